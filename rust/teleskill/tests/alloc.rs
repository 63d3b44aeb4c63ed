//! The per-cycle path allocates nothing: a counting global allocator around pipeline calls.
//! Counts are per thread (teleskill-testkit), so the harness's threads never disturb them.

use teleskill_testkit::allocations_during;

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

use teleskill::dynamics::{self, DynamicsData7, DynamicsDataN};
use teleskill::panda::panda;

#[test]
fn pipeline_allocates_nothing() {
    let model = panda();
    let mut d7 = DynamicsData7::new(&model).unwrap();
    let mut dn = DynamicsDataN::new(&model).unwrap();
    let mut q = [0.1, -0.5, 0.2, -2.0, 0.3, 1.5, 0.6];
    let dq = [0.2, -0.1, 0.3, 0.1, -0.2, 0.4, 0.1];
    let mut checksum = 0.0;
    let count = allocations_during(|| for k in 0..1000 {
        q[0] = 0.001 * k as f64;
        dynamics::pipeline(&model, &mut d7, &q, &dq).unwrap();
        dynamics::pipeline(&model, &mut dn, &q, &dq).unwrap();
        dynamics::pipeline7(&model, &mut d7, &q, &dq).unwrap();
        let _ = dynamics::singularity_metrics(&d7);
        checksum += d7.task_inertia[(0, 0)] + dn.nullspace_t[(0, 0)];
        // error paths too: a NaN input is rejected without allocating
        let mut bad = q;
        bad[2] = f64::NAN;
        assert!(dynamics::pipeline(&model, &mut d7, &bad, &dq).is_err());
    });
    assert!(checksum.is_finite());
    assert_eq!(count, 0, "allocations in 1000 cycles");
    // the counter does see allocations on this thread
    assert!(allocations_during(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
}

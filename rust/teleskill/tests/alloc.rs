//! The per-cycle path allocates nothing: a counting global allocator around pipeline calls.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

use teleskill::dynamics::{self, DynamicsData7, DynamicsDataN};
use teleskill::panda::panda;

#[test]
fn pipeline_allocates_nothing() {
    let model = panda();
    let mut d7 = DynamicsData7::new(&model).unwrap();
    let mut dn = DynamicsDataN::new(&model).unwrap();
    let mut q = [0.1, -0.5, 0.2, -2.0, 0.3, 1.5, 0.6];
    let dq = [0.2, -0.1, 0.3, 0.1, -0.2, 0.4, 0.1];
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    let mut checksum = 0.0;
    for k in 0..1000 {
        q[0] = 0.001 * k as f64;
        dynamics::pipeline(&model, &mut d7, &q, &dq).unwrap();
        dynamics::pipeline(&model, &mut dn, &q, &dq).unwrap();
        let _ = dynamics::singularity_metrics(&d7);
        checksum += d7.task_inertia[(0, 0)] + dn.nullspace_t[(0, 0)];
        // error paths too: a NaN input is rejected without allocating
        let mut bad = q;
        bad[2] = f64::NAN;
        assert!(dynamics::pipeline(&model, &mut d7, &bad, &dq).is_err());
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(checksum.is_finite());
    assert_eq!(after - before, 0, "allocations in 1000 cycles");
}

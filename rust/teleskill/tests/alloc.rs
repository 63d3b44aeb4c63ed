//! The per-cycle path allocates nothing: a counting global allocator around pipeline calls.
//! Only allocations made by the measuring thread count (the test harness's own threads may
//! allocate at any time).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static MEASURING: Cell<bool> = const { Cell::new(false) };
}

fn note_allocation() {
    if MEASURING.try_with(|m| m.get()).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        System.realloc(ptr, layout, new_size)
    }
}

/// Allocations made by this thread while running `f`.
fn allocations_during<F: FnOnce()>(f: F) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    MEASURING.with(|m| m.set(true));
    f();
    MEASURING.with(|m| m.set(false));
    ALLOCATIONS.load(Ordering::SeqCst) - before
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
    let mut checksum = 0.0;
    let count = allocations_during(|| for k in 0..1000 {
        q[0] = 0.001 * k as f64;
        dynamics::pipeline(&model, &mut d7, &q, &dq).unwrap();
        dynamics::pipeline(&model, &mut dn, &q, &dq).unwrap();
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

//! Test support shared by the teleskill crates.
//!
//! [`CountingAllocator`] proves that a 1 kHz path allocates nothing (the idea of Pinocchio's
//! `EIGEN_RUNTIME_NO_MALLOC`): install it in a test binary with
//! `#[global_allocator] static A: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;`
//! and measure with [`allocations_during`]. Counts are per thread, so the test harness's own
//! threads, which may allocate at any time, never disturb a measurement.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

/// The system allocator, counting allocations and reallocations made by each thread.
pub struct CountingAllocator;

fn note_allocation() {
    // try_with: during thread teardown the counter may already be gone
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations made by this thread so far (only meaningful with [`CountingAllocator`] installed).
pub fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

/// Allocations made by this thread while `f` runs.
pub fn allocations_during<F: FnOnce()>(f: F) -> u64 {
    let before = allocations();
    f();
    allocations() - before
}

//! A lock-free single-writer / single-reader slot for `Copy` values (a triple buffer).
//!
//! Three cells: the writer owns one (back), the reader owns one (front), the third is shared
//! (middle). `write` fills the back cell and swaps it with the middle one, marking it fresh;
//! `read` swaps the front cell with the middle one if it is fresh. Each side only ever touches
//! the cell it owns, and ownership moves by one atomic swap, so neither side waits, spins or
//! allocates, and the reader always gets the newest complete value (older ones are dropped,
//! which is what a policy's action hand-over wants).

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;

const FRESH: usize = 0b100;
const INDEX: usize = 0b011;

struct Shared<T> {
    cells: [UnsafeCell<T>; 3],
    /// Index of the middle cell, plus [`FRESH`] when it holds a value not yet read.
    middle: AtomicUsize,
    /// Values written so far.
    written: AtomicU64,
}

// SAFETY: a cell is only accessed by the side that owns its index; ownership is transferred by
// the AcqRel swap of `middle`, which orders the owner's writes before the next owner's reads.
unsafe impl<T: Send> Sync for Shared<T> {}

/// The writing end (exactly one).
pub struct SlotWriter<T> {
    shared: Arc<Shared<T>>,
    back: usize,
}

/// The reading end (exactly one).
pub struct SlotReader<T> {
    shared: Arc<Shared<T>>,
    front: usize,
}

/// A new slot whose three cells start as `init`: (writer, reader).
pub fn slot<T: Copy + Send>(init: T) -> (SlotWriter<T>, SlotReader<T>) {
    let shared = Arc::new(Shared {
        cells: [UnsafeCell::new(init), UnsafeCell::new(init), UnsafeCell::new(init)],
        middle: AtomicUsize::new(1),
        written: AtomicU64::new(0),
    });
    (SlotWriter { shared: shared.clone(), back: 0 }, SlotReader { shared, front: 2 })
}

impl<T: Copy + Send> SlotWriter<T> {
    /// Publishes `value` (never blocks).
    pub fn write(&mut self, value: &T) {
        // SAFETY: `back` is owned by this writer (see `Shared`).
        unsafe { *self.shared.cells[self.back].get() = *value };
        let old = self.shared.middle.swap(self.back | FRESH, Ordering::AcqRel);
        self.back = old & INDEX;
        self.shared.written.fetch_add(1, Ordering::Release);
    }

    /// Values written so far.
    pub fn written(&self) -> u64 {
        self.shared.written.load(Ordering::Acquire)
    }
}

impl<T: Copy + Send> SlotReader<T> {
    /// The newest value if one arrived since the last call (never blocks, never allocates).
    pub fn read(&mut self) -> Option<&T> {
        if self.shared.middle.load(Ordering::Acquire) & FRESH == 0 {
            return None;
        }
        let old = self.shared.middle.swap(self.front, Ordering::AcqRel);
        self.front = old & INDEX;
        // SAFETY: `front` is now owned by this reader.
        Some(unsafe { &*self.shared.cells[self.front].get() })
    }

    /// Values the writer has published so far.
    pub fn written(&self) -> u64 {
        self.shared.written.load(Ordering::Acquire)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn newest_value_wins_and_is_read_once() {
        let (mut w, mut r) = slot([0u64; 4]);
        assert!(r.read().is_none());
        w.write(&[1; 4]);
        w.write(&[2; 4]);
        assert_eq!(r.read(), Some(&[2; 4]));
        assert!(r.read().is_none());
        w.write(&[3; 4]);
        assert_eq!(r.read(), Some(&[3; 4]));
        assert_eq!(w.written(), 3);
    }

    #[test]
    fn concurrent_reader_never_sees_a_torn_value() {
        // each value is [k; 64]: a torn read would mix two k
        let (mut w, mut r) = slot([0u64; 64]);
        let writer = std::thread::spawn(move || {
            for k in 1..=200_000u64 {
                w.write(&[k; 64]);
            }
        });
        let mut last = 0;
        let mut reads = 0;
        while last < 200_000 {
            if let Some(v) = r.read() {
                assert!(v.iter().all(|x| *x == v[0]), "torn value");
                assert!(v[0] > last, "went backwards: {} after {last}", v[0]);
                last = v[0];
                reads += 1;
            }
        }
        writer.join().unwrap();
        assert!(reads > 0);
    }
}

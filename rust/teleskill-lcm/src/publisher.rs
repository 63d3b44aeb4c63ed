//! The publisher thread: the 1 kHz loop hands messages over through a bounded lock-free queue
//! (crossbeam's `ArrayQueue`, preallocated) and never blocks or allocates; a thread of its own encodes and
//! publishes them through liblcm. When the queue is full the message is dropped and counted.

use crate::transport::{Lcm, LcmError};
use crate::AnyMessage;
use crossbeam_queue::ArrayQueue;
use std::ffi::CString;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// How long the publisher thread sleeps when the queue is empty (bounds the added latency) [µs].
pub const IDLE_SLEEP_US: u64 = 100;

/// Counters of a [`Publisher`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PublisherStats {
    /// Messages handed to `push` and accepted.
    pub queued: u64,
    /// Messages published by liblcm.
    pub published: u64,
    /// Messages dropped because the queue was full (or the channel index was unknown).
    pub dropped: u64,
    /// Messages that failed to encode or publish.
    pub failed: u64,
}

#[derive(Default)]
struct Shared {
    queued: AtomicU64,
    published: AtomicU64,
    dropped: AtomicU64,
    failed: AtomicU64,
    stop: AtomicBool,
}

/// Handle to the publisher thread. `push` may be called from one real-time thread (it is also safe from
/// several: the queue is MPMC). Dropping the handle drains the queue and joins the thread.
pub struct Publisher {
    queue: Arc<ArrayQueue<(u8, AnyMessage)>>,
    shared: Arc<Shared>,
    channels: usize,
    thread: Option<JoinHandle<()>>,
}

impl Publisher {
    /// Pins the publisher thread to CPU `cpu` (`None`: the CPU the caller runs on now, e.g.
    /// called from the control thread after it pinned itself). See [`crate::affinity`] for why a
    /// shared core makes the push cheaper. Returns the CPU; on error nothing changes.
    pub fn pin_to_cpu(&self, cpu: Option<usize>) -> Result<usize, String> {
        crate::affinity::pin(self.thread.as_ref(), cpu)
    }

    /// Starts liblcm on `url` (see [`Lcm::new`]) and a thread publishing on `channels` (indexed by
    /// position in `push`), with room for `capacity` queued messages (allocated now, once).
    pub fn spawn(url: Option<&str>, channels: &[&str], capacity: usize) -> Result<Publisher, LcmError> {
        let lcm = Lcm::new(url)?;
        let names: Vec<CString> = channels
            .iter()
            .map(|c| CString::new(*c).map_err(|_| LcmError::InvalidName(c.to_string())))
            .collect::<Result<_, _>>()?;
        if names.len() > u8::MAX as usize {
            return Err(LcmError::InvalidName(format!("{} channels (at most 255)", names.len())));
        }
        let queue: Arc<ArrayQueue<(u8, AnyMessage)>> = Arc::new(ArrayQueue::new(capacity.max(1)));
        let shared = Arc::new(Shared::default());
        let (q, s) = (queue.clone(), shared.clone());
        let thread = std::thread::Builder::new()
            .name("teleskill-lcm-publisher".into())
            .spawn(move || {
                let mut buf = vec![0u8; 1 << 16];
                loop {
                    match q.pop() {
                        Some((ch, msg)) => {
                            let ok = msg
                                .encode(&mut buf)
                                .ok()
                                .and_then(|n| lcm.publish(&names[ch as usize], &buf[..n]).ok())
                                .is_some();
                            let counter = if ok { &s.published } else { &s.failed };
                            counter.fetch_add(1, Ordering::Relaxed);
                        }
                        None if s.stop.load(Ordering::Acquire) => break,
                        None => std::thread::sleep(Duration::from_micros(IDLE_SLEEP_US)),
                    }
                }
            })
            .map_err(|e| LcmError::Create { url: format!("publisher thread: {e}") })?;
        Ok(Publisher { queue, shared, channels: channels.len(), thread: Some(thread) })
    }

    /// Queues `msg` for channel number `channel`. Never blocks, never allocates: returns `false` (and
    /// counts a drop) when the queue is full or the channel number is unknown.
    #[inline]
    pub fn push(&self, channel: usize, msg: AnyMessage) -> bool {
        if channel >= self.channels {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        match self.queue.push((channel as u8, msg)) {
            Ok(()) => {
                self.shared.queued.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(_) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> PublisherStats {
        PublisherStats {
            queued: self.shared.queued.load(Ordering::Relaxed),
            published: self.shared.published.load(Ordering::Relaxed),
            dropped: self.shared.dropped.load(Ordering::Relaxed),
            failed: self.shared.failed.load(Ordering::Relaxed),
        }
    }

    /// Publishes what is queued, stops the thread and returns the final counters.
    pub fn shutdown(mut self) -> PublisherStats {
        self.stop();
        self.stats()
    }

    fn stop(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Publisher {
    fn drop(&mut self) {
        self.stop();
    }
}

//! A publisher for the 1 kHz loop that encodes on the caller's thread into preallocated byte
//! slots and hands the slots to a publisher thread through two bounded lock-free queues
//! (crossbeam's `ArrayQueue`: `free` → caller encodes → `full` → thread publishes → `free`).
//!
//! Unlike [`crate::Publisher`] (which moves message values), nothing owned by a message crosses
//! the queue, so types with strings (`wrench_t.frame_id`) are pushed without cloning them:
//! [`SlotPublisher::push`] never blocks and never allocates. A full queue drops the message and
//! counts it.

use crate::codec::LcmMessage;
use crate::transport::{Lcm, LcmError};
use crossbeam_queue::ArrayQueue;
use std::ffi::CString;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Bytes per slot: robot_state_t encodes to 537 bytes, controller_status_t to 84, wrench_t with a
/// short frame id to ~170, teleop_state_t to 154.
pub const SLOT_BYTES: usize = 1024;
/// Largest number of slots [`SlotPublisher::spawn`] accepts.
pub const MAX_SLOTS: usize = 1 << 16;

struct Slot {
    channel: u8,
    len: usize,
    buf: [u8; SLOT_BYTES],
}

#[derive(Default)]
struct Counters {
    queued: AtomicU64,
    published: AtomicU64,
    dropped: AtomicU64,
    failed: AtomicU64,
    stop: AtomicBool,
}

/// Counters of a [`SlotPublisher`] (messages).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SlotStats {
    /// Accepted into the queue.
    pub queued: u64,
    /// Handed to liblcm and published.
    pub published: u64,
    /// Dropped: the queue was full (or the channel number unknown).
    pub dropped: u64,
    /// Failed to encode (larger than a slot) or liblcm refused to publish.
    pub failed: u64,
}

/// See the module documentation. `push` is for one thread at a time (the queues are MPMC, so
/// several are safe too); `stats` and `flush` from any thread. Dropping it publishes what is
/// queued and joins the thread.
pub struct SlotPublisher {
    free: Arc<ArrayQueue<Box<Slot>>>,
    full: Arc<ArrayQueue<Box<Slot>>>,
    counters: Arc<Counters>,
    channels: usize,
    thread: Option<JoinHandle<()>>,
}

impl SlotPublisher {
    /// Pins the publisher thread to CPU `cpu` (`None`: the CPU the caller runs on now, e.g.
    /// called from the control thread after it pinned itself). See [`crate::affinity`] for why a
    /// shared core makes the push cheaper. Returns the CPU; on error nothing changes.
    pub fn pin_to_cpu(&self, cpu: Option<usize>) -> Result<usize, String> {
        crate::affinity::pin(self.thread.as_ref(), cpu)
    }

    /// Starts liblcm on `url` ([`Lcm::new`]: `None` uses `LCM_DEFAULT_URL`, else LCM's default)
    /// and a publisher thread for `channels` (indexed by position in [`Self::push`], at most
    /// 255), with `capacity` slots (1..=[`MAX_SLOTS`]) allocated now, once.
    pub fn spawn(url: Option<&str>, channels: &[&str], capacity: usize) -> Result<SlotPublisher, LcmError> {
        if capacity == 0 || capacity > MAX_SLOTS {
            return Err(LcmError::InvalidName(format!("queue capacity {capacity} (1..={MAX_SLOTS})")));
        }
        if channels.is_empty() || channels.len() > u8::MAX as usize {
            return Err(LcmError::InvalidName(format!("{} channels (1..=255)", channels.len())));
        }
        let names: Vec<CString> = channels
            .iter()
            .map(|c| CString::new(*c).map_err(|_| LcmError::InvalidName(c.to_string())))
            .collect::<Result<_, _>>()?;
        let lcm = Lcm::new(url)?;
        let free = Arc::new(ArrayQueue::new(capacity));
        for _ in 0..capacity {
            let _ = free.push(Box::new(Slot { channel: 0, len: 0, buf: [0; SLOT_BYTES] }));
        }
        let full: Arc<ArrayQueue<Box<Slot>>> = Arc::new(ArrayQueue::new(capacity));
        let counters = Arc::new(Counters::default());
        let (f, q, c) = (free.clone(), full.clone(), counters.clone());
        let thread = std::thread::Builder::new()
            .name("tsk-lcm-slots".into())
            .spawn(move || loop {
                match q.pop() {
                    Some(slot) => {
                        let ok = lcm.publish(&names[slot.channel as usize], &slot.buf[..slot.len]).is_ok();
                        // count before the slot goes back, so flush sees published + failed == queued
                        (if ok { &c.published } else { &c.failed }).fetch_add(1, Ordering::Release);
                        let _ = f.push(slot);
                    }
                    None if c.stop.load(Ordering::Acquire) => break,
                    None => std::thread::sleep(Duration::from_micros(crate::publisher::IDLE_SLEEP_US)),
                }
            })
            .map_err(|e| LcmError::Create { url: format!("publisher thread: {e}") })?;
        Ok(SlotPublisher { free, full, counters, channels: channels.len(), thread: Some(thread) })
    }

    /// Encodes `msg` into a free slot and queues it for channel number `channel`. Never blocks,
    /// never allocates. `false` when it was dropped (no free slot, unknown channel: counted in
    /// `dropped`) or did not fit a slot (counted in `failed`).
    #[inline]
    pub fn push<T: LcmMessage>(&self, channel: usize, msg: &T) -> bool {
        if channel >= self.channels {
            self.counters.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        let Some(mut slot) = self.free.pop() else {
            self.counters.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        };
        match msg.encode(&mut slot.buf) {
            Ok(n) => {
                slot.channel = channel as u8;
                slot.len = n;
                // count first: the publisher thread may publish it at once
                self.counters.queued.fetch_add(1, Ordering::Release);
                if let Err(slot) = self.full.push(slot) {
                    // cannot happen (both queues hold `capacity` slots), but never lose a slot
                    self.counters.queued.fetch_sub(1, Ordering::Release);
                    self.counters.dropped.fetch_add(1, Ordering::Relaxed);
                    let _ = self.free.push(slot);
                    return false;
                }
                true
            }
            Err(_) => {
                self.counters.failed.fetch_add(1, Ordering::Relaxed);
                let _ = self.free.push(slot);
                false
            }
        }
    }

    /// Counters so far (allocation-free).
    pub fn stats(&self) -> SlotStats {
        let c = &self.counters;
        SlotStats {
            queued: c.queued.load(Ordering::Acquire),
            published: c.published.load(Ordering::Acquire),
            dropped: c.dropped.load(Ordering::Relaxed),
            failed: c.failed.load(Ordering::Acquire),
        }
    }

    /// Waits until every queued message was handed to liblcm, at most `timeout`; `false` on
    /// timeout. Not for the control loop.
    pub fn flush(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            let c = &self.counters;
            if c.published.load(Ordering::Acquire) + c.failed.load(Ordering::Acquire) >= c.queued.load(Ordering::Acquire) {
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }
}

impl Drop for SlotPublisher {
    fn drop(&mut self) {
        self.counters.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Compute-time statistics of a control step [s]: the last and the largest so far, from a
/// duration the caller measured (a monotonic clock read around the step). Allocation-free.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ComputeTimes {
    /// Last measured step [s] (NaN before the first).
    pub last: f64,
    /// Largest step so far [s] (NaN before the first).
    pub max: f64,
    /// Steps longer than the period given to [`Self::record`] (they finished after their deadline).
    pub late: i64,
}

impl ComputeTimes {
    pub fn new() -> Self {
        ComputeTimes { last: f64::NAN, max: f64::NAN, late: 0 }
    }

    /// Records one step of `seconds`; a step longer than `period` [s] counts as late.
    #[inline]
    pub fn record(&mut self, seconds: f64, period: f64) {
        self.last = seconds;
        self.max = if self.max.is_nan() { seconds } else { self.max.max(seconds) };
        self.late += (seconds > period) as i64;
    }
}

/// Microseconds since the Unix epoch by the wall clock (LCM's `utime`); allocation-free.
pub fn utime_now() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros() as i64)
}

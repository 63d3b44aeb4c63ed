//! The policy thread: waits for an observation from the loop, runs the policy, publishes the
//! chunk. It may allocate and take milliseconds; the loop only ever polls the two slots.

use crate::slot::{SlotReader, SlotWriter};
use crate::{ActionChunk, Observation, Policy};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Counters shared with the policy thread.
#[derive(Debug, Default)]
pub struct RunnerStats {
    /// Observations answered (with or without a chunk).
    pub answered: AtomicU64,
    /// Chunks published.
    pub published: AtomicU64,
    /// Inferences that returned an error.
    pub errors: AtomicU64,
    /// Total and largest inference time [ns].
    pub total_ns: AtomicU64,
    pub max_ns: AtomicU64,
    pub last_error: Mutex<String>,
}

/// A running policy thread; stops and joins on drop.
pub struct PolicyRunner {
    stop: Arc<AtomicBool>,
    stats: Arc<RunnerStats>,
    handle: Option<JoinHandle<()>>,
}

impl PolicyRunner {
    /// Spawns the thread: each new observation read from `observations` is answered once.
    pub fn spawn(
        mut policy: Box<dyn Policy>,
        mut observations: SlotReader<Observation>,
        mut actions: SlotWriter<ActionChunk>,
    ) -> Result<Self, crate::PolicyError> {
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(RunnerStats::default());
        let (s, st) = (stop.clone(), stats.clone());
        let handle = std::thread::Builder::new()
            .name("teleskill-policy".into())
            .spawn(move || {
                let mut chunk = ActionChunk::default();
                while !s.load(Ordering::Acquire) {
                    let Some(obs) = observations.read().copied() else {
                        std::thread::sleep(Duration::from_micros(100));
                        continue;
                    };
                    let t = Instant::now();
                    match policy.act(&obs, &mut chunk) {
                        Ok(true) => {
                            actions.write(&chunk);
                            st.published.fetch_add(1, Ordering::AcqRel);
                        }
                        Ok(false) => {}
                        Err(e) => {
                            st.errors.fetch_add(1, Ordering::AcqRel);
                            if let Ok(mut m) = st.last_error.lock() {
                                *m = e.to_string();
                            }
                        }
                    }
                    let ns = t.elapsed().as_nanos() as u64;
                    st.total_ns.fetch_add(ns, Ordering::AcqRel);
                    st.max_ns.fetch_max(ns, Ordering::AcqRel);
                    st.answered.fetch_add(1, Ordering::AcqRel);
                }
            })
            .map_err(|e| crate::PolicyError::Config(format!("spawning the policy thread: {e}")))?;
        Ok(PolicyRunner { stop, stats, handle: Some(handle) })
    }

    pub fn stats(&self) -> &RunnerStats {
        &self.stats
    }

    /// Waits (wall clock, up to `timeout`) until `n` observations have been answered; false on timeout.
    /// For lock-step simulation only — a real-time loop never calls this.
    pub fn wait_answered(&self, n: u64, timeout: Duration) -> bool {
        let t = Instant::now();
        while self.stats.answered.load(Ordering::Acquire) < n {
            if t.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(Duration::from_micros(50));
        }
        true
    }
}

impl Drop for PolicyRunner {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

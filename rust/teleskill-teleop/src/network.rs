//! A simulated one-way link for tests and the simulator app: fixed delay with uniform jitter,
//! random loss, packets delivered in arrival order (so jitter reorders them, as UDP does).
//! The in-flight queue has a fixed capacity chosen at construction; sending and polling
//! allocate nothing.

/// Link settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkConfig {
    /// Mean one-way delay [s] (half the round trip).
    pub delay: f64,
    /// Jitter as a fraction of the delay: each packet's delay is uniform in delay·(1 ± jitter).
    pub jitter: f64,
    /// Probability that a packet is lost [0, 1].
    pub loss: f64,
    /// Seed of the link's random numbers (xorshift64*).
    pub seed: u64,
}

impl LinkConfig {
    pub fn ideal() -> Self {
        LinkConfig { delay: 0.0, jitter: 0.0, loss: 0.0, seed: 1 }
    }
}

/// A simulated link carrying packets of type `T`.
#[derive(Debug, Clone)]
pub struct Link<T: Copy> {
    cfg: LinkConfig,
    queue: Vec<(f64, T)>,
    rng: u64,
    /// Packets dropped by loss, and because the queue was full.
    pub lost: u64,
    pub overflowed: u64,
}

impl<T: Copy> Link<T> {
    /// A link holding at most `capacity` packets in flight.
    pub fn new(cfg: LinkConfig, capacity: usize) -> Self {
        Link { cfg, queue: Vec::with_capacity(capacity), rng: cfg.seed.max(1), lost: 0, overflowed: 0 }
    }

    fn uniform(&mut self) -> f64 {
        // xorshift64* (Vigna 2016)
        let mut x = self.rng;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.rng = x;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Sends `pkt` at time `now`.
    pub fn send(&mut self, now: f64, pkt: T) {
        let lost = self.uniform() < self.cfg.loss;
        let j = (self.uniform() * 2.0 - 1.0) * self.cfg.jitter;
        if lost {
            self.lost += 1;
            return;
        }
        if self.queue.len() == self.queue.capacity() {
            self.overflowed += 1;
            return;
        }
        self.queue.push((now + self.cfg.delay * (1.0 + j), pkt));
    }

    /// Delivers every packet due by `now`, earliest arrival first.
    pub fn poll(&mut self, now: f64, mut deliver: impl FnMut(&T)) {
        loop {
            let mut best: Option<usize> = None;
            for (i, (t, _)) in self.queue.iter().enumerate() {
                if *t <= now + 1e-12 && best.map_or(true, |b| *t < self.queue[b].0) {
                    best = Some(i);
                }
            }
            match best {
                Some(i) => {
                    let (_, p) = self.queue.swap_remove(i);
                    deliver(&p);
                }
                None => break,
            }
        }
    }

    /// Packets in flight.
    pub fn in_flight(&self) -> usize {
        self.queue.len()
    }
}

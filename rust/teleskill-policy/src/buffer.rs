//! The N-step action buffer (thesis §8.3.1, decode layer: "we create a buffer … to store the N
//! steps"): every accepted chunk is kept while any of its waypoints is still ahead, and the
//! target at time t is read from the chunks that cover t.
//!
//! Two policies, chosen by [`BufferMode`]:
//! - **temporal ensembling** (ACT, Zhao et al. 2023, §IV "temporal ensemble"): the target is the
//!   weighted mean of every covering chunk's prediction for t, weights wᵢ = exp(−m·i) with
//!   i = 0 for the *oldest* chunk, normalised (ACT's convention: a small m weights old and new
//!   predictions nearly equally; larger m favours the oldest, i.e. smooths more);
//! - **replacement**: only the newest covering chunk counts (each new chunk replaces the rest).
//!
//! Within one chunk, the prediction for t interpolates its waypoints linearly (positions) and
//! by normalised linear interpolation (quaternions); waypoint i belongs to t₀ + (i+1)·T, and
//! the interval (t₀, t₀ + T] before the first waypoint reads the first waypoint (the chunk
//! leads the robot, as the demonstrator's command did). Quaternions are averaged by the
//! sign-aligned weighted sum, normalised (accurate for the nearby orientations of one task;
//! Markley et al. 2007 give the exact eigenvector mean). Nothing here allocates after `new`.

use crate::{ActionChunk, Waypoint};

/// How overlapping chunks are combined.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BufferMode {
    /// ACT temporal ensembling with weight exponent m ≥ 0 (per chunk of age rank).
    TemporalEnsemble { m: f64 },
    /// The newest chunk replaces the older ones.
    Replace,
}

/// Ring of the chunks still relevant.
pub struct ActionBuffer {
    mode: BufferMode,
    chunks: Vec<ActionChunk>,
    /// Index of the oldest chunk and number held.
    head: usize,
    count: usize,
}

fn nlerp(a: &[f64; 4], b: &[f64; 4], u: f64) -> [f64; 4] {
    let s = if a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() < 0.0 { -1.0 } else { 1.0 };
    let mut q = [0.0; 4];
    for k in 0..4 {
        q[k] = a[k] * (1.0 - u) + s * b[k] * u;
    }
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    q.map(|x| x / n)
}

impl ActionBuffer {
    /// A buffer holding at most `capacity` chunks (≥ 1; normally N, so every chunk that can
    /// still cover the present is kept).
    pub fn new(mode: BufferMode, capacity: usize) -> Result<Self, crate::PolicyError> {
        if capacity == 0 || capacity > 4 * crate::MAX_STEPS {
            return Err(crate::PolicyError::Config(format!("buffer capacity must be 1..{}, got {capacity}", 4 * crate::MAX_STEPS)));
        }
        if let BufferMode::TemporalEnsemble { m } = mode {
            if !(m.is_finite() && m >= 0.0) {
                return Err(crate::PolicyError::Config(format!("ensemble weight m must be finite and ≥ 0, got {m}")));
            }
        }
        Ok(ActionBuffer { mode, chunks: vec![ActionChunk::default(); capacity], head: 0, count: 0 })
    }

    pub fn mode(&self) -> BufferMode {
        self.mode
    }

    /// Chunks held.
    pub fn len(&self) -> usize {
        self.count
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Forgets every chunk (after a hold).
    pub fn clear(&mut self) {
        self.count = 0;
    }

    /// Adds a chunk (already checked by the bounds); the oldest is dropped when full.
    pub fn push(&mut self, chunk: &ActionChunk) {
        let cap = self.chunks.len();
        if self.count == cap {
            self.head = (self.head + 1) % cap;
            self.count -= 1;
        }
        let slot = (self.head + self.count) % cap;
        self.chunks[slot] = *chunk;
        self.count += 1;
    }

    /// Drops the chunks whose last waypoint lies before `t`.
    pub fn prune(&mut self, t: f64) {
        while self.count > 0 {
            let c = &self.chunks[self.head];
            if c.observation_time + c.len as f64 * c.period < t {
                self.head = (self.head + 1) % self.chunks.len();
                self.count -= 1;
            } else {
                break;
            }
        }
    }

    fn chunk_at(c: &ActionChunk, t: f64) -> Option<Waypoint> {
        if c.len == 0 || !(c.period > 0.0) {
            return None;
        }
        let u = (t - c.observation_time) / c.period - 1.0;
        let last = (c.len - 1) as f64;
        if !(u >= -1.0 && u <= last) {
            return None;
        }
        let u = u.max(0.0);
        let i = (u.floor() as usize).min(c.len - 1);
        let f = u - i as f64;
        let a = &c.waypoints[i];
        if f <= 0.0 || i + 1 >= c.len {
            return Some(*a);
        }
        let b = &c.waypoints[i + 1];
        let mut p = [0.0; 3];
        for k in 0..3 {
            p[k] = a.position[k] * (1.0 - f) + b.position[k] * f;
        }
        Some(Waypoint { position: p, orientation: nlerp(&a.orientation, &b.orientation, f) })
    }

    /// The target for time `t`, or `None` if no chunk covers it.
    pub fn target_at(&self, t: f64) -> Option<Waypoint> {
        let cap = self.chunks.len();
        match self.mode {
            BufferMode::Replace => {
                for k in (0..self.count).rev() {
                    if let Some(w) = Self::chunk_at(&self.chunks[(self.head + k) % cap], t) {
                        return Some(w);
                    }
                }
                None
            }
            BufferMode::TemporalEnsemble { m } => {
                let mut wsum = 0.0;
                let mut p = [0.0; 3];
                let mut q = [0.0; 4];
                let mut reference: Option<[f64; 4]> = None;
                let mut rank = 0.0;
                for k in 0..self.count {
                    let Some(w) = Self::chunk_at(&self.chunks[(self.head + k) % cap], t) else { continue };
                    let weight = (-m * rank).exp();
                    rank += 1.0;
                    let r = *reference.get_or_insert(w.orientation);
                    let s = if r.iter().zip(&w.orientation).map(|(x, y)| x * y).sum::<f64>() < 0.0 { -1.0 } else { 1.0 };
                    for j in 0..3 {
                        p[j] += weight * w.position[j];
                    }
                    for j in 0..4 {
                        q[j] += weight * s * w.orientation[j];
                    }
                    wsum += weight;
                }
                if wsum == 0.0 {
                    return None;
                }
                let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                Some(Waypoint { position: p.map(|x| x / wsum), orientation: q.map(|x| x / n) })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk(t0: f64, x0: f64, n: usize) -> ActionChunk {
        let mut c = ActionChunk { observation_time: t0, period: 0.1, len: n, ..Default::default() };
        for i in 0..n {
            c.waypoints[i] = Waypoint { position: [x0 + 0.01 * (i + 1) as f64, 0.0, 0.0], orientation: [1.0, 0.0, 0.0, 0.0] };
        }
        c
    }

    #[test]
    fn one_chunk_interpolates_its_waypoints_in_time() {
        let mut b = ActionBuffer::new(BufferMode::Replace, 4).unwrap();
        b.push(&chunk(1.0, 0.0, 5));
        assert_eq!(b.target_at(1.05).unwrap().position[0], 0.01); // before the first waypoint: the first
        assert!((b.target_at(1.25).unwrap().position[0] - 0.025).abs() < 1e-12);
        assert!((b.target_at(1.5).unwrap().position[0] - 0.05).abs() < 1e-12);
        assert!(b.target_at(1.51).is_none());
        assert!(b.target_at(0.99).is_none());
    }

    #[test]
    fn ensembling_weights_follow_act_and_replacement_takes_the_newest() {
        let m = 0.5;
        let mut e = ActionBuffer::new(BufferMode::TemporalEnsemble { m }, 4).unwrap();
        let mut r = ActionBuffer::new(BufferMode::Replace, 4).unwrap();
        // two chunks predicting different x for t = 1.3
        for b in [&mut e, &mut r] {
            b.push(&chunk(1.0, 0.0, 5)); // predicts 0.03 at 1.3
            b.push(&chunk(1.1, 1.0, 5)); // predicts 1.02 at 1.3
        }
        let (w0, w1) = (1.0, (-m).exp());
        let want = (w0 * 0.03 + w1 * 1.02) / (w0 + w1);
        assert!((e.target_at(1.3).unwrap().position[0] - want).abs() < 1e-12);
        assert!((r.target_at(1.3).unwrap().position[0] - 1.02).abs() < 1e-12);
    }

    #[test]
    fn prune_and_capacity_drop_the_oldest() {
        let mut b = ActionBuffer::new(BufferMode::Replace, 2).unwrap();
        b.push(&chunk(0.0, 0.0, 3));
        b.push(&chunk(0.1, 0.0, 3));
        b.push(&chunk(0.2, 0.0, 3));
        assert_eq!(b.len(), 2);
        b.prune(0.45);
        assert_eq!(b.len(), 1);
        b.prune(10.0);
        assert!(b.is_empty());
        assert!(ActionBuffer::new(BufferMode::Replace, 0).is_err());
        assert!(ActionBuffer::new(BufferMode::TemporalEnsemble { m: f64::NAN }, 3).is_err());
    }
}

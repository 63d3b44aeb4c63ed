//! Loop health: per-step compute time, late and missed cycles from the robot clock.

/// Counters of the control loop's timing, carried in every [`crate::ControlOutput`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopHealth {
    /// Steps run since construction.
    pub steps: u64,
    /// Steps whose robot-clock interval exceeded `late_factor`·period (a late cycle).
    pub late_cycles: u64,
    /// Periods with no step at all, estimated as round(Δt/period) − 1 summed over steps.
    pub missed_cycles: u64,
    /// Steps whose clock did not advance (Δt ≤ 0; repeated or out-of-order input).
    pub non_monotonic: u64,
    /// Compute time of the last step [ns].
    pub last_compute_ns: u64,
    /// Largest compute time seen [ns].
    pub max_compute_ns: u64,
    /// Robot-clock interval of the last step [s] (0 on the first step).
    pub last_period: f64,
}

/// Nominal control period of the Franka loop [s].
pub const DEFAULT_PERIOD: f64 = 1e-3;
/// A cycle counts as late when its interval exceeds this multiple of the period.
pub const DEFAULT_LATE_FACTOR: f64 = 1.5;

/// Tracks the robot clock between steps and updates a [`LoopHealth`].
#[derive(Debug, Clone)]
pub struct LoopClock {
    period: f64,
    late_factor: f64,
    last_time: Option<f64>,
    /// The counters.
    pub health: LoopHealth,
}

impl LoopClock {
    /// A clock with nominal period `period` [s] (> 0) and late threshold `late_factor`·period.
    pub fn new(period: f64, late_factor: f64) -> Self {
        LoopClock { period, late_factor, last_time: None, health: LoopHealth::default() }
    }

    /// Records a step at robot time `time` [s]; returns the interval since the last step
    /// (the nominal period on the first step or when the clock is not usable).
    pub fn tick(&mut self, time: f64) -> f64 {
        self.health.steps += 1;
        let dt = match self.last_time {
            Some(last) if time.is_finite() => time - last,
            _ => {
                if time.is_finite() {
                    self.last_time = Some(time);
                }
                self.health.last_period = 0.0;
                return self.period;
            }
        };
        self.last_time = Some(time);
        self.health.last_period = dt;
        if !(dt > 0.0) {
            self.health.non_monotonic += 1;
            return self.period;
        }
        if dt > self.late_factor * self.period {
            self.health.late_cycles += 1;
            let missed = (dt / self.period).round() as u64;
            self.health.missed_cycles += missed.saturating_sub(1);
        }
        dt
    }

    /// Records the compute time of the step just finished [ns].
    pub fn record_compute(&mut self, ns: u64) {
        self.health.last_compute_ns = ns;
        self.health.max_compute_ns = self.health.max_compute_ns.max(ns);
    }

    /// Nominal period [s].
    pub fn period(&self) -> f64 {
        self.period
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_late_and_missed_cycles() {
        let mut c = LoopClock::new(1e-3, 1.5);
        c.tick(0.0);
        c.tick(0.001);
        c.tick(0.0014); // early: fine
        c.tick(0.0044); // 3 ms late: 2 missed
        c.tick(0.0044); // repeated
        assert_eq!(c.health.steps, 5);
        assert_eq!(c.health.late_cycles, 1);
        assert_eq!(c.health.missed_cycles, 2);
        assert_eq!(c.health.non_monotonic, 1);
    }
}

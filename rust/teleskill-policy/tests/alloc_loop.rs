//! The 1 kHz side of a policy run (slot read, bounds, N-step buffer with ensembling, watchdog,
//! bridge, controller, simulator) allocates nothing per tick while the policy thread runs
//! beside it (and allocates as it likes: counts are per thread).

use teleskill_policy::simloop::{run_policy, RunConfig};
use teleskill_policy::{ActionChunk, Observation, Policy, PolicyError};

#[global_allocator]
static GLOBAL: teleskill_testkit::CountingAllocator = teleskill_testkit::CountingAllocator;

/// Moves 5 cm along y in chunks, allocating in the policy thread on purpose; goes silent and
/// emits NaN for a while so the hold and refusal paths run too.
struct Wander;

impl Policy for Wander {
    fn period(&self) -> f64 {
        0.05
    }
    fn act(&mut self, obs: &Observation, out: &mut ActionChunk) -> Result<bool, PolicyError> {
        let garbage: Vec<u8> = vec![1; 4096];
        std::hint::black_box(&garbage);
        if obs.time > 1.0 && obs.time < 1.5 {
            return Ok(false);
        }
        out.observation_time = obs.time;
        out.period = 0.05;
        out.len = 10;
        for i in 0..10 {
            let s = ((obs.time + 0.05 * (i + 1) as f64) / 3.0).min(1.0);
            out.waypoints[i].position = [obs.position[0], 0.05 * s, obs.position[2]];
            out.waypoints[i].orientation = obs.orientation;
        }
        if obs.time > 2.0 && obs.time < 2.3 {
            out.waypoints[2].position[0] = f64::NAN;
        }
        Ok(true)
    }
}

#[test]
fn the_policy_loop_does_not_allocate_per_tick() {
    let cfg = RunConfig::new(0.05, 10, 3.0);
    let r = run_policy(Box::new(Wander), &cfg, &teleskill_testkit::allocations).unwrap();
    assert!(r.executor.accepted > 30 && r.executor.holds >= 1 && r.executor.rejected_non_finite > 0, "{:?}", r.executor);
    assert_eq!(r.loop_allocations, 0);
}

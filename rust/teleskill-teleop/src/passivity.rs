//! Time-domain passivity layer for a delayed position–force teleoperator.
//!
//! **Formulation.** The time-domain passivity approach (TDPA) of Hannaford & Ryu,
//! "Time-domain passivity control of haptic interfaces", IEEE T-RA 18(1), 2002, and
//! Ryu, Kwon & Hannaford, "Stable teleoperation with time-domain passivity control",
//! IEEE T-RA 20(2), 2004, extended to time-varying delay by Ryu & Preusche, "Stable bilateral
//! control of teleoperators under time-varying communication delay: time domain passivity
//! approach", ICRA 2007 (energies observed at each port, split into input and output flows,
//! cumulative input energy transmitted to the other side).
//!
//! The two-port observed here is the *whole teleoperator between the operator and the
//! environment*: the communication channel **and** the follower controller, robot and its
//! contact port. The leader port is the stylus (force `u` the teleoperator applies to it,
//! velocity `ẋ_m`); the environment port is the follower's tool point (force `f_app = −f_ext`
//! the robot applies to the environment, velocity `ẋ_r`). Watching the channel alone misses
//! energy generated between the channel and the environment (sampled stiff contact, the
//! follower's discrete controller): a channel observer reads zero at zero delay while such a
//! loop oscillates. Powers counted positive *into* the teleoperator:
//!
//! - leader port: `P_L = α·(−u·ẋ_m)`, with α = s_p / k_f (position scale over force scale),
//!   the power scaling of a scaled teleoperator (leader power k_f·f·ẋ_m equals follower power
//!   f·s_p·ẋ_m divided by α), so both ports are measured in follower units;
//! - environment port: `P_E = f_ext·ẋ_r + m_ext·ω_r` (force–velocity and torque–angular
//!   velocity: the rotational port counts too, so a stiff rotational contact is watched
//!   like a stiff wall); for a leader that renders torque (a 6-axis device) the leader port
//!   adds α_r·(−τ·ω_m) with α_r = s_o / k_t.
//!
//! Each port keeps a [`PortLedger`]: E_in = Σ max(P, 0)·Δt, E_out = Σ max(−P, 0)·Δt. Each port
//! keeps a share σ of its own input energy as credit for its side's output and sends the rest,
//! (1 − σ)·E_in, to the other side (cumulative, so loss and reordering are harmless: the
//! receiver keeps the largest value seen); every joule of input is credited exactly once.
//! With σ = 0 this is the observer pair of Ryu & Preusche (ICRA 2007, eqs 9–10); σ > 0 lets
//! a side return energy it was given itself without waiting a round trip, which removes the
//! chatter a pure cross-credit controller shows around a static contact. The shares are per
//! port, all 0.5 by default: the leader's translational port σ_L (`leader_share`), its
//! rotational port σ_Lr (`leader_rotation_share`, 6-axis devices) and the environment port
//! σ_E (`follower_share`). The trade-off is the leader's σ_L. A friction stroke spends at the
//! follower all the energy the operator puts in, joule for joule, so it needs σ_L = 0 to reach
//! the end: 0.5 stalls it at 37 % of a 0.2 m stroke at μ = 0.3
//! (tests/bilateral.rs). A held static contact wants σ_L > 0: with σ_L = 0 the Touch press test
//! renders 0.94 N of its 2.9 N feedback. Choose per task (the layup demo's stroke uses 0).
//! A 6-axis device holding a stiff rotational contact chatters with σ_Lr = 0. Written for the
//! leader's ports t, r and the environment port E:
//!
//! - leader: E_out,L(k) ≤ σ_L·E_in,Lt(k) + σ_Lr·E_in,Lr(k) + (1 − σ_E)·E_in,E(k − T_b) + E₀ (the feedback may give
//!   the operator only energy that entered), by removing the part of the feedback force along
//!   the stylus velocity (the impedance-type passivity controller of Ryu et al. 2004, a
//!   variable damper whose force is never larger than the feedback it corrects);
//! - follower: E_out,E(k) ≤ σ_E·E_in,E(k) + (1 − σ_L)·E_in,Lt(k − T_f) + (1 − σ_Lr)·E_in,Lr(k − T_f) + E₀ (the robot may push
//!   into the environment only energy that entered), by stopping the target's advance and relaxing it
//!   — position and orientation — towards the robot (the position-drift form of Artigas, Ryu, Preusche, "Time domain
//!   passivity control for position-position teleoperation architectures", Presence 19(5),
//!   2010); the drift is returned at a bounded speed once energy is available, so the
//!   target never jumps.
//!
//! E₀ (`initial_energy`) is the energy the teleoperator may be considered to store at start;
//! adding the two inequalities, each port's input appears once with σ and once with 1 − σ,
//! so passivity reads Σ(P_L + P_E)·Δt ≥ −2·E₀ for all time, for any delay, jitter or loss and
//! any shares (the other side's credit is only ever older, hence smaller).

use crate::{check, ConfigError};

/// Settings of the passivity layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassivityConfig {
    /// Off = plain position–force teleoperation (for comparison; unstable under delay).
    pub enabled: bool,
    /// Initial energy E₀ each side may spend before the other side's energy arrives [J].
    pub initial_energy: f64,
    /// Time constant of the follower target's relaxation towards the robot while the
    /// follower is energy-limited [s].
    pub relax_time: f64,
    /// Speed at which a drift left by the follower controller is returned [m/s].
    pub drift_return_speed: f64,
    /// Angular speed at which an orientation drift left by the follower controller is
    /// returned [rad/s].
    pub drift_return_rate: f64,
    /// Share σ_L ∈ [0, 1] of the leader's translational port input energy (force–velocity)
    /// the leader keeps as credit for its own output (the rest goes to the follower).
    pub leader_share: f64,
    /// Share σ_Lr ∈ [0, 1] of the leader's rotational port input energy (torque–angular
    /// velocity, 6-axis devices) kept the same way.
    pub leader_rotation_share: f64,
    /// Share σ_E ∈ [0, 1] of the environment port's input energy the follower keeps as credit
    /// for its own output (the rest goes to the leader).
    pub follower_share: f64,
}

impl Default for PassivityConfig {
    fn default() -> Self {
        PassivityConfig { enabled: true, initial_energy: 0.05, relax_time: 0.02, drift_return_speed: 0.02, drift_return_rate: 0.2, leader_share: 0.5, leader_rotation_share: 0.5, follower_share: 0.5 }
    }
}

impl PassivityConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check("passivity.initial_energy", self.initial_energy, 0.0, false)?;
        check("passivity.relax_time", self.relax_time, 0.0, true)?;
        check("passivity.drift_return_speed", self.drift_return_speed, 0.0, false)?;
        check("passivity.drift_return_rate", self.drift_return_rate, 0.0, false)?;
        if !(self.leader_share >= 0.0 && self.leader_share <= 1.0) {
            return Err(ConfigError { field: "passivity.leader_share", reason: "must be in [0, 1]" });
        }
        if !(self.leader_rotation_share >= 0.0 && self.leader_rotation_share <= 1.0) {
            return Err(ConfigError { field: "passivity.leader_rotation_share", reason: "must be in [0, 1]" });
        }
        if !(self.follower_share >= 0.0 && self.follower_share <= 1.0) {
            return Err(ConfigError { field: "passivity.follower_share", reason: "must be in [0, 1]" });
        }
        Ok(())
    }
}

/// Cumulative input and output energy of one port [J].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PortLedger {
    /// Σ max(P, 0)·Δt: energy that entered the teleoperator through this port.
    pub energy_in: f64,
    /// Σ max(−P, 0)·Δt: energy the teleoperator gave out through this port.
    pub energy_out: f64,
}

impl PortLedger {
    /// Adds one sample of power `p` (positive into the teleoperator) held for `dt`. A
    /// non-finite sample is ignored (the ledger never becomes NaN).
    #[inline]
    pub fn add(&mut self, p: f64, dt: f64) {
        let e = p * dt;
        if !e.is_finite() {
            return;
        }
        if e > 0.0 {
            self.energy_in += e;
        } else {
            self.energy_out -= e;
        }
    }

    /// E_in − E_out: net energy absorbed through this port [J].
    pub fn net(&self) -> f64 {
        self.energy_in - self.energy_out
    }
}

/// Leader-side passivity controller (Ryu et al. 2004, impedance-type port): returns the
/// device force after removing, if needed, the component along the stylus velocity `v` that
/// would make this step's output exceed the `available` energy [J, leader units]. The result
/// is never larger in norm than `u`, and its power u'·v never exceeds max(u·v, 0)
/// nor `available`/dt when `available` ≥ 0.
#[inline]
pub fn limit_output_force<const N: usize>(u: &nalgebra::SVector<f64, N>, v: &nalgebra::SVector<f64, N>, available: f64, dt: f64) -> nalgebra::SVector<f64, N> {
    let p_out = u.dot(v); // power delivered to the stylus
    let allowed = available.max(0.0);
    let v2 = v.norm_squared();
    if p_out <= 0.0 || p_out * dt <= allowed || !(v2 > 1e-18) {
        return *u;
    }
    // remove c·v with c = (p_out − allowed/dt)/|v|² ∈ (0, p_out/|v|²]
    let c = (p_out - allowed / dt) / v2;
    u - v * c
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn ledger_splits_flows() {
        let mut l = PortLedger::default();
        l.add(2.0, 0.5);
        l.add(-1.0, 0.5);
        l.add(f64::NAN, 1.0);
        assert_eq!(l.energy_in, 1.0);
        assert_eq!(l.energy_out, 0.5);
        assert_eq!(l.net(), 0.5);
    }

    #[test]
    fn limiter_caps_output_power_and_never_grows_the_force() {
        let u = Vector3::new(2.0, 1.0, -0.5);
        let v = Vector3::new(0.1, 0.0, 0.0);
        // plenty of energy: unchanged
        assert_eq!(limit_output_force(&u, &v, 1.0, 1e-3), u);
        // none: the force does no work on the stylus
        let w = limit_output_force(&u, &v, 0.0, 1e-3);
        assert!(w.dot(&v).abs() < 1e-15 && w.norm() <= u.norm());
        // some: exactly the available energy is given out this step
        let w = limit_output_force(&u, &v, 1e-4, 1e-3);
        assert!((w.dot(&v) * 1e-3 - 1e-4).abs() < 1e-15, "{}", w.dot(&v));
        // an input (u·v < 0) is never touched
        assert_eq!(limit_output_force(&-u, &v, 0.0, 1e-3), -u);
    }
}

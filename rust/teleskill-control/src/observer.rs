//! Momentum-based joint disturbance observer (the generalised-momentum residual).
//!
//! De Luca, Albu-Schäffer, Haddadin and Hirzinger, "Collision detection and safe reaction with
//! the DLR-III lightweight manipulator arm", IROS 2006, eq. (6) (also De Luca & Mattone,
//! ICRA 2005): with the generalised momentum p = M(q)q̇, whose dynamics are
//! ṗ = τ + Cᵀ(q,q̇)q̇ − g(q) + τ_d, the residual
//!
//! r(t) = K_O·( p(t) − p(0) − ∫₀ᵗ (τ + Cᵀq̇ − g + r) ds )
//!
//! obeys ṙ = K_O·(τ_d − r): a first-order low-pass (time constant 1/K_O per joint) of the
//! disturbance torque τ_d — joint friction (τ_d = −τ_f), model error and external torques
//! alike — without joint accelerations and without inverting M. Cᵀq̇ is taken as Ṁq̇ − Cq̇
//! (Ṁ = C + Cᵀ), Ṁ from the difference of M between consecutive steps.
//!
//! Use: run the dynamics pipeline at (q, q̇) — the controller does every cycle — then call
//! [`MomentumObserver::step`] with the joint torque that acted on the arm (on a Franka the
//! commanded torque plus the gravity the firmware adds, or the measured `tau_J`). Compensation
//! adds −r to the commanded torque. Because r contains *every* non-modelled torque, including
//! contact forces, compensate only on joints/phases where that is wanted (e.g. free motion), or
//! subtract the F/T sensor's Jᵀ·w_ext from r first ([`MomentumObserver::residual`] is the
//! total). The step allocates nothing.

use crate::{Matrix7, Vector7};
use teleskill::dynamics::DynamicsData7;

/// The observer state (see the module doc).
#[derive(Debug, Clone)]
pub struct MomentumObserver {
    gain: Vector7,
    dt: f64,
    p0: Vector7,
    integral: Vector7,
    residual: Vector7,
    m_prev: Matrix7,
    started: bool,
    rejected: u64,
}

impl MomentumObserver {
    /// Observer with per-joint gains K_O [1/s] (finite, > 0; K_O·dt < 1) for period `dt` [s].
    pub fn new(gain: [f64; 7], dt: f64) -> Result<Self, crate::ConfigError> {
        crate::check_pos("observer.dt", dt)?;
        for (i, k) in gain.iter().enumerate() {
            if !(k.is_finite() && *k > 0.0 && k * dt < 1.0) {
                return Err(crate::ConfigError { field: format!("observer.gain[{i}]"), reason: "must be finite, > 0 and < 1/dt" });
            }
        }
        Ok(MomentumObserver {
            gain: Vector7::from_column_slice(&gain),
            dt,
            p0: Vector7::zeros(),
            integral: Vector7::zeros(),
            residual: Vector7::zeros(),
            m_prev: Matrix7::zeros(),
            started: false,
            rejected: 0,
        })
    }

    /// Forgets the history: the next step restarts with r = 0.
    pub fn reset(&mut self) {
        self.started = false;
        self.integral.fill(0.0);
        self.residual.fill(0.0);
    }

    /// One cycle. `data` holds the dynamics at the current (q, q̇) (after
    /// `teleskill::dynamics::pipeline`), `dq` is that q̇ and `tau` the joint torque that acted
    /// over the last cycle [N·m]. Returns the residual r ≈ τ_d [N·m]. A non-finite input leaves
    /// the residual unchanged (counted in [`Self::rejected`]).
    pub fn step(&mut self, data: &DynamicsData7, dq: &Vector7, tau: &Vector7) -> &Vector7 {
        let m = &data.mass_matrix;
        let finite = dq.iter().chain(tau.iter()).chain(m.iter()).chain(data.gravity_torque.iter()).chain(data.coriolis_torque.iter()).all(|v| v.is_finite());
        if !finite {
            self.rejected += 1;
            return &self.residual;
        }
        let p = m * dq;
        if !self.started {
            self.p0 = p;
            self.m_prev.copy_from(m);
            self.integral.fill(0.0);
            self.residual.fill(0.0);
            self.started = true;
            return &self.residual;
        }
        // β = g − Cᵀq̇ = g + Cq̇ − Ṁq̇
        let mdot_dq = (m - self.m_prev) * dq / self.dt;
        for i in 0..7 {
            let beta = data.gravity_torque[i] + data.coriolis_torque[i] - mdot_dq[i];
            self.integral[i] += (tau[i] - beta + self.residual[i]) * self.dt;
            self.residual[i] = self.gain[i] * (p[i] - self.p0[i] - self.integral[i]);
        }
        self.m_prev.copy_from(m);
        &self.residual
    }

    /// The last residual (estimated disturbance torque τ_d) [N·m].
    pub fn residual(&self) -> &Vector7 {
        &self.residual
    }

    /// Steps refused for non-finite input.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

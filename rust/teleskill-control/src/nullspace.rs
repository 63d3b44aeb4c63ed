//! Null-space posture task: joint centring (thesis eqs 7.12–7.13) and a posture PD, projected
//! with the dynamically consistent Nᵀ = I − Jᵀ·J̄ᵀ (eqs 7.9–7.11) so they do not disturb the task.

use crate::{check_nonneg, ConfigError, Matrix7, Vector7, DOF};

/// Gains of the null-space task. All zero = no null-space torque.
#[derive(Debug, Clone, PartialEq)]
pub struct NullspaceConfig {
    /// Joint-centring gain K_o: τ_n = K_o·∂Q/∂q [N·m] (default), or τ_n = M·K_o·∂Q/∂q [1/s²]
    /// as in thesis eq 7.12 when `centring_mass_weighted`.
    pub centring_gain: f64,
    /// Use eq 7.12's M-weighted form. Its equilibrium is Nᵀ·M·∇Q = 0, which is *not* the
    /// maximum of Q on the task's self-motion manifold (that needs Nᵀ·∇Q = 0, i.e. the
    /// unweighted form), so it can settle at a pose with a lower Q than it started from.
    pub centring_mass_weighted: bool,
    /// Posture stiffness k_ns [N·m/rad] towards [`crate::ControlInput::posture`].
    pub posture_stiffness: f64,
    /// Joint damping d_ns of the null-space motion [N·m·s/rad].
    pub damping: f64,
    /// Joint ranges used by Q(q): lower and upper limit [rad].
    pub joint_lower: [f64; DOF],
    pub joint_upper: [f64; DOF],
}

impl NullspaceConfig {
    /// Only damping (2 N·m·s/rad), with the joint ranges of `model`.
    pub fn new(model: &teleskill::RobotModel) -> Self {
        let mut lower = [-1.0; DOF];
        let mut upper = [1.0; DOF];
        for (i, (lo, hi)) in model.position_limits().enumerate().take(DOF) {
            lower[i] = lo;
            upper[i] = hi;
        }
        NullspaceConfig { centring_gain: 0.0, centring_mass_weighted: false, posture_stiffness: 0.0, damping: 2.0, joint_lower: lower, joint_upper: upper }
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        check_nonneg("nullspace.gains", &[self.centring_gain, self.posture_stiffness, self.damping])?;
        for i in 0..DOF {
            if !(self.joint_lower[i].is_finite() && self.joint_upper[i].is_finite() && self.joint_lower[i] < self.joint_upper[i]) {
                return Err(ConfigError { field: format!("nullspace.joint_lower/upper[{i}]"), reason: "need finite lower < upper" });
            }
        }
        Ok(())
    }
}

/// Q(q) = −½·Σ((qᵢ − q_mid,ᵢ)/(q_max,ᵢ − q_min,ᵢ))² (thesis eq 7.13); 0 at the range centres.
pub fn centring_cost(cfg: &NullspaceConfig, q: &Vector7) -> f64 {
    let mut s = 0.0;
    for i in 0..DOF {
        let range = cfg.joint_upper[i] - cfg.joint_lower[i];
        let mid = 0.5 * (cfg.joint_upper[i] + cfg.joint_lower[i]);
        let x = (q[i] - mid) / range;
        s += x * x;
    }
    -0.5 * s
}

/// ∂Q/∂q of eq 7.13: −(qᵢ − q_mid,ᵢ)/(q_max,ᵢ − q_min,ᵢ)², written into `out`.
pub fn centring_gradient_to(cfg: &NullspaceConfig, q: &Vector7, out: &mut Vector7) {
    for i in 0..DOF {
        let range = cfg.joint_upper[i] - cfg.joint_lower[i];
        let mid = 0.5 * (cfg.joint_upper[i] + cfg.joint_lower[i]);
        out[i] = -(q[i] - mid) / (range * range);
    }
}

/// The unprojected null-space torque τ₀ = K_o·∂Q/∂q (or M·K_o·∂Q/∂q, eq 7.12) plus
/// k_ns·(q_ns − q) − d_ns·q̇, written into `out`; `posture` None drops the posture PD.
pub fn task_torque_to(cfg: &NullspaceConfig, mass: &Matrix7, q: &Vector7, dq: &Vector7, posture: Option<&Vector7>, out: &mut Vector7) {
    let mut grad = Vector7::zeros();
    if cfg.centring_gain != 0.0 {
        centring_gradient_to(cfg, q, &mut grad);
        grad *= cfg.centring_gain;
        if cfg.centring_mass_weighted {
            out.gemv(1.0, mass, &grad, 0.0);
        } else {
            *out = grad;
        }
    } else {
        out.fill(0.0);
    }
    if let Some(qn) = posture {
        if cfg.posture_stiffness != 0.0 {
            for i in 0..DOF {
                out[i] += cfg.posture_stiffness * (qn[i] - q[i]);
            }
        }
    }
    for i in 0..DOF {
        out[i] -= cfg.damping * dq[i];
    }
}

/// τ_null = Nᵀ·τ₀ (eq 7.9) into `out`.
#[inline]
pub fn project_to(nullspace_t: &Matrix7, tau0: &Vector7, out: &mut Vector7) {
    out.gemv(1.0, nullspace_t, tau0, 0.0);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_matches_finite_difference() {
        let model = teleskill::panda::panda();
        let cfg = NullspaceConfig::new(&model);
        let q = Vector7::from_column_slice(&[0.3, -0.5, 1.2, -2.0, 0.4, 2.5, -1.0]);
        let mut g = Vector7::zeros();
        centring_gradient_to(&cfg, &q, &mut g);
        let h = 1e-6;
        for i in 0..DOF {
            let mut a = q;
            let mut b = q;
            a[i] += h;
            b[i] -= h;
            let fd = (centring_cost(&cfg, &a) - centring_cost(&cfg, &b)) / (2.0 * h);
            assert!((fd - g[i]).abs() < 1e-8, "joint {i}: {fd} vs {}", g[i]);
        }
    }
}

//! Forward-dynamics simulator of a 7-DoF arm at a fixed step (default 1 kHz).
//!
//! q̈ = M(q)⁻¹·(τ_cmd [+ g] − C(q,q̇)q̇ − g(q) − D_j·q̇ + Jᵀ·(w_contact + w_ext)) (eq 3.1 solved for
//! q̈, M⁻¹ by Cholesky), integrated semi-implicitly (q̇ ← q̇ + q̈·dt, then q ← q + q̇·dt).
//! Optional contact of a tool point with a plane: spring–damper normal force, regularised
//! Coulomb friction. `robot_adds_gravity` emulates a Franka, whose firmware adds g(q) to the
//! commanded torque.

use crate::{Vector6, Vector7, DOF};
use nalgebra::{Matrix3, Vector3};
use teleskill::dynamics::{pipeline, DynamicsData7};
use teleskill::linalg::cholesky_solve_in_place;
use teleskill::RobotModel;

/// A plane the tool point can press on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneContact {
    /// A point on the plane [m, base].
    pub point: Vector3<f64>,
    /// Unit normal pointing out of the surface (towards the free side).
    pub normal: Vector3<f64>,
    /// Normal stiffness [N/m] and damping [N·s/m].
    pub stiffness: f64,
    pub damping: f64,
    /// Coulomb friction coefficient μ and the slip speed at which it is reached [m/s].
    pub friction: f64,
    pub slip_speed: f64,
    /// Contact point in the tip frame [m].
    pub tool_offset: Vector3<f64>,
}

impl PlaneContact {
    /// A horizontal plane at height `z` [m], 20 kN/m, 300 N·s/m, μ = 0.3, contact at the tip origin.
    pub fn horizontal(z: f64) -> Self {
        PlaneContact {
            point: Vector3::new(0.0, 0.0, z),
            normal: Vector3::z(),
            stiffness: 2.0e4,
            damping: 300.0,
            friction: 0.3,
            slip_speed: 0.01,
            tool_offset: Vector3::zeros(),
        }
    }
}

/// Simulator settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Integration step [s].
    pub dt: f64,
    /// Add g(q) to the commanded torque, as the Franka firmware does.
    pub robot_adds_gravity: bool,
    /// Viscous joint friction [N·m·s/rad].
    pub joint_damping: [f64; DOF],
    pub plane: Option<PlaneContact>,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig { dt: 1e-3, robot_adds_gravity: true, joint_damping: [0.05; DOF], plane: None }
    }
}

/// The simulated arm: state, last contact wrench, a user external wrench input.
pub struct Simulator {
    model: RobotModel,
    data: DynamicsData7,
    pub cfg: SimConfig,
    /// Joint positions [rad] and velocities [rad/s].
    pub q: Vector7,
    pub dq: Vector7,
    /// Simulated time [s].
    pub time: f64,
    /// Wrench applied by the outside world at the tip origin, base axes [N, N·m] (held until changed).
    pub external_wrench: Vector6,
    contact_wrench: Vector6,
    acc: Vector7,
}

impl Simulator {
    /// A simulator of `model` (7 coordinates) starting at rest at `q0`.
    pub fn new(model: &RobotModel, cfg: SimConfig, q0: &[f64; DOF]) -> Result<Self, teleskill::Error> {
        let data = DynamicsData7::new(model)?;
        let mut s = Simulator {
            model: model.clone(),
            data,
            cfg,
            q: Vector7::from_column_slice(q0),
            dq: Vector7::zeros(),
            time: 0.0,
            external_wrench: Vector6::zeros(),
            contact_wrench: Vector6::zeros(),
            acc: Vector7::zeros(),
        };
        pipeline(&s.model, &mut s.data, s.q.as_slice(), s.dq.as_slice())?;
        s.contact_wrench = s.contact();
        Ok(s)
    }

    /// Tip pose of the current state.
    pub fn tip(&self) -> (&Matrix3<f64>, &Vector3<f64>) {
        (&self.data.o_t_tip.r, &self.data.o_t_tip.p)
    }

    /// The dynamics at the current state.
    pub fn dynamics(&self) -> &DynamicsData7 {
        &self.data
    }

    /// Joint accelerations of the last step [rad/s²].
    pub fn acceleration(&self) -> &Vector7 {
        &self.acc
    }

    /// Contact wrench the plane applies to the robot at the tip origin, base axes [N, N·m].
    pub fn contact_wrench(&self) -> &Vector6 {
        &self.contact_wrench
    }

    /// What an ideal wrist F/T sensor reads: contact + external wrench (environment on robot).
    pub fn measured_wrench(&self) -> Vector6 {
        self.contact_wrench + self.external_wrench
    }

    /// Tool point (contact point) [m, base].
    pub fn tool_point(&self) -> Vector3<f64> {
        let off = self.cfg.plane.map(|p| p.tool_offset).unwrap_or_else(Vector3::zeros);
        self.data.o_t_tip.p + self.data.o_t_tip.r * off
    }

    fn contact(&self) -> Vector6 {
        let Some(pl) = self.cfg.plane else { return Vector6::zeros() };
        let r = self.data.o_t_tip.r;
        let p = self.data.o_t_tip.p;
        let lever = r * pl.tool_offset;
        let c = p + lever;
        let depth = -(c - pl.point).dot(&pl.normal);
        if depth <= 0.0 {
            return Vector6::zeros();
        }
        let twist = self.data.jacobian.matrix * self.dq;
        let v = Vector3::new(twist[0], twist[1], twist[2]);
        let w = Vector3::new(twist[3], twist[4], twist[5]);
        let vc = v + w.cross(&lever);
        let vn = vc.dot(&pl.normal);
        let fn_ = (pl.stiffness * depth - pl.damping * vn).max(0.0);
        let vt = vc - pl.normal * vn;
        let speed = vt.norm();
        let ft = if speed > 1e-12 { -vt * (pl.friction * fn_ * (speed / pl.slip_speed).tanh() / speed) } else { Vector3::zeros() };
        let f = pl.normal * fn_ + ft;
        let m = lever.cross(&f);
        Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
    }

    /// Advances one step with commanded torque `tau` [N·m] (non-finite entries count as 0,
    /// as a drive would reject them). Allocation-free.
    pub fn step(&mut self, tau: &Vector7) -> Result<(), teleskill::Error> {
        pipeline(&self.model, &mut self.data, self.q.as_slice(), self.dq.as_slice())?;
        self.contact_wrench = self.contact();
        let w = self.contact_wrench + self.external_wrench;
        let mut rhs = Vector7::zeros();
        rhs.gemv_tr(1.0, &self.data.jacobian.matrix, &w, 0.0);
        for i in 0..DOF {
            let cmd = if tau[i].is_finite() { tau[i] } else { 0.0 };
            let g = self.data.gravity_torque[i];
            rhs[i] += cmd + if self.cfg.robot_adds_gravity { g } else { 0.0 } - g - self.data.coriolis_torque[i]
                - self.cfg.joint_damping[i] * self.dq[i];
        }
        cholesky_solve_in_place(&self.data.mass_cholesky, &mut rhs);
        self.acc = rhs;
        self.dq += self.acc * self.cfg.dt;
        self.q += self.dq * self.cfg.dt;
        self.time += self.cfg.dt;
        pipeline(&self.model, &mut self.data, self.q.as_slice(), self.dq.as_slice())?;
        self.contact_wrench = self.contact();
        Ok(())
    }
}

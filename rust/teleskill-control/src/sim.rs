//! Forward-dynamics simulator of any loaded serial-chain model at a fixed step (default 1 kHz).
//!
//! q̈ = M(q)⁻¹·(τ_cmd [+ g] − C(q,q̇)q̇ − g(q) − d_j·q̇ + Jᵀ·(w_contact + w_ext)) (thesis eq 3.1
//! solved for q̈, M⁻¹ by the Cholesky factor of the dynamics pipeline), integrated
//! semi-implicitly (q̇ ← q̇ + q̈·dt, then q ← q + q̇·dt). Optional contact of a tool point with a
//! plane: spring–damper normal force, regularised Coulomb friction. `robot_adds_gravity`
//! emulates a Franka, whose firmware adds g(q) to the commanded torque.
//!
//! [`Simulator`] is the fixed-size 7-DoF fast path; [`SimulatorN`] runs any model size on the
//! same code (`DynamicsData<Dyn>`). Both allocate nothing per step.
//!
//! Optional joint friction ([`crate::friction::JointFriction`], smooth Stribeck + viscous,
//! [`GenericSimulator::set_joint_friction`]) and rotor armature (reflected motor inertia added to
//! the diagonal of M, [`GenericSimulator::set_armature`]). Friction with a small regularisation
//! velocity is a stiff damper near zero speed (slope F_c/v_ε ≈ 50 N·m·s/rad against a wrist
//! inertia of ≈ 0.01 kg·m²), which explicit Euler at 1 ms cannot integrate; it is integrated
//! linearly implicitly (Rosenbrock–Euler, Hairer & Wanner, *Solving ODEs II*, §IV.7):
//! (M + A + dt·∂τ_f/∂q̇)·q̈ = rhs(q, q̇), so the friction torque used is
//! τ_f(q̇) + ∂τ_f/∂q̇·(q̇⁺ − q̇), its value at the end-of-step velocity to first order.
//! [`GenericSimulator::friction_torque`] returns that torque (what friction did in the step).
//! Without friction and armature the step is exactly the one above. The realistic plant
//! (model mismatch, sensing, delay) is built on this simulator in [`crate::plant`].

use nalgebra::{allocator::Allocator, DefaultAllocator, Dim, Dyn, Matrix3, OVector, Vector3, Vector6, U6, U7};
use crate::friction::JointFriction;
use teleskill::dynamics::{pipeline, DynamicsData};
use teleskill::linalg::{cholesky_in_place, cholesky_solve_in_place};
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
    /// Viscous joint friction, same on every joint [N·m·s/rad].
    pub joint_damping: f64,
    pub plane: Option<PlaneContact>,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig { dt: 1e-3, robot_adds_gravity: true, joint_damping: 0.05, plane: None }
    }
}

/// The simulated arm: state, last contact wrench, a user external wrench input.
pub struct GenericSimulator<D: Dim>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    model: RobotModel,
    data: DynamicsData<D>,
    pub cfg: SimConfig,
    /// Joint positions [rad] and velocities [rad/s].
    pub q: OVector<f64, D>,
    pub dq: OVector<f64, D>,
    /// Simulated time [s].
    pub time: f64,
    /// Wrench applied by the outside world at the tip origin, base axes [N, N·m] (held until changed).
    pub external_wrench: Vector6<f64>,
    contact_wrench: Vector6<f64>,
    acc: OVector<f64, D>,
    /// Per-coordinate friction (empty: none).
    friction: Vec<JointFriction>,
    /// Reflected rotor inertia per coordinate [kg·m²] (zeros: none).
    armature: OVector<f64, D>,
    /// Friction torque of the last step [N·m].
    friction_torque: OVector<f64, D>,
    /// Workspace of the implicit step: M + A + dt·∂τ_f/∂q̇, then its Cholesky factor.
    implicit: nalgebra::OMatrix<f64, D, D>,
}

/// The 7-DoF simulator (Panda fast path).
pub type Simulator = GenericSimulator<U7>;
/// The simulator for any number of coordinates.
pub type SimulatorN = GenericSimulator<Dyn>;

impl<D: Dim> GenericSimulator<D>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    /// A simulator of `model` starting at rest at `q0` (length = model coordinates).
    pub fn new(model: &RobotModel, cfg: SimConfig, q0: &[f64]) -> Result<Self, teleskill::Error> {
        let data = DynamicsData::<D>::new(model)?;
        let n = D::from_usize(model.nq());
        if q0.len() != model.nq() {
            return Err(teleskill::Error::SizeMismatch { what: "q0", expected: model.nq(), got: q0.len() });
        }
        let mut s = GenericSimulator {
            model: model.clone(),
            data,
            cfg,
            q: OVector::<f64, D>::from_iterator_generic(n, nalgebra::U1, q0.iter().copied()),
            dq: OVector::<f64, D>::zeros_generic(n, nalgebra::U1),
            time: 0.0,
            external_wrench: Vector6::zeros(),
            contact_wrench: Vector6::zeros(),
            acc: OVector::<f64, D>::zeros_generic(n, nalgebra::U1),
            friction: Vec::new(),
            armature: OVector::<f64, D>::zeros_generic(n, nalgebra::U1),
            friction_torque: OVector::<f64, D>::zeros_generic(n, nalgebra::U1),
            implicit: nalgebra::OMatrix::<f64, D, D>::zeros_generic(n, n),
        };
        pipeline(&s.model, &mut s.data, s.q.as_slice(), s.dq.as_slice())?;
        s.contact_wrench = s.contact();
        Ok(s)
    }

    /// Sets the load payload of the simulated arm (a grasped object, libfranka's `m_load`
    /// convention), effective from the next step. The model is unchanged on error.
    pub fn set_load(&mut self, load: teleskill::model::Payload) -> Result<(), teleskill::Error> {
        self.model.set_load(load)
    }

    /// Sets the joint friction, one entry per coordinate (an empty slice removes it). Each
    /// entry is validated; on error nothing changes.
    pub fn set_joint_friction(&mut self, friction: &[JointFriction]) -> Result<(), teleskill::Error> {
        if !friction.is_empty() && friction.len() != self.q.len() {
            return Err(teleskill::Error::SizeMismatch { what: "joint friction", expected: self.q.len(), got: friction.len() });
        }
        for (i, f) in friction.iter().enumerate() {
            f.validate().map_err(|why| teleskill::Error::Model { reason: format!("joint friction [{i}]: {why}") })?;
        }
        self.friction.clear();
        if friction.iter().any(|f| !f.is_zero()) {
            self.friction.extend_from_slice(friction);
        }
        Ok(())
    }

    /// The joint friction in effect (empty: none).
    pub fn joint_friction(&self) -> &[JointFriction] {
        &self.friction
    }

    /// Sets the reflected rotor inertia added to each diagonal entry of M [kg·m²] (finite,
    /// ≥ 0; one per coordinate). On error nothing changes.
    pub fn set_armature(&mut self, armature: &[f64]) -> Result<(), teleskill::Error> {
        if armature.len() != self.q.len() {
            return Err(teleskill::Error::SizeMismatch { what: "armature", expected: self.q.len(), got: armature.len() });
        }
        if !armature.iter().all(|a| a.is_finite() && *a >= 0.0) {
            return Err(teleskill::Error::Model { reason: "armature must be finite and ≥ 0".into() });
        }
        self.armature.copy_from_slice(armature);
        Ok(())
    }

    /// Friction torque of the last step per coordinate [N·m] (zero without friction): the
    /// friction power of the step is −friction_torque·q̇.
    pub fn friction_torque(&self) -> &OVector<f64, D> {
        &self.friction_torque
    }

    /// The model the simulator integrates (with its payloads).
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Tip pose of the current state.
    pub fn tip(&self) -> (&Matrix3<f64>, &Vector3<f64>) {
        (&self.data.o_t_tip.r, &self.data.o_t_tip.p)
    }

    /// The dynamics at the current state.
    pub fn dynamics(&self) -> &DynamicsData<D> {
        &self.data
    }

    /// Joint accelerations of the last step [rad/s²].
    pub fn acceleration(&self) -> &OVector<f64, D> {
        &self.acc
    }

    /// Contact wrench the plane applies to the robot at the tip origin, base axes [N, N·m].
    pub fn contact_wrench(&self) -> &Vector6<f64> {
        &self.contact_wrench
    }

    /// What an ideal wrist F/T sensor reads: contact + external wrench (environment on robot).
    pub fn measured_wrench(&self) -> Vector6<f64> {
        self.contact_wrench + self.external_wrench
    }

    /// Tool point (contact point) [m, base].
    pub fn tool_point(&self) -> Vector3<f64> {
        let off = self.cfg.plane.map(|p| p.tool_offset).unwrap_or_else(Vector3::zeros);
        self.data.o_t_tip.p + self.data.o_t_tip.r * off
    }

    fn contact(&self) -> Vector6<f64> {
        let Some(pl) = self.cfg.plane else { return Vector6::zeros() };
        let r = self.data.o_t_tip.r;
        let p = self.data.o_t_tip.p;
        let lever = r * pl.tool_offset;
        let c = p + lever;
        let depth = -(c - pl.point).dot(&pl.normal);
        if depth <= 0.0 {
            return Vector6::zeros();
        }
        let twist = &self.data.jacobian.matrix * &self.dq;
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
    pub fn step(&mut self, tau: &OVector<f64, D>) -> Result<(), teleskill::Error> {
        pipeline(&self.model, &mut self.data, self.q.as_slice(), self.dq.as_slice())?;
        self.contact_wrench = self.contact();
        let w = self.contact_wrench + self.external_wrench;
        self.acc.gemv_tr(1.0, &self.data.jacobian.matrix, &w, 0.0);
        for i in 0..self.q.len() {
            let cmd = if tau[i].is_finite() { tau[i] } else { 0.0 };
            let g = self.data.gravity_torque[i];
            self.acc[i] += cmd + if self.cfg.robot_adds_gravity { g } else { 0.0 } - g - self.data.coriolis_torque[i]
                - self.cfg.joint_damping * self.dq[i];
        }
        if self.friction.is_empty() && self.armature.iter().all(|a| *a == 0.0) {
            cholesky_solve_in_place(&self.data.mass_cholesky, &mut self.acc);
        } else {
            // linearly implicit in the friction (module doc)
            self.implicit.copy_from(&self.data.mass_matrix);
            for i in 0..self.q.len() {
                self.implicit[(i, i)] += self.armature[i];
                if let Some(f) = self.friction.get(i) {
                    let v = self.dq[i];
                    self.acc[i] -= f.torque(v);
                    // a falling Stribeck branch (negative slope) is kept explicit
                    self.implicit[(i, i)] += self.cfg.dt * f.slope(v).max(0.0);
                }
            }
            if !cholesky_in_place(&mut self.implicit) {
                return Err(teleskill::Error::Model { reason: "M + armature is not positive definite".into() });
            }
            cholesky_solve_in_place(&self.implicit, &mut self.acc);
            for i in 0..self.friction.len() {
                let v = self.dq[i];
                let f = &self.friction[i];
                self.friction_torque[i] = f.torque(v) + f.slope(v).max(0.0) * self.cfg.dt * self.acc[i];
            }
        }
        self.dq.axpy(self.cfg.dt, &self.acc, 1.0);
        self.q.axpy(self.cfg.dt, &self.dq, 1.0);
        self.time += self.cfg.dt;
        pipeline(&self.model, &mut self.data, self.q.as_slice(), self.dq.as_slice())?;
        self.contact_wrench = self.contact();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Matrix7Of = nalgebra::SMatrix<f64, 7, 7>;

    #[test]
    fn fixed_and_dynamic_paths_agree() {
        let model = teleskill::panda::panda();
        let q0 = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, 0.5];
        let cfg = SimConfig { robot_adds_gravity: false, ..SimConfig::default() };
        let mut a = Simulator::new(&model, cfg.clone(), &q0).unwrap();
        let mut b = SimulatorN::new(&model, cfg, &q0).unwrap();
        let ta = OVector::<f64, U7>::zeros();
        let tb = OVector::<f64, Dyn>::zeros(7);
        for _ in 0..500 {
            a.step(&ta).unwrap();
            b.step(&tb).unwrap();
        }
        let d = (a.q.as_slice().iter().zip(b.q.as_slice())).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(d < 1e-12, "{d}");
        // falling under gravity from rest: the arm has moved
        assert!((a.q - OVector::<f64, U7>::from_column_slice(&q0)).norm() > 0.1);
        assert!(SimulatorN::new(&model, SimConfig::default(), &[0.0; 6]).is_err());
    }

    /// Potential energy difference U(q1) − U(q0) = ∫₀¹ g(q0 + s·Δq)·Δq ds (g = ∂U/∂q), by
    /// composite Simpson on the dynamics' gravity torque — independent of the integrator.
    fn potential_difference(model: &RobotModel, q0: &[f64], q1: &[f64]) -> f64 {
        let mut d = teleskill::dynamics::DynamicsData7::new(model).unwrap();
        let n = 64;
        let dq: Vec<f64> = q1.iter().zip(q0).map(|(a, b)| a - b).collect();
        let mut sum = 0.0;
        for k in 0..=n {
            let s = k as f64 / n as f64;
            let q: Vec<f64> = q0.iter().zip(&dq).map(|(a, b)| a + s * b).collect();
            pipeline(model, &mut d, &q, &[0.0; 7]).unwrap();
            let p: f64 = (0..7).map(|i| d.gravity_torque[i] * dq[i]).sum();
            let w = if k == 0 || k == n { 1.0 } else if k % 2 == 1 { 4.0 } else { 2.0 };
            sum += w * p;
        }
        sum / (3.0 * n as f64)
    }

    #[test]
    fn energy_decays_by_exactly_what_joint_friction_dissipates() {
        // E = ½q̇ᵀMq̇ + U(q); with τ = 0, no gravity added and viscous joint friction d,
        // dE/dt = −d·|q̇|² (thesis eq 3.1: C is such that Ṁ − 2C is skew). Truth: U from the
        // line integral of g(q), the dissipation from the trajectory; the integrator is not used.
        let model = teleskill::panda::panda();
        let q0 = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, 0.5];
        let cfg = SimConfig { robot_adds_gravity: false, joint_damping: 0.5, dt: 2e-4, ..SimConfig::default() };
        let mut s = Simulator::new(&model, cfg.clone(), &q0).unwrap();
        let zero = OVector::<f64, U7>::zeros();
        let mut dissipated = 0.0;
        let kinetic = |s: &Simulator| 0.5 * s.dq.dot(&(Matrix7Of::from_column_slice(s.dynamics().mass_matrix.as_slice()) * s.dq));
        let mut e_prev = 0.0;
        for k in 0..2500 {
            let p0 = s.dq.norm_squared();
            s.step(&zero).unwrap();
            dissipated += cfg.joint_damping * 0.5 * (p0 + s.dq.norm_squared()) * cfg.dt;
            if k % 500 == 499 {
                let e = kinetic(&s) + potential_difference(&model, &q0, s.q.as_slice());
                assert!(e < e_prev + 1e-3, "energy rose: {e} after {e_prev}");
                e_prev = e;
            }
        }
        let e_end = kinetic(&s) + potential_difference(&model, &q0, s.q.as_slice());
        println!("energy drop {:.4} J, dissipated {:.4} J", -e_end, dissipated);
        // the arm fell (E dropped by a real amount) and the drop equals the dissipated work
        assert!(dissipated > 0.5, "dissipated only {dissipated} J");
        assert!((-e_end - dissipated).abs() < 0.03 * dissipated, "energy drop {} J vs dissipated {} J", -e_end, dissipated);
    }

    #[test]
    fn zero_torque_holds_still_when_the_robot_adds_gravity() {
        let model = teleskill::panda::panda();
        let mut s = Simulator::new(&model, SimConfig::default(), &teleskill::panda::Q_READY).unwrap();
        for _ in 0..1000 {
            s.step(&OVector::<f64, U7>::zeros()).unwrap();
        }
        assert!(s.dq.amax() < 1e-12, "{}", s.dq.amax());
    }

    #[test]
    fn energy_decays_by_exactly_the_friction_work() {
        // As above with Stribeck + Coulomb + viscous joint friction and armature: dE/dt =
        // −Σ τ_f(q̇ᵢ)·q̇ᵢ, E = ½q̇ᵀ(M + A)q̇ + U. Friction work from the model's own torque law
        // evaluated on the trajectory (trapezoid), not from the simulator's internals.
        use crate::friction::JointFriction;
        let model = teleskill::panda::panda();
        let q0 = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, 0.5];
        let cfg = SimConfig { robot_adds_gravity: false, joint_damping: 0.0, dt: 1e-4, ..SimConfig::default() };
        let mut s = Simulator::new(&model, cfg.clone(), &q0).unwrap();
        let fr: Vec<JointFriction> = (0..7)
            .map(|i| JointFriction { static_level: 0.5 + 0.05 * i as f64, ..JointFriction::coulomb_viscous(0.3 + 0.05 * i as f64, 0.1) })
            .collect();
        s.set_joint_friction(&fr).unwrap();
        let arm = [0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1];
        s.set_armature(&arm).unwrap();
        let zero = OVector::<f64, U7>::zeros();
        let power = |s: &Simulator| -> f64 { (0..7).map(|i| fr[i].torque(s.dq[i]) * s.dq[i]).sum() };
        let kinetic = |s: &Simulator| {
            let mut m = Matrix7Of::from_column_slice(s.dynamics().mass_matrix.as_slice());
            for i in 0..7 {
                m[(i, i)] += arm[i];
            }
            0.5 * s.dq.dot(&(m * s.dq))
        };
        let mut dissipated = 0.0;
        for _ in 0..10000 {
            let p0 = power(&s);
            s.step(&zero).unwrap();
            dissipated += 0.5 * (p0 + power(&s)) * cfg.dt;
        }
        let e_end = kinetic(&s) + potential_difference(&model, &q0, s.q.as_slice());
        println!("friction: energy drop {:.4} J, friction work {:.4} J", -e_end, dissipated);
        assert!(dissipated > 1.0, "friction did little: {dissipated} J");
        assert!((-e_end - dissipated).abs() < 0.01 * dissipated, "energy drop {} J vs friction work {} J", -e_end, dissipated);
        // the simulator's reported friction torque is the law's (to first order in dt)
        for i in 0..7 {
            assert!((s.friction_torque()[i] - fr[i].torque(s.dq[i])).abs() < 2e-3 + 0.01 * fr[i].torque(s.dq[i]).abs());
        }
    }

    /// One vertical revolute joint (no gravity torque) carrying a 2 kg, 0.1 m disc: I known.
    fn turntable() -> (RobotModel, f64) {
        let (m, r) = (2.0, 0.1);
        let izz = 0.5 * m * r * r;
        let urdf = format!(
            r#"<robot name="turntable"><link name="base"/><link name="disc"><inertial><origin xyz="0 0 0"/><mass value="{m}"/>
            <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="{izz}"/></inertial></link>
            <joint name="j" type="continuous"><parent link="base"/><child link="disc"/><axis xyz="0 0 1"/></joint></robot>"#
        );
        let opts = teleskill::urdf::ChainOptions { tip: "disc".into(), locks: vec![], gravity: None };
        (teleskill::urdf::load_chain(&urdf, &opts).unwrap(), izz)
    }

    #[test]
    fn friction_only_turntable_follows_the_analytic_solution() {
        use crate::friction::JointFriction;
        let (model, inertia) = turntable();
        let (fc, fv) = (0.05, 0.02);
        let fr = JointFriction::coulomb_viscous(fc, fv);
        let cfg = SimConfig { joint_damping: 0.0, ..SimConfig::default() };
        let mut s = SimulatorN::new(&model, cfg, &[0.0]).unwrap();
        s.set_joint_friction(&[fr]).unwrap();
        // spin-up under τ > F_c: I·v̇ = τ − F_c − F_v·v (v ≫ v_ε) → v = v*(1 − e^(−t F_v/I)),
        // v* = (τ − F_c)/F_v; the tanh regularisation only matters for the first ≈ v_ε
        let tau = 0.15;
        let v_star = (tau - fc) / fv;
        let tc = inertia / fv;
        let mut worst = 0.0f64;
        let t_cmd = OVector::<f64, Dyn>::from_element(1, tau);
        for _ in 0..1000 {
            s.step(&t_cmd).unwrap();
            let v = v_star * (1.0 - (-s.time / tc).exp());
            worst = worst.max((s.dq[0] - v).abs());
        }
        assert!(worst < 0.01 * v_star, "spin-up: worst |v − v_analytic| {worst} (v* {v_star})");
        // coast-down with τ = 0 from v0: v(t) = (v0 + F_c/F_v)·e^(−t F_v/I) − F_c/F_v, stops at
        // t_stop = (I/F_v)·ln(1 + F_v·v0/F_c)
        let v0 = s.dq[0];
        let t0 = s.time;
        let t_stop = tc * (1.0 + fv * v0 / fc).ln();
        let zero = OVector::<f64, Dyn>::zeros(1);
        let mut stopped_at = None;
        let mut worst = 0.0f64;
        for _ in 0..((t_stop + 0.3) / 1e-3) as usize {
            s.step(&zero).unwrap();
            let t = s.time - t0;
            if t < t_stop - 0.01 {
                let v = (v0 + fc / fv) * (-t / tc).exp() - fc / fv;
                worst = worst.max((s.dq[0] - v).abs());
            }
            if stopped_at.is_none() && s.dq[0] < 0.02 {
                stopped_at = Some(t);
            }
        }
        println!("coast-down: stop at {:?} s, analytic {t_stop:.4} s, worst |Δv| {worst:.2e}", stopped_at);
        assert!(worst < 0.01 * v0, "coast-down: {worst}");
        let ts = stopped_at.unwrap();
        assert!((ts - t_stop).abs() < 0.01 * t_stop + 0.005, "stopped at {ts}, analytic {t_stop}");
        // and it stays stopped (no chatter or creep): regularised Coulomb holds it
        assert!(s.dq[0].abs() < 1e-3, "{}", s.dq[0]);
        // stiction: below breakaway the disc creeps at the v where F_c·tanh(v/v_ε) + F_v·v = τ
        let tau = 0.6 * fc;
        let t_cmd = OVector::<f64, Dyn>::from_element(1, tau);
        for _ in 0..2000 {
            s.step(&t_cmd).unwrap();
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if fr.torque(mid) > tau { hi = mid } else { lo = mid }
        }
        assert!((s.dq[0] - lo).abs() < 1e-6, "creep {} vs {}", s.dq[0], lo);
        assert!(lo < fr.smoothing_velocity);
    }

}

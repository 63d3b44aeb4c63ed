//! Rigid-body dynamics of a serial chain: forward kinematics, geometric Jacobians, M(q) by the
//! composite-rigid-body algorithm, g(q) and C(q,q̇)q̇ by the recursive Newton–Euler algorithm,
//! and the operational-space quantities Λ, J̄, Nᵀ, μ (Khatib 1987).
//!
//! All recursions run on spatial vectors expressed in the base frame and referenced at the
//! base origin (Featherstone 2008, §2 and §5–6): body poses are composed once by FK, after
//! which CRBA and RNEA are sums of 6-vectors and composite inertias are plain sums.
//!
//! Usage follows Pinocchio's model/data split: `let mut data = DynamicsData::<U7>::new(&model)?;`
//! once, then `pipeline(&model, &mut data, q, dq)?` every cycle; results land in `data`.
//! `DynamicsData<U7>` is the fixed-size 7-DoF fast path, `DynamicsData<Dyn>` the general one;
//! both run the same code and allocate nothing after construction.

use crate::error::{check_finite, check_len, Error, Result};
use crate::model::{JointKind, RobotModel};
use crate::spatial::{OriginInertia, Pose};
use crate::linalg::cholesky_in_place;
use nalgebra::{allocator::Allocator, DefaultAllocator, Dim, Dyn, Matrix3, Matrix6, OMatrix, OVector, Vector3, Vector6, U6, U7};
use std::marker::PhantomData;

/// Marker: quantities expressed in the base frame axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Base;
/// Marker: quantities expressed in the end-effector (tip) frame axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EndEffector;

/// A 6×n geometric Jacobian of the tip frame: rows linear [m/s per unit q̇] then angular
/// [rad/s per unit q̇], referenced at the tip frame origin, expressed in the axes of frame `F`
/// ([`Base`] = Pinocchio's `LOCAL_WORLD_ALIGNED`, libfranka's `zeroJacobian`; [`EndEffector`]
/// = Pinocchio's `LOCAL`, libfranka's `bodyJacobian`). The frame is part of the type so base-
/// and end-effector-frame Jacobians cannot be mixed up.
#[derive(Debug, Clone, PartialEq)]
pub struct Jacobian<F, D: Dim>
where
    DefaultAllocator: Allocator<U6, D>,
{
    pub matrix: OMatrix<f64, U6, D>,
    _frame: PhantomData<F>,
}

impl<F, D: Dim> Jacobian<F, D>
where
    DefaultAllocator: Allocator<U6, D>,
{
    fn zeros(d: D) -> Self {
        Jacobian { matrix: OMatrix::zeros_generic(U6, d), _frame: PhantomData }
    }
}

impl<D: Dim> Jacobian<Base, D>
where
    DefaultAllocator: Allocator<U6, D>,
{
    /// Re-expresses this base-frame Jacobian in the tip frame axes, given the tip pose
    /// `o_t_tip`: `J_ee = diag(Rᵀ, Rᵀ)·J_base`. Writes into `out` (no allocation).
    pub fn to_end_effector(&self, o_t_tip: &Pose, out: &mut Jacobian<EndEffector, D>) {
        rotate_rows(&self.matrix, &o_t_tip.r.transpose(), &mut out.matrix);
    }
}

impl<D: Dim> Jacobian<EndEffector, D>
where
    DefaultAllocator: Allocator<U6, D>,
{
    /// Re-expresses this tip-frame Jacobian in base axes: `J_base = diag(R, R)·J_ee`.
    pub fn to_base(&self, o_t_tip: &Pose, out: &mut Jacobian<Base, D>) {
        rotate_rows(&self.matrix, &o_t_tip.r, &mut out.matrix);
    }
}

fn rotate_rows<D: Dim>(src: &OMatrix<f64, U6, D>, r: &Matrix3<f64>, out: &mut OMatrix<f64, U6, D>)
where
    DefaultAllocator: Allocator<U6, D>,
{
    for c in 0..src.ncols() {
        for block in [0usize, 3] {
            let v = Vector3::new(src[(block, c)], src[(block + 1, c)], src[(block + 2, c)]);
            let w = r * v;
            out[(block, c)] = w.x;
            out[(block + 1, c)] = w.y;
            out[(block + 2, c)] = w.z;
        }
    }
}

/// Continuous damping of the task-space inversion near singularities.
///
/// With `λ̂` an estimate of the smallest eigenvalue of `A = J·M⁻¹·Jᵀ` (inverse power
/// iteration: 1/λ̂ is a Rayleigh quotient of Λ after four power steps from a fixed start, so
/// λ̂ ≥ λ_min and converges fastest exactly when A is near-singular), the inverted matrix is
/// `A + δ·I` with `δ = threshold·(1 − λ̂/threshold)²` while `λ̂ < threshold`, and δ = 0 above.
/// δ is continuous in q (zero with zero slope at the threshold), so Λ never jumps; at an
/// exact singularity δ = threshold bounds ‖Λ‖ by about 1/threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskDamping {
    /// Smallest eigenvalue of J·M⁻¹·Jᵀ below which damping starts [1/kg, 1/(kg·m²)].
    pub threshold: f64,
}

impl TaskDamping {
    /// Default threshold: 1e-7, i.e. damping only once some task direction's effective
    /// inertia exceeds 10⁷ kg — beyond what any in-limit Panda pose reaches (about 3.5·10⁶).
    pub const DEFAULT: TaskDamping = TaskDamping { threshold: 1e-7 };

    /// Damping added to the diagonal for a smallest-eigenvalue estimate `lambda_min`.
    #[inline]
    pub fn damping(&self, lambda_min: f64) -> f64 {
        if lambda_min >= self.threshold {
            0.0
        } else {
            let s = 1.0 - lambda_min.max(0.0) / self.threshold;
            self.threshold * s * s
        }
    }
}

/// How well-conditioned the last task-space inversion was.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TaskConditioning {
    /// Estimate of λ_min(J·M⁻¹·Jᵀ) (an upper bound, tight near singularities).
    pub min_eigenvalue_estimate: f64,
    /// Damping δ that was added to J·M⁻¹·Jᵀ before inversion (0 = exact inverse).
    pub damping: f64,
    /// True when δ > 0: Λ, J̄ and Nᵀ are then the damped ones.
    pub damped: bool,
}

/// Singularity measures of the current pose (computed on demand, see [`singularity_metrics`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingularityMetrics {
    /// Smallest singular value of the base-frame Jacobian (0 for fewer than 6 joints' rank).
    pub sigma_min_jacobian: f64,
    /// Yoshikawa manipulability √det(J·Jᵀ).
    pub manipulability: f64,
    /// Condition number of J·M⁻¹·Jᵀ (λ_max/λ_min; ∞ when singular).
    pub condition_task_inverse: f64,
}

type SpatialPair = (Vector3<f64>, Vector3<f64>);

/// Preallocated workspace for one model. Every field is written by the functions below; each
/// function's doc names the fields it fills. Sized once in [`DynamicsData::new`].
#[derive(Debug, Clone)]
pub struct DynamicsData<D: Dim>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    nq: usize,
    /// Pose of each body (joint frame after its motion) in the base frame.
    pub body_pose: Vec<Pose>,
    /// Motion subspace of each body's joint, times its mimic multiplier, in base axes at the
    /// base origin, as (angular, linear).
    motion: Vec<SpatialPair>,
    body_inertia: Vec<OriginInertia>,
    composite: Vec<OriginInertia>,
    velocity: Vec<SpatialPair>,
    acceleration: Vec<SpatialPair>,
    force: Vec<SpatialPair>,
    /// Tip frame pose in the base frame, `O_T_tip`.
    pub o_t_tip: Pose,
    /// Tip Jacobian, base axes (see [`Jacobian`]).
    pub jacobian: Jacobian<Base, D>,
    /// Classical acceleration of the tip origin for q̈ = 0: J̇(q,q̇)·q̇ with J̇ the time
    /// derivative of the base-frame Jacobian [m/s², rad/s²], rows linear then angular.
    pub jdot_qdot: Vector6<f64>,
    /// Joint-space inertia M(q) [kg·m² …].
    pub mass_matrix: OMatrix<f64, D, D>,
    /// Lower Cholesky factor of M(q).
    pub mass_cholesky: OMatrix<f64, D, D>,
    mass_inv_diag: OVector<f64, D>,
    /// Gravity torque g(q) [N·m or N]: τ = M q̈ + C q̇ + g.
    pub gravity_torque: OVector<f64, D>,
    /// Coriolis and centrifugal torque C(q,q̇)·q̇ [N·m or N].
    pub coriolis_torque: OVector<f64, D>,
    /// Generic torque output of [`inverse_dynamics`].
    pub tau: OVector<f64, D>,
    /// M⁻¹·Jᵀ (n×6).
    pub minv_jt: OMatrix<f64, D, U6>,
    /// J·M⁻¹·Jᵀ, the inverse task-space inertia (undamped).
    pub task_inertia_inverse: Matrix6<f64>,
    task_cholesky: Matrix6<f64>,
    /// Task-space inertia Λ = (J·M⁻¹·Jᵀ)⁻¹ (damped near singularities, see [`TaskDamping`]).
    pub task_inertia: Matrix6<f64>,
    /// Dynamically consistent generalised inverse J̄ = M⁻¹·Jᵀ·Λ (n×6).
    pub jbar: OMatrix<f64, D, U6>,
    /// Null-space projector for torques Nᵀ = I − Jᵀ·J̄ᵀ (n×n).
    pub nullspace_t: OMatrix<f64, D, D>,
    /// Task-space Coriolis/centrifugal force μ = J̄ᵀ·C(q,q̇)q̇ − Λ·J̇q̇ [N, N·m].
    pub task_coriolis: Vector6<f64>,
    /// Task-space gravity force p = J̄ᵀ·g(q) [N, N·m].
    pub task_gravity: Vector6<f64>,
    /// Conditioning of the last task-space inversion.
    pub conditioning: TaskConditioning,
    /// Damping rule used by [`task_space`].
    pub damping: TaskDamping,
}

/// The fixed-size 7-DoF workspace (Panda fast path).
pub type DynamicsData7 = DynamicsData<U7>;
/// The general n-DoF workspace.
pub type DynamicsDataN = DynamicsData<Dyn>;

impl<D: Dim> DynamicsData<D>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    /// Sizes a workspace for `model`. Fails when `D` is a fixed size other than `model.nq()`.
    pub fn new(model: &RobotModel) -> Result<Self> {
        let nq = model.nq();
        if let Some(fixed) = D::try_to_usize() {
            check_len("DynamicsData size (model coordinates)", fixed, nq)?;
        }
        let d = D::from_usize(nq);
        let nb = model.n_bodies();
        let z = (Vector3::zeros(), Vector3::zeros());
        Ok(DynamicsData {
            nq,
            body_pose: vec![Pose::identity(); nb],
            motion: vec![z; nb],
            body_inertia: vec![OriginInertia::zero(); nb],
            composite: vec![OriginInertia::zero(); nb],
            velocity: vec![z; nb],
            acceleration: vec![z; nb],
            force: vec![z; nb],
            o_t_tip: Pose::identity(),
            jacobian: Jacobian::zeros(d),
            jdot_qdot: Vector6::zeros(),
            mass_matrix: OMatrix::zeros_generic(d, d),
            mass_cholesky: OMatrix::zeros_generic(d, d),
            mass_inv_diag: OVector::zeros_generic(d, nalgebra::U1),
            gravity_torque: OVector::zeros_generic(d, nalgebra::U1),
            coriolis_torque: OVector::zeros_generic(d, nalgebra::U1),
            tau: OVector::zeros_generic(d, nalgebra::U1),
            minv_jt: OMatrix::zeros_generic(d, U6),
            task_inertia_inverse: Matrix6::zeros(),
            task_cholesky: Matrix6::zeros(),
            task_inertia: Matrix6::zeros(),
            jbar: OMatrix::zeros_generic(d, U6),
            nullspace_t: OMatrix::zeros_generic(d, d),
            task_coriolis: Vector6::zeros(),
            task_gravity: Vector6::zeros(),
            conditioning: TaskConditioning::default(),
            damping: TaskDamping::DEFAULT,
        })
    }

    /// Number of generalised coordinates this workspace was sized for.
    pub fn nq(&self) -> usize {
        self.nq
    }

    /// Writes the tip Jacobian in end-effector axes into `out` (call after any function that
    /// fills `jacobian`).
    pub fn jacobian_end_effector(&self, out: &mut Jacobian<EndEffector, D>) {
        self.jacobian.to_end_effector(&self.o_t_tip, out);
    }

    /// A zeroed end-effector-frame Jacobian of the right size, for [`Self::jacobian_end_effector`].
    pub fn new_jacobian_end_effector(&self) -> Jacobian<EndEffector, D> {
        Jacobian::zeros(D::from_usize(self.nq))
    }
}

fn check_vec(model: &RobotModel, what: &'static str, v: &[f64]) -> Result<()> {
    check_len(what, model.nq(), v.len())?;
    check_finite(what, v)
}

fn check_data<D: Dim>(model: &RobotModel, data: &DynamicsData<D>) -> Result<()>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    check_len("DynamicsData (model coordinates)", model.nq(), data.nq)?;
    check_len("DynamicsData (model bodies)", model.n_bodies(), data.body_pose.len())
}

#[inline]
fn cross_motion(a: &SpatialPair, b: &SpatialPair) -> SpatialPair {
    (a.0.cross(&b.0), a.0.cross(&b.1) + a.1.cross(&b.0))
}

#[inline]
fn cross_force(v: &SpatialPair, f: &SpatialPair) -> SpatialPair {
    (v.0.cross(&f.0) + v.1.cross(&f.1), v.0.cross(&f.1))
}

#[inline]
fn dot_motion_force(m: &SpatialPair, f: &SpatialPair) -> f64 {
    m.0.dot(&f.0) + m.1.dot(&f.1)
}

/// Body poses and motion subspaces for configuration `q` (unchecked).
fn kinematics_unchecked<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>, q: &[f64])
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    let mut parent = Pose::identity();
    for (b, joint) in model.joints.iter().enumerate() {
        let x = joint.multiplier * q[joint.coordinate] + joint.offset;
        let fixed = parent.compose(&joint.placement);
        let pose = match joint.kind {
            // Revolute about z (every Panda joint): R·Rz(x) only mixes the first two columns.
            JointKind::Revolute if joint.axis == Vector3::new(0.0, 0.0, 1.0) => {
                let (s, c) = x.sin_cos();
                let (a0, a1) = (fixed.r.column(0).into_owned(), fixed.r.column(1).into_owned());
                let mut r = fixed.r;
                r.set_column(0, &(a0 * c + a1 * s));
                r.set_column(1, &(a1 * c - a0 * s));
                Pose::new(r, fixed.p)
            }
            _ => fixed.compose(&joint.motion(x)),
        };
        let axis = pose.r * joint.axis * joint.multiplier;
        data.motion[b] = match joint.kind {
            JointKind::Revolute => (axis, pose.p.cross(&axis)),
            JointKind::Prismatic => (Vector3::zeros(), axis),
        };
        data.body_pose[b] = pose;
        parent = pose;
    }
    let tip = model.tip_frame();
    data.o_t_tip = parent.compose(&tip.placement);
}

/// Base-frame inertias of every body (needs `body_pose`).
fn inertias_unchecked<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>)
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    for (b, pose) in data.body_pose.iter().enumerate() {
        data.body_inertia[b] = OriginInertia::from_body_in_base(model.body_inertia(b), &pose.r, &pose.p);
    }
}

fn jacobian_unchecked<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>)
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    let p = data.o_t_tip.p;
    data.jacobian.matrix.fill(0.0);
    for (b, joint) in model.joints.iter().enumerate() {
        let (w, v) = &data.motion[b];
        let lin = v + w.cross(&p);
        let c = joint.coordinate;
        let m = &mut data.jacobian.matrix;
        m[(0, c)] += lin.x;
        m[(1, c)] += lin.y;
        m[(2, c)] += lin.z;
        m[(3, c)] += w.x;
        m[(4, c)] += w.y;
        m[(5, c)] += w.z;
    }
}

fn composites_unchecked<D: Dim>(data: &mut DynamicsData<D>)
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    let nb = data.body_inertia.len();
    let mut acc = OriginInertia::zero();
    for b in (0..nb).rev() {
        acc.add_assign(&data.body_inertia[b]);
        data.composite[b] = acc;
    }
}

/// CRBA (Featherstone 2008, §6.2) on base-frame composites: M[a,b] = S_aᵀ·Iᶜ_b·S_b for a ≤ b.
fn crba_unchecked<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>)
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    data.mass_matrix.fill(0.0);
    for (b, jb) in model.joints.iter().enumerate() {
        let s = &data.motion[b];
        let f = data.composite[b].apply(&s.0, &s.1);
        for (a, ja) in model.joints.iter().enumerate().take(b + 1) {
            let value = dot_motion_force(&data.motion[a], &f);
            data.mass_matrix[(ja.coordinate, jb.coordinate)] += value;
            if a != b {
                data.mass_matrix[(jb.coordinate, ja.coordinate)] += value;
            }
        }
    }
}

/// g(q) from the composites: with q̇ = q̈ = 0 every body accelerates at −g, so the force below
/// body b is (hᶜ_b × (−g), mᶜ_b·(−g)) (RNEA, Featherstone §5.3, with the base-acceleration trick).
fn gravity_unchecked<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>)
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    let a = -model.gravity;
    data.gravity_torque.fill(0.0);
    for (b, joint) in model.joints.iter().enumerate() {
        let c = &data.composite[b];
        let f = (c.first_moment.cross(&a), a * c.mass);
        data.gravity_torque[joint.coordinate] += dot_motion_force(&data.motion[b], &f);
    }
}

/// RNEA passes for q̇ and q̈ (`ddq = None` means q̈ = 0), base acceleration `a0`; leaves the
/// joint torques in `out` and body velocities/accelerations in `data`.
fn rnea_unchecked<D: Dim>(
    model: &RobotModel,
    data: &mut DynamicsData<D>,
    dq: &[f64],
    ddq: Option<&[f64]>,
    a0: Vector3<f64>,
    out: Out,
) where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    let nb = model.n_bodies();
    let mut v: SpatialPair = (Vector3::zeros(), Vector3::zeros());
    let mut a: SpatialPair = (Vector3::zeros(), a0);
    for (b, joint) in model.joints.iter().enumerate() {
        let s = data.motion[b];
        let rate = dq[joint.coordinate];
        let vj = (s.0 * rate, s.1 * rate);
        v = (v.0 + vj.0, v.1 + vj.1);
        let bias = cross_motion(&v, &vj);
        a = (a.0 + bias.0, a.1 + bias.1);
        if let Some(ddq) = ddq {
            let acc = ddq[joint.coordinate];
            a = (a.0 + s.0 * acc, a.1 + s.1 * acc);
        }
        data.velocity[b] = v;
        data.acceleration[b] = a;
        let inertia = &data.body_inertia[b];
        let ia = inertia.apply(&a.0, &a.1);
        let h = inertia.apply(&v.0, &v.1);
        let gyro = cross_force(&v, &h);
        data.force[b] = (ia.0 + gyro.0, ia.1 + gyro.1);
    }
    let target = match out {
        Out::Coriolis => &mut data.coriolis_torque,
        Out::Tau => &mut data.tau,
    };
    target.fill(0.0);
    let mut f: SpatialPair = (Vector3::zeros(), Vector3::zeros());
    for b in (0..nb).rev() {
        f = (f.0 + data.force[b].0, f.1 + data.force[b].1);
        target[model.joints[b].coordinate] += dot_motion_force(&data.motion[b], &f);
    }
}

#[derive(Clone, Copy)]
enum Out {
    Coriolis,
    Tau,
}

/// Classical tip acceleration from the last body's spatial velocity and acceleration.
fn jdot_qdot_unchecked<D: Dim>(data: &mut DynamicsData<D>)
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    let last = data.velocity.len() - 1;
    let (w, vo) = data.velocity[last];
    let (dw, dvo) = data.acceleration[last];
    let p = data.o_t_tip.p;
    let pdot = vo + w.cross(&p);
    let pddot = dvo + dw.cross(&p) + w.cross(&pdot);
    data.jdot_qdot = Vector6::new(pddot.x, pddot.y, pddot.z, dw.x, dw.y, dw.z);
}

/// Forward kinematics. Fills `body_pose` and `o_t_tip`; returns the tip pose.
pub fn forward_kinematics<'a, D: Dim>(model: &RobotModel, data: &'a mut DynamicsData<D>, q: &[f64]) -> Result<&'a Pose>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    check_data(model, data)?;
    check_vec(model, "q", q)?;
    kinematics_unchecked(model, data, q);
    Ok(&data.o_t_tip)
}

/// Pose of any named frame in the base frame, using the body poses of the last FK call.
pub fn frame_pose<D: Dim>(model: &RobotModel, data: &DynamicsData<D>, frame: usize) -> Result<Pose>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    let f = model
        .frames
        .get(frame)
        .ok_or(Error::InvalidParameter { name: "frame", reason: "index out of range" })?;
    Ok(match f.body {
        None => f.placement,
        Some(b) => data.body_pose[b].compose(&f.placement),
    })
}

/// Tip Jacobian in base axes. Fills `body_pose`, `o_t_tip`, `jacobian`.
pub fn jacobian<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>, q: &[f64]) -> Result<()>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    forward_kinematics(model, data, q)?;
    jacobian_unchecked(model, data);
    Ok(())
}

/// Joint-space inertia M(q) by CRBA. Fills `mass_matrix` (and FK fields).
pub fn mass_matrix<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>, q: &[f64]) -> Result<()>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    forward_kinematics(model, data, q)?;
    inertias_unchecked(model, data);
    composites_unchecked(data);
    crba_unchecked(model, data);
    Ok(())
}

/// Gravity torque g(q). Fills `gravity_torque` (and FK fields).
pub fn gravity<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>, q: &[f64]) -> Result<()>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    forward_kinematics(model, data, q)?;
    inertias_unchecked(model, data);
    composites_unchecked(data);
    gravity_unchecked(model, data);
    Ok(())
}

/// Coriolis/centrifugal torque C(q,q̇)q̇ by RNEA without gravity, and J̇q̇ of the tip.
/// Fills `coriolis_torque`, `jdot_qdot` (and FK fields).
pub fn coriolis<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>, q: &[f64], dq: &[f64]) -> Result<()>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    check_vec(model, "dq", dq)?;
    forward_kinematics(model, data, q)?;
    inertias_unchecked(model, data);
    rnea_unchecked(model, data, dq, None, Vector3::zeros(), Out::Coriolis);
    jdot_qdot_unchecked(data);
    Ok(())
}

/// Inverse dynamics τ = M(q)q̈ + C(q,q̇)q̇ + g(q) by RNEA. Fills `tau` (and FK fields).
pub fn inverse_dynamics<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>, q: &[f64], dq: &[f64], ddq: &[f64]) -> Result<()>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    check_vec(model, "dq", dq)?;
    check_vec(model, "ddq", ddq)?;
    forward_kinematics(model, data, q)?;
    inertias_unchecked(model, data);
    rnea_unchecked(model, data, dq, Some(ddq), -model.gravity, Out::Tau);
    Ok(())
}

/// Nonlinear effects C(q,q̇)q̇ + g(q) in one RNEA pass (Pinocchio's `nonLinearEffects`).
/// Fills `tau` (and FK fields).
pub fn nonlinear_effects<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>, q: &[f64], dq: &[f64]) -> Result<()>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    check_vec(model, "dq", dq)?;
    forward_kinematics(model, data, q)?;
    inertias_unchecked(model, data);
    rnea_unchecked(model, data, dq, None, -model.gravity, Out::Tau);
    Ok(())
}

/// Operational-space quantities from `mass_matrix`, `jacobian`, `coriolis_torque`,
/// `gravity_torque` and `jdot_qdot` already in `data` (Khatib 1987):
/// Λ = (J·M⁻¹·Jᵀ + δI)⁻¹, J̄ = M⁻¹·Jᵀ·Λ, Nᵀ = I − Jᵀ·J̄ᵀ, μ = J̄ᵀ·Cq̇ − Λ·J̇q̇, p = J̄ᵀ·g.
/// Fills `mass_cholesky`, `minv_jt`, `task_inertia_inverse`, `task_inertia`, `jbar`,
/// `nullspace_t`, `task_coriolis`, `task_gravity`, `conditioning`.
pub fn task_space<D: Dim>(data: &mut DynamicsData<D>) -> Result<()>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    // nrows() is a compile-time constant for fixed sizes, which lets the loops below unroll.
    let n = data.mass_matrix.nrows();
    data.mass_cholesky.copy_from(&data.mass_matrix);
    if !cholesky_in_place(&mut data.mass_cholesky) {
        return Err(Error::NotPositiveDefinite { what: "M(q)" });
    }
    let l = &data.mass_cholesky;
    for i in 0..n {
        data.mass_inv_diag[i] = 1.0 / l[(i, i)];
    }
    // Y = L⁻¹·Jᵀ (forward substitution), kept in `minv_jt` until it is turned into M⁻¹·Jᵀ.
    let j = &data.jacobian.matrix;
    let y = &mut data.minv_jt;
    for c in 0..6 {
        for i in 0..n {
            let mut s = j[(c, i)];
            for k in 0..i {
                s -= l[(i, k)] * y[(k, c)];
            }
            y[(i, c)] = s * data.mass_inv_diag[i];
        }
    }
    // A = J·M⁻¹·Jᵀ = Yᵀ·Y (symmetric by construction)
    let a = &mut data.task_inertia_inverse;
    for r in 0..6 {
        for c in r..6 {
            let mut s = 0.0;
            for k in 0..n {
                s += y[(k, r)] * y[(k, c)];
            }
            a[(r, c)] = s;
            a[(c, r)] = s;
        }
    }
    // M⁻¹·Jᵀ = L⁻ᵀ·Y (back substitution, in place)
    for c in 0..6 {
        for i in (0..n).rev() {
            let mut s = y[(i, c)];
            for k in (i + 1)..n {
                s -= l[(k, i)] * y[(k, c)];
            }
            y[(i, c)] = s * data.mass_inv_diag[i];
        }
    }
    if !a.iter().all(|v| v.is_finite()) {
        return Err(Error::NonFinite { field: "J·M⁻¹·Jᵀ" });
    }

    // First the exact inverse; estimate λ_min from it; damp if needed.
    let mut lambda_min = 0.0;
    if invert_spd6(a, 0.0, &mut data.task_cholesky, &mut data.task_inertia) {
        lambda_min = 1.0 / largest_eigenvalue_estimate(&data.task_inertia);
        if !lambda_min.is_finite() {
            lambda_min = 0.0;
        }
    }
    let delta = data.damping.damping(lambda_min);
    if delta > 0.0 && !invert_spd6(a, delta, &mut data.task_cholesky, &mut data.task_inertia) {
        return Err(Error::NotPositiveDefinite { what: "J·M⁻¹·Jᵀ + δI" });
    }
    data.conditioning = TaskConditioning { min_eigenvalue_estimate: lambda_min, damping: delta, damped: delta > 0.0 };

    let lam = &data.task_inertia;
    for r in 0..n {
        for c in 0..6 {
            let mut s = 0.0;
            for k in 0..6 {
                s += data.minv_jt[(r, k)] * lam[(k, c)];
            }
            data.jbar[(r, c)] = s;
        }
    }
    for r in 0..n {
        for c in 0..n {
            let mut s = 0.0;
            for k in 0..6 {
                s += j[(k, r)] * data.jbar[(c, k)];
            }
            data.nullspace_t[(r, c)] = if r == c { 1.0 - s } else { -s };
        }
    }
    for k in 0..6 {
        let mut mu = 0.0;
        let mut p = 0.0;
        for r in 0..n {
            mu += data.jbar[(r, k)] * data.coriolis_torque[r];
            p += data.jbar[(r, k)] * data.gravity_torque[r];
        }
        let mut lj = 0.0;
        for c in 0..6 {
            lj += lam[(k, c)] * data.jdot_qdot[c];
        }
        data.task_coriolis[k] = mu - lj;
        data.task_gravity[k] = p;
    }
    Ok(())
}

/// `out = (a + δI)⁻¹` for a symmetric positive definite 6×6 `a`, via `a + δI = L·Lᵀ`,
/// `W = L⁻¹` and `out = Wᵀ·W` (exactly symmetric). `work` receives W. False when not SPD.
fn invert_spd6(a: &Matrix6<f64>, delta: f64, work: &mut Matrix6<f64>, out: &mut Matrix6<f64>) -> bool {
    let mut l = *a;
    for i in 0..6 {
        l[(i, i)] += delta;
    }
    if !cholesky_in_place::<U6>(&mut l) {
        return false;
    }
    // W = L⁻¹, lower triangular: W[i][i] = 1/L[i][i]; W[i][k] = −(Σ_{m=k}^{i−1} L[i][m]·W[m][k]) / L[i][i]
    work.fill(0.0);
    for i in 0..6 {
        let inv = 1.0 / l[(i, i)];
        work[(i, i)] = inv;
        for k in 0..i {
            let mut s = 0.0;
            for m in k..i {
                s += l[(i, m)] * work[(m, k)];
            }
            work[(i, k)] = -s * inv;
        }
    }
    // out = Wᵀ·W: out[r][c] = Σ_{m ≥ max(r,c)} W[m][r]·W[m][c]
    for r in 0..6 {
        for c in r..6 {
            let mut s = 0.0;
            for m in c..6 {
                s += work[(m, r)] * work[(m, c)];
            }
            out[(r, c)] = s;
            out[(c, r)] = s;
        }
    }
    true
}

/// Four power-iteration steps from a fixed start, then the Rayleigh quotient: a lower bound on
/// λ_max(Λ) that is accurate when one eigenvalue dominates (i.e. near a singularity).
fn largest_eigenvalue_estimate(lambda: &Matrix6<f64>) -> f64 {
    let mut y = Vector6::new(1.0, 0.9, 0.8, 0.7, 0.6, 0.5);
    for _ in 0..4 {
        let z = lambda * y;
        let n = z.norm();
        if !(n > 0.0) || !n.is_finite() {
            return n;
        }
        y = z * (1.0 / n);
    }
    y.dot(&(lambda * y))
}

/// The whole per-cycle computation from (q, q̇): FK, J, J̇q̇, M, g, Cq̇, Λ, J̄, Nᵀ, μ, p.
/// Allocation-free; fills every public field of `data`.
pub fn pipeline<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>, q: &[f64], dq: &[f64]) -> Result<()>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    check_data(model, data)?;
    check_vec(model, "q", q)?;
    check_vec(model, "dq", dq)?;
    pipeline_unchecked(model, data, q, dq)
}

/// [`pipeline`] on the fixed-size 7-DoF workspace from typed joint vectors: the lengths are in
/// the types, so only the workspace/model match and finiteness are checked at run time (the
/// entry for a 1 kHz caller that already holds `[f64; 7]`, e.g. a C struct's arrays).
pub fn pipeline7(model: &RobotModel, data: &mut DynamicsData7, q: &[f64; 7], dq: &[f64; 7]) -> Result<()> {
    check_data(model, data)?;
    check_finite("q", q)?;
    check_finite("dq", dq)?;
    pipeline_unchecked(model, data, q, dq)
}

/// The pipeline's stages on checked inputs (lengths equal to nq, finite).
fn pipeline_unchecked<D: Dim>(model: &RobotModel, data: &mut DynamicsData<D>, q: &[f64], dq: &[f64]) -> Result<()>
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    kinematics_unchecked(model, data, q);
    jacobian_unchecked(model, data);
    inertias_unchecked(model, data);
    composites_unchecked(data);
    crba_unchecked(model, data);
    gravity_unchecked(model, data);
    rnea_unchecked(model, data, dq, None, Vector3::zeros(), Out::Coriolis);
    jdot_qdot_unchecked(data);
    task_space(data)
}

/// σ_min(J), manipulability and cond(J·M⁻¹·Jᵀ) for the quantities currently in `data`
/// (after [`pipeline`]). Uses fixed-size 6×6 symmetric eigen-decompositions (no allocation);
/// not part of the pipeline because it costs more than the rest of it.
pub fn singularity_metrics<D: Dim>(data: &DynamicsData<D>) -> SingularityMetrics
where
    DefaultAllocator: Allocator<D> + Allocator<D, D> + Allocator<U6, D> + Allocator<D, U6>,
{
    let j = &data.jacobian.matrix;
    let mut jjt = Matrix6::zeros();
    for r in 0..6 {
        for c in r..6 {
            let mut s = 0.0;
            for k in 0..data.nq {
                s += j[(r, k)] * j[(c, k)];
            }
            jjt[(r, c)] = s;
            jjt[(c, r)] = s;
        }
    }
    let ej = jjt.symmetric_eigenvalues();
    let emin = ej.min().max(0.0);
    let det: f64 = ej.iter().map(|e| e.max(0.0)).product();
    let ea = data.task_inertia_inverse.symmetric_eigenvalues();
    let (amin, amax) = (ea.min(), ea.max());
    SingularityMetrics {
        sigma_min_jacobian: emin.sqrt(),
        manipulability: det.sqrt(),
        condition_task_inverse: if amin > 0.0 { amax / amin } else { f64::INFINITY },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::panda::{panda, Q_READY};

    #[test]
    fn fixed_and_dynamic_paths_agree() {
        let model = panda();
        let mut d7 = DynamicsData7::new(&model).unwrap();
        let mut dn = DynamicsDataN::new(&model).unwrap();
        let dq = [0.1, -0.2, 0.3, 0.1, -0.5, 0.2, 0.7];
        pipeline(&model, &mut d7, &Q_READY, &dq).unwrap();
        pipeline(&model, &mut dn, &Q_READY, &dq).unwrap();
        assert_eq!(d7.mass_matrix.as_slice(), dn.mass_matrix.as_slice());
        assert_eq!(d7.nullspace_t.as_slice(), dn.nullspace_t.as_slice());
        assert_eq!(d7.task_inertia, dn.task_inertia);
    }

    #[test]
    fn typed_entry_equals_the_slice_pipeline() {
        let model = panda();
        let (mut a, mut b) = (DynamicsData7::new(&model).unwrap(), DynamicsData7::new(&model).unwrap());
        let dq = [0.1, -0.2, 0.3, 0.1, -0.5, 0.2, 0.7];
        pipeline(&model, &mut a, &Q_READY, &dq).unwrap();
        pipeline7(&model, &mut b, &Q_READY, &dq).unwrap();
        assert_eq!(a.nullspace_t, b.nullspace_t);
        assert_eq!(a.task_coriolis, b.task_coriolis);
        assert_eq!(a.jbar, b.jbar);
        let mut q = Q_READY;
        q[1] = f64::NAN;
        assert_eq!(pipeline7(&model, &mut b, &q, &dq), Err(Error::NonFinite { field: "q" }));
    }

    #[test]
    fn wrong_sizes_and_nan_are_errors() {
        let model = panda();
        let mut d = DynamicsData7::new(&model).unwrap();
        assert!(matches!(pipeline(&model, &mut d, &[0.0; 6], &[0.0; 7]), Err(Error::SizeMismatch { .. })));
        let mut q = Q_READY;
        q[3] = f64::NAN;
        assert_eq!(pipeline(&model, &mut d, &q, &[0.0; 7]), Err(Error::NonFinite { field: "q" }));
        let dq = [0.0, 0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(pipeline(&model, &mut d, &Q_READY, &dq), Err(Error::NonFinite { field: "dq" }));
        assert!(DynamicsData::<nalgebra::U6>::new(&model).is_err());
    }

    #[test]
    fn damping_is_continuous_and_zero_above_threshold() {
        let d = TaskDamping::DEFAULT;
        assert_eq!(d.damping(2e-7), 0.0);
        assert_eq!(d.damping(1e-7), 0.0);
        assert!(d.damping(0.999_999e-7) < 1e-18);
        assert!((d.damping(0.0) - 1e-7).abs() < 1e-22);
    }
}

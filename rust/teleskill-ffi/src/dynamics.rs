//! `tsk_dynamics`: the per-cycle dynamics workspace (FK, Jacobians, M, g, C·q̇, Λ, J̄, Nᵀ, μ).

use crate::model::tsk_model;
use crate::boundary::{guard, AbiResult, Handle};
use crate::errors::core_status;
use crate::tsk_status;
use nalgebra::{Dim, Dyn, Matrix, RawStorage, U7};
use teleskill_core::dynamics::{self, DynamicsData};

/// Matrix layout of an output buffer.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum tsk_layout {
    /// Rows one after another (C arrays, NumPy default).
    TSK_ROW_MAJOR = 0,
    /// Columns one after another (Eigen default, libfranka's `O_T_EE` and `zeroJacobian` arrays).
    TSK_COLUMN_MAJOR = 1,
}

/// Quantities a `tsk_dynamics` workspace holds after `tsk_dynamics_pipeline`. Shapes (nq = model
/// coordinates): see `tsk_dynamics_quantity_shape`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum tsk_quantity {
    /// M(q), nq×nq [kg·m²].
    TSK_MASS_MATRIX = 0,
    /// g(q), nq [N·m].
    TSK_GRAVITY_TORQUE = 1,
    /// C(q,q̇)·q̇, nq [N·m].
    TSK_CORIOLIS_TORQUE = 2,
    /// Tip Jacobian in base axes, 6×nq, rows linear then angular.
    TSK_JACOBIAN_BASE = 3,
    /// Tip Jacobian in tip-frame axes, 6×nq.
    TSK_JACOBIAN_EE = 4,
    /// J̇·q̇, classical tip acceleration for q̈ = 0, 6 [m/s², rad/s²].
    TSK_JDOT_QDOT = 5,
    /// Task-space inertia Λ, 6×6.
    TSK_TASK_INERTIA = 6,
    /// Dynamically consistent inverse J̄ = M⁻¹·Jᵀ·Λ, nq×6.
    TSK_JBAR = 7,
    /// Null-space projector Nᵀ = I − Jᵀ·J̄ᵀ, nq×nq.
    TSK_NULLSPACE_T = 8,
    /// Task-space Coriolis/centrifugal force μ, 6.
    TSK_TASK_CORIOLIS = 9,
    /// Task-space gravity J̄ᵀ·g, 6.
    TSK_TASK_GRAVITY = 10,
    /// Tip pose O_T_tip, 4×4 homogeneous.
    TSK_O_T_TIP = 11,
    /// Output of tsk_dynamics_inverse_dynamics, nq [N·m].
    TSK_TAU = 12,
}

/// Conditioning of the last task-space inversion (see the core's `TaskDamping`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_task_conditioning {
    /// Estimate of λ_min(J·M⁻¹·Jᵀ).
    pub min_eigenvalue_estimate: f64,
    /// Damping δ added before inversion (0 = exact).
    pub damping: f64,
    /// True when δ > 0.
    pub damped: bool,
}

/// σ_min(J), manipulability √det(J·Jᵀ) and cond(J·M⁻¹·Jᵀ) (infinity when singular).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_singularity_metrics {
    /// Smallest singular value of the base-frame Jacobian J [m or -].
    pub sigma_min_jacobian: f64,
    /// Yoshikawa manipulability √det(J·Jᵀ).
    pub manipulability: f64,
    /// Condition number of J·M⁻¹·Jᵀ (infinity when singular).
    pub condition_task_inverse: f64,
}

enum Workspace {
    Seven(Box<DynamicsData<U7>>),
    General(Box<DynamicsData<Dyn>>),
}

/// A dynamics workspace sized for one model (the fixed-size 7-DoF path when nq = 7).
/// Thread safety: not thread-safe; use one workspace per thread (they may share a model).
/// Every call takes the model handle it was made for (payload changes made on that handle
/// apply at the next call); any other model handle gives TSK_ERR_WRONG_MODEL.
/// Ownership: `tsk_dynamics_new`, released by `tsk_dynamics_free`. No call allocates after creation.
pub struct tsk_dynamics {
    ws: Workspace,
    nq: usize,
    model_id: u64,
    /// What the last successful call left consistent. A call rejected for its arguments
    /// (wrong size, non-finite value: checked before anything is written) leaves the earlier
    /// results readable; any other failure leaves nothing readable.
    computed: Computed,
}

/// Which quantities of the workspace belong to the last successful computation.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Computed {
    Nothing,
    /// Frame poses and the tip pose (forward kinematics).
    Kinematics,
    /// Frame poses and τ (inverse dynamics runs FK at its own q).
    KinematicsAndTau,
    /// Everything but τ (the pipeline).
    Pipeline,
}

impl Computed {
    fn has(self, q: tsk_quantity) -> bool {
        match q {
            tsk_quantity::TSK_O_T_TIP => self != Computed::Nothing,
            tsk_quantity::TSK_TAU => self == Computed::KinematicsAndTau,
            _ => self == Computed::Pipeline,
        }
    }
}

/// Records what a computation on the workspace leaves readable: `on_success` on success;
/// unchanged when the arguments were rejected (the core checks sizes and finiteness of q, q̇, q̈
/// before writing anything, so the earlier results are intact); nothing otherwise.
fn record(h: &mut tsk_dynamics, on_success: Computed, r: teleskill_core::Result<()>) -> AbiResult {
    let r = r.map_err(core_status);
    h.computed = match r {
        Ok(()) => on_success,
        Err(tsk_status::TSK_ERR_SIZE_MISMATCH | tsk_status::TSK_ERR_NON_FINITE) => h.computed,
        Err(_) => Computed::Nothing,
    };
    r
}

macro_rules! with_data {
    ($h:expr, $d:ident => $body:expr) => {
        match &mut $h.ws {
            Workspace::Seven($d) => $body,
            Workspace::General($d) => $body,
        }
    };
}

macro_rules! with_data_ref {
    ($h:expr, $d:ident => $body:expr) => {
        match &$h.ws {
            Workspace::Seven($d) => $body,
            Workspace::General($d) => $body,
        }
    };
}

impl_handle!(tsk_dynamics);

/// Creates a workspace for `model`; `*out` receives it.
#[no_mangle]
pub unsafe extern "C" fn tsk_dynamics_new(model: *const tsk_model, out: *mut *mut tsk_dynamics) -> tsk_status {
    guard(|| {
        require!(model, out);
        let model = try_ref!(model);
        let m = &model.inner;
        let ws = if m.nq() == 7 {
            Workspace::Seven(Box::new(DynamicsData::<U7>::new(m).map_err(core_status)?))
        } else {
            Workspace::General(Box::new(DynamicsData::<Dyn>::new(m).map_err(core_status)?))
        };
        try_out!(out).write(tsk_dynamics { ws, nq: m.nq(), model_id: model.id, computed: Computed::Nothing }.into_raw());
        Ok(())
    })
}

/// Releases a workspace. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_dynamics_free(dynamics: *mut tsk_dynamics) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_dynamics_new).
    unsafe { tsk_dynamics::free(dynamics) }
}

/// The workspace and its model's core, refusing a model the workspace was not made for.
fn same_model<'a, H: std::borrow::Borrow<tsk_dynamics>>(h: H, m: &'a tsk_model) -> AbiResult<(H, &'a teleskill_core::RobotModel)> {
    ensure!(h.borrow().model_id == m.id, TSK_ERR_WRONG_MODEL);
    Ok((h, &m.inner))
}

/// The whole per-cycle computation from (q, q̇), each `nq` doubles: FK, J, J̇q̇, M, g, C·q̇,
/// Λ, J̄, Nᵀ, μ, J̄ᵀg. Read results with `tsk_dynamics_get`. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_dynamics_pipeline(
    dynamics: *mut tsk_dynamics,
    model: *const tsk_model,
    q: *const f64,
    nq: usize,
    dq: *const f64,
    ndq: usize,
) -> tsk_status {
    guard(|| {
        require!(dynamics, model);
        let (h, m) = same_model(try_mut!(dynamics), try_ref!(model))?;
        let (q, dq) = (try_slice!(q, nq), try_slice!(dq, ndq));
        // the 7-DoF workspace takes the typed entry: the lengths are then in the types
        let r = match (&mut h.ws, <&[f64; 7]>::try_from(q), <&[f64; 7]>::try_from(dq)) {
            (Workspace::Seven(d), Ok(q), Ok(dq)) => dynamics::pipeline7(m, d, q, dq),
            _ => with_data!(h, d => dynamics::pipeline(m, d, q, dq)),
        };
        record(h, Computed::Pipeline, r)
    })
}

/// Forward kinematics only (fills the tip pose and every frame pose).
#[no_mangle]
pub unsafe extern "C" fn tsk_dynamics_forward_kinematics(dynamics: *mut tsk_dynamics, model: *const tsk_model, q: *const f64, nq: usize) -> tsk_status {
    guard(|| {
        require!(dynamics, model);
        let (h, m) = same_model(try_mut!(dynamics), try_ref!(model))?;
        let q = try_slice!(q, nq);
        let r = with_data!(h, d => dynamics::forward_kinematics(m, d, q).map(|_| ()));
        record(h, Computed::Kinematics, r)
    })
}

/// Inverse dynamics τ = M q̈ + C q̇ + g (RNEA); result in TSK_TAU. Each array holds nq doubles.
#[no_mangle]
pub unsafe extern "C" fn tsk_dynamics_inverse_dynamics(
    dynamics: *mut tsk_dynamics,
    model: *const tsk_model,
    q: *const f64,
    dq: *const f64,
    ddq: *const f64,
    nq: usize,
) -> tsk_status {
    guard(|| {
        require!(dynamics, model);
        let (h, m) = same_model(try_mut!(dynamics), try_ref!(model))?;
        let (q, dq, ddq) = (try_slice!(q, nq), try_slice!(dq, nq), try_slice!(ddq, nq));
        let r = with_data!(h, d => dynamics::inverse_dynamics(m, d, q, dq, ddq));
        record(h, Computed::KinematicsAndTau, r)
    })
}

fn quantity_from(q: i32) -> Option<tsk_quantity> {
    use tsk_quantity::*;
    Some(match q {
        0 => TSK_MASS_MATRIX,
        1 => TSK_GRAVITY_TORQUE,
        2 => TSK_CORIOLIS_TORQUE,
        3 => TSK_JACOBIAN_BASE,
        4 => TSK_JACOBIAN_EE,
        5 => TSK_JDOT_QDOT,
        6 => TSK_TASK_INERTIA,
        7 => TSK_JBAR,
        8 => TSK_NULLSPACE_T,
        9 => TSK_TASK_CORIOLIS,
        10 => TSK_TASK_GRAVITY,
        11 => TSK_O_T_TIP,
        12 => TSK_TAU,
        _ => return None,
    })
}

fn shape(q: tsk_quantity, nq: usize) -> (usize, usize) {
    use tsk_quantity::*;
    match q {
        TSK_MASS_MATRIX | TSK_NULLSPACE_T => (nq, nq),
        TSK_GRAVITY_TORQUE | TSK_CORIOLIS_TORQUE | TSK_TAU => (nq, 1),
        TSK_JACOBIAN_BASE | TSK_JACOBIAN_EE => (6, nq),
        TSK_JDOT_QDOT | TSK_TASK_CORIOLIS | TSK_TASK_GRAVITY => (6, 1),
        TSK_TASK_INERTIA => (6, 6),
        TSK_JBAR => (nq, 6),
        TSK_O_T_TIP => (4, 4),
    }
}

fn layout_from(layout: i32) -> AbiResult<tsk_layout> {
    match layout {
        0 => Ok(tsk_layout::TSK_ROW_MAJOR),
        1 => Ok(tsk_layout::TSK_COLUMN_MAJOR),
        _ => Err(tsk_status::TSK_ERR_INVALID_PARAMETER),
    }
}

/// Rows and columns of `quantity` (a `tsk_quantity` value) for this workspace; vectors have 1 column.
#[no_mangle]
pub unsafe extern "C" fn tsk_dynamics_quantity_shape(dynamics: *const tsk_dynamics, quantity: i32, rows: *mut usize, cols: *mut usize) -> tsk_status {
    guard(|| {
        require!(dynamics, rows, cols);
        let q = quantity_from(quantity).ok_or(tsk_status::TSK_ERR_INVALID_PARAMETER)?;
        let (r, c) = shape(q, try_ref!(dynamics).nq);
        try_out!(rows).write(r);
        try_out!(cols).write(c);
        Ok(())
    })
}

fn copy_out<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(m: &Matrix<f64, R, C, S>, layout: tsk_layout, out: &mut [f64]) {
    let (rows, cols) = m.shape();
    for r in 0..rows {
        for c in 0..cols {
            let k = match layout {
                tsk_layout::TSK_ROW_MAJOR => r * cols + c,
                tsk_layout::TSK_COLUMN_MAJOR => c * rows + r,
            };
            out[k] = m[(r, c)];
        }
    }
}

/// Writes diag(Rᵀ, Rᵀ)·J (the tip-frame Jacobian) without a temporary.
fn copy_out_rotated<C: Dim, S: RawStorage<f64, nalgebra::U6, C>>(j: &Matrix<f64, nalgebra::U6, C, S>, r: &nalgebra::Matrix3<f64>, layout: tsk_layout, out: &mut [f64]) {
    let cols = j.ncols();
    for c in 0..cols {
        for block in [0usize, 3] {
            for i in 0..3 {
                let v = r[(0, i)] * j[(block, c)] + r[(1, i)] * j[(block + 1, c)] + r[(2, i)] * j[(block + 2, c)];
                let row = block + i;
                let k = match layout {
                    tsk_layout::TSK_ROW_MAJOR => row * cols + c,
                    tsk_layout::TSK_COLUMN_MAJOR => c * 6 + row,
                };
                out[k] = v;
            }
        }
    }
}

/// Copies `quantity` (a `tsk_quantity`) into `out`, which holds `len` = rows·cols doubles, in
/// `layout` (a `tsk_layout`). Values are those of the last call, which must have computed them:
/// the pipeline gives everything but TSK_TAU, inverse dynamics gives TSK_TAU and the tip pose,
/// forward kinematics the tip pose; anything else gives TSK_ERR_NOT_COMPUTED, never a mix of
/// old and new values. A call rejected for its arguments (TSK_ERR_SIZE_MISMATCH,
/// TSK_ERR_NON_FINITE: nothing was written) leaves the earlier results readable.
#[no_mangle]
pub unsafe extern "C" fn tsk_dynamics_get(dynamics: *const tsk_dynamics, quantity: i32, layout: i32, out: *mut f64, len: usize) -> tsk_status {
    guard(|| {
        require!(dynamics, out);
        let q = quantity_from(quantity).ok_or(tsk_status::TSK_ERR_INVALID_PARAMETER)?;
        let layout = layout_from(layout)?;
        let h = try_ref!(dynamics);
        let (r, c) = shape(q, h.nq);
        ensure!(len == r * c, TSK_ERR_SIZE_MISMATCH);
        ensure!(h.computed.has(q), TSK_ERR_NOT_COMPUTED);
        let out = try_slice_mut!(out, len);
        use tsk_quantity::*;
        with_data_ref!(h, d => match q {
            TSK_MASS_MATRIX => copy_out(&d.mass_matrix, layout, out),
            TSK_GRAVITY_TORQUE => copy_out(&d.gravity_torque, layout, out),
            TSK_CORIOLIS_TORQUE => copy_out(&d.coriolis_torque, layout, out),
            TSK_JACOBIAN_BASE => copy_out(&d.jacobian.matrix, layout, out),
            TSK_JACOBIAN_EE => copy_out_rotated(&d.jacobian.matrix, &d.o_t_tip.r, layout, out),
            TSK_JDOT_QDOT => copy_out(&d.jdot_qdot, layout, out),
            TSK_TASK_INERTIA => copy_out(&d.task_inertia, layout, out),
            TSK_JBAR => copy_out(&d.jbar, layout, out),
            TSK_NULLSPACE_T => copy_out(&d.nullspace_t, layout, out),
            TSK_TASK_CORIOLIS => copy_out(&d.task_coriolis, layout, out),
            TSK_TASK_GRAVITY => copy_out(&d.task_gravity, layout, out),
            TSK_O_T_TIP => copy_out(&d.o_t_tip.to_homogeneous(), layout, out),
            TSK_TAU => copy_out(&d.tau, layout, out),
        });
        Ok(())
    })
}

/// Pose of frame `frame` (from `tsk_model_frame_index`) after the last successful FK, pipeline
/// or inverse dynamics (else TSK_ERR_NOT_COMPUTED), as a 4×4 matrix in `layout`.
#[no_mangle]
pub unsafe extern "C" fn tsk_dynamics_frame_pose(
    dynamics: *const tsk_dynamics,
    model: *const tsk_model,
    frame: usize,
    layout: i32,
    out: *mut f64,
    len: usize,
) -> tsk_status {
    guard(|| {
        require!(dynamics, model);
        let (h, m) = same_model(try_ref!(dynamics), try_ref!(model))?;
        let layout = layout_from(layout)?;
        ensure!(len == 16, TSK_ERR_SIZE_MISMATCH);
        let out = try_slice_mut!(out, len);
        ensure!(h.computed != Computed::Nothing, TSK_ERR_NOT_COMPUTED);
        let pose = with_data_ref!(h, d => dynamics::frame_pose(m, d, frame)).map_err(core_status)?;
        copy_out(&pose.to_homogeneous(), layout, out);
        Ok(())
    })
}

/// The workspace after a pipeline call (TSK_ERR_NOT_COMPUTED otherwise).
fn after_pipeline(h: &tsk_dynamics) -> AbiResult<&tsk_dynamics> {
    ensure!(h.computed == Computed::Pipeline, TSK_ERR_NOT_COMPUTED);
    Ok(h)
}

/// Conditioning of the last task-space inversion.
#[no_mangle]
pub unsafe extern "C" fn tsk_dynamics_conditioning(dynamics: *const tsk_dynamics, out: *mut tsk_task_conditioning) -> tsk_status {
    guard(|| {
        require!(dynamics, out);
        let c = with_data_ref!(after_pipeline(try_ref!(dynamics))?, d => d.conditioning);
        try_out!(out).write(tsk_task_conditioning { min_eigenvalue_estimate: c.min_eigenvalue_estimate, damping: c.damping, damped: c.damped });
        Ok(())
    })
}

/// Singularity measures of the last pipeline call (costs two 6×6 eigen-decompositions).
#[no_mangle]
pub unsafe extern "C" fn tsk_dynamics_singularity_metrics(dynamics: *const tsk_dynamics, out: *mut tsk_singularity_metrics) -> tsk_status {
    guard(|| {
        require!(dynamics, out);
        let s = with_data_ref!(after_pipeline(try_ref!(dynamics))?, d => dynamics::singularity_metrics(&**d));
        try_out!(out).write(tsk_singularity_metrics {
            sigma_min_jacobian: s.sigma_min_jacobian,
            manipulability: s.manipulability,
            condition_task_inverse: s.condition_task_inverse,
        });
        Ok(())
    })
}

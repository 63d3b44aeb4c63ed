//! Skills online over the C ABI (issue 16):
//! - `tsk_wrench_drive`: a force skill driving the hybrid force/position controller's desired
//!   wrench S_d(t) (thesis §5.3.2, eqs. 5.15–5.19) through one call per period,
//!   tsk_wrench_drive_step, which writes `tsk_control_input.desired_wrench`;
//! - `tsk_online_correction`: the thesis' iterative multi-pass human correction with the learned
//!   H applied online (§5.3, eqs. 5.10–5.11, 5.21–5.22), learned by an incremental locally
//!   weighted regression that adds receptive fields where corrections arrive (LWPR-style:
//!   Schaal & Atkeson 1998; Vijayakumar & Schaal 2000/2005), bounded in size.

use crate::boundary::{fail_with, guard, Handle};
use crate::skills::{new_skill, skill_error, tsk_dmp, tsk_skill};
use crate::{tsk_bool, tsk_control_input, tsk_status};
use nalgebra::{Matrix3, Vector6};
use std::ffi::c_char;
use teleskill_skills::correction::Mode;
use teleskill_skills::force::{fit_force, ForceModel};
use teleskill_skills::library::Skill;
use teleskill_skills::lwpr::{LocalRegressionConfig, OnlineCorrection};
use teleskill_skills::wrench_drive::WrenchDrive;
use teleskill_skills::ScalingMode;

/// A force profile driving axes of the hybrid controller's desired wrench. Thread safety: not
/// thread-safe (one thread steps it); tsk_wrench_drive_step allocates nothing. Ownership: made
/// by tsk_wrench_drive_new, released by tsk_wrench_drive_free.
pub struct tsk_wrench_drive {
    model: ForceModel<6>,
    dims: usize,
    inner: WrenchDrive<6>,
}

impl_handle!(tsk_wrench_drive, tsk_online_correction);

/// Learns a force profile and makes its drive: `samples` holds `n_samples` rows of `dims`
/// doubles (1 … 6, row-major), the desired wrench components every `dt` [s] (base axes, what
/// the robot applies to the environment: pressing down is negative z); `n_basis` basis functions
/// (0 = 50). Component i drives wrench axis `axes[i]` (`dims` entries; 0–2 force x, y, z, 3–5
/// torque x, y, z; distinct). `position_axes` (6 tsk_bool) is the hybrid controller's selection
/// (`tsk_controller_config.hybrid.position_axes`, non-zero = position): a driven axis the
/// controller keeps in position control gives TSK_ERR_SKILL_CONFIG (its wrench would be
/// ignored). `duration` [s] (≤ 0: the demonstration's). The profile's levels are kept as
/// learned (identity scaling). Fewer than 5 samples or dt ≤ 0: TSK_ERR_SKILL_CONFIG; NaN:
/// TSK_ERR_NON_FINITE; dims outside 1 … 6: TSK_ERR_SIZE_MISMATCH.
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_drive_new(
    samples: *const f64,
    n_samples: usize,
    dims: usize,
    dt: f64,
    n_basis: usize,
    axes: *const usize,
    position_axes: *const tsk_bool,
    duration: f64,
    out: *mut *mut tsk_wrench_drive,
) -> tsk_status {
    guard(|| {
        require!(out, axes, position_axes);
        if !(1..=6).contains(&dims) {
            return fail_with(tsk_status::TSK_ERR_SIZE_MISMATCH, format!("a force profile has 1 … 6 components, got {dims}"));
        }
        let n = n_samples.checked_mul(dims).ok_or(tsk_status::TSK_ERR_SIZE_MISMATCH)?;
        let data = try_slice!(samples, n);
        ensure!(dt.is_finite() && duration.is_finite() && data.iter().all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        let axes = try_slice!(axes, dims);
        let selection: [tsk_bool; 6] = try_array!(position_axes);
        let position = selection.map(|s| s != 0);
        let rows: Vec<Vector6<f64>> = data
            .chunks_exact(dims)
            .map(|r| {
                let mut v = Vector6::zeros();
                v.as_mut_slice()[..dims].copy_from_slice(r);
                v
            })
            .collect();
        let n_basis = if n_basis == 0 { teleskill_skills::learn::DEFAULT_BASIS } else { n_basis };
        let model = fit_force(&rows, dt, n_basis, ScalingMode::Identity).map_err(skill_error)?;
        let inner = WrenchDrive::with_components(&model, axes, &position, dt, (duration > 0.0).then_some(duration)).map_err(skill_error)?;
        try_out!(out).write(tsk_wrench_drive { model, dims, inner }.into_raw());
        Ok(())
    })
}

/// Releases a wrench drive. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_drive_free(drive: *mut tsk_wrench_drive) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_wrench_drive_new).
    unsafe { tsk_wrench_drive::free(drive) }
}

/// **The call** that drives the hybrid controller from a force skill: one period of the force
/// DMP, its components written into the driven axes of `input->desired_wrench` (other fields and
/// axes untouched; then call tsk_controller_step with `input`). `*canonical_time` (may be NULL)
/// receives s = t/τ (1 at the demonstrated end; the profile then holds its last level).
/// Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_drive_step(drive: *mut tsk_wrench_drive, input: *mut tsk_control_input, canonical_time: *mut f64) -> tsk_status {
    guard(|| {
        require!(drive, input);
        let d = try_mut!(drive);
        let input = try_mut!(input);
        let mut wrench = Vector6::from(input.desired_wrench);
        let s = d.inner.drive(&d.model, &mut wrench);
        input.desired_wrench = wrench.into();
        if let Some(c) = opt_out!(canonical_time) {
            c.write(s);
        }
        Ok(())
    })
}

/// Restarts the profile from the level `start` (at rest) towards `goal` (`dims` doubles each,
/// the drive's component count; otherwise TSK_ERR_SIZE_MISMATCH; NaN: TSK_ERR_NON_FINITE).
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_drive_reset(drive: *mut tsk_wrench_drive, start: *const f64, goal: *const f64, dims: usize) -> tsk_status {
    guard(|| {
        let d = try_mut!(drive);
        ensure!(dims == d.dims, TSK_ERR_SIZE_MISMATCH);
        let (s, g) = (try_slice!(start, dims), try_slice!(goal, dims));
        ensure!(s.iter().chain(g).all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        let pad = |v: &[f64]| {
            let mut o = Vector6::zeros();
            o.as_mut_slice()[..v.len()].copy_from_slice(v);
            o
        };
        d.inner.reset(&d.model, &pad(s), &pad(g)).map_err(skill_error)
    })
}

/// Settings of an online correction (start from tsk_online_correction_config_default).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_online_correction_config {
    /// Corrected DoFs, bit k for DoF k of (x, y, z, rx, ry, rz) (0x3F all, 0x04 z only); bits
    /// above 5 are invalid. Other DoFs keep H = 0.
    pub dof_mask: u32,
    /// Maximum number of receptive fields (1 … 4096; default 64), all reserved at construction.
    pub max_fields: usize,
    /// Distance metric D [-] of every field over canonical time s: w = exp(−½ D (s − c)²)
    /// (> 0; default 2000).
    pub metric: f64,
    /// Allocation threshold w_gen ∈ (0, 1): a field is added where none is above it (default 0.2).
    pub w_gen: f64,
    /// Forgetting factor λ ∈ (0, 1] of each field's recursive least squares (default 0.999).
    pub forgetting: f64,
    /// Initial covariance of a new field's local model (> 0; default 1e4).
    pub initial_covariance: f64,
    /// Stiffness k_c [1/s²] of the correction dynamics δÿ + b_c δẏ + k_c δy = u (eq. 5.22; > 0; default 100).
    pub stiffness: f64,
    /// Damping b_c [1/s] (≥ 0; default 20).
    pub damping: f64,
}

/// Writes the default online-correction settings into `*out`.
#[no_mangle]
pub unsafe extern "C" fn tsk_online_correction_config_default(out: *mut tsk_online_correction_config) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let d = LocalRegressionConfig::default();
        out.write(tsk_online_correction_config {
            dof_mask: 0x3F,
            max_fields: d.max_fields,
            metric: d.metric,
            w_gen: d.w_gen,
            forgetting: d.forgetting,
            initial_covariance: d.initial_covariance,
            stiffness: 100.0,
            damping: 20.0,
        });
        Ok(())
    })
}

/// What an online correction has learned so far.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct tsk_online_correction_info {
    /// Receptive fields of the applied H (learned up to the last tsk_online_correction_end_pass).
    pub applied_fields: usize,
    /// Receptive fields of the live learner (this pass included).
    pub live_fields: usize,
    /// Fields not created because max_fields was reached.
    pub refused: u64,
    /// Completed passes.
    pub passes: u32,
    /// Current mode, a tsk_correction_mode value.
    pub mode: i32,
}

/// The multi-pass online correction: correction dynamics (eq. 5.22), a live LWPR-style learner
/// of H(s) and the H applied during the current pass. Starts in correction mode with H = 0.
/// Thread safety: not thread-safe (one thread feeds it); coupling, step and end_pass allocate
/// nothing. Ownership: made by tsk_online_correction_new, released by tsk_online_correction_free.
pub struct tsk_online_correction {
    inner: OnlineCorrection,
}

/// A zero online correction with `config`. Invalid settings give TSK_ERR_SKILL_CONFIG naming the
/// field (bad mask bits: TSK_ERR_INVALID_PARAMETER, NaN: TSK_ERR_NON_FINITE).
#[no_mangle]
pub unsafe extern "C" fn tsk_online_correction_new(config: *const tsk_online_correction_config, out: *mut *mut tsk_online_correction) -> tsk_status {
    guard(|| {
        require!(config, out);
        let c = *try_ref!(config);
        if c.dof_mask & !0x3F != 0 {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("dof_mask {:#x} has bits above 5", c.dof_mask));
        }
        ensure!([c.metric, c.w_gen, c.forgetting, c.initial_covariance, c.stiffness, c.damping].iter().all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        let mut mask = [false; 6];
        for (k, m) in mask.iter_mut().enumerate() {
            *m = c.dof_mask & (1 << k) != 0;
        }
        let cfg = LocalRegressionConfig {
            max_fields: c.max_fields,
            metric: c.metric,
            w_gen: c.w_gen,
            forgetting: c.forgetting,
            initial_covariance: c.initial_covariance,
            mask,
        };
        let inner = OnlineCorrection::new(&cfg, c.stiffness, c.damping).map_err(skill_error)?;
        try_out!(out).write(tsk_online_correction { inner }.into_raw());
        Ok(())
    })
}

/// Releases an online correction. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_online_correction_free(correction: *mut tsk_online_correction) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_online_correction_new).
    unsafe { tsk_online_correction::free(correction) }
}

/// Switches between autonomous mode (H = 0, nothing learned) and correction mode (eq. 5.11);
/// `mode` is a tsk_correction_mode value (others: TSK_ERR_INVALID_PARAMETER).
#[no_mangle]
pub unsafe extern "C" fn tsk_online_correction_set_mode(correction: *mut tsk_online_correction, mode: i32) -> tsk_status {
    guard(|| {
        require!(correction);
        let m = match mode {
            0 => Mode::Autonomous,
            1 => Mode::Correction,
            _ => return Err(tsk_status::TSK_ERR_INVALID_PARAMETER),
        };
        try_mut!(correction).inner.mode = m;
        Ok(())
    })
}

/// H(s) at canonical time `s` (tsk_dmp_output.canonical_time of the rollout, read before the
/// step) into `h` (6 doubles): the term learned up to the last tsk_online_correction_end_pass,
/// zero in autonomous mode. Pass it as tsk_dmp_input.coupling. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_online_correction_coupling(correction: *const tsk_online_correction, s: f64, h: *mut f64) -> tsk_status {
    guard(|| {
        require!(correction);
        ensure!(s.is_finite(), TSK_ERR_NON_FINITE);
        let h_s = try_ref!(correction).inner.coupling(s);
        try_out!(h as *mut [f64; 6]).write(std::array::from_fn(|k| h_s[k]));
        Ok(())
    })
}

/// One control period of a correction pass at canonical time `s` with the rollout's τ [s] and
/// α_z (tsk_skill_info.alpha_z): the operator input `u` (6 doubles; non-finite counts as 0)
/// drives δy (eq. 5.22), and the live learner takes the sample H(s) + H_δ,
/// H_δ = −(τ² δÿ + α_z τ δẏ + α_z β_z δy). `delta_y` (6 doubles) receives δy: add it to the
/// rollout's reference (eq. 5.21). `dt` [s] > 0. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_online_correction_step(
    correction: *mut tsk_online_correction,
    u: *const f64,
    s: f64,
    tau: f64,
    alpha_z: f64,
    dt: f64,
    delta_y: *mut f64,
) -> tsk_status {
    guard(|| {
        require!(correction);
        let u = Vector6::from(try_array!(u; 6));
        ensure!([s, tau, alpha_z, dt].iter().all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        if !(tau > 0.0 && alpha_z > 0.0 && dt > 0.0) {
            return fail_with(tsk_status::TSK_ERR_SKILL_CONFIG, format!("tau, alpha_z and dt must be > 0, got {tau}, {alpha_z}, {dt}"));
        }
        require!(delta_y);
        let dy = try_mut!(correction).inner.step(&u, s, tau, alpha_z, dt);
        try_out!(delta_y as *mut [f64; 6]).write(std::array::from_fn(|k| dy[k]));
        Ok(())
    })
}

/// Ends a pass: what was learned becomes the H applied in the next pass, and the correction
/// dynamics restart at rest. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_online_correction_end_pass(correction: *mut tsk_online_correction) -> tsk_status {
    guard(|| {
        try_mut!(correction).inner.end_pass();
        Ok(())
    })
}

/// Fills `*out` with the learner's state.
#[no_mangle]
pub unsafe extern "C" fn tsk_online_correction_get_info(correction: *const tsk_online_correction, out: *mut tsk_online_correction_info) -> tsk_status {
    guard(|| {
        require!(correction, out);
        let c = &try_ref!(correction).inner;
        try_out!(out).write(tsk_online_correction_info {
            applied_fields: c.applied().len(),
            live_fields: c.live().len(),
            refused: c.live().refused(),
            passes: c.passes(),
            mode: if c.mode == Mode::Autonomous { 0 } else { 1 },
        });
        Ok(())
    })
}

/// The corrected skill as a new tsk_skill named `name`: the applied H(s) projected onto the
/// skill's basis and added to its weights, `w ← w + S⁻¹ h`, with S_p, S_o the spatial scalings of
/// the rollout `dmp` the corrections were made on (NULL: S = I, the demonstrated start and
/// goal). `dmp` must come from `skill` (otherwise TSK_ERR_WRONG_MODEL). Free the result with
/// tsk_skill_free.
#[no_mangle]
pub unsafe extern "C" fn tsk_online_correction_fold(
    correction: *const tsk_online_correction,
    skill: *const tsk_skill,
    dmp: *const tsk_dmp,
    name: *const c_char,
    out: *mut *mut tsk_skill,
) -> tsk_status {
    guard(|| {
        require!(correction, skill, out);
        let name = try_str!(name);
        let sk = try_ref!(skill);
        let (sp, so) = if dmp.is_null() {
            (Matrix3::identity(), Matrix3::identity())
        } else {
            let d = try_ref!(dmp);
            if d.skill_id != sk.id {
                return fail_with(tsk_status::TSK_ERR_WRONG_MODEL, "tsk_online_correction_fold: the rollout was made from another skill handle");
            }
            (*d.dmp.position_scaling(), *d.dmp.orientation_scaling())
        };
        let model = try_ref!(correction).inner.fold_into(&sk.inner.model, &sp, &so).map_err(skill_error)?;
        let mut metadata = sk.inner.metadata.clone();
        metadata.notes = format!("corrected from `{}` by the online-learned interaction term H (thesis eq. 5.10)", sk.inner.name);
        try_out!(out).write(new_skill(Skill { name: name.to_string(), metadata, model }));
        Ok(())
    })
}

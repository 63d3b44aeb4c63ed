//! Human-in-the-loop correction over the C ABI (thesis §5.3, eqs. 5.10–5.11 and 5.21–5.22):
//! the operator's input drives the correction dynamics, the interaction term H(·) is learned
//! online from the corrections it produced, and the learned term is folded into a new skill.

use crate::boundary::{fail_with, guard, Handle};
use crate::errors::skill_error;
use super::dmp::tsk_dmp;
use super::skill::{new_skill, tsk_skill};
use crate::tsk_status;

impl_handle!(tsk_correction);
use nalgebra::{Matrix3, Vector6};
use std::ffi::c_char;
use teleskill_skills::correction::{CorrectionDynamics, CorrectionTerm, Mode};
use teleskill_skills::library::Skill;

/// Autonomous (γ = 0, H = 0) or human-correction (γ = 1, H = h(s)) mode of eq. 5.11.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum tsk_correction_mode {
    TSK_CORRECTION_AUTONOMOUS = 0,
    TSK_CORRECTION_ACTIVE = 1,
}

/// Settings of a correction (start from tsk_correction_config_default).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_correction_config {
    /// Corrected degrees of freedom, bit k for DoF k of (x, y, z, rx, ry, rz): 0x3F = all six,
    /// 0x07 = position only. Other DoFs keep H = 0. Bits above 5 are invalid.
    pub dof_mask: u32,
    /// RLS forgetting factor λ ∈ (0, 1] (1 = never forget; default 0.999).
    pub forgetting: f64,
    /// Initial RLS covariance (> 0; larger learns faster; default 1e3).
    pub p0: f64,
    /// Stiffness k_c [1/s²] of the correction dynamics δÿ + b_c δẏ + k_c δy = u (eq. 5.22; > 0; default 100).
    pub stiffness: f64,
    /// Damping b_c [1/s] (≥ 0; default 20, critical for the default stiffness).
    pub damping: f64,
}

/// Writes the default correction settings into `*out`.
#[no_mangle]
pub unsafe extern "C" fn tsk_correction_config_default(out: *mut tsk_correction_config) -> tsk_status {
    guard(|| {
        try_out!(out).write(tsk_correction_config { dof_mask: 0x3F, forgetting: 0.999, p0: 1e3, stiffness: 100.0, damping: 20.0 });
        Ok(())
    })
}

/// State of the correction dynamics: δy (position DoFs [m], orientation DoFs [rad]), δẏ, δÿ,
/// ordered x, y, z, rx, ry, rz. Also a correction sample for tsk_correction_update.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct tsk_correction_state {
    pub offset: [f64; 6],
    pub rate: [f64; 6],
    pub accel: [f64; 6],
}

/// A correction of one skill: the correction dynamics (eq. 5.22) and the interaction term H(·)
/// over the skill's basis, learned per basis function by recursive least squares (a
/// receptive-field scheme like LWPR's; thesis §5.3.1). It keeps its own copy of the skill (which
/// may be freed afterwards). Starts in autonomous mode. Thread safety: not thread-safe (one
/// thread feeds it); input, update and eval allocate nothing. Ownership: made by
/// tsk_correction_new, released by tsk_correction_free.
pub struct tsk_correction {
    skill: Skill,
    /// The tsk_skill::id of the handle it was made from (for tsk_correction_fold's rollout).
    skill_id: u64,
    term: CorrectionTerm,
    dynamics: CorrectionDynamics,
}

/// A zero correction for `skill` with `config`. Invalid settings give TSK_ERR_SKILL_CONFIG
/// (bad mask bits: TSK_ERR_INVALID_PARAMETER, NaN: TSK_ERR_NON_FINITE) naming the field.
#[no_mangle]
pub unsafe extern "C" fn tsk_correction_new(skill: *const tsk_skill, config: *const tsk_correction_config, out: *mut *mut tsk_correction) -> tsk_status {
    guard(|| {
        require!(skill, config, out);
        let c = *try_ref!(config);
        if c.dof_mask & !0x3F != 0 {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("dof_mask {:#x} has bits above 5", c.dof_mask));
        }
        if ![c.forgetting, c.p0, c.stiffness, c.damping].iter().all(|v| v.is_finite()) {
            return fail_with(tsk_status::TSK_ERR_NON_FINITE, "correction config: non-finite value");
        }
        let s = try_ref!(skill);
        let (skill_id, skill) = (s.id, s.inner.clone());
        let mask = std::array::from_fn(|k| c.dof_mask & (1 << k) != 0);
        let term = CorrectionTerm::new(&skill.model.basis, mask, c.forgetting, c.p0).map_err(skill_error)?;
        let dynamics = CorrectionDynamics::new(c.stiffness, c.damping).map_err(skill_error)?;
        try_out!(out).write(tsk_correction { skill, skill_id, term, dynamics }.into_raw());
        Ok(())
    })
}

/// Releases a correction. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_correction_free(correction: *mut tsk_correction) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_correction_new).
    unsafe { tsk_correction::free(correction) }
}

/// Switches between autonomous mode (H = 0, updates ignored) and correction mode (eq. 5.11);
/// `mode` is a tsk_correction_mode value (others: TSK_ERR_INVALID_PARAMETER). The learned term
/// is kept across switches.
#[no_mangle]
pub unsafe extern "C" fn tsk_correction_set_mode(correction: *mut tsk_correction, mode: i32) -> tsk_status {
    guard(|| {
        let c = try_mut!(correction);
        c.term.mode = match mode {
            0 => Mode::Autonomous,
            1 => Mode::Correction,
            _ => return Err(tsk_status::TSK_ERR_INVALID_PARAMETER),
        };
        Ok(())
    })
}

/// The current mode.
#[no_mangle]
pub unsafe extern "C" fn tsk_correction_get_mode(correction: *const tsk_correction, mode: *mut tsk_correction_mode) -> tsk_status {
    guard(|| {
        require!(correction, mode);
        let m = match try_ref!(correction).term.mode {
            Mode::Autonomous => tsk_correction_mode::TSK_CORRECTION_AUTONOMOUS,
            Mode::Correction => tsk_correction_mode::TSK_CORRECTION_ACTIVE,
        };
        try_out!(mode).write(m);
        Ok(())
    })
}

/// One semi-implicit Euler step of the correction dynamics `δÿ + b_c δẏ + k_c δy = u` (eq. 5.22)
/// over `dt` [s] (> 0) with the operator's input `u` (6 doubles, e.g. the haptic device's output);
/// the commanded state is `x = x_n + δy` (eq. 5.21). `*state` (may be NULL) receives δy, δẏ, δÿ.
/// A non-finite `u` gives TSK_ERR_NON_FINITE with the state unchanged. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_correction_input(correction: *mut tsk_correction, u: *const f64, dt: f64, state: *mut tsk_correction_state) -> tsk_status {
    guard(|| {
        let c = try_mut!(correction);
        let u = Vector6::from(try_array!(u; 6)); // copied before `*state` is written
        ensure!(dt.is_finite() && u.iter().all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        ensure!(dt > 0.0, TSK_ERR_SKILL_CONFIG);
        let d = &mut c.dynamics;
        d.step(&u, dt);
        if let Some(state) = opt_out!(state) {
            state.write(tsk_correction_state { offset: d.offset.into(), rate: d.rate.into(), accel: d.accel.into() });
        }
        Ok(())
    })
}

/// Checks a phase x ∈ [0, 1].
fn check_phase(phase: f64) -> Result<(), tsk_status> {
    if !phase.is_finite() {
        Err(tsk_status::TSK_ERR_NON_FINITE)
    } else if !(0.0..=1.0).contains(&phase) {
        Err(tsk_status::TSK_ERR_INVALID_PARAMETER)
    } else {
        Ok(())
    }
}

/// Learns from one correction sample (δy, δẏ, δÿ in `sample`, e.g. from tsk_correction_input)
/// observed at phase `phase` (tsk_dmp_output.phase, 0 … 1) of a rollout at temporal scale `tau`
/// [s] (tsk_dmp_output.tau): the forcing that reproduces it, `H_target = −(τ² δÿ + α_z τ δẏ +
/// α_z β_z δy)` (the DMP of eq. 5.10 on e = g − y), updates the RLS model of every active basis
/// function on the corrected DoFs. Ignored in autonomous mode. Non-finite values give
/// TSK_ERR_NON_FINITE, a phase outside [0, 1] TSK_ERR_INVALID_PARAMETER, τ ≤ 0
/// TSK_ERR_SKILL_CONFIG; nothing is learned then. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_correction_update(correction: *mut tsk_correction, phase: f64, tau: f64, sample: *const tsk_correction_state) -> tsk_status {
    guard(|| {
        require!(correction, sample);
        check_phase(phase)?;
        let s = *try_ref!(sample);
        ensure!(tau.is_finite() && s.offset.iter().chain(&s.rate).chain(&s.accel).all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        ensure!(tau > 0.0, TSK_ERR_SKILL_CONFIG);
        let c = try_mut!(correction);
        let model = &c.skill.model;
        let target = CorrectionTerm::target(&Vector6::from(s.offset), &Vector6::from(s.rate), &Vector6::from(s.accel), tau, model.gains.alpha_z);
        c.term.update(&model.basis, phase, &target);
        Ok(())
    })
}

/// H(x) at phase `phase` (eq. 5.11; 0 … 1) into `h` (6 doubles: position x, y, z | orientation):
/// zero in autonomous mode and on uncorrected DoFs. Pass it as tsk_dmp_input.coupling of the
/// rollout to apply the correction (eq. 5.10). Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_correction_eval(correction: *const tsk_correction, phase: f64, h: *mut f64) -> tsk_status {
    guard(|| {
        let c = try_ref!(correction);
        let out = try_out!(h as *mut [f64; 6]);
        check_phase(phase)?;
        out.write(c.term.eval(&c.skill.model.basis, phase).into());
        Ok(())
    })
}

/// The corrected skill as a new tsk_skill named `name`: the learned term is added to the weights,
/// `w ← w + S⁻¹ h`, with S_p, S_o the spatial scalings of the rollout `dmp` the corrections were
/// recorded on (NULL: recorded at the demonstrated start and goal, S = I). The mode does not
/// matter. A rollout whose goal equals its start (singular S) gives TSK_ERR_SKILL_CONFIG; a
/// rollout made from another skill handle than the one the correction was made from gives
/// TSK_ERR_WRONG_MODEL. The result is a new skill handle (its own identity): free it with
/// tsk_skill_free.
#[no_mangle]
pub unsafe extern "C" fn tsk_correction_fold(correction: *const tsk_correction, dmp: *const tsk_dmp, name: *const c_char, out: *mut *mut tsk_skill) -> tsk_status {
    guard(|| {
        require!(correction, out);
        let name = try_str!(name);
        let c = try_ref!(correction);
        let (sp, so) = if dmp.is_null() {
            (Matrix3::identity(), Matrix3::identity())
        } else {
            let d = try_ref!(dmp);
            if d.skill_id != c.skill_id {
                return fail_with(tsk_status::TSK_ERR_WRONG_MODEL, "tsk_correction_fold: the rollout was made from another skill handle than the correction");
            }
            (*d.dmp.position_scaling(), *d.dmp.orientation_scaling())
        };
        let model = c.term.fold_into(&c.skill.model, &sp, &so).map_err(skill_error)?;
        let mut metadata = c.skill.metadata.clone();
        metadata.notes = format!("corrected from `{}` by the learned interaction term H (thesis eq. 5.10)", c.skill.name);
        try_out!(out).write(new_skill(Skill { name: name.to_string(), metadata, model }));
        Ok(())
    })
}

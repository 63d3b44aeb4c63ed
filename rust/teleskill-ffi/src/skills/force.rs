//! Force/wrench DMPs over the C ABI: a 1–6-component force profile learned as a skill (the
//! thesis' rolling force along z, §5.4; the layup contact force, §7.5) and its rollout, the
//! desired wrench S_d(t) of the hybrid force/position controller (eqs. 5.15–5.19).
//!
//! Storage: a force skill is its own handle (`tsk_force_skill`), not part of `tsk_skill`: the
//! skill file format (`teleskill-skill` v1) describes Cartesian motion only, so force skills live
//! in memory (fit them from the recorded profile at start-up). Internally every profile is held
//! as 6 components with the unused ones zero: the regression solves each component on its own
//! (one shared Gram matrix), so a D-component fit gives exactly the weights of `fit_force::<D>`,
//! and a zero component stays zero in the rollout.

use crate::boundary::{fail_with, guard, Handle};
use crate::errors::skill_error;
use super::skill::{scaling_from, scaling_to, tsk_scaling};
use crate::tsk_status;

impl_handle!(tsk_force_skill, tsk_force_dmp);
use nalgebra::Vector6;
use std::sync::Arc;
use teleskill_skills::force::{fit_force, ForceDmp, ForceModel};

/// A learned force profile (immutable). Thread safety: it may be read (tsk_force_dmp_new,
/// tsk_force_skill_get_info) from several threads at once. Ownership: made by
/// tsk_force_skill_fit, released by tsk_force_skill_free. Rollouts share the profile (reference
/// counted, thread-safe): the skill may be freed while rollouts made from it are still in use,
/// and those calls take no skill argument.
pub struct tsk_force_skill {
    model: Arc<ForceModel<6>>,
    dims: usize,
}

/// What a force skill learned. Components are in the units of the samples (N, N·m).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_force_skill_info {
    /// Number of components D (1 … 6).
    pub dims: usize,
    /// Basis functions N.
    pub n_basis: usize,
    /// Demonstrated duration [s].
    pub duration: f64,
    /// Scaling of new start/goal levels (TSK_SCALING_DIAGONAL rescales per component; the
    /// others keep the learned profile and move only the levels).
    pub scaling: tsk_scaling,
    /// Smoothed demonstrated first and last values (the first `dims` entries; the rest are 0).
    pub demo_start: [f64; 6],
    pub demo_goal: [f64; 6],
}

fn pad(v: &[f64]) -> Vector6<f64> {
    let mut out = Vector6::zeros();
    out.as_mut_slice()[..v.len()].copy_from_slice(v);
    out
}

/// Learns a force profile sampled uniformly every `dt` [s]: `samples` holds `n_samples` rows of
/// `dims` doubles (1 … 6; row-major), `n_basis` basis functions (0 = 50), `scaling` a tsk_scaling
/// value. The profile is smoothed (cutoff 0.5·N/T Hz) and differentiated, and the forcing term of
/// the error dynamics (eqs. 4.11–4.12 on y = force) fitted by ridge regression. Fewer than 5
/// samples or dt ≤ 0 give TSK_ERR_SKILL_CONFIG, NaN TSK_ERR_NON_FINITE, dims outside 1 … 6
/// TSK_ERR_SIZE_MISMATCH, an undeclared scaling TSK_ERR_INVALID_PARAMETER.
#[no_mangle]
pub unsafe extern "C" fn tsk_force_skill_fit(
    samples: *const f64,
    n_samples: usize,
    dims: usize,
    dt: f64,
    n_basis: usize,
    scaling: i32,
    out: *mut *mut tsk_force_skill,
) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        if !(1..=6).contains(&dims) {
            return fail_with(tsk_status::TSK_ERR_SIZE_MISMATCH, format!("a force profile has 1 … 6 components, got {dims}"));
        }
        let mode = scaling_from(scaling).ok_or(tsk_status::TSK_ERR_INVALID_PARAMETER)?;
        let data = try_slice!(samples, n_samples.checked_mul(dims).ok_or(tsk_status::TSK_ERR_SIZE_MISMATCH)?);
        ensure!(dt.is_finite(), TSK_ERR_NON_FINITE);
        let rows: Vec<Vector6<f64>> = data.chunks_exact(dims).map(pad).collect();
        let n_basis = if n_basis == 0 { teleskill_skills::learn::DEFAULT_BASIS } else { n_basis };
        let m = fit_force(&rows, dt, n_basis, mode).map_err(skill_error)?;
        out.write(tsk_force_skill { model: Arc::new(m), dims }.into_raw());
        Ok(())
    })
}

/// Releases a force skill (rollouts made from it stay valid). NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_force_skill_free(skill: *mut tsk_force_skill) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_force_skill_*).
    unsafe { tsk_force_skill::free(skill) }
}

/// Fills `*out` with the force skill's summary.
#[no_mangle]
pub unsafe extern "C" fn tsk_force_skill_get_info(skill: *const tsk_force_skill, out: *mut tsk_force_skill_info) -> tsk_status {
    guard(|| {
        require!(skill, out);
        let s = try_ref!(skill);
        let m = &s.model;
        try_out!(out).write(tsk_force_skill_info {
            dims: s.dims,
            n_basis: m.basis.len(),
            duration: m.demo_duration,
            scaling: scaling_to(m.scaling),
            demo_start: m.demo_start.into(),
            demo_goal: m.demo_goal.into(),
        });
        Ok(())
    })
}

/// Rollout state of a force skill (holds a reference to its profile). Thread safety: not
/// thread-safe (one thread steps it); tsk_force_dmp_step allocates nothing. Ownership: made by
/// tsk_force_dmp_new, released by tsk_force_dmp_free.
pub struct tsk_force_dmp {
    model: Arc<ForceModel<6>>,
    dims: usize,
    inner: ForceDmp<6>,
}

/// A rollout at period `dt` [s] over `duration` [s] (≤ 0: the demonstration's), from the
/// demonstrated start level to the demonstrated goal level (change them with tsk_force_dmp_reset).
#[no_mangle]
pub unsafe extern "C" fn tsk_force_dmp_new(skill: *const tsk_force_skill, dt: f64, duration: f64, out: *mut *mut tsk_force_dmp) -> tsk_status {
    guard(|| {
        require!(skill, out);
        ensure!(dt.is_finite() && duration.is_finite(), TSK_ERR_NON_FINITE);
        let s = try_ref!(skill);
        let d = ForceDmp::new(&s.model, dt, (duration > 0.0).then_some(duration)).map_err(skill_error)?;
        try_out!(out).write(tsk_force_dmp { model: Arc::clone(&s.model), dims: s.dims, inner: d }.into_raw());
        Ok(())
    })
}

/// Releases a force rollout. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_force_dmp_free(dmp: *mut tsk_force_dmp) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_force_dmp_*).
    unsafe { tsk_force_dmp::free(dmp) }
}

/// Restarts from `start` (at rest) towards the level `goal` (`dims` doubles each, the skill's
/// component count; otherwise TSK_ERR_SIZE_MISMATCH). NaN gives TSK_ERR_NON_FINITE with the
/// state unchanged. Allocation-free on success (a level the profile cannot be scaled to records
/// its reason for tsk_last_error_message, which allocates).
#[no_mangle]
pub unsafe extern "C" fn tsk_force_dmp_reset(dmp: *mut tsk_force_dmp, start: *const f64, goal: *const f64, dims: usize) -> tsk_status {
    guard(|| {
        let d = try_mut!(dmp);
        ensure!(dims == d.dims, TSK_ERR_SIZE_MISMATCH);
        let (s, g) = (try_slice!(start, dims), try_slice!(goal, dims));
        ensure!(s.iter().chain(g).all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        d.inner.reset(&d.model, &pad(s), &pad(g)).map_err(skill_error)
    })
}

/// One period: `wrench` (`dims` doubles, the skill's component count; otherwise
/// TSK_ERR_SIZE_MISMATCH) receives the desired force/torque components; `*canonical_time` (may
/// be NULL) the normalised time s = t/τ (1 at the demonstrated end). Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_force_dmp_step(dmp: *mut tsk_force_dmp, wrench: *mut f64, dims: usize, canonical_time: *mut f64) -> tsk_status {
    guard(|| {
        let d = try_mut!(dmp);
        ensure!(dims == d.dims, TSK_ERR_SIZE_MISMATCH);
        let out = try_slice_mut!(wrench, dims);
        let v = d.inner.step(&d.model);
        out.copy_from_slice(&v.as_slice()[..dims]);
        if let Some(t) = opt_out!(canonical_time) {
            t.write(d.inner.canonical_time());
        }
        Ok(())
    })
}

//! Learned skills over the C ABI: load a skill file (the versioned JSON written by
//! `teleskill dmp fit`) or learn one from samples, and roll out its composite Cartesian DMP one
//! control step at a time (thesis §4.3.1, eqs. 4.11–4.22).
//!
//! The rest of the skills crate lives in the sibling modules: `skills_sequence` (eqs. 5.12–5.13),
//! `skills_bt` (behaviour trees), `skills_correction` (eqs. 5.10–5.11, 5.21–5.22),
//! `skills_force` (force DMPs), `skills_library` (named skills in one file) and
//! `skills_coverage` (layup strips, §7.5.4).

use crate::boundary::{copy_str, guard, AbiResult, Handle};
use crate::errors::{fail, skill_error};
use crate::tsk_status;
use nalgebra::Vector3;
use std::ffi::c_char;
use std::sync::atomic::{AtomicU64, Ordering};
use teleskill_skills::cartesian::{DmpGains, Pose};
use teleskill_skills::demo::Demo;
use teleskill_skills::learn::{fit_cartesian, EndVelocity, LearnConfig};
use teleskill_skills::library::{Metadata, Skill};
use teleskill_skills::ScalingMode;

pub(crate) fn pose_from(v: &[f64]) -> Pose {
    Pose::new(Vector3::new(v[0], v[1], v[2]), [v[3], v[4], v[5], v[6]])
}

/// A pose (7 doubles) checked as `CartesianDmp::reset` would: finite, unit quaternion.
pub(crate) fn checked_pose(what: &str, v: &[f64]) -> Result<Pose, tsk_status> {
    if !v.iter().all(|x| x.is_finite()) {
        return Err(fail(tsk_status::TSK_ERR_NON_FINITE, format!("{what}: non-finite value")));
    }
    let n = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]).sqrt();
    if (n - 1.0).abs() > 1e-6 {
        return Err(fail(tsk_status::TSK_ERR_SKILL_CONFIG, format!("{what}: quaternion is not unit (norm {n:.9})")));
    }
    Ok(pose_from(v))
}

/// Three optional doubles (NULL = zero).
pub(crate) unsafe fn vec3_or_zero(p: *const f64) -> AbiResult<Vector3<f64>> {
    Ok(if p.is_null() { Vector3::zeros() } else { Vector3::from(try_array!(p; 3)) })
}

/// Reads an enum-typed (`repr(C)`, C `int`) field of a caller-owned struct as its raw value: C may have
/// stored any number there, and materialising an undeclared value as a Rust enum would be
/// undefined behaviour, so such structs are only ever read field by field through raw pointers.
pub(crate) unsafe fn raw_i32<T>(field: *const T) -> i32 {
    const { assert!(std::mem::size_of::<T>() == 4) };
    // SAFETY: `field` points to a readable 4-byte field (caller contract; size asserted above),
    // read as i32 without materialising a possibly invalid `T`.
    unsafe { field.cast::<i32>().read() }
}

/// Spatial scaling of the forcing term for a new start/goal (see teleskill-skills `transform`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum tsk_scaling {
    /// `S = (‖b‖/‖a‖)·R(a→b)` (Koutras & Doulgeri 2020): the demo shape rotated and scaled; the default.
    TSK_SCALING_ROTATION_SCALE = 0,
    /// Per-axis `(g − y₀)ᵢ/(g_d − y₀_d)ᵢ` (thesis eqs. 4.6, 4.11, 4.27); ill-posed for a near-zero demo axis.
    TSK_SCALING_DIAGONAL = 1,
    /// `S = I`: the forcing term as learned.
    TSK_SCALING_IDENTITY = 2,
}

pub(crate) fn scaling_from(v: i32) -> Option<ScalingMode> {
    match v {
        0 => Some(ScalingMode::RotationScale),
        1 => Some(ScalingMode::Diagonal),
        2 => Some(ScalingMode::Identity),
        _ => None,
    }
}

pub(crate) fn scaling_to(m: ScalingMode) -> tsk_scaling {
    match m {
        ScalingMode::RotationScale => tsk_scaling::TSK_SCALING_ROTATION_SCALE,
        ScalingMode::Diagonal => tsk_scaling::TSK_SCALING_DIAGONAL,
        ScalingMode::Identity => tsk_scaling::TSK_SCALING_IDENTITY,
    }
}

/// Whether a learned primitive ends at rest or keeps the demonstrated end (junction) velocity,
/// which lets a sequence flow through the junction (eqs. 5.12–5.13).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum tsk_end_velocity {
    /// Keep the demonstrated end velocity if it exceeds 10 % of the peak speed, else rest.
    TSK_END_VELOCITY_AUTO = 0,
    /// Always end at rest.
    TSK_END_VELOCITY_REST = 1,
    /// Always keep the (smoothed) demonstrated end velocity.
    TSK_END_VELOCITY_FROM_DEMO = 2,
}

/// Learning settings for tsk_skill_fit_with_config; start from tsk_learn_config_default. The
/// desired forcing term `f_d = τ_d² ë + α_z(β_z e + τ_d ė)` (eqs. 4.27–4.28 on e = g − y) is fitted
/// by ridge regression over the normalised basis (the minimiser of eq. 4.29 over all samples).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_learn_config {
    /// Basis functions per degree of freedom N (2 … 10000; default 50).
    pub n_basis: usize,
    /// α_z of the transformation system, β_z = α_z/4 (critical damping); thesis Table 4.1: 60.
    pub alpha_z: f64,
    /// Canonical-system gain α_x (eq. 4.8; default ln 100: the phase is 1 % at t = τ).
    pub alpha_x: f64,
    /// A tsk_scaling value.
    pub scaling: tsk_scaling,
    /// Smoothing cutoff of the demonstration [Hz]: < 0 = automatic (0.5·N/T_d), 0 = no smoothing.
    pub cutoff_hz: f64,
    /// Ridge factor relative to the mean diagonal of the Gram matrix (≥ 0; default 1e-9).
    pub ridge: f64,
    /// A tsk_end_velocity value.
    pub end_velocity: tsk_end_velocity,
}

/// Writes the default learning settings into `*out` (what tsk_skill_fit uses).
#[no_mangle]
pub unsafe extern "C" fn tsk_learn_config_default(out: *mut tsk_learn_config) -> tsk_status {
    guard(|| {
        let d = LearnConfig::default();
        try_out!(out).write(tsk_learn_config {
            n_basis: d.n_basis,
            alpha_z: d.gains.alpha_z,
            alpha_x: d.gains.alpha_x,
            scaling: scaling_to(d.gains.scaling),
            cutoff_hz: -1.0,
            ridge: d.ridge,
            end_velocity: tsk_end_velocity::TSK_END_VELOCITY_AUTO,
        });
        Ok(())
    })
}

unsafe fn learn_config_from(c: *const tsk_learn_config) -> Result<LearnConfig, tsk_status> {
    use std::ptr::addr_of;
    // SAFETY: `c` is a readable tsk_learn_config (checked non-NULL by the caller); the plain
    // fields are read one by one, the enum fields as raw integers (any value C stored is valid).
    let (n_basis, alpha_z, alpha_x, cutoff, ridge) = unsafe {
        (
            addr_of!((*c).n_basis).read(),
            addr_of!((*c).alpha_z).read(),
            addr_of!((*c).alpha_x).read(),
            addr_of!((*c).cutoff_hz).read(),
            addr_of!((*c).ridge).read(),
        )
    };
    // SAFETY: as above.
    let (scaling, end) = unsafe { (raw_i32(addr_of!((*c).scaling)), raw_i32(addr_of!((*c).end_velocity))) };
    if ![alpha_z, alpha_x, cutoff, ridge].iter().all(|v| v.is_finite()) {
        return Err(fail(tsk_status::TSK_ERR_NON_FINITE, "learn config: non-finite gain, cutoff or ridge"));
    }
    let scaling = scaling_from(scaling).ok_or_else(|| fail(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("learn config: scaling {scaling} is not a tsk_scaling")))?;
    let end_velocity = match end {
        0 => EndVelocity::Auto,
        1 => EndVelocity::Rest,
        2 => EndVelocity::FromDemo,
        _ => return Err(fail(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("learn config: end_velocity {end} is not a tsk_end_velocity"))),
    };
    let cfg = LearnConfig {
        n_basis,
        gains: DmpGains { alpha_z, alpha_x, scaling },
        cutoff_hz: if cutoff < 0.0 { None } else { Some(cutoff) },
        ridge,
        end_velocity,
    };
    cfg.validate().map_err(skill_error)?;
    Ok(cfg)
}

/// A learned skill (immutable). Thread safety: every call takes it as `const tsk_skill*` and it
/// may be used from several threads at once (e.g. two rollouts of it stepped on two threads).
/// Ownership: made by tsk_skill_load, tsk_skill_fit, tsk_skill_fit_with_config, tsk_library_get
/// or tsk_correction_fold, released by tsk_skill_free (not while another thread uses it).
/// Sequences and corrections copy what they need and may outlive it; a rollout (tsk_dmp) borrows
/// it per call instead. Every handle has its own identity: a rollout works only with the handle
/// it was made from, and a copy (tsk_library_get, a second tsk_skill_load of the same file) is
/// another handle (TSK_ERR_WRONG_MODEL).
pub struct tsk_skill {
    pub(crate) inner: Skill,
    /// Unique per handle (never reused within the process): binds rollouts to their skill.
    pub(crate) id: u64,
}

static NEXT_SKILL_ID: AtomicU64 = AtomicU64::new(1);

impl_handle!(tsk_skill);

/// Every tsk_skill is made here, with a new identity.
pub(crate) fn new_skill(skill: Skill) -> *mut tsk_skill {
    let id = NEXT_SKILL_ID.fetch_add(1, Ordering::Relaxed);
    tsk_skill { inner: skill, id }.into_raw()
}

/// Loads a skill file. Corrupt, truncated or future-version files give TSK_ERR_SKILL_FILE with
/// the reason in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_load(path: *const c_char, out: *mut *mut tsk_skill) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let path = try_str!(path);
        out.write(new_skill(Skill::load(std::path::Path::new(path)).map_err(skill_error)?));
        Ok(())
    })
}

unsafe fn fit_skill(samples: *const f64, n_samples: usize, n_columns: usize, cfg: &LearnConfig, name: *const c_char, out: *mut *mut tsk_skill) -> AbiResult {
    let out = try_out!(out);
    ensure!(n_columns == 4 || n_columns == 8, TSK_ERR_SIZE_MISMATCH);
    let name = try_str!(name).to_string();
    let data = try_slice!(samples, n_samples.checked_mul(n_columns).ok_or(tsk_status::TSK_ERR_SIZE_MISMATCH)?);
    let rows = data.chunks_exact(n_columns);
    let t: Vec<f64> = rows.clone().map(|r| r[0]).collect();
    let position: Vec<Vector3<f64>> = rows.clone().map(|r| Vector3::new(r[1], r[2], r[3])).collect();
    let orientation = (n_columns == 8).then(|| rows.map(|r| teleskill_skills::quat::from_wxyz(&r[4..8])).collect());
    let demo = Demo::new(t, position, orientation).map_err(skill_error)?;
    let model = fit_cartesian(&demo, cfg).map_err(skill_error)?;
    let skill = Skill { name, metadata: Metadata::new("C ABI (tsk_skill_fit)", demo.len()), model };
    out.write(new_skill(skill));
    Ok(())
}

/// Learns a skill from a demonstration held in memory: `samples` holds `n_samples` rows of
/// `n_columns` doubles, row-major, with columns t, x, y, z (n_columns = 4) or
/// t, x, y, z, qw, qx, qy, qz (n_columns = 8); time strictly increasing. `n_basis` basis
/// functions per degree of freedom (0 = the default). `name` (NUL-terminated) names the skill.
/// Bad demonstrations (too short, non-monotonic time, non-unit quaternion, NaN) give
/// TSK_ERR_SKILL_CONFIG or TSK_ERR_NON_FINITE with the reason in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_fit(samples: *const f64, n_samples: usize, n_columns: usize, n_basis: usize, name: *const c_char, out: *mut *mut tsk_skill) -> tsk_status {
    guard(|| {
        let mut cfg = LearnConfig::default();
        if n_basis > 0 {
            cfg.n_basis = n_basis;
        }
        // SAFETY: forwarded ABI contract.
        unsafe { fit_skill(samples, n_samples, n_columns, &cfg, name, out) }
    })
}

/// tsk_skill_fit with every learning setting of `config` (see tsk_learn_config_default). A value
/// out of range gives TSK_ERR_SKILL_CONFIG (or TSK_ERR_INVALID_PARAMETER for an undeclared enum
/// value, TSK_ERR_NON_FINITE for NaN), with the field named in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_fit_with_config(
    samples: *const f64,
    n_samples: usize,
    n_columns: usize,
    config: *const tsk_learn_config,
    name: *const c_char,
    out: *mut *mut tsk_skill,
) -> tsk_status {
    guard(|| {
        require!(config);
        // SAFETY: `config` is non-NULL and readable (ABI contract).
        let cfg = unsafe { learn_config_from(config) }?;
        // SAFETY: forwarded ABI contract.
        unsafe { fit_skill(samples, n_samples, n_columns, &cfg, name, out) }
    })
}

/// Saves a skill to `path` in the versioned JSON format (written to a temporary file, then
/// renamed: an existing file is never left half-written).
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_save(skill: *const tsk_skill, path: *const c_char) -> tsk_status {
    guard(|| {
        let s = try_ref!(skill);
        let path = try_str!(path);
        s.inner.save(std::path::Path::new(path)).map_err(skill_error)
    })
}

/// Releases a skill. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_free(skill: *mut tsk_skill) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_skill_*).
    unsafe { tsk_skill::free(skill) }
}

/// What a skill learned (read-only summary). Poses are x, y, z [m], qw, qx, qy, qz (base frame).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_skill_info {
    /// Basis functions per degree of freedom N.
    pub n_basis: usize,
    /// Demonstrated duration τ_d [s].
    pub duration: f64,
    /// α_z (β_z = α_z/4) and α_x the weights were learned with.
    pub alpha_z: f64,
    pub alpha_x: f64,
    /// Spatial scaling for new starts/goals.
    pub scaling: tsk_scaling,
    /// Whether the demonstration carried orientation.
    pub has_orientation: bool,
    /// Demonstrated start and goal poses.
    pub demo_start: [f64; 7],
    pub demo_goal: [f64; 7],
    /// Demonstrated end (junction) velocity [m/s]; zero for a movement ending at rest.
    pub demo_goal_velocity: [f64; 3],
}

fn pose7(p: &Pose) -> [f64; 7] {
    let q = p.orientation;
    [p.position.x, p.position.y, p.position.z, q.w, q.i, q.j, q.k]
}

/// Fills `*out` with the skill's learned summary.
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_get_info(skill: *const tsk_skill, out: *mut tsk_skill_info) -> tsk_status {
    guard(|| {
        require!(skill, out);
        let m = &try_ref!(skill).inner.model;
        let v = m.demo_goal_velocity;
        try_out!(out).write(tsk_skill_info {
            n_basis: m.basis.len(),
            duration: m.demo_duration,
            alpha_z: m.gains.alpha_z,
            alpha_x: m.gains.alpha_x,
            scaling: scaling_to(m.gains.scaling),
            has_orientation: m.has_orientation,
            demo_start: pose7(&m.demo_start),
            demo_goal: pose7(&m.demo_goal),
            demo_goal_velocity: [v.x, v.y, v.z],
        });
        Ok(())
    })
}

/// Copies the skill's name into `buf` (NUL-terminated, truncated to `len` bytes); `*written`
/// (may be NULL) receives its full length in bytes without the NUL, so `*written >= len` means
/// the name was truncated. With `buf` NULL and `len` 0 only the length is stored (`written` is
/// then required): allocate `*written + 1` bytes and call again. A non-NULL `buf` with `len` 0
/// gives TSK_ERR_SIZE_MISMATCH.
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_name(skill: *const tsk_skill, buf: *mut c_char, len: usize, written: *mut usize) -> tsk_status {
    guard(|| {
        let s = try_ref!(skill);
        // SAFETY: forwarded ABI contract (`buf` holds `len` bytes, `written` one size_t).
        unsafe { copy_str(&s.inner.name, buf, len, written) }
    })
}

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
use nalgebra::{Quaternion, Vector3, Vector6};
use std::ffi::c_char;
use std::sync::atomic::{AtomicU64, Ordering};
use teleskill_skills::cartesian::{CartesianDmp, CartesianInput, CartesianModel, CartesianOutput, DmpConfig, DmpGains, Pose, Status};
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

impl_handle!(tsk_skill, tsk_dmp);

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

/// Rollout state of a skill's composite Cartesian DMP (one canonical system for position and
/// orientation). Thread safety: not thread-safe (one thread steps it; several rollouts of one
/// skill may run on several threads); every tsk_dmp_step* call allocates nothing. Ownership: made
/// by tsk_dmp_new or tsk_dmp_new_with_config, released by tsk_dmp_free. It does not own the
/// skill: pass the skill handle it was made from to every call that takes one (another handle,
/// even a copy of the same skill, gives TSK_ERR_WRONG_MODEL); that skill must outlive its use.
pub struct tsk_dmp {
    pub(crate) dmp: CartesianDmp,
    output: CartesianOutput,
    /// The tsk_skill::id of the skill it was made from.
    pub(crate) skill_id: u64,
}

/// `*status` of tsk_dmp_step and tsk_dmp_step_input: running (canonical time s < 1).
pub const TSK_DMP_RUNNING: i32 = 0;
/// `*status` of tsk_dmp_step and tsk_dmp_step_input: past the demonstrated duration (s ≥ 1);
/// stepping further keeps converging to the goal.
pub const TSK_DMP_FINISHED: i32 = 1;
/// `*status` of tsk_dmp_step and tsk_dmp_step_input: a non-finite input or state; nothing
/// advanced and the outputs were not written.
pub const TSK_DMP_NON_FINITE: i32 = -1;

pub(crate) fn dmp_status(s: Status) -> i32 {
    match s {
        Status::Working => TSK_DMP_RUNNING,
        Status::Finished => TSK_DMP_FINISHED,
        Status::NonFinite => TSK_DMP_NON_FINITE,
    }
}

/// A rollout and the skill passed with it, checked to belong together (allocation-free: a
/// mismatch is reported by its status alone).
unsafe fn dmp_with_skill<'a>(dmp: *mut tsk_dmp, skill: *const tsk_skill) -> AbiResult<(&'a mut tsk_dmp, &'a CartesianModel)> {
    require!(dmp, skill);
    let (h, s) = (try_mut!(dmp), try_ref!(skill));
    ensure!(h.skill_id == s.id, TSK_ERR_WRONG_MODEL);
    Ok((h, &s.inner.model))
}

/// Rollout settings (validated by tsk_dmp_new_with_config); start from tsk_dmp_config_default.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_dmp_config {
    /// Control period [s] (> 0; default 1e-3).
    pub dt: f64,
    /// Nominal duration τ [s] for a motion the size of the demonstration; 0 = the demo's; a
    /// negative value is TSK_ERR_SKILL_CONFIG (as in the CLI).
    pub duration: f64,
    /// Phase-stopping gain α_e [1/m²] (≥ 0; 0 = off): `τ ẋ = −α_x x/(1 + α_e ε²)` (eq. 4.8 with
    /// Ijspeert et al. 2013's coupling), ε = tsk_dmp_input.tracking_error.
    pub phase_stop_gain: f64,
    /// Temporal coupling gain γ [1/s] of `τ̇ = −γ(τ − τ_a) + τ̇_a` (eqs. 4.20–4.22; ≥ 0; 0 keeps τ fixed).
    pub temporal_coupling_gain: f64,
}

/// Writes the default rollout settings (1 kHz, the demo's duration, no phase stopping, no
/// temporal coupling: what tsk_dmp_new uses) into `*out`.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_config_default(out: *mut tsk_dmp_config) -> tsk_status {
    guard(|| {
        let d = DmpConfig::default();
        try_out!(out).write(tsk_dmp_config { dt: d.dt, duration: 0.0, phase_stop_gain: d.phase_stop_gain, temporal_coupling_gain: d.temporal_coupling_gain });
        Ok(())
    })
}

/// Converts and validates a rollout configuration.
pub(crate) unsafe fn dmp_config_from(c: *const tsk_dmp_config) -> Result<DmpConfig, tsk_status> {
    let c = *try_ref!(c);
    if ![c.dt, c.duration, c.phase_stop_gain, c.temporal_coupling_gain].iter().all(|v| v.is_finite()) {
        return Err(fail(tsk_status::TSK_ERR_NON_FINITE, "dmp config: non-finite value"));
    }
    let cfg = DmpConfig {
        dt: c.dt,
        duration: rollout_duration(c.duration)?,
        phase_stop_gain: c.phase_stop_gain,
        temporal_coupling_gain: c.temporal_coupling_gain,
    };
    cfg.validate().map_err(skill_error)?;
    Ok(cfg)
}

/// 0 = the demonstration's duration, a negative one is an error (the same rule as `--duration`).
fn rollout_duration(duration: f64) -> Result<Option<f64>, tsk_status> {
    if duration == 0.0 {
        Ok(None)
    } else if duration > 0.0 {
        Ok(Some(duration))
    } else {
        Err(fail(tsk_status::TSK_ERR_SKILL_CONFIG, format!("invalid config `duration`: must be > 0 (0 = the demo's), got {duration}")))
    }
}

unsafe fn new_dmp(skill: *const tsk_skill, cfg: &DmpConfig, start: *const f64, goal: *const f64, out: *mut *mut tsk_dmp) -> AbiResult {
    require!(skill, out);
    let (s, g): ([f64; 7], [f64; 7]) = (try_array!(start), try_array!(goal));
    let skill = try_ref!(skill);
    let model = &skill.inner.model;
    let mut dmp = CartesianDmp::new(model, cfg).map_err(skill_error)?;
    dmp.reset(model, &pose_from(&s), &Vector3::zeros(), &Vector3::zeros(), &pose_from(&g)).map_err(skill_error)?;
    let output = dmp.output();
    try_out!(out).write(tsk_dmp { dmp, output, skill_id: skill.id }.into_raw());
    Ok(())
}

/// A rollout at control period `dt` [s] (≤ the duration) and duration `duration` [s] (0: the
/// demonstration's; negative: TSK_ERR_SKILL_CONFIG),
/// starting at `start` and aimed at `goal` (7 doubles each: x, y, z, qw, qx, qy, qz; unit quaternions).
/// The rollout is bound to this `skill` handle (see tsk_dmp).
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_new(skill: *const tsk_skill, dt: f64, duration: f64, start: *const f64, goal: *const f64, out: *mut *mut tsk_dmp) -> tsk_status {
    guard(|| {
        ensure!(duration.is_finite(), TSK_ERR_NON_FINITE);
        let cfg = DmpConfig { dt, duration: rollout_duration(duration)?, ..DmpConfig::default() };
        // SAFETY: forwarded ABI contract.
        unsafe { new_dmp(skill, &cfg, start, goal, out) }
    })
}

/// A rollout with every setting of `config` (phase stopping, temporal coupling), starting at rest
/// at `start` and aimed at `goal` (7 doubles each: x, y, z, qw, qx, qy, qz; unit quaternions,
/// |‖q‖ − 1| ≤ 1e-6). An invalid setting gives TSK_ERR_SKILL_CONFIG naming the field.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_new_with_config(skill: *const tsk_skill, config: *const tsk_dmp_config, start: *const f64, goal: *const f64, out: *mut *mut tsk_dmp) -> tsk_status {
    guard(|| {
        // SAFETY: forwarded ABI contract.
        let cfg = unsafe { dmp_config_from(config) }?;
        // SAFETY: forwarded ABI contract.
        unsafe { new_dmp(skill, &cfg, start, goal, out) }
    })
}

/// Releases a rollout. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_free(dmp: *mut tsk_dmp) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_dmp_new*).
    unsafe { tsk_dmp::free(dmp) }
}

/// Restarts the rollout (phase 1, canonical time 0) at `start` aimed at `goal` (7 doubles each,
/// unit quaternions) with initial `velocity` [m/s] and `angular_velocity` [rad/s] (3 doubles each,
/// base frame; NULL = at rest) — a non-zero start velocity continues a previous primitive
/// (eqs. 5.12–5.13). The spatial scaling is recomputed for the new start/goal. On failure the
/// state is unchanged. `skill` must be the handle the rollout was made from (otherwise
/// TSK_ERR_WRONG_MODEL). Allocation-free on success (a rejected start or goal records its reason
/// for tsk_last_error_message, which allocates).
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_reset(
    dmp: *mut tsk_dmp,
    skill: *const tsk_skill,
    start: *const f64,
    velocity: *const f64,
    angular_velocity: *const f64,
    goal: *const f64,
) -> tsk_status {
    guard(|| {
        require!(dmp, skill);
        let (s, g) = (pose_from(&try_array!(start; 7)), pose_from(&try_array!(goal; 7)));
        // SAFETY: forwarded ABI contract (NULL or 3 doubles each).
        let (v, w) = unsafe { (vec3_or_zero(velocity)?, vec3_or_zero(angular_velocity)?) };
        // SAFETY: forwarded ABI contract (live handles).
        let (h, model) = unsafe { dmp_with_skill(dmp, skill) }?;
        h.dmp.reset(model, &s, &v, &w, &g).map_err(skill_error)?;
        h.output = h.dmp.output();
        Ok(())
    })
}

/// One step towards `goal` (7 doubles; may move every step, `goal_velocity` 3 doubles [m/s] or
/// NULL). `pose` (7 doubles) and `twist` (6 doubles: linear then angular, base frame) receive the
/// reference; they may share memory with `goal` / `goal_velocity` (e.g. `pose` == `goal` to feed
/// the reference back as the next goal): every input is read before an output is written.
/// `*status` TSK_DMP_RUNNING, TSK_DMP_FINISHED (past the demonstrated duration) or
/// TSK_DMP_NON_FINITE (non-finite input: state unchanged, `pose` and `twist` not written).
/// `skill` must be the handle the rollout was made from (otherwise TSK_ERR_WRONG_MODEL, nothing
/// written). Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_step(
    dmp: *mut tsk_dmp,
    skill: *const tsk_skill,
    goal: *const f64,
    goal_velocity: *const f64,
    pose: *mut f64,
    twist: *mut f64,
    status: *mut i32,
) -> tsk_status {
    guard(|| {
        require!(dmp, skill, goal, pose, twist, status);
        // Inputs are copied into locals first; the outputs are written at the end through raw
        // pointers (no Rust reference to caller memory is alive then), so they may alias inputs.
        let goal_pose = pose_from(&try_array!(goal; 7));
        // SAFETY: forwarded ABI contract (NULL or 3 doubles).
        let gv = unsafe { vec3_or_zero(goal_velocity) }?;
        // SAFETY: forwarded ABI contract (live handles).
        let (h, model) = unsafe { dmp_with_skill(dmp, skill) }?;
        let input = CartesianInput {
            goal_position: goal_pose.position,
            goal_velocity: gv,
            goal_orientation: goal_pose.orientation,
            tracking_error: 0.0,
            coupling: Vector6::zeros(),
        };
        let s = h.dmp.step(model, &input, &mut h.output);
        let o = output_from(&h.output);
        try_out!(status).write(dmp_status(s));
        if s != Status::NonFinite {
            try_out!(pose as *mut [f64; 7]).write(o.pose);
            try_out!(twist as *mut [f64; 6]).write(o.twist);
        }
        Ok(())
    })
}

/// Everything that may change every control cycle (the DMP's CartesianInput).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_dmp_input {
    /// Goal pose x, y, z [m], qw, qx, qy, qz (base frame). It may move every step; a new goal
    /// orientation is normalised and re-anchors the orientation error at the current pose (a
    /// quaternion of norm < 0.5 counts as non-finite input).
    pub goal: [f64; 7],
    /// Goal velocity ġ [m/s] (feed-forward of a moving goal; zero for a fixed goal).
    pub goal_velocity: [f64; 3],
    /// Tracking error ε [m] of the robot w.r.t. the last reference: slows the phase when the
    /// rollout was made with a phase-stopping gain α_e > 0.
    pub tracking_error: f64,
    /// Additive coupling on the forcing term (position x, y, z | orientation x, y, z), e.g. the
    /// human correction H(·) of eq. 5.10 (tsk_correction_eval); zero in autonomous mode (eq. 5.11).
    pub coupling: [f64; 6],
}

/// The reference a step produces.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct tsk_dmp_output {
    /// Reference pose x, y, z [m], qw, qx, qy, qz (unit), base frame.
    pub pose: [f64; 7],
    /// Reference twist: linear [m/s] then angular [rad/s], base frame.
    pub twist: [f64; 6],
    /// Reference linear acceleration [m/s²].
    pub acceleration: [f64; 3],
    /// Phase x ∈ (0, 1] (eq. 4.8).
    pub phase: f64,
    /// Normalised canonical time s = t/τ (1 at the demonstrated end).
    pub canonical_time: f64,
    /// Current temporal scale τ [s].
    pub tau: f64,
}

pub(crate) fn output_from(o: &CartesianOutput) -> tsk_dmp_output {
    let (p, v, a, q, w) = (o.position, o.velocity, o.acceleration, o.orientation, o.angular_velocity);
    tsk_dmp_output {
        pose: [p.x, p.y, p.z, q.w, q.i, q.j, q.k],
        twist: [v.x, v.y, v.z, w.x, w.y, w.z],
        acceleration: [a.x, a.y, a.z],
        phase: o.phase,
        canonical_time: o.canonical_time,
        tau: o.tau,
    }
}

/// One step with the full input (moving goal and its velocity, tracking error for phase stopping,
/// 6-D coupling term): position `τ²ë = −α_z(β_z e + τė) + S_p f(x) + H_p` on `e = g − p`
/// (eqs. 4.11–4.12, 5.10), orientation on `e_o = 2 log(q_g * q̄)` (eqs. 4.13–4.16), then temporal
/// coupling (eq. 4.20). `*output` receives the reference; `*status` TSK_DMP_RUNNING,
/// TSK_DMP_FINISHED (past the demonstrated duration) or TSK_DMP_NON_FINITE (non-finite input or
/// state: nothing advanced, `*output` not written). `skill` must be the handle the rollout was
/// made from (otherwise TSK_ERR_WRONG_MODEL, nothing written). `*input` is read before anything
/// is written. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_step_input(dmp: *mut tsk_dmp, skill: *const tsk_skill, input: *const tsk_dmp_input, output: *mut tsk_dmp_output, status: *mut i32) -> tsk_status {
    guard(|| {
        require!(dmp, skill, input, output, status);
        let i = *try_ref!(input); // copied before any output is written
        let g = &i.goal;
        let input = CartesianInput {
            goal_position: Vector3::new(g[0], g[1], g[2]),
            goal_velocity: Vector3::from(i.goal_velocity),
            goal_orientation: Quaternion::new(g[3], g[4], g[5], g[6]),
            tracking_error: i.tracking_error,
            coupling: Vector6::from(i.coupling),
        };
        // SAFETY: forwarded ABI contract (live handles).
        let (h, model) = unsafe { dmp_with_skill(dmp, skill) }?;
        let s = h.dmp.step(model, &input, &mut h.output);
        let o = output_from(&h.output);
        try_out!(status).write(dmp_status(s));
        if s != Status::NonFinite {
            try_out!(output).write(o);
        }
        Ok(())
    })
}

/// Changes the nominal duration to `duration` [s] (> 0) online: the motion speeds up or slows
/// down from this step on, keeping phase, pose and velocity (τ and the temporal-coupling
/// attractor of eq. 4.21 scale by the ratio). Right after a reset it equals a rollout made with
/// that duration. A non-positive value gives TSK_ERR_SKILL_CONFIG, NaN TSK_ERR_NON_FINITE.
/// Allocation-free on success.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_set_duration(dmp: *mut tsk_dmp, duration: f64) -> tsk_status {
    guard(|| {
        require!(dmp);
        ensure!(duration.is_finite(), TSK_ERR_NON_FINITE);
        let h = try_mut!(dmp);
        h.dmp.set_duration(duration).map_err(skill_error)?;
        h.output.tau = h.dmp.tau();
        Ok(())
    })
}

/// The current reference without stepping: the last step's output (after a reset: the start
/// pose at rest, phase 1, canonical time 0, τ).
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_get_output(dmp: *const tsk_dmp, output: *mut tsk_dmp_output) -> tsk_status {
    guard(|| {
        require!(dmp, output);
        try_out!(output).write(output_from(&try_ref!(dmp).output));
        Ok(())
    })
}

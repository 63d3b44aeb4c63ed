//! Learned skills over the C ABI: load a skill file (the versioned JSON written by
//! `teleskill dmp fit`) and roll out its composite Cartesian DMP one control step at a time.

use crate::{c_str, f64_slice, f64_slice_mut, guard, set_last_error, tsk_status};
use nalgebra::{Vector3, Vector6};
use teleskill_skills::cartesian::{CartesianDmp, CartesianInput, CartesianOutput, DmpConfig, Pose};
use teleskill_skills::demo::Demo;
use teleskill_skills::learn::{fit_cartesian, LearnConfig};
use teleskill_skills::library::{Metadata, Skill};

fn skill_error(e: teleskill_skills::Error) -> tsk_status {
    use teleskill_skills::Error as E;
    let status = match &e {
        E::SkillFile { .. } | E::UnsupportedVersion { .. } => tsk_status::TSK_ERR_SKILL_FILE,
        E::Io { .. } => tsk_status::TSK_ERR_IO,
        E::NonFinite { .. } => tsk_status::TSK_ERR_NON_FINITE,
        E::SizeMismatch { .. } => tsk_status::TSK_ERR_SIZE_MISMATCH,
        _ => tsk_status::TSK_ERR_SKILL_CONFIG,
    };
    set_last_error(e.to_string());
    status
}

fn pose_from(v: &[f64]) -> Pose {
    Pose::new(Vector3::new(v[0], v[1], v[2]), [v[3], v[4], v[5], v[6]])
}

/// A learned skill (immutable). Thread-safe to read from several threads.
pub struct tsk_skill {
    inner: Skill,
}

/// Loads a skill file. Corrupt, truncated or future-version files give TSK_ERR_SKILL_FILE with
/// the reason in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_load(path: *const std::ffi::c_char, out: *mut *mut tsk_skill) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let path = match unsafe { c_str(path) } {
            Ok(p) => p,
            Err(e) => return e,
        };
        match Skill::load(std::path::Path::new(path)) {
            Ok(s) => {
                unsafe { *out = Box::into_raw(Box::new(tsk_skill { inner: s })) };
                tsk_status::TSK_OK
            }
            Err(e) => skill_error(e),
        }
    })
}

/// Learns a skill from a demonstration held in memory: `samples` holds `n_samples` rows of
/// `n_columns` doubles, row-major, with columns t, x, y, z (n_columns = 4) or
/// t, x, y, z, qw, qx, qy, qz (n_columns = 8); time strictly increasing. `n_basis` basis
/// functions per degree of freedom (0 = the default). `name` (NUL-terminated) names the skill.
/// Bad demonstrations (too short, non-monotonic time, non-unit quaternion, NaN) give
/// TSK_ERR_SKILL_CONFIG or TSK_ERR_NON_FINITE with the reason in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_fit(
    samples: *const f64,
    n_samples: usize,
    n_columns: usize,
    n_basis: usize,
    name: *const std::ffi::c_char,
    out: *mut *mut tsk_skill,
) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        if n_columns != 4 && n_columns != 8 {
            return tsk_status::TSK_ERR_SIZE_MISMATCH;
        }
        let name = match unsafe { c_str(name) } {
            Ok(n) => n.to_string(),
            Err(e) => return e,
        };
        let data = match unsafe { f64_slice(samples, n_samples * n_columns) } {
            Ok(d) => d,
            Err(e) => return e,
        };
        let rows = data.chunks_exact(n_columns);
        let t: Vec<f64> = rows.clone().map(|r| r[0]).collect();
        let position: Vec<Vector3<f64>> = rows.clone().map(|r| Vector3::new(r[1], r[2], r[3])).collect();
        let orientation = (n_columns == 8).then(|| rows.map(|r| teleskill_skills::quat::from_wxyz(&r[4..8])).collect());
        let demo = match Demo::new(t, position, orientation) {
            Ok(d) => d,
            Err(e) => return skill_error(e),
        };
        let mut cfg = LearnConfig::default();
        if n_basis > 0 {
            cfg.n_basis = n_basis;
        }
        match fit_cartesian(&demo, &cfg) {
            Ok(model) => {
                let skill = Skill { name, metadata: Metadata::new("C ABI (tsk_skill_fit)", demo.len()), model };
                unsafe { *out = Box::into_raw(Box::new(tsk_skill { inner: skill })) };
                tsk_status::TSK_OK
            }
            Err(e) => skill_error(e),
        }
    })
}

/// Saves a skill to `path` in the versioned JSON format (written to a temporary file, then
/// renamed: an existing file is never left half-written).
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_save(skill: *const tsk_skill, path: *const std::ffi::c_char) -> tsk_status {
    guard(|| {
        if skill.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let path = match unsafe { c_str(path) } {
            Ok(p) => p,
            Err(e) => return e,
        };
        match unsafe { &(*skill).inner }.save(std::path::Path::new(path)) {
            Ok(()) => tsk_status::TSK_OK,
            Err(e) => skill_error(e),
        }
    })
}

/// Releases a skill. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_skill_free(skill: *mut tsk_skill) {
    unsafe { crate::free_handle(skill) }
}

/// Rollout state of a skill's composite Cartesian DMP (one canonical system for position and
/// orientation). Not thread-safe; `tsk_dmp_step` allocates nothing.
pub struct tsk_dmp {
    dmp: CartesianDmp,
    output: CartesianOutput,
}

/// A rollout at control period `dt` [s] and duration `duration` [s] (≤ 0: the demonstration's),
/// starting at `start` and aimed at `goal` (7 doubles each: x, y, z, qw, qx, qy, qz; unit quaternions).
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_new(skill: *const tsk_skill, dt: f64, duration: f64, start: *const f64, goal: *const f64, out: *mut *mut tsk_dmp) -> tsk_status {
    guard(|| {
        if skill.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let (s, g) = match unsafe { (f64_slice(start, 7), f64_slice(goal, 7)) } {
            (Ok(a), Ok(b)) => (a, b),
            (Err(e), _) | (_, Err(e)) => return e,
        };
        if !duration.is_finite() {
            return tsk_status::TSK_ERR_NON_FINITE;
        }
        let model = unsafe { &(*skill).inner.model };
        let cfg = DmpConfig { dt, duration: if duration > 0.0 { Some(duration) } else { None }, ..DmpConfig::default() };
        let mut dmp = match CartesianDmp::new(model, &cfg) {
            Ok(d) => d,
            Err(e) => return skill_error(e),
        };
        if let Err(e) = dmp.reset(model, &pose_from(s), &Vector3::zeros(), &Vector3::zeros(), &pose_from(g)) {
            return skill_error(e);
        }
        let output = dmp.output();
        unsafe { *out = Box::into_raw(Box::new(tsk_dmp { dmp, output })) };
        tsk_status::TSK_OK
    })
}

/// Releases a rollout. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_dmp_free(dmp: *mut tsk_dmp) {
    unsafe { crate::free_handle(dmp) }
}

/// One step towards `goal` (7 doubles; may move every step, `goal_velocity` 3 doubles [m/s] or
/// NULL). `pose` (7 doubles) and `twist` (6 doubles: linear then angular, base frame) receive the
/// reference; `*status` 0 = running, 1 = past the demonstrated duration, -1 = non-finite input
/// (state unchanged, outputs not written).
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
        if dmp.is_null() || skill.is_null() || status.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let g = match unsafe { f64_slice(goal, 7) } {
            Ok(g) => g,
            Err(e) => return e,
        };
        let gv = if goal_velocity.is_null() {
            Vector3::zeros()
        } else {
            match unsafe { f64_slice(goal_velocity, 3) } {
                Ok(v) => Vector3::new(v[0], v[1], v[2]),
                Err(e) => return e,
            }
        };
        let (p, t) = match unsafe { (f64_slice_mut(pose, 7), f64_slice_mut(twist, 6)) } {
            (Ok(a), Ok(b)) => (a, b),
            (Err(e), _) | (_, Err(e)) => return e,
        };
        let h = unsafe { &mut *dmp };
        let model = unsafe { &(*skill).inner.model };
        let goal_pose = pose_from(g);
        let input = CartesianInput {
            goal_position: goal_pose.position,
            goal_velocity: gv,
            goal_orientation: goal_pose.orientation,
            tracking_error: 0.0,
            coupling: Vector6::zeros(),
        };
        let s = h.dmp.step(model, &input, &mut h.output);
        unsafe { *status = s as i32 };
        if s as i32 >= 0 {
            let o = &h.output;
            p.copy_from_slice(&[o.position.x, o.position.y, o.position.z, o.orientation.w, o.orientation.i, o.orientation.j, o.orientation.k]);
            t.copy_from_slice(&[o.velocity.x, o.velocity.y, o.velocity.z, o.angular_velocity.x, o.angular_velocity.y, o.angular_velocity.z]);
        }
        tsk_status::TSK_OK
    })
}

//! `tsk_model`: an immutable robot model (URDF or built-in Panda) with a run-time payload.

use crate::{c_str, f64_slice, guard, set_last_error, tsk_status};
use nalgebra::{Matrix3, Vector3};
use std::ffi::c_char;
use teleskill_core::spatial::Inertia;
use teleskill_core::urdf::{load_chain, ChainOptions};
use teleskill_core::RobotModel;

/// A robot model. Thread safety: the model may be read from several threads at once
/// (every function taking `const tsk_model*`); the payload setters need exclusive access and
/// must not run during a control cycle that uses the model. Ownership: created by
/// `tsk_model_new_*`, released by `tsk_model_free`.
pub struct tsk_model {
    pub(crate) inner: RobotModel,
    /// Unique per handle: workspaces remember it to refuse another model (TSK_ERR_WRONG_MODEL).
    pub(crate) id: u64,
}

static NEXT_MODEL_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

pub(crate) fn store(model: RobotModel, out: *mut *mut tsk_model) -> tsk_status {
    let id = NEXT_MODEL_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    // SAFETY: `out` was checked non-NULL by the caller.
    unsafe { *out = crate::into_handle(tsk_model { inner: model, id }) };
    tsk_status::TSK_OK
}

fn fail(e: teleskill_core::Error) -> tsk_status {
    let status = tsk_status::from(&e);
    set_last_error(e.to_string());
    status
}

/// The built-in Franka Panda (franka_description parameters, flange `panda_link8`, Franka
/// Hand as end-effector payload, fingers closed). `*out` receives a new handle.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_new_panda(out: *mut *mut tsk_model) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        store(teleskill_core::panda::panda(), out)
    })
}

unsafe fn locks_from(names: *const *const c_char, values: *const f64, n: usize) -> Result<Vec<(String, f64)>, tsk_status> {
    if n == 0 {
        return Ok(Vec::new());
    }
    if names.is_null() || values.is_null() {
        return Err(tsk_status::TSK_ERR_NULL_POINTER);
    }
    let mut locks = Vec::new(); // grows with what is read: no reservation from a caller count
    for i in 0..n {
        // SAFETY: the caller guarantees `n` entries in both arrays.
        let name = unsafe { c_str(*names.add(i)) }?;
        let value = unsafe { *values.add(i) };
        if !value.is_finite() {
            set_last_error(format!("lock value of joint '{name}' is not finite"));
            return Err(tsk_status::TSK_ERR_NON_FINITE);
        }
        locks.push((name.to_string(), value));
    }
    Ok(locks)
}

/// Loads a URDF document held in memory (NUL-terminated `urdf`) and reduces it to the chain
/// from the root to link `tip`; `n_locks` joints named in `lock_names` are frozen at
/// `lock_values` [rad or m] (joints off the chain default to 0). Errors: TSK_ERR_URDF with
/// the element named in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_new_from_urdf_string(
    urdf: *const c_char,
    tip: *const c_char,
    lock_names: *const *const c_char,
    lock_values: *const f64,
    n_locks: usize,
    out: *mut *mut tsk_model,
) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let (text, tip) = match unsafe { (c_str(urdf), c_str(tip)) } {
            (Ok(a), Ok(b)) => (a, b),
            (Err(e), _) | (_, Err(e)) => return e,
        };
        let locks = match unsafe { locks_from(lock_names, lock_values, n_locks) } {
            Ok(l) => l,
            Err(e) => return e,
        };
        match load_chain(text, &ChainOptions { tip: tip.to_string(), locks, gravity: None }) {
            Ok(m) => store(m, out),
            Err(e) => fail(e),
        }
    })
}

/// As [`tsk_model_new_from_urdf_string`], reading the URDF from the file at `path`.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_new_from_urdf_file(
    path: *const c_char,
    tip: *const c_char,
    lock_names: *const *const c_char,
    lock_values: *const f64,
    n_locks: usize,
    out: *mut *mut tsk_model,
) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let path = match unsafe { c_str(path) } {
            Ok(p) => p,
            Err(e) => return e,
        };
        let text = match teleskill_core::urdf::read_text_limited(std::path::Path::new(path), teleskill_core::urdf::MAX_URDF_BYTES) {
            Ok(t) => t,
            Err(e) => {
                set_last_error(format!("cannot read {path}: {e}"));
                return tsk_status::TSK_ERR_IO;
            }
        };
        let Ok(c) = std::ffi::CString::new(text) else {
            set_last_error(format!("{path} contains a NUL byte"));
            return tsk_status::TSK_ERR_URDF;
        };
        unsafe { tsk_model_new_from_urdf_string(c.as_ptr(), tip, lock_names, lock_values, n_locks, out) }
    })
}

/// Releases a model. NULL is a no-op. Dynamics workspaces made for it must not be used with it afterwards.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_free(model: *mut tsk_model) {
    unsafe { crate::free_handle(model) }
}

/// Number of generalised coordinates (length of q, q̇, τ).
#[no_mangle]
pub unsafe extern "C" fn tsk_model_nq(model: *const tsk_model, out: *mut usize) -> tsk_status {
    guard(|| {
        if model.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        unsafe { *out = (*model).inner.nq() };
        tsk_status::TSK_OK
    })
}

/// Position limits per coordinate [rad or m]; `lower`/`upper` hold `n` = nq doubles.
/// Continuous joints report ±infinity.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_position_limits(model: *const tsk_model, lower: *mut f64, upper: *mut f64, n: usize) -> tsk_status {
    guard(|| {
        if model.is_null() || lower.is_null() || upper.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let m = unsafe { &(*model).inner };
        if n != m.nq() {
            return tsk_status::TSK_ERR_SIZE_MISMATCH;
        }
        for (i, (lo, hi)) in m.position_limits().enumerate() {
            unsafe {
                *lower.add(i) = lo;
                *upper.add(i) = hi;
            }
        }
        tsk_status::TSK_OK
    })
}

/// Index of the frame named `name` (any URDF link), for `tsk_dynamics_frame_pose`.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_frame_index(model: *const tsk_model, name: *const c_char, out: *mut usize) -> tsk_status {
    guard(|| {
        if model.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let name = match unsafe { c_str(name) } {
            Ok(n) => n,
            Err(e) => return e,
        };
        match unsafe { &(*model).inner }.frame_index(name) {
            Some(i) => {
                unsafe { *out = i };
                tsk_status::TSK_OK
            }
            None => {
                set_last_error(format!("no frame named {name}"));
                tsk_status::TSK_ERR_MODEL
            }
        }
    })
}

unsafe fn payload_from(mass: f64, com: *const f64, inertia: *const f64) -> Result<Inertia, tsk_status> {
    let com = unsafe { f64_slice(com, 3) }?;
    let i = unsafe { f64_slice(inertia, 9) }?;
    if !mass.is_finite() || !com.iter().chain(i.iter()).all(|v| v.is_finite()) {
        return Err(tsk_status::TSK_ERR_NON_FINITE);
    }
    Ok(Inertia::new(mass, Vector3::from_column_slice(com), Matrix3::from_column_slice(i)))
}

/// Sets the end-effector payload like libfranka's `m_ee`, `F_x_Cee` (`com`, 3 doubles, tip
/// frame [m]) and `I_ee` (`inertia`, 9 doubles, column-major, about the centre of mass
/// [kg·m²]). mass = 0 with zero inertia removes it. The model is unchanged on error.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_set_end_effector(model: *mut tsk_model, mass: f64, com: *const f64, inertia: *const f64) -> tsk_status {
    unsafe { set_payload(model, mass, com, inertia, RobotModel::set_end_effector) }
}

/// Sets the load payload like libfranka's `m_load`, `F_x_Cload`, `I_load` (same layout as
/// [`tsk_model_set_end_effector`]); mass = 0 with zero inertia clears it.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_set_load(model: *mut tsk_model, mass: f64, com: *const f64, inertia: *const f64) -> tsk_status {
    unsafe { set_payload(model, mass, com, inertia, RobotModel::set_load) }
}

/// Reads a payload (mass, `com` 3 doubles, `inertia` 9 doubles column-major) and hands it to
/// `apply` (a model's, controller's or simulator's setter); a refusal is reported with its
/// reason. Shared by every payload export.
pub(crate) unsafe fn apply_payload(
    mass: f64,
    com: *const f64,
    inertia: *const f64,
    apply: impl FnOnce(Inertia) -> teleskill_core::Result<()>,
) -> tsk_status {
    match unsafe { payload_from(mass, com, inertia) } {
        Ok(p) => match apply(p) {
            Ok(()) => tsk_status::TSK_OK,
            Err(e) => fail(e),
        },
        Err(s) => s,
    }
}

unsafe fn set_payload(
    model: *mut tsk_model,
    mass: f64,
    com: *const f64,
    inertia: *const f64,
    setter: fn(&mut RobotModel, Inertia) -> teleskill_core::Result<()>,
) -> tsk_status {
    guard(|| {
        if model.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        unsafe { apply_payload(mass, com, inertia, |p| setter(&mut (*model).inner, p)) }
    })
}

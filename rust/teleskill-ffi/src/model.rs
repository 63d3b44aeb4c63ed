//! `tsk_model`: an immutable robot model (URDF or built-in Panda) with a run-time payload.

use crate::boundary::{fail_with, guard, AbiResult, Handle};
use crate::errors::core_fail;
use crate::tsk_status;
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

impl_handle!(tsk_model);

/// Stores a new handle for `model` in `*out` (checked non-NULL by the caller); see [`new_model`].
#[allow(dead_code)]
pub(crate) fn store(model: RobotModel, out: *mut *mut tsk_model) -> tsk_status {
    // SAFETY: `out` was checked non-NULL by the caller and is writable (ABI contract).
    unsafe { out.write(new_model(model)) };
    tsk_status::TSK_OK
}

/// Wraps `model` as a new handle with a fresh identity.
pub(crate) fn new_model(model: RobotModel) -> *mut tsk_model {
    let id = NEXT_MODEL_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    tsk_model { inner: model, id }.into_raw()
}

/// The built-in Franka Panda (franka_description parameters, flange `panda_link8`, Franka
/// Hand as end-effector payload, fingers closed). `*out` receives a new handle.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_new_panda(out: *mut *mut tsk_model) -> tsk_status {
    guard(|| {
        try_out!(out).write(new_model(teleskill_core::panda::panda()));
        Ok(())
    })
}

unsafe fn locks_from(names: *const *const c_char, values: *const f64, n: usize) -> AbiResult<Vec<(String, f64)>> {
    if n == 0 {
        return Ok(Vec::new());
    }
    let (names, values) = (try_slice!(names, n), try_slice!(values, n));
    let mut locks = Vec::new(); // grows with what is read: no reservation from a caller count
    for (&name, &value) in names.iter().zip(values) {
        let name = try_str!(name);
        if !value.is_finite() {
            return fail_with(tsk_status::TSK_ERR_NON_FINITE, format!("lock value of joint '{name}' is not finite"));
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
        let out = try_out!(out);
        let (text, tip) = (try_str!(urdf), try_str!(tip));
        // SAFETY: forwarded ABI contract (n_locks entries in both arrays).
        let locks = unsafe { locks_from(lock_names, lock_values, n_locks) }?;
        let m = load_chain(text, &ChainOptions { tip: tip.to_string(), locks, gravity: None }).map_err(core_fail)?;
        out.write(new_model(m));
        Ok(())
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
        require!(out);
        let path = try_str!(path);
        let text = teleskill_core::urdf::read_text_limited(std::path::Path::new(path), teleskill_core::urdf::MAX_URDF_BYTES)
            .or_else(|e| fail_with(tsk_status::TSK_ERR_IO, format!("cannot read {path}: {e}")))?;
        let c = std::ffi::CString::new(text).or_else(|_| fail_with(tsk_status::TSK_ERR_URDF, format!("{path} contains a NUL byte")))?;
        // SAFETY: `c` is NUL-terminated and outlives the call; the rest is the caller's contract.
        unsafe { tsk_model_new_from_urdf_string(c.as_ptr(), tip, lock_names, lock_values, n_locks, out) }.ok()
    })
}

/// Releases a model. NULL is a no-op. Dynamics workspaces made for it must not be used with it afterwards.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_free(model: *mut tsk_model) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_model_new_*).
    unsafe { tsk_model::free(model) }
}

/// Number of generalised coordinates (length of q, q̇, τ).
#[no_mangle]
pub unsafe extern "C" fn tsk_model_nq(model: *const tsk_model, out: *mut usize) -> tsk_status {
    guard(|| {
        require!(model, out);
        try_out!(out).write(try_ref!(model).inner.nq());
        Ok(())
    })
}

/// Position limits per coordinate [rad or m]; `lower`/`upper` hold `n` = nq doubles.
/// Continuous joints report ±infinity.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_position_limits(model: *const tsk_model, lower: *mut f64, upper: *mut f64, n: usize) -> tsk_status {
    guard(|| {
        require!(model, lower, upper);
        let m = &try_ref!(model).inner;
        ensure!(n == m.nq(), TSK_ERR_SIZE_MISMATCH);
        let (lower, upper) = (try_slice_mut!(lower, n), try_slice_mut!(upper, n));
        for (i, (lo, hi)) in m.position_limits().enumerate() {
            lower[i] = lo;
            upper[i] = hi;
        }
        Ok(())
    })
}

/// Index of the frame named `name` (any URDF link), for `tsk_dynamics_frame_pose`.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_frame_index(model: *const tsk_model, name: *const c_char, out: *mut usize) -> tsk_status {
    guard(|| {
        require!(model, out);
        let name = try_str!(name);
        let i = try_ref!(model).inner.frame_index(name).map_or_else(|| fail_with(tsk_status::TSK_ERR_MODEL, format!("no frame named {name}")), Ok)?;
        try_out!(out).write(i);
        Ok(())
    })
}

unsafe fn payload_from(mass: f64, com: *const f64, inertia: *const f64) -> AbiResult<Inertia> {
    let com: [f64; 3] = try_array!(com);
    let i: [f64; 9] = try_array!(inertia);
    if !mass.is_finite() || !com.iter().chain(i.iter()).all(|v| v.is_finite()) {
        return Err(tsk_status::TSK_ERR_NON_FINITE);
    }
    Ok(Inertia::new(mass, Vector3::from(com), Matrix3::from_column_slice(&i)))
}

/// Sets the end-effector payload like libfranka's `m_ee`, `F_x_Cee` (`com`, 3 doubles, tip
/// frame [m]) and `I_ee` (`inertia`, 9 doubles, column-major, about the centre of mass
/// [kg·m²]). mass = 0 with zero inertia removes it. The model is unchanged on error.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_set_end_effector(model: *mut tsk_model, mass: f64, com: *const f64, inertia: *const f64) -> tsk_status {
    guard(|| {
        let m = try_mut!(model);
        // SAFETY: forwarded ABI contract (3 and 9 doubles).
        unsafe { apply_payload(mass, com, inertia, |p| m.inner.set_end_effector(p)) }
    })
}

/// Sets the load payload like libfranka's `m_load`, `F_x_Cload`, `I_load` (same layout as
/// [`tsk_model_set_end_effector`]); mass = 0 with zero inertia clears it.
#[no_mangle]
pub unsafe extern "C" fn tsk_model_set_load(model: *mut tsk_model, mass: f64, com: *const f64, inertia: *const f64) -> tsk_status {
    guard(|| {
        let m = try_mut!(model);
        // SAFETY: forwarded ABI contract (3 and 9 doubles).
        unsafe { apply_payload(mass, com, inertia, |p| m.inner.set_load(p)) }
    })
}

/// Reads a payload (mass, `com` 3 doubles, `inertia` 9 doubles column-major) and hands it to
/// `apply` (a model's, controller's or simulator's setter); a refusal is reported with its
/// reason. Shared by every payload export.
pub(crate) unsafe fn apply_payload(
    mass: f64,
    com: *const f64,
    inertia: *const f64,
    apply: impl FnOnce(Inertia) -> teleskill_core::Result<()>,
) -> AbiResult {
    // SAFETY: forwarded contract.
    let p = unsafe { payload_from(mass, com, inertia) }?;
    apply(p).map_err(core_fail)
}

//! The C ABI of teleskill, following the rustls-ffi conventions:
//! - one prefix (`tsk_`), opaque handles with `tsk_<type>_new…` / `tsk_<type>_free` pairs
//!   (`free(NULL)` is a no-op; a second free of the same handle, or a free through another
//!   type's `_free`, is detected, ignored and reported);
//! - self pointer first, inputs next, outputs last; a variable-length buffer is followed by its
//!   element count; fixed-size arrays (a position: 3 doubles, a quaternion w x y z: 4, a
//!   6-vector linear then angular: 6, joint vectors of the 7-DoF handles: 7, a 3×3 rotation: 9,
//!   a 4×4 pose: 16, column-major like libfranka's `O_T_EE`) are named in each function's doc
//!   and take no count;
//! - every fallible call returns [`tsk_status`]; outputs are written only on success, and an
//!   output may share memory with an input of the same call (inputs are read first);
//! - truth values that C passes in (struct fields and parameters) are [`tsk_bool`] (`uint8_t`,
//!   any non-zero value is true), so no bit pattern a C caller can store is undefined
//!   behaviour on the Rust side; values the library writes may be C `bool`;
//! - every exported body runs inside a panic boundary (an escaping panic would abort the
//!   host). A call that returns TSK_ERR_PANIC may have left its handle half-updated: free it
//!   (the controller refuses further steps until `tsk_controller_reset`);
//! - the 1 kHz calls never format strings or allocate on success; error details are kept per
//!   thread, cleared at the start of every call, and read with [`tsk_last_error_message`];
//! - handles are not thread-safe unless their doc says so: use one per thread, or lock.
//!
//! The header `include/teleskill/teleskill.h` is generated from this crate by cbindgen.
#![allow(non_camel_case_types)]
#![allow(clippy::missing_safety_doc)]
#![deny(unsafe_op_in_unsafe_fn, clippy::undocumented_unsafe_blocks)]

#[macro_use]
pub(crate) mod boundary;
mod control;
mod control_contact;
mod control_plant;
mod dynamics;
mod errors;
mod filters;
mod lcm;
mod mirrors;
mod lcm_teleop;
mod model;
mod operator;
mod policy;
mod robot;
mod skills;
mod skills_online;
mod status;
mod teleop;
mod teleop_recorder;

// The module paths of the layout before issue 17, for branches written against it (new code
// uses the paths above; the lead may drop these after the merge).
#[allow(unused_imports)]
pub(crate) use self::{
    control as control_config, filters as filters_metrics, filters as filters_signal, filters as filters_wrench, skills as skills_bt,
    skills as skills_correction, skills as skills_coverage, skills as skills_force, skills as skills_library, skills as skills_sequence,
    teleop as teleop_loop,
};

pub use control::*;
pub use control_contact::*;
pub use control_plant::*;
pub use dynamics::*;
pub use filters::*;
pub use lcm::*;
pub use lcm_teleop::*;
pub use model::*;
pub use operator::*;
pub use policy::*;
pub use robot::*;
pub use skills::*;
pub use skills_online::*;
pub use status::*;
pub use teleop::*;
pub use teleop_recorder::*;

use std::cell::RefCell;
use std::ffi::c_char;

thread_local! {
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
}

/// A truth value passed in from C: `uint8_t`, 0 is false and any other value true.
pub type tsk_bool = u8;

/// Records the detail of the last error on this thread (slow paths only). During thread
/// teardown, when the thread-local is gone, the detail is dropped.
pub(crate) fn set_last_error(message: String) {
    let _ = LAST_ERROR.try_with(|e| {
        if let Ok(mut e) = e.try_borrow_mut() {
            *e = message;
        }
    });
}

/// Forgets the last error detail; allocation-free (the buffer is kept).
fn clear_last_error() {
    let _ = LAST_ERROR.try_with(|e| {
        if let Ok(mut e) = e.try_borrow_mut() {
            e.clear();
        }
    });
}

/// The helpers new export files use (`crate::guard`, `crate::into_handle`, `crate::free_handle`).
#[allow(unused_imports)]
pub(crate) use boundary::{free_handle, guard, into_handle, take_handle};

/// Library version as a NUL-terminated string ("0.1.0"), static storage; equals
/// TELESKILL_VERSION_STRING of the header the caller compiled against when they match.
#[no_mangle]
pub extern "C" fn tsk_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr() as *const c_char
}

/// Copies the message of the last failed call on this thread into `buf` (NUL-terminated,
/// truncated to `len` bytes) and stores the full length (without NUL) in `*written` when
/// `written` is not NULL. With `buf` NULL and `len` 0 it only stores the length (then `written`
/// is required). The message is empty when the failed call had nothing to add to its status.
/// Thread-safe: each thread has its own last error. Reading does not clear it.
#[no_mangle]
pub unsafe extern "C" fn tsk_last_error_message(buf: *mut c_char, len: usize, written: *mut usize) -> tsk_status {
    boundary::guard_keep_error(|| {
        LAST_ERROR.with(|e| {
            // SAFETY: the caller's buffers are distinct from the thread's message (forwarded contract).
            unsafe { boundary::copy_str(&e.borrow(), buf, len, written) }
        })
    })
}

/// Borrows a C string as UTF-8 (for files not yet on the `try_str!` macro).
#[allow(dead_code)] // kept for new export files written against the older helpers
pub(crate) unsafe fn c_str<'a>(p: *const c_char) -> Result<&'a str, tsk_status> {
    // SAFETY: forwarded contract.
    unsafe { boundary::str_from(p) }
}

/// Borrows `len` doubles at `p` (NULL is allowed only when `len == 0`); see `try_slice!`.
#[allow(dead_code)] // kept for new export files written against the older helpers
pub(crate) unsafe fn f64_slice<'a>(p: *const f64, len: usize) -> Result<&'a [f64], tsk_status> {
    // SAFETY: forwarded contract.
    unsafe { boundary::slice_from(p, len) }
}

/// Borrows `len` elements of any type at `p` from a caller; see `try_slice!`.
#[allow(dead_code)] // kept for new export files written against the older helpers
pub(crate) unsafe fn caller_slice<'a, T>(p: *const T, len: usize) -> Result<&'a [T], tsk_status> {
    // SAFETY: forwarded contract.
    unsafe { boundary::slice_from(p, len) }
}

/// Copies exactly `N` finite doubles from a caller buffer of `len` elements: TSK_ERR_SIZE_MISMATCH
/// unless `len == N`, TSK_ERR_NULL_POINTER, TSK_ERR_NON_FINITE for NaN or infinity; see `try_finite!`.
#[allow(dead_code)] // kept for new export files written against the older helpers
pub(crate) unsafe fn finite_array<const N: usize>(p: *const f64, len: usize) -> Result<[f64; N], tsk_status> {
    // SAFETY: forwarded contract.
    boundary::finite(unsafe { boundary::array_sized(p, len) }?)
}

/// Mutable variant of [`f64_slice`]; see `try_slice_mut!`.
#[allow(dead_code)] // kept for new export files written against the older helpers
pub(crate) unsafe fn f64_slice_mut<'a>(p: *mut f64, len: usize) -> Result<&'a mut [f64], tsk_status> {
    // SAFETY: forwarded contract.
    unsafe { boundary::slice_mut_from(p, len) }
}

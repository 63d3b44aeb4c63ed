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

mod control;
mod control_config;
mod control_contact;
mod control_plant;
mod dynamics;
mod filters;
mod filters_metrics;
mod filters_signal;
mod filters_wrench;
mod lcm;
mod model;
mod robot;
mod skills;
mod skills_bt;
mod skills_correction;
mod skills_coverage;
mod skills_force;
mod skills_library;
mod skills_sequence;
mod status;
mod teleop;
mod teleop_loop;

pub use control::*;
pub use control_config::*;
pub use control_contact::*;
pub use control_plant::*;
pub use dynamics::*;
pub use filters::*;
pub use filters_metrics::*;
pub use filters_signal::*;
pub use filters_wrench::*;
pub use lcm::*;
pub use model::*;
pub use robot::*;
pub use skills::*;
pub use skills_bt::*;
pub use skills_correction::*;
pub use skills_coverage::*;
pub use skills_force::*;
pub use skills_library::*;
pub use skills_sequence::*;
pub use status::*;
pub use teleop::*;
pub use teleop_loop::*;

use std::cell::RefCell;
use std::ffi::{c_char, CStr};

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

/// Runs `body` behind a panic boundary after clearing the last error detail (so a message
/// always belongs to the call that failed); a panic becomes `TSK_ERR_PANIC`.
pub(crate) fn guard<F: FnOnce() -> tsk_status>(body: F) -> tsk_status {
    clear_last_error();
    guard_keep_error(body)
}

/// [`guard`] without clearing the last error (for the calls that read it).
fn guard_keep_error<F: FnOnce() -> tsk_status>(body: F) -> tsk_status {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(body)) {
        Ok(status) => status,
        Err(_) => {
            set_last_error("internal error: a panic was caught at the C ABI boundary".into());
            tsk_status::TSK_ERR_PANIC
        }
    }
}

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
    guard_keep_error(|| {
        let query = buf.is_null() && len == 0;
        if (buf.is_null() && !query) || (query && written.is_null()) {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        if !query && len == 0 {
            return tsk_status::TSK_ERR_SIZE_MISMATCH;
        }
        LAST_ERROR.with(|e| {
            let e = e.borrow();
            let bytes = e.as_bytes();
            // SAFETY: the caller guarantees `buf` holds `len` bytes and `written` one usize.
            unsafe {
                if !query {
                    let n = bytes.len().min(len - 1);
                    std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf as *mut u8, n);
                    *buf.add(n) = 0;
                }
                if !written.is_null() {
                    *written = bytes.len();
                }
            }
        });
        tsk_status::TSK_OK
    })
}

/// Addresses and types of the handles this library has handed out and not yet released.
/// Consulted only by constructors and `_free` calls (never on the 1 kHz path), so that freeing
/// a handle twice, or through the `_free` of another type, is caught instead of corrupting the
/// heap. It cannot catch every misuse: once an address is reused by a new handle of the same
/// type, a stale pointer to it is indistinguishable from the new one.
static LIVE_HANDLES: std::sync::Mutex<Option<std::collections::HashSet<(usize, std::any::TypeId)>>> = std::sync::Mutex::new(None);

fn live_handles() -> std::sync::MutexGuard<'static, Option<std::collections::HashSet<(usize, std::any::TypeId)>>> {
    // a panic while the lock was held cannot leave the set half-updated: recover it
    LIVE_HANDLES.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Boxes `value` as a C handle and records it as live. Every `tsk_*_new…` goes through here.
pub(crate) fn into_handle<T: 'static>(value: T) -> *mut T {
    let handle = Box::into_raw(Box::new(value));
    live_handles().get_or_insert_with(Default::default).insert((handle as usize, std::any::TypeId::of::<T>()));
    handle
}

/// Drops a handle made by [`into_handle`]; NULL is a no-op. A pointer that is not a live handle
/// of this type (already freed, or another type's) is left alone and reported through
/// tsk_last_error_message. A panic in a destructor is contained. Every `tsk_*_free` goes
/// through here.
pub(crate) unsafe fn free_handle<T: 'static>(handle: *mut T) {
    if handle.is_null() {
        return;
    }
    let known = {
        let mut live = live_handles();
        let known = live.as_mut().is_some_and(|set| set.remove(&(handle as usize, std::any::TypeId::of::<T>())));
        if live.as_ref().is_some_and(|set| set.is_empty()) {
            *live = None; // all released: give the storage back (a clean exit leaks nothing)
        }
        known
    };
    if !known {
        let _ = std::panic::catch_unwind(|| {
            let name = std::any::type_name::<T>().rsplit("::").next().unwrap_or("tsk");
            set_last_error(format!("{name}_free: not a live handle (freed twice, or a handle of another type); ignored"));
        });
        return;
    }
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        // SAFETY: the pointer came from into_handle (it was live) and is now unregistered.
        drop(unsafe { Box::from_raw(handle) });
    }));
}

/// Borrows a C string as UTF-8.
pub(crate) unsafe fn c_str<'a>(p: *const c_char) -> Result<&'a str, tsk_status> {
    if p.is_null() {
        return Err(tsk_status::TSK_ERR_NULL_POINTER);
    }
    // SAFETY: NUL-terminated by the caller's contract.
    unsafe { CStr::from_ptr(p) }.to_str().map_err(|_| tsk_status::TSK_ERR_INVALID_UTF8)
}

/// Largest element count a caller buffer of doubles can have (a Rust slice spans at most
/// isize::MAX bytes); longer counts are refused as TSK_ERR_SIZE_MISMATCH.
const MAX_F64_LEN: usize = isize::MAX as usize / std::mem::size_of::<f64>();

/// Borrows `len` doubles at `p` (NULL is allowed only when `len == 0`).
pub(crate) unsafe fn f64_slice<'a>(p: *const f64, len: usize) -> Result<&'a [f64], tsk_status> {
    if p.is_null() {
        return if len == 0 { Ok(&[]) } else { Err(tsk_status::TSK_ERR_NULL_POINTER) };
    }
    if len > MAX_F64_LEN {
        return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
    }
    // SAFETY: the caller guarantees `len` readable doubles.
    Ok(unsafe { std::slice::from_raw_parts(p, len) })
}

/// Borrows `len` elements of any type at `p` from a caller (NULL only when `len == 0`), refusing
/// counts a Rust slice cannot span (TSK_ERR_SIZE_MISMATCH).
pub(crate) unsafe fn caller_slice<'a, T>(p: *const T, len: usize) -> Result<&'a [T], tsk_status> {
    if len == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(tsk_status::TSK_ERR_NULL_POINTER);
    }
    if len > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
    }
    // SAFETY: the caller guarantees `len` readable elements at `p`.
    Ok(unsafe { std::slice::from_raw_parts(p, len) })
}

/// Copies exactly `N` finite doubles from a caller buffer of `len` elements: TSK_ERR_SIZE_MISMATCH
/// unless `len == N`, TSK_ERR_NULL_POINTER, TSK_ERR_NON_FINITE for NaN or infinity.
pub(crate) unsafe fn finite_array<const N: usize>(p: *const f64, len: usize) -> Result<[f64; N], tsk_status> {
    if len != N {
        return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
    }
    let s = unsafe { f64_slice(p, N) }?;
    if s.iter().any(|v| !v.is_finite()) {
        return Err(tsk_status::TSK_ERR_NON_FINITE);
    }
    let mut out = [0.0; N];
    out.copy_from_slice(s);
    Ok(out)
}

/// Mutable variant of [`f64_slice`].
pub(crate) unsafe fn f64_slice_mut<'a>(p: *mut f64, len: usize) -> Result<&'a mut [f64], tsk_status> {
    if p.is_null() {
        return Err(tsk_status::TSK_ERR_NULL_POINTER);
    }
    if len > MAX_F64_LEN {
        return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
    }
    // SAFETY: the caller guarantees `len` writable doubles.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, len) })
}

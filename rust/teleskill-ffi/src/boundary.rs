//! The boundary toolkit, written once (rustls-ffi `ffi.rs` / `panic.rs` style): every export is
//! `guard(|| { … Ok(()) })`, and inside it a caller pointer becomes a reference, a slice, an
//! array or an output slot through one macro each — `try_ref!`, `try_mut!`, `try_slice!`,
//! `try_slice_mut!`, `try_array!`, `try_str!`, `try_out!` — which returns the status
//! (TSK_ERR_NULL_POINTER, TSK_ERR_SIZE_MISMATCH, …) early through `?`. The one argument why
//! each of them is sound sits beside it here, so export bodies need no `unsafe` of their own.
//!
//! The safety contract the macros rely on is the ABI's, stated in the header: every pointer a
//! caller passes is NULL or points to memory that is valid for the documented element count
//! (and, for a handle, to a live handle of that type) for the duration of the call, and no
//! other thread mutates it during the call. An output may share memory with an input: inputs
//! are read (copied) before an output is written, and the output is written only through
//! [`Out::write`] or a slice borrowed after the inputs' last use.
//!
//! Handles: [`Handle`] ties an opaque C type to its boxed Rust value and owns the registry of
//! live handles, so a double free or a free through another type's `_free` is detected.

use crate::{set_last_error, tsk_status};
use std::any::TypeId;
use std::collections::HashSet;
use std::ffi::{c_char, CStr};
use std::sync::{Mutex, MutexGuard};

/// The result of an export body: the status on failure.
pub(crate) type AbiResult<T = ()> = Result<T, tsk_status>;

/// What an export body may return: a status (the older bodies) or an [`AbiResult`].
pub(crate) trait IntoStatus {
    fn into_status(self) -> tsk_status;
}

impl IntoStatus for tsk_status {
    fn into_status(self) -> tsk_status {
        self
    }
}

impl IntoStatus for AbiResult {
    fn into_status(self) -> tsk_status {
        match self {
            Ok(()) => tsk_status::TSK_OK,
            Err(s) => s,
        }
    }
}

impl tsk_status {
    /// TSK_OK as `Ok(())`, anything else as `Err` (to chain a status-returning helper with `?`).
    pub(crate) fn ok(self) -> AbiResult {
        match self {
            tsk_status::TSK_OK => Ok(()),
            s => Err(s),
        }
    }
}

/// Runs `body` behind a panic boundary after clearing the last error detail (so a message
/// always belongs to the call that failed); a panic becomes `TSK_ERR_PANIC`. `body` returns an
/// [`AbiResult`] (so `?` works) or a bare status.
pub(crate) fn guard<R: IntoStatus, F: FnOnce() -> R>(body: F) -> tsk_status {
    crate::clear_last_error();
    guard_keep_error(body)
}

/// [`guard`] without clearing the last error (for the calls that read it).
pub(crate) fn guard_keep_error<R: IntoStatus, F: FnOnce() -> R>(body: F) -> tsk_status {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| body().into_status())) {
        Ok(status) => status,
        Err(_) => {
            set_last_error("internal error: a panic was caught at the C ABI boundary".into());
            tsk_status::TSK_ERR_PANIC
        }
    }
}

/// Sets the last error detail and returns `status` as an error, for `return fail_with(…)` /
/// `.map_err(|e| fail_with(…))`.
pub(crate) fn fail_with<T>(status: tsk_status, message: impl Into<String>) -> AbiResult<T> {
    set_last_error(message.into());
    Err(status)
}

/// The addresses and types of the handles this library has handed out and not yet released.
/// Consulted only by constructors and `_free` calls (never on the 1 kHz path), so that freeing
/// a handle twice, or through the `_free` of another type, is caught instead of corrupting the
/// heap. It cannot catch every misuse: once an address is reused by a new handle of the same
/// type, a stale pointer to it is indistinguishable from the new one.
static LIVE_HANDLES: Mutex<Option<HashSet<(usize, TypeId)>>> = Mutex::new(None);

fn live_handles() -> MutexGuard<'static, Option<HashSet<(usize, TypeId)>>> {
    // a panic while the lock was held cannot leave the set half-updated: recover it
    LIVE_HANDLES.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// An opaque C handle: a boxed Rust value handed to C by [`Handle::into_raw`] and taken back by
/// [`Handle::free`], both through the live-handle registry. Borrowing a handle during a call
/// (`try_ref!` / `try_mut!`) does not consult the registry (the 1 kHz path takes no lock).
pub(crate) trait Handle: Sized + 'static {
    /// Boxes `self` as a C handle and records it as live. Every `tsk_*_new…` goes through here.
    fn into_raw(self) -> *mut Self {
        into_handle(self)
    }

    /// Drops a handle made by [`Handle::into_raw`]; NULL is a no-op. A pointer that is not a
    /// live handle of this type (already freed, or another type's) is left alone and reported
    /// through tsk_last_error_message. A panic in a destructor is contained.
    ///
    /// # Safety
    /// `handle` is NULL or a pointer this library returned; no other call uses it concurrently.
    unsafe fn free(handle: *mut Self) {
        // SAFETY: forwarded contract.
        unsafe { free_handle(handle) }
    }
}

/// [`Handle::into_raw`] for a type without the marker (prefer the trait).
pub(crate) fn into_handle<T: 'static>(value: T) -> *mut T {
    let handle = Box::into_raw(Box::new(value));
    live_handles().get_or_insert_with(Default::default).insert((handle as usize, TypeId::of::<T>()));
    handle
}

/// [`Handle::free`] for a type without the marker (prefer the trait).
///
/// # Safety
/// `handle` is NULL or a pointer this library returned; no other call uses it concurrently.
pub(crate) unsafe fn free_handle<T: 'static>(handle: *mut T) {
    if handle.is_null() {
        return;
    }
    let known = {
        let mut live = live_handles();
        let known = live.as_mut().is_some_and(|set| set.remove(&(handle as usize, TypeId::of::<T>())));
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
        // SAFETY: the pointer came from into_handle (it was live) and is now unregistered, so
        // this is the only owner of the box.
        drop(unsafe { Box::from_raw(handle) });
    }));
}

/// Takes ownership back of a live handle made by [`into_handle`] without dropping it (a handle
/// moved into another owner, e.g. a policy into its executor's thread); `None` when `handle` is
/// not a live handle of this type (then nothing changes).
///
/// # Safety
/// `handle` is NULL or a pointer this library returned; no other call uses it concurrently.
pub(crate) unsafe fn take_handle<T: 'static>(handle: *mut T) -> Option<Box<T>> {
    if handle.is_null() {
        return None;
    }
    let known = {
        let mut live = live_handles();
        let known = live.as_mut().is_some_and(|set| set.remove(&(handle as usize, TypeId::of::<T>())));
        if live.as_ref().is_some_and(|set| set.is_empty()) {
            *live = None;
        }
        known
    };
    // SAFETY: the pointer came from into_handle (it was live) and is now unregistered, so the
    // returned box is its only owner.
    known.then(|| unsafe { Box::from_raw(handle) })
}

/// An output slot of the caller (checked non-NULL by `try_out!`), written once on success.
/// Writing goes through the raw pointer, so the slot may be uninitialised and may alias an
/// input that was read before.
pub(crate) struct Out<T>(*mut T);

impl<T> Out<T> {
    /// Only `try_out!` / `opt_out!` make one, after the NULL check.
    #[doc(hidden)]
    pub(crate) fn new_unchecked(p: *mut T) -> Self {
        Out(p)
    }

    /// Stores `value` (without reading or dropping what was there).
    pub(crate) fn write(self, value: T) {
        // SAFETY: the pointer is non-NULL (checked by the macro that made `self`) and, by the
        // ABI contract, valid for writing one `T` for the duration of the call.
        unsafe { self.0.write(value) }
    }
}

/// Borrows a caller's `*const T` / `*mut T` as `&T`; NULL → `Err(TSK_ERR_NULL_POINTER)`.
///
/// # Safety
/// `p` is NULL or valid for reads of one `T` for `'a`, and not mutated during `'a`.
pub(crate) unsafe fn ref_from<'a, T>(p: *const T) -> AbiResult<&'a T> {
    // SAFETY: non-NULL and valid by the contract above.
    unsafe { p.as_ref() }.ok_or(tsk_status::TSK_ERR_NULL_POINTER)
}

/// Borrows a caller's `*mut T` as `&mut T`; NULL → `Err(TSK_ERR_NULL_POINTER)`.
///
/// # Safety
/// `p` is NULL or valid for reads and writes of one `T` for `'a`, and not otherwise accessed
/// during `'a`.
pub(crate) unsafe fn mut_from<'a, T>(p: *mut T) -> AbiResult<&'a mut T> {
    // SAFETY: non-NULL and exclusive by the contract above.
    unsafe { p.as_mut() }.ok_or(tsk_status::TSK_ERR_NULL_POINTER)
}

/// Borrows `len` elements at `p` from a caller (NULL only when `len == 0`), refusing counts a
/// Rust slice cannot span (TSK_ERR_SIZE_MISMATCH).
///
/// # Safety
/// `p` is valid for reads of `len` elements for `'a` (or `len == 0`), not mutated during `'a`.
pub(crate) unsafe fn slice_from<'a, T>(p: *const T, len: usize) -> AbiResult<&'a [T]> {
    if p.is_null() {
        return if len == 0 { Ok(&[]) } else { Err(tsk_status::TSK_ERR_NULL_POINTER) };
    }
    if len > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
    }
    // SAFETY: non-NULL, spanning at most isize::MAX bytes, readable by the contract above.
    Ok(unsafe { std::slice::from_raw_parts(p, len) })
}

/// Mutable variant of [`slice_from`]; NULL is refused even for `len == 0`.
///
/// # Safety
/// `p` is valid for reads and writes of `len` elements for `'a`, not otherwise accessed then.
pub(crate) unsafe fn slice_mut_from<'a, T>(p: *mut T, len: usize) -> AbiResult<&'a mut [T]> {
    if p.is_null() {
        return Err(tsk_status::TSK_ERR_NULL_POINTER);
    }
    if len > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
    }
    // SAFETY: non-NULL, spanning at most isize::MAX bytes, exclusive by the contract above.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, len) })
}

/// Copies the `N` elements at `p` (a fixed-size array named in the function's doc).
///
/// # Safety
/// `p` is NULL or valid for reads of `N` elements.
pub(crate) unsafe fn array_from<T: Copy, const N: usize>(p: *const T) -> AbiResult<[T; N]> {
    if p.is_null() {
        return Err(tsk_status::TSK_ERR_NULL_POINTER);
    }
    // SAFETY: non-NULL and readable for N elements by the contract; `[T; N]` has the layout
    // of N consecutive `T` and alignment of `T`, but `p` may be only `T`-aligned: read unaligned.
    Ok(unsafe { (p as *const [T; N]).read_unaligned() })
}

/// [`array_from`] for a buffer that comes with its element count: TSK_ERR_SIZE_MISMATCH unless
/// `len == N` (checked first), then TSK_ERR_NULL_POINTER.
///
/// # Safety
/// `p` is NULL or valid for reads of `len` elements.
pub(crate) unsafe fn array_sized<T: Copy, const N: usize>(p: *const T, len: usize) -> AbiResult<[T; N]> {
    if len != N {
        return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
    }
    // SAFETY: forwarded contract, len == N.
    unsafe { array_from(p) }
}

/// Borrows a NUL-terminated C string as UTF-8 (TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_UTF8).
///
/// # Safety
/// `p` is NULL or a NUL-terminated string valid for reads for `'a`.
pub(crate) unsafe fn str_from<'a>(p: *const c_char) -> AbiResult<&'a str> {
    if p.is_null() {
        return Err(tsk_status::TSK_ERR_NULL_POINTER);
    }
    // SAFETY: non-NULL and NUL-terminated by the contract above.
    unsafe { CStr::from_ptr(p) }.to_str().map_err(|_| tsk_status::TSK_ERR_INVALID_UTF8)
}

/// `Err(TSK_ERR_NON_FINITE)` unless every value is finite.
pub(crate) fn finite<const N: usize>(a: [f64; N]) -> AbiResult<[f64; N]> {
    if a.iter().all(|v| v.is_finite()) {
        Ok(a)
    } else {
        Err(tsk_status::TSK_ERR_NON_FINITE)
    }
}

/// Copies `s` into the caller's `buf` (NUL-terminated, truncated to `len` bytes) and stores the
/// full length (without NUL) in `*written` when `written` is not NULL. With `buf` NULL and `len`
/// 0 it only stores the length (then `written` is required); `len` 0 with a buffer is
/// TSK_ERR_SIZE_MISMATCH. Shared by every string-returning export.
///
/// # Safety
/// `buf` is NULL or holds `len` writable bytes; `written` is NULL or valid for one usize; neither
/// overlaps `s`.
pub(crate) unsafe fn copy_str(s: &str, buf: *mut c_char, len: usize, written: *mut usize) -> AbiResult {
    let query = buf.is_null() && len == 0;
    if (buf.is_null() && !query) || (query && written.is_null()) {
        return Err(tsk_status::TSK_ERR_NULL_POINTER);
    }
    if !query && len == 0 {
        return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
    }
    // SAFETY: by the contract above `buf` holds `len` > n bytes and `written` one usize.
    unsafe {
        if !query {
            let n = s.len().min(len - 1);
            std::ptr::copy_nonoverlapping(s.as_ptr(), buf as *mut u8, n);
            *buf.add(n) = 0;
        }
        if !written.is_null() {
            *written = s.len();
        }
    }
    Ok(())
}

/// Borrows `n_points` points stored as 2·n_points doubles (x0, y0, x1, y1, …) as `[x, y]` pairs,
/// without copying. NULL is allowed only for zero points.
///
/// # Safety
/// As [`slice_from`] for 2·n_points doubles.
pub(crate) unsafe fn points_from<'a>(xy: *const f64, n_points: usize) -> AbiResult<&'a [[f64; 2]]> {
    let len = n_points.checked_mul(2).ok_or(tsk_status::TSK_ERR_SIZE_MISMATCH)?;
    // SAFETY: forwarded contract.
    let flat = unsafe { slice_from(xy, len) }?;
    // SAFETY: `[f64; 2]` has the size and alignment of two consecutive f64, and `flat` spans
    // exactly n_points of them.
    Ok(unsafe { std::slice::from_raw_parts(flat.as_ptr() as *const [f64; 2], n_points) })
}

/// `&[[f64; 2]]` of `n_points` points from 2·n_points caller doubles, or the status.
macro_rules! try_points {
    ($p:expr, $n:expr) => {
        // SAFETY: the ABI contract: a point buffer holds 2·n_points doubles, not mutated during the call.
        unsafe { $crate::boundary::points_from($p, $n) }?
    };
}

/// Copies `src` to the caller's `dst` (NULL = the caller does not want it) with `memmove`
/// semantics, so `dst` may overlap an input already read.
///
/// # Safety
/// `dst` is NULL or valid for writes of `src.len()` elements.
pub(crate) unsafe fn write_slice<T: Copy>(dst: *mut T, src: &[T]) {
    if !dst.is_null() {
        // SAFETY: non-NULL and writable for src.len() elements by the contract; `copy` allows overlap.
        unsafe { std::ptr::copy(src.as_ptr(), dst, src.len()) };
    }
}

/// Writes a Rust slice into an optional caller buffer of the same documented length.
macro_rules! write_to {
    ($dst:expr, $src:expr) => {
        // SAFETY: the ABI contract: an output buffer holds the documented count (the source's length).
        unsafe { $crate::boundary::write_slice($dst, $src) }
    };
}

/// One field list for a C mirror of a core struct: generates `From<&Core> for Mirror` and
/// `From<&Mirror> for Core`. Both are struct literals without `..`, so a field added to either
/// side and not to the list stops the build. A field marked `bool` is a C `tsk_bool` (any
/// non-zero value is true) on the mirror side, `bools` an array of them, `into` a nested mirror
/// (converted by its own `From`); the mirror's own
/// definition stays written out because cbindgen reads it (and its docs) for the header.
///
/// `mirror_fields!(CoreType <=> tsk_mirror { a, b: bool, c: bools });` — both directions;
/// `CoreType => tsk_mirror` only Rust → C (results). `#[same_layout]` before it also asserts at
/// compile time that both are `repr(C)` twins (size, alignment and every field's offset), for
/// core structs that are themselves `#[repr(C)]`.
macro_rules! mirror_fields {
    (#[same_layout] $core:ident $($dir:tt)+) => {
        $crate::boundary::mirror_fields!(@layout $core $($dir)+);
        $crate::boundary::mirror_fields!($core $($dir)+);
    };
    (@layout $core:ident $(<=>)? $(=>)? $c:ident { $($f:ident $(: $kind:ident)?),+ $(,)? }) => {
        const _: () = {
            assert!(std::mem::size_of::<$c>() == std::mem::size_of::<$core>());
            assert!(std::mem::align_of::<$c>() == std::mem::align_of::<$core>());
            $(assert!(std::mem::offset_of!($c, $f) == std::mem::offset_of!($core, $f));)+
        };
    };
    ($core:ident => $c:ident { $($f:ident $(: $kind:ident)?),+ $(,)? }) => {
        impl From<&$core> for $c {
            fn from(s: &$core) -> Self {
                Self { $($f: $crate::boundary::mirror_fields!(@to $($kind)? s.$f)),+ }
            }
        }
    };
    ($core:ident <=> $c:ident { $($f:ident $(: $kind:ident)?),+ $(,)? }) => {
        $crate::boundary::mirror_fields!($core => $c { $($f $(: $kind)?),+ });
        impl From<&$c> for $core {
            fn from(s: &$c) -> Self {
                Self { $($f: $crate::boundary::mirror_fields!(@from $($kind)? s.$f)),+ }
            }
        }
    };
    (@to bool $e:expr) => { $e as $crate::tsk_bool };
    (@to bools $e:expr) => { $e.map(|b| b as $crate::tsk_bool) };
    (@to into $e:expr) => { (&$e).into() };
    (@to $e:expr) => { $e };
    (@from bool $e:expr) => { $e != 0 };
    (@from bools $e:expr) => { $e.map(|b| b != 0) };
    (@from into $e:expr) => { (&$e).into() };
    (@from $e:expr) => { $e };
}

/// `&T` from a caller pointer, or `return Err(TSK_ERR_NULL_POINTER)`.
macro_rules! try_ref {
    ($p:expr) => {
        // SAFETY: the ABI contract (module doc of `boundary`): a non-NULL pointer a caller
        // passes is valid for reads for the whole call and not mutated during it.
        unsafe { $crate::boundary::ref_from($p) }?
    };
}

/// `&mut T` from a caller pointer, or `return Err(TSK_ERR_NULL_POINTER)`.
macro_rules! try_mut {
    ($p:expr) => {
        // SAFETY: the ABI contract: a non-NULL `T*` is valid for reads and writes for the call,
        // and a handle is used by one call at a time (handles are not thread-safe).
        unsafe { $crate::boundary::mut_from($p) }?
    };
}

/// `&[T]` of `len` elements (NULL allowed only for `len == 0`), or the status.
macro_rules! try_slice {
    ($p:expr, $len:expr) => {
        // SAFETY: the ABI contract: a buffer is followed by its element count, or holds the
        // fixed count named in the function's doc, and is not mutated during the call.
        unsafe { $crate::boundary::slice_from($p, $len) }?
    };
}

/// `&mut [T]` of `len` elements, or the status. Borrow it after the last use of any input that
/// may share its memory.
macro_rules! try_slice_mut {
    ($p:expr, $len:expr) => {
        // SAFETY: the ABI contract: an output buffer holds its documented count, and inputs that
        // may alias it are no longer borrowed (callers borrow outputs after reading inputs).
        unsafe { $crate::boundary::slice_mut_from($p, $len) }?
    };
}

/// `[T; N]` copied from a fixed-size caller array: `try_array!(p)` (N from the binding's type),
/// `try_array!(p, len)` (TSK_ERR_SIZE_MISMATCH unless `len == N`), `…; N` to name N.
macro_rules! try_array {
    ($p:expr) => {
        // SAFETY: the ABI contract: a fixed-size array holds the count named in the doc.
        unsafe { $crate::boundary::array_from($p) }?
    };
    ($p:expr; $n:expr) => {
        // SAFETY: the ABI contract: a fixed-size array holds the count named in the doc.
        unsafe { $crate::boundary::array_from::<_, $n>($p) }?
    };
    ($p:expr, $len:expr) => {
        // SAFETY: the ABI contract: the buffer holds `len` elements, checked equal to N first.
        unsafe { $crate::boundary::array_sized($p, $len) }?
    };
    ($p:expr, $len:expr; $n:expr) => {
        // SAFETY: the ABI contract: the buffer holds `len` elements, checked equal to N first.
        unsafe { $crate::boundary::array_sized::<_, $n>($p, $len) }?
    };
}

/// [`try_array!`] that also refuses NaN and infinity (TSK_ERR_NON_FINITE).
macro_rules! try_finite {
    ($($args:tt)*) => {
        $crate::boundary::finite($crate::boundary::try_array!($($args)*))?
    };
}

/// `&str` from a NUL-terminated UTF-8 caller string, or the status.
macro_rules! try_str {
    ($p:expr) => {
        // SAFETY: the ABI contract: a non-NULL `const char*` is NUL-terminated and readable.
        unsafe { $crate::boundary::str_from($p) }?
    };
}

/// An [`Out`] slot from a caller's output pointer, or `return Err(TSK_ERR_NULL_POINTER)`.
macro_rules! try_out {
    ($p:expr) => {{
        let p = $p;
        if p.is_null() {
            return Err($crate::tsk_status::TSK_ERR_NULL_POINTER);
        }
        $crate::boundary::Out::new_unchecked(p)
    }};
}

/// `Option<Out>`: an optional output pointer (NULL = the caller does not want it).
macro_rules! opt_out {
    ($p:expr) => {{
        let p = $p;
        (!p.is_null()).then(|| $crate::boundary::Out::new_unchecked(p))
    }};
}

/// `Err(TSK_ERR_NULL_POINTER)` unless every pointer is non-NULL (for the checks a body makes
/// before it borrows, to keep the documented order of errors).
macro_rules! require {
    ($($p:expr),+ $(,)?) => {
        if false $(|| $p.is_null())+ {
            return Err($crate::tsk_status::TSK_ERR_NULL_POINTER);
        }
    };
}

/// `return Err(status)` unless `cond` holds.
macro_rules! ensure {
    ($cond:expr, $status:ident) => {
        if !$cond {
            return Err($crate::tsk_status::$status);
        }
    };
}

/// Marks opaque C types as boxed [`Handle`]s: `impl_handle!(tsk_model, tsk_dynamics)`.
macro_rules! impl_handle {
    ($($t:ty),+ $(,)?) => {
        $(impl $crate::boundary::Handle for $t {})+
    };
}

// Path access (`crate::boundary::try_ref!`) besides the textual scope of `#[macro_use]`.
#[allow(unused_imports)]
pub(crate) use {ensure, impl_handle, mirror_fields, opt_out, require, try_array, try_finite, try_mut, try_out, try_points, try_ref, try_slice, try_slice_mut, try_str, write_to};

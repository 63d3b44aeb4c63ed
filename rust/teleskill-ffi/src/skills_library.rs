//! The skill library over the C ABI: many named skills in one versioned JSON file
//! (`teleskill-skill-library`, version 1; see teleskill-skills `library`).

use crate::skills::{copy_str, fail, new_skill, skill_error, tsk_skill};
use crate::{c_str, guard, set_last_error, tsk_status};
use std::ffi::c_char;
use std::path::Path;
use teleskill_skills::library::SkillLibrary;

/// Named skills, sorted by name (byte order). Thread safety: reading (count, name, get, save)
/// may happen from several threads at once; insert and remove need exclusive access (no other
/// call on the library meanwhile). Ownership: made by tsk_library_new or tsk_library_load,
/// released by tsk_library_free. Skills go in and come out as copies: tsk_library_insert copies
/// the skill (free yours whenever), tsk_library_get returns a new tsk_skill handle (its own
/// identity; free it with tsk_skill_free).
pub struct tsk_library {
    inner: SkillLibrary,
}

fn boxed(inner: SkillLibrary) -> *mut tsk_library {
    crate::into_handle(tsk_library { inner })
}

/// An empty library.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_new(out: *mut *mut tsk_library) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        unsafe { *out = boxed(SkillLibrary::default()) };
        tsk_status::TSK_OK
    })
}

/// Reads a library file. A missing or unreadable file gives TSK_ERR_IO; corrupt or truncated
/// JSON, another format, a newer format version (of the library or of any skill in it) or
/// inconsistent skill content give TSK_ERR_SKILL_FILE, with the reason in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_load(path: *const c_char, out: *mut *mut tsk_library) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let path = match unsafe { c_str(path) } {
            Ok(p) => p,
            Err(e) => return e,
        };
        match SkillLibrary::load(Path::new(path)) {
            Ok(lib) => {
                unsafe { *out = boxed(lib) };
                tsk_status::TSK_OK
            }
            Err(e) => {
                let status = skill_error(e.clone());
                if status == tsk_status::TSK_ERR_SKILL_FILE {
                    set_last_error(format!("{path}: {e}"));
                }
                status
            }
        }
    })
}

/// Writes the library to `path` (temporary file + rename: an existing file is never left
/// half-written). Failures give TSK_ERR_IO.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_save(library: *const tsk_library, path: *const c_char) -> tsk_status {
    guard(|| {
        if library.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let path = match unsafe { c_str(path) } {
            Ok(p) => p,
            Err(e) => return e,
        };
        match unsafe { &(*library).inner }.save(Path::new(path)) {
            Ok(()) => tsk_status::TSK_OK,
            Err(e) => skill_error(e),
        }
    })
}

/// Releases a library. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_free(library: *mut tsk_library) {
    unsafe { crate::free_handle(library) }
}

/// Number of skills.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_count(library: *const tsk_library, count: *mut usize) -> tsk_status {
    guard(|| {
        if library.is_null() || count.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        unsafe { *count = (*library).inner.skills.len() };
        tsk_status::TSK_OK
    })
}

/// The name of skill `index` (0 … count − 1, names in byte order) into `buf` (NUL-terminated,
/// truncated to `len` bytes); `*written` (may be NULL) receives the full length without the NUL,
/// so `*written >= len` means the name was truncated. With `buf` NULL and `len` 0 only the
/// length is stored (`written` is then required); a non-NULL `buf` with `len` 0 gives
/// TSK_ERR_SIZE_MISMATCH. An index out of range gives TSK_ERR_INVALID_PARAMETER.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_name(library: *const tsk_library, index: usize, buf: *mut c_char, len: usize, written: *mut usize) -> tsk_status {
    guard(|| {
        if library.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        match unsafe { &(*library).inner }.skills.keys().nth(index) {
            Some(name) => unsafe { copy_str(name, buf, len, written) },
            None => tsk_status::TSK_ERR_INVALID_PARAMETER,
        }
    })
}

/// A copy of the skill named `name` as a new tsk_skill (free it with tsk_skill_free); an unknown
/// name gives TSK_ERR_SKILL_NOT_FOUND.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_get(library: *const tsk_library, name: *const c_char, out: *mut *mut tsk_skill) -> tsk_status {
    guard(|| {
        if library.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let name = match unsafe { c_str(name) } {
            Ok(n) => n,
            Err(e) => return e,
        };
        match unsafe { &(*library).inner }.get(name) {
            Some(s) => {
                unsafe { *out = new_skill(s.clone()) };
                tsk_status::TSK_OK
            }
            None => fail(tsk_status::TSK_ERR_SKILL_NOT_FOUND, format!("no skill named `{name}` in the library")),
        }
    })
}

/// Adds a copy of `skill` under `name` (NULL: the skill's own name; the stored copy takes that
/// name), replacing a skill of the same name. An empty name gives TSK_ERR_INVALID_PARAMETER.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_insert(library: *mut tsk_library, skill: *const tsk_skill, name: *const c_char) -> tsk_status {
    guard(|| {
        if library.is_null() || skill.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let mut s = unsafe { (*skill).inner.clone() };
        if !name.is_null() {
            match unsafe { c_str(name) } {
                Ok(n) => s.name = n.to_string(),
                Err(e) => return e,
            }
        }
        if s.name.is_empty() {
            return fail(tsk_status::TSK_ERR_INVALID_PARAMETER, "a library skill needs a non-empty name");
        }
        unsafe { (*library).inner.insert(s) };
        tsk_status::TSK_OK
    })
}

/// Removes the skill named `name`; an unknown name gives TSK_ERR_SKILL_NOT_FOUND.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_remove(library: *mut tsk_library, name: *const c_char) -> tsk_status {
    guard(|| {
        if library.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let name = match unsafe { c_str(name) } {
            Ok(n) => n,
            Err(e) => return e,
        };
        match unsafe { (*library).inner.skills.remove(name) } {
            Some(_) => tsk_status::TSK_OK,
            None => fail(tsk_status::TSK_ERR_SKILL_NOT_FOUND, format!("no skill named `{name}` in the library")),
        }
    })
}

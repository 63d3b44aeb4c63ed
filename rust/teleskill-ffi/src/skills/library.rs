//! The skill library over the C ABI: many named skills in one versioned JSON file
//! (`teleskill-skill-library`, version 1; see teleskill-skills `library`).

use crate::boundary::{copy_str, fail_with, guard, Handle};
use crate::errors::skill_error;
use super::skill::{new_skill, tsk_skill};
use crate::{set_last_error, tsk_status};

impl_handle!(tsk_library);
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
    tsk_library { inner }.into_raw()
}

/// An empty library.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_new(out: *mut *mut tsk_library) -> tsk_status {
    guard(|| {
        try_out!(out).write(boxed(SkillLibrary::default()));
        Ok(())
    })
}

/// Reads a library file. A missing or unreadable file gives TSK_ERR_IO; corrupt or truncated
/// JSON, another format, a newer format version (of the library or of any skill in it) or
/// inconsistent skill content give TSK_ERR_SKILL_FILE, with the reason in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_load(path: *const c_char, out: *mut *mut tsk_library) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        let path = try_str!(path);
        let lib = SkillLibrary::load(Path::new(path)).map_err(|e| {
            let status = skill_error(e.clone());
            if status == tsk_status::TSK_ERR_SKILL_FILE {
                set_last_error(format!("{path}: {e}"));
            }
            status
        })?;
        out.write(boxed(lib));
        Ok(())
    })
}

/// Writes the library to `path` (temporary file + rename: an existing file is never left
/// half-written). Failures give TSK_ERR_IO.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_save(library: *const tsk_library, path: *const c_char) -> tsk_status {
    guard(|| {
        let l = try_ref!(library);
        let path = try_str!(path);
        l.inner.save(Path::new(path)).map_err(skill_error)
    })
}

/// Releases a library. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_free(library: *mut tsk_library) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_library_new / _load).
    unsafe { tsk_library::free(library) }
}

/// Number of skills.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_count(library: *const tsk_library, count: *mut usize) -> tsk_status {
    guard(|| {
        require!(library, count);
        try_out!(count).write(try_ref!(library).inner.skills.len());
        Ok(())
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
        let name = try_ref!(library).inner.skills.keys().nth(index).ok_or(tsk_status::TSK_ERR_INVALID_PARAMETER)?;
        // SAFETY: forwarded ABI contract (`buf` holds `len` bytes, `written` one size_t).
        unsafe { copy_str(name, buf, len, written) }
    })
}

/// A copy of the skill named `name` as a new tsk_skill (free it with tsk_skill_free); an unknown
/// name gives TSK_ERR_SKILL_NOT_FOUND.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_get(library: *const tsk_library, name: *const c_char, out: *mut *mut tsk_skill) -> tsk_status {
    guard(|| {
        require!(library, out);
        let name = try_str!(name);
        let s = try_ref!(library).inner.get(name).map_or_else(|| fail_with(tsk_status::TSK_ERR_SKILL_NOT_FOUND, format!("no skill named `{name}` in the library")), Ok)?;
        try_out!(out).write(new_skill(s.clone()));
        Ok(())
    })
}

/// Adds a copy of `skill` under `name` (NULL: the skill's own name; the stored copy takes that
/// name), replacing a skill of the same name. An empty name gives TSK_ERR_INVALID_PARAMETER.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_insert(library: *mut tsk_library, skill: *const tsk_skill, name: *const c_char) -> tsk_status {
    guard(|| {
        require!(library, skill);
        let mut s = try_ref!(skill).inner.clone();
        if !name.is_null() {
            s.name = try_str!(name).to_string();
        }
        if s.name.is_empty() {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, "a library skill needs a non-empty name");
        }
        try_mut!(library).inner.insert(s);
        Ok(())
    })
}

/// Removes the skill named `name`; an unknown name gives TSK_ERR_SKILL_NOT_FOUND.
#[no_mangle]
pub unsafe extern "C" fn tsk_library_remove(library: *mut tsk_library, name: *const c_char) -> tsk_status {
    guard(|| {
        let l = try_mut!(library);
        let name = try_str!(name);
        match l.inner.skills.remove(name) {
            Some(_) => Ok(()),
            None => fail_with(tsk_status::TSK_ERR_SKILL_NOT_FOUND, format!("no skill named `{name}` in the library")),
        }
    })
}

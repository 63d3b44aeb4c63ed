//! Skill sequencing over the C ABI (thesis §5.3.1, eqs. 5.12–5.13; Saveriano, Franzel & Lee 2019,
//! first merging method): primitives run one after the other, each starting at the previous
//! one's pose, velocity and angular velocity.

use crate::skills::{checked_pose, dmp_config_from, fail, output_from, skill_error, tsk_dmp_config, tsk_dmp_output, tsk_skill};
use crate::{f64_slice, guard, tsk_status};
use teleskill_skills::cartesian::{CartesianModel, CartesianOutput, DmpConfig, Pose};
use teleskill_skills::sequence::{Sequence, SequenceItem, SequenceStatus};

/// One primitive of a sequence: which skill (index into the `skills` array given to
/// tsk_sequence_new; a skill may appear in several items) and its goal pose
/// x, y, z [m], qw, qx, qy, qz (unit quaternion, base frame).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_sequence_item {
    pub skill: usize,
    pub goal: [f64; 7],
}

/// A sequence of primitives with continuity at the junctions. It owns copies of the skills it
/// was built from (they may be freed afterwards) and one rollout state per item, so stepping,
/// including the switch to the next item, allocates nothing. Thread safety: not thread-safe (one
/// thread steps it). Ownership: made by tsk_sequence_new, released by tsk_sequence_free.
pub struct tsk_sequence {
    models: Vec<CartesianModel>,
    items: Vec<SequenceItem>,
    config: DmpConfig,
    inner: Sequence,
    output: CartesianOutput,
}

/// `*status` of tsk_sequence_step: an item is running.
pub const TSK_SEQUENCE_RUNNING: i32 = 0;
/// `*status` of tsk_sequence_step: the last item has reached its demonstrated end (stepping
/// further keeps converging to its goal).
pub const TSK_SEQUENCE_FINISHED: i32 = 1;
/// `*status` of tsk_sequence_step: a non-finite state; nothing advanced, `*output` not written.
pub const TSK_SEQUENCE_NON_FINITE: i32 = -1;

fn sequence_status(s: SequenceStatus) -> i32 {
    match s {
        SequenceStatus::Working => TSK_SEQUENCE_RUNNING,
        SequenceStatus::Finished => TSK_SEQUENCE_FINISHED,
        SequenceStatus::NonFinite => TSK_SEQUENCE_NON_FINITE,
    }
}

fn start_output(start: &Pose) -> CartesianOutput {
    CartesianOutput { position: start.position, orientation: start.orientation, ..CartesianOutput::default() }
}

/// Builds a sequence over `n_items` items referring to `n_skills` skills (none of either gives
/// TSK_ERR_SIZE_MISMATCH), starting at rest
/// at `start` (7 doubles, unit quaternion) with the rollout settings `config` (the duration field
/// is ignored: each item runs for its own skill's demonstrated duration). Every goal is checked
/// here: a bad skill index gives TSK_ERR_INVALID_PARAMETER, NaN TSK_ERR_NON_FINITE, a non-unit
/// quaternion TSK_ERR_SKILL_CONFIG (the item is named in tsk_last_error_message).
#[no_mangle]
pub unsafe extern "C" fn tsk_sequence_new(
    skills: *const *const tsk_skill,
    n_skills: usize,
    items: *const tsk_sequence_item,
    n_items: usize,
    start: *const f64,
    config: *const tsk_dmp_config,
    out: *mut *mut tsk_sequence,
) -> tsk_status {
    guard(|| {
        if skills.is_null() || items.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        if n_skills == 0 || n_items == 0 {
            return fail(tsk_status::TSK_ERR_SIZE_MISMATCH, "a sequence needs at least one skill and one item");
        }
        let mut config = match unsafe { dmp_config_from(config) } {
            Ok(c) => c,
            Err(e) => return e,
        };
        config.duration = None;
        let start = match unsafe { f64_slice(start, 7) }.and_then(|s| checked_pose("start", s)) {
            Ok(p) => p,
            Err(e) => return e,
        };
        // SAFETY: the caller guarantees `n_skills` pointers and `n_items` items.
        let (skill_ptrs, c_items) = match unsafe { (crate::caller_slice(skills, n_skills), crate::caller_slice(items, n_items)) } {
            (Ok(a), Ok(b)) => (a, b),
            (Err(e), _) | (_, Err(e)) => return e,
        };
        if skill_ptrs.iter().any(|p| p.is_null()) {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let mut seq_items = Vec::new(); // grows with what is read: no reservation from a caller count
        for (k, it) in c_items.iter().enumerate() {
            if it.skill >= n_skills {
                return fail(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("item {k}: skill index {} but {n_skills} skills", it.skill));
            }
            match checked_pose(&format!("item {k} goal"), &it.goal) {
                Ok(goal) => seq_items.push(SequenceItem { model: it.skill, goal }),
                Err(e) => return e,
            }
        }
        let models: Vec<CartesianModel> = skill_ptrs.iter().map(|p| unsafe { (**p).inner.model.clone() }).collect();
        match Sequence::new(&models, &seq_items, &start, &config) {
            Ok(inner) => {
                let h = tsk_sequence { models, items: seq_items, config, inner, output: start_output(&start) };
                unsafe { *out = crate::into_handle(h) };
                tsk_status::TSK_OK
            }
            Err(e) => skill_error(e),
        }
    })
}

/// Releases a sequence. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_sequence_free(sequence: *mut tsk_sequence) {
    unsafe { crate::free_handle(sequence) }
}

/// Advances the running item one control period; when it reaches its demonstrated end the next
/// item starts from its pose, velocity and angular velocity (eqs. 5.12–5.13). `*output`
/// receives the reference, `*status` TSK_SEQUENCE_RUNNING, TSK_SEQUENCE_FINISHED (the last item
/// has reached its end; stepping further keeps converging to its goal) or TSK_SEQUENCE_NON_FINITE
/// (non-finite state: nothing advanced, `*output` not written); `*current` (may be NULL) the
/// index of the item now running. Allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_sequence_step(sequence: *mut tsk_sequence, output: *mut tsk_dmp_output, status: *mut i32, current: *mut usize) -> tsk_status {
    guard(|| {
        if sequence.is_null() || output.is_null() || status.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let h = unsafe { &mut *sequence };
        let mut o = h.output;
        let s = h.inner.step(&h.models, &mut o);
        unsafe { *status = sequence_status(s) };
        if s != SequenceStatus::NonFinite {
            h.output = o;
            unsafe { *output = output_from(&o) };
        }
        if !current.is_null() {
            unsafe { *current = h.inner.current() };
        }
        tsk_status::TSK_OK
    })
}

/// Index of the item now running (0 … n_items − 1).
#[no_mangle]
pub unsafe extern "C" fn tsk_sequence_current(sequence: *const tsk_sequence, current: *mut usize) -> tsk_status {
    guard(|| {
        if sequence.is_null() || current.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        unsafe { *current = (*sequence).inner.current() };
        tsk_status::TSK_OK
    })
}

/// Starts the sequence over from its first item, at rest at `start` (7 doubles, unit
/// quaternion). Set-up call: it rebuilds the rollout states (allocates). On failure the
/// sequence is unchanged.
#[no_mangle]
pub unsafe extern "C" fn tsk_sequence_restart(sequence: *mut tsk_sequence, start: *const f64) -> tsk_status {
    guard(|| {
        if sequence.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let start = match unsafe { f64_slice(start, 7) }.and_then(|s| checked_pose("start", s)) {
            Ok(p) => p,
            Err(e) => return e,
        };
        let h = unsafe { &mut *sequence };
        match Sequence::new(&h.models, &h.items, &start, &h.config) {
            Ok(inner) => {
                h.inner = inner;
                h.output = start_output(&start);
                tsk_status::TSK_OK
            }
            Err(e) => skill_error(e),
        }
    })
}

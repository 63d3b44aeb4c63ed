//! Skill sequencing over the C ABI (thesis §5.3.1, eqs. 5.12–5.13; Saveriano, Franzel & Lee 2019,
//! first merging method): primitives run one after the other, each starting at the previous
//! one's pose, velocity and angular velocity.

use crate::boundary::{fail_with, guard, Handle};
use crate::errors::skill_error;
use super::dmp::{dmp_config_from, output_from, tsk_dmp_config, tsk_dmp_output};
use super::skill::{checked_pose, tsk_skill};
use crate::tsk_status;

impl_handle!(tsk_sequence);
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
        require!(skills, items, out);
        if n_skills == 0 || n_items == 0 {
            return fail_with(tsk_status::TSK_ERR_SIZE_MISMATCH, "a sequence needs at least one skill and one item");
        }
        // SAFETY: forwarded ABI contract (NULL or a readable tsk_dmp_config).
        let mut config = unsafe { dmp_config_from(config) }?;
        config.duration = None;
        let start = checked_pose("start", &try_array!(start; 7))?;
        let (skill_ptrs, c_items) = (try_slice!(skills, n_skills), try_slice!(items, n_items));
        ensure!(skill_ptrs.iter().all(|p| !p.is_null()), TSK_ERR_NULL_POINTER);
        let mut seq_items = Vec::new(); // grows with what is read: no reservation from a caller count
        for (k, it) in c_items.iter().enumerate() {
            if it.skill >= n_skills {
                return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("item {k}: skill index {} but {n_skills} skills", it.skill));
            }
            seq_items.push(SequenceItem { model: it.skill, goal: checked_pose(&format!("item {k} goal"), &it.goal)? });
        }
        let mut models: Vec<CartesianModel> = Vec::new();
        for &p in skill_ptrs {
            models.push(try_ref!(p).inner.model.clone());
        }
        let inner = Sequence::new(&models, &seq_items, &start, &config).map_err(skill_error)?;
        let h = tsk_sequence { models, items: seq_items, config, inner, output: start_output(&start) };
        try_out!(out).write(h.into_raw());
        Ok(())
    })
}

/// Releases a sequence. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_sequence_free(sequence: *mut tsk_sequence) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_sequence_new).
    unsafe { tsk_sequence::free(sequence) }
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
        require!(sequence, output, status);
        let h = try_mut!(sequence);
        let mut o = h.output;
        let s = h.inner.step(&h.models, &mut o);
        try_out!(status).write(sequence_status(s));
        if s != SequenceStatus::NonFinite {
            h.output = o;
            try_out!(output).write(output_from(&o));
        }
        if let Some(c) = opt_out!(current) {
            c.write(h.inner.current());
        }
        Ok(())
    })
}

/// Index of the item now running (0 … n_items − 1).
#[no_mangle]
pub unsafe extern "C" fn tsk_sequence_current(sequence: *const tsk_sequence, current: *mut usize) -> tsk_status {
    guard(|| {
        require!(sequence, current);
        try_out!(current).write(try_ref!(sequence).inner.current());
        Ok(())
    })
}

/// Starts the sequence over from its first item, at rest at `start` (7 doubles, unit
/// quaternion). Set-up call: it rebuilds the rollout states (allocates). On failure the
/// sequence is unchanged.
#[no_mangle]
pub unsafe extern "C" fn tsk_sequence_restart(sequence: *mut tsk_sequence, start: *const f64) -> tsk_status {
    guard(|| {
        require!(sequence);
        let start = checked_pose("start", &try_array!(start; 7))?;
        let h = try_mut!(sequence);
        h.inner = Sequence::new(&h.models, &h.items, &start, &h.config).map_err(skill_error)?;
        h.output = start_output(&start);
        Ok(())
    })
}

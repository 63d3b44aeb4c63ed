//! The demonstration recorder of `teleskill-teleop` over the C ABI: a buffer sized once, rows
//! pushed at the loop rate (from a rig sample or a caller-filled row), started and stopped by
//! command or by a debounced device button, written as CSV (the `teleskill dmp fit --demo`
//! columns first) or as an LCM log (`teleskill.demonstration_sample_t` per row, optionally
//! `teleskill.teleop_state_t` for the leader; `teleskill lcm log-to-csv` reads it back).

use crate::teleop_loop::tsk_teleop_sample;
use crate::boundary::{fail_with, guard, Handle};
use crate::{tsk_bool, tsk_status};
use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector6};
use std::ffi::c_char;
use teleskill_teleop::recorder::{LcmLogOptions, RecordRow, Recorder};

/// One recorded sample. Follower in the robot base, leader in the leader base.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_teleop_record_row {
    /// Loop time [s] (files start at 0 at the first row).
    pub time: f64,
    /// Follower tool position [m], orientation (w x y z, non-zero; normalised here), twist
    /// [m/s, rad/s], wrench of the environment on the follower [N, N·m].
    pub follower_position: [f64; 3],
    pub follower_orientation: [f64; 4],
    pub follower_twist: [f64; 6],
    pub follower_wrench: [f64; 6],
    /// Leader position [m], orientation (w x y z), velocity [m/s], device force [N].
    pub leader_position: [f64; 3],
    pub leader_orientation: [f64; 4],
    pub leader_velocity: [f64; 3],
    pub leader_force: [f64; 3],
}

/// A demonstration recorder. Ownership: `tsk_teleop_recorder_new`, released by
/// `tsk_teleop_recorder_free`. Not thread-safe (one thread, or lock). `_push*`, `_button`,
/// `_start`, `_stop` allocate nothing; the `_write_*` calls do (call them after stopping).
pub struct tsk_teleop_recorder {
    inner: Recorder,
}

impl_handle!(tsk_teleop_recorder);

fn quaternion(q: &[f64; 4]) -> Option<UnitQuaternion<f64>> {
    let q = Quaternion::new(q[0], q[1], q[2], q[3]);
    let n = q.norm();
    (n.is_finite() && n > 1e-12).then(|| UnitQuaternion::from_quaternion(q))
}

/// A recorder holding at most `capacity` rows (1 ..= 10 000 000; e.g. 120 000 = 2 min at
/// 1 kHz). TSK_ERR_INVALID_PARAMETER outside that range (nothing is allocated then).
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_recorder_new(capacity: usize, out: *mut *mut tsk_teleop_recorder) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        match Recorder::new(capacity) {
            Ok(r) => out.write(tsk_teleop_recorder { inner: r }.into_raw()),
            Err(e) => return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, e),
        }
        Ok(())
    })
}

/// Releases a recorder. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_recorder_free(recorder: *mut tsk_teleop_recorder) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_teleop_recorder_new).
    unsafe { tsk_teleop_recorder::free(recorder) }
}

/// Starts a new recording (the previous rows are discarded).
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_recorder_start(recorder: *mut tsk_teleop_recorder) -> tsk_status {
    guard(|| {
        try_mut!(recorder).inner.start();
        Ok(())
    })
}

/// Stops recording (the rows are kept until the next start).
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_recorder_stop(recorder: *mut tsk_teleop_recorder) -> tsk_status {
    guard(|| {
        try_mut!(recorder).inner.stop();
        Ok(())
    })
}

/// Feeds the record button's state at loop time `now` [s]: a press (released → pressed)
/// toggles recording unless it follows the last toggle by less than the 50 ms debounce.
/// TSK_ERR_NON_FINITE for a non-finite `now`.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_recorder_button(recorder: *mut tsk_teleop_recorder, pressed: tsk_bool, now: f64) -> tsk_status {
    guard(|| {
        let r = &mut try_mut!(recorder).inner;
        ensure!(now.is_finite(), TSK_ERR_NON_FINITE);
        r.button(pressed != 0, now);
        Ok(())
    })
}

/// Writes whether the recorder is recording, the rows held and the rows refused (buffer
/// full or non-finite) since the last start. Any output pointer may be NULL.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_recorder_status(recorder: *const tsk_teleop_recorder, recording: *mut bool, rows: *mut usize, dropped: *mut u64) -> tsk_status {
    guard(|| {
        let r = &try_ref!(recorder).inner;
        if let Some(p) = opt_out!(recording) {
            p.write(r.is_recording());
        }
        if let Some(p) = opt_out!(rows) {
            p.write(r.rows().len());
        }
        if let Some(p) = opt_out!(dropped) {
            p.write(r.dropped);
        }
        Ok(())
    })
}

/// Stores `row` while recording; `*stored` (may be NULL) says whether it was kept (false when
/// not recording or the buffer is full). TSK_ERR_NON_FINITE for a non-finite value or a zero
/// quaternion: the row is not stored (a non-finite one counts as dropped while recording).
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_recorder_push(recorder: *mut tsk_teleop_recorder, row: *const tsk_teleop_record_row, stored: *mut bool) -> tsk_status {
    guard(|| {
        require!(recorder, row);
        let c = *try_ref!(row); // copied before the recorder is borrowed
        let r = &mut try_mut!(recorder).inner;
        let (Some(qf), Some(ql)) = (quaternion(&c.follower_orientation), quaternion(&c.leader_orientation)) else {
            return Err(tsk_status::TSK_ERR_NON_FINITE);
        };
        let rr = RecordRow {
            time: c.time,
            follower_position: Vector3::from(c.follower_position),
            follower_orientation: qf,
            follower_twist: Vector6::from(c.follower_twist),
            follower_wrench: Vector6::from(c.follower_wrench),
            leader_position: Vector3::from(c.leader_position),
            leader_orientation: ql,
            leader_velocity: Vector3::from(c.leader_velocity),
            leader_force: Vector3::from(c.leader_force),
        };
        let finite = [c.time].iter().chain(&c.follower_position).chain(&c.follower_twist).chain(&c.follower_wrench).chain(&c.leader_position).chain(&c.leader_velocity).chain(&c.leader_force).all(|v| v.is_finite());
        let ok = r.push(&rr); // a non-finite row is refused (and counted as dropped) by the recorder
        ensure!(finite, TSK_ERR_NON_FINITE);
        if let Some(p) = opt_out!(stored) {
            p.write(ok);
        }
        Ok(())
    })
}

/// Stores one tick of the simulated rig (`tsk_teleop_rig_step`'s sample) while recording;
/// `*stored` as in `tsk_teleop_recorder_push`.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_recorder_push_sample(recorder: *mut tsk_teleop_recorder, sample: *const tsk_teleop_sample, stored: *mut bool) -> tsk_status {
    guard(|| {
        let s = try_ref!(sample);
        let row = tsk_teleop_record_row {
            time: s.time,
            follower_position: s.follower_position,
            follower_orientation: s.follower_orientation,
            follower_twist: s.follower_twist,
            follower_wrench: s.wrench,
            leader_position: s.stylus,
            leader_orientation: [1.0, 0.0, 0.0, 0.0],
            leader_velocity: s.stylus_velocity,
            leader_force: s.device_force,
        };
        // SAFETY: forwarded ABI contract; `row` is a local.
        let st = unsafe { tsk_teleop_recorder_push(recorder, &row, stored) };
        if st != tsk_status::TSK_OK {
            return Err(st);
        }
        Ok(())
    })
}

/// Writes the rows as CSV to `path` (UTF-8; written to `path.part`, then renamed): header
/// `t,x,y,z,qw,qx,qy,qz,vx,…,leader_fz`, time from 0, quaternions sign-continuous.
/// TSK_ERR_IO when the file cannot be written.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_recorder_write_csv(recorder: *const tsk_teleop_recorder, path: *const c_char) -> tsk_status {
    guard(|| {
        let r = &try_ref!(recorder).inner;
        let path = try_str!(path);
        let tmp = format!("{path}.part");
        let res = std::fs::File::create(&tmp).and_then(|f| r.write_csv(std::io::BufWriter::new(f))).and_then(|_| std::fs::rename(&tmp, path));
        if let Err(e) = res {
            let _ = std::fs::remove_file(&tmp);
            return fail_with(tsk_status::TSK_ERR_IO, format!("{path}: {e}"));
        }
        Ok(())
    })
}

/// Writes the rows as an LCM log to `path` through liblcm's eventlog: one
/// `teleskill.demonstration_sample_t` per row on `channel` (demo_id `demo_id`, `utime` =
/// `start_utime` [µs] + the row's time), and, when `leader_channel` is not NULL, one
/// `teleskill.teleop_state_t` per row on it. `*events` (may be NULL) receives the number of
/// events written. TSK_ERR_INVALID_PARAMETER for an empty channel name, TSK_ERR_LCM when the
/// log cannot be written.
#[no_mangle]
pub unsafe extern "C" fn tsk_teleop_recorder_write_lcm_log(
    recorder: *const tsk_teleop_recorder,
    path: *const c_char,
    channel: *const c_char,
    leader_channel: *const c_char,
    demo_id: i32,
    start_utime: i64,
    events: *mut usize,
) -> tsk_status {
    guard(|| {
        let r = &try_ref!(recorder).inner;
        let path = try_str!(path);
        let channel = try_str!(channel);
        let leader = if leader_channel.is_null() { None } else { Some(try_str!(leader_channel)) };
        if channel.is_empty() || leader.is_some_and(str::is_empty) {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, "recorder LCM log: empty channel name");
        }
        match r.write_lcm_log(path, &LcmLogOptions { channel, leader_channel: leader, demo_id, start_utime }) {
            Ok(n) => {
                if let Some(p) = opt_out!(events) {
                    p.write(n);
                }
                Ok(())
            }
            Err(e) => fail_with(tsk_status::TSK_ERR_LCM, format!("{path}: {e}")),
        }
    })
}

//! LCM for teleoperation and the robot loop through the C ABI:
//! - `tsk_lcm_teleop_subscriber`: the newest valid `teleop_state_t` (leader pose, twist, buttons,
//!   clutch, force feedback, mode) on one channel and how stale it is — its age by the sender's
//!   clock (now − utime) and by this machine's monotonic clock since it arrived (immune to clock
//!   offsets between the leader's and the robot's computers);
//! - `tsk_lcm_robot_publisher`: the loop core's per-cycle messages (`robot_state_t`,
//!   `controller_status_t` with the step's measured compute time, `wrench_t`) from a
//!   `tsk_robot_state` and the `tsk_robot_output` of `tsk_robot_step`, queued without allocating
//!   and published by a thread of its own (crate `teleskill-robot`, `lcm_out`).
//!
//! Transport is liblcm's own (crate `teleskill-lcm`), so any LCM peer reads and writes these.

use crate::boundary::{fail_with, guard, Handle};
use crate::errors::lcm_error;
use crate::lcm::{channel_ok, flush_slots, opt_url, pump};
use crate::{set_last_error, tsk_bool, tsk_lcm_stats, tsk_robot_output, tsk_robot_state, tsk_status, TSK_LCM_MAX_QUEUE, TSK_LCM_MAX_TIMEOUT_MS};
use std::ffi::c_char;
use std::sync::{Arc, Mutex};
use std::time::Instant;
use teleskill_lcm::{DecodeError, Lcm, SlotPublisher, TeleopState};
use teleskill_robot::lcm_out::{CycleReport, LcmOutput};
use teleskill_robot::{ModeKind, Phase, RobotState};

/// A leader-device state received over LCM (`teleop_state_t`; fields as in lcm_types/).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_lcm_teleop_state {
    /// Time the device was sampled, since the Unix epoch [µs].
    pub utime: i64,
    /// Leader tool position in the leader's base frame [m].
    pub leader_position: [f64; 3],
    /// Leader tool orientation, quaternion w, x, y, z [-].
    pub leader_orientation: [f64; 4],
    /// Leader twist: linear then angular [m/s, rad/s].
    pub leader_twist: [f64; 6],
    /// Bitwise OR of teleop_state_t's BUTTON_* bits held down.
    pub buttons: i32,
    /// 1 while the clutch is engaged.
    pub clutch_engaged: tsk_bool,
    /// Force rendered on the leader [N].
    pub force_feedback: [f64; 3],
    /// teleop_state_t's MODE_*: 0 disabled, 1 position, 2 rate.
    pub mode: i32,
}

/// How stale the newest teleop state is.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_lcm_message_age {
    /// now − utime by the wall clock [s] (the sender's clock: includes any offset between the
    /// two computers' clocks).
    pub since_sent: f64,
    /// Time since it was received, by this machine's monotonic clock [s] (no clock offset).
    pub since_received: f64,
}

struct Inbox {
    latest: Option<(TeleopState, Instant)>,
    rejected: u64,
    last_reject: Option<String>,
}

/// Receives `teleop_state_t` on one channel. Ownership: tsk_lcm_teleop_subscriber_new, then
/// tsk_lcm_teleop_subscriber_free. Not thread-safe.
pub struct tsk_lcm_teleop_subscriber {
    lcm: Lcm,
    inbox: Arc<Mutex<Inbox>>,
    ended: bool,
}

/// Why a decoded teleop state is refused (NaN / infinity, an unknown mode).
fn teleop_invalid(t: &TeleopState) -> Option<String> {
    let finite = t.leader_position.iter().chain(&t.leader_orientation).chain(&t.leader_twist).chain(&t.force_feedback).all(|v| v.is_finite());
    if !finite {
        return Some("refused a teleop_state_t holding NaN or infinity".into());
    }
    if !(TeleopState::MODE_DISABLED..=TeleopState::MODE_RATE).contains(&t.mode) {
        return Some(format!("refused a teleop_state_t with mode {} (0 disabled, 1 position, 2 rate)", t.mode));
    }
    None
}

impl_handle!(tsk_lcm_teleop_subscriber, tsk_lcm_robot_publisher);

/// Starts liblcm on `url` (NULL: LCM_DEFAULT_URL, else LCM's default; `file:///x.lcmlog?speed=0`
/// replays a log) and subscribes to `channel` (an exact name or an LCM regular expression, at
/// most TSK_LCM_MAX_CHANNEL bytes). Errors: TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_UTF8,
/// TSK_ERR_SIZE_MISMATCH (channel length), TSK_ERR_LCM.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_teleop_subscriber_new(url: *const c_char, channel: *const c_char, out: *mut *mut tsk_lcm_teleop_subscriber) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        // SAFETY: forwarded ABI contract (NULL or a NUL-terminated URL).
        let url = unsafe { opt_url(url) }?;
        let channel = try_str!(channel);
        channel_ok(channel)?;
        let mut lcm = Lcm::new(url).map_err(lcm_error)?;
        let inbox = Arc::new(Mutex::new(Inbox { latest: None, rejected: 0, last_reject: None }));
        let ib = inbox.clone();
        let sub = lcm.subscribe_message::<TeleopState, _>(channel, move |_, msg: Result<TeleopState, DecodeError>, _| {
            let arrived = Instant::now();
            let mut ib = ib.lock().unwrap_or_else(|p| p.into_inner());
            let refused = match msg {
                Ok(t) => match teleop_invalid(&t) {
                    None => {
                        ib.latest = Some((t, arrived));
                        None
                    }
                    Some(why) => Some(why),
                },
                Err(e) => Some(format!("refused an LCM message: {e}")),
            };
            if let Some(why) = refused {
                ib.rejected += 1;
                ib.last_reject = Some(why);
            }
        });
        sub.map_err(lcm_error)?;
        out.write(tsk_lcm_teleop_subscriber { lcm, inbox, ended: false }.into_raw());
        Ok(())
    })
}

/// Frees the subscriber (NULL is a no-op).
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_teleop_subscriber_free(subscriber: *mut tsk_lcm_teleop_subscriber) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_lcm_teleop_subscriber_new).
    unsafe { tsk_lcm_teleop_subscriber::free(subscriber) }
}

/// Waits up to `timeout_ms` (0..=TSK_LCM_MAX_TIMEOUT_MS) for a message, handles what else is
/// pending (at most 1000 messages), then writes the newest valid teleop state to `*out` and how
/// stale it is to `*age` (a caller compares it with its own limit, e.g. the controller's
/// watchdog). Messages that fail to decode (another type, truncated), hold NaN/infinity or an
/// unknown mode are refused and counted (`*rejected` when not NULL; the last reason in
/// tsk_last_error_message) and never replace the newest valid state. Errors:
/// TSK_ERR_NULL_POINTER (subscriber, out, age), TSK_ERR_INVALID_PARAMETER (timeout),
/// TSK_ERR_LCM_NO_MESSAGE (no valid state yet: nothing written), TSK_ERR_LCM (liblcm stopped —
/// the end of a replayed log, or a broken transport — before any valid state arrived). After
/// liblcm stopped, polls return at once with the newest state, its age growing.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_teleop_subscriber_poll(
    subscriber: *mut tsk_lcm_teleop_subscriber,
    timeout_ms: i32,
    out: *mut tsk_lcm_teleop_state,
    age: *mut tsk_lcm_message_age,
    rejected: *mut u64,
) -> tsk_status {
    guard(|| {
        require!(subscriber, out, age);
        ensure!((0..=TSK_LCM_MAX_TIMEOUT_MS).contains(&timeout_ms), TSK_ERR_INVALID_PARAMETER);
        let sub = try_mut!(subscriber);
        pump(&mut sub.lcm, &mut sub.ended, timeout_ms);
        let mut ib = sub.inbox.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(r) = opt_out!(rejected) {
            r.write(ib.rejected);
        }
        if let Some(why) = ib.last_reject.take() {
            set_last_error(why);
        }
        let Some((t, arrived)) = ib.latest.as_ref() else {
            if sub.ended {
                return fail_with(
                    tsk_status::TSK_ERR_LCM,
                    "liblcm stopped handling messages (end of a replayed log, or a transport failure) before any valid teleop state arrived",
                );
            }
            return Err(tsk_status::TSK_ERR_LCM_NO_MESSAGE);
        };
        let c = tsk_lcm_teleop_state {
            utime: t.utime,
            leader_position: t.leader_position,
            leader_orientation: t.leader_orientation,
            leader_twist: t.leader_twist,
            buttons: t.buttons,
            clutch_engaged: t.clutch_engaged as u8,
            force_feedback: t.force_feedback,
            mode: t.mode as i32,
        };
        let a = tsk_lcm_message_age {
            since_sent: teleskill_lcm::slots::utime_now().saturating_sub(t.utime) as f64 * 1e-6,
            since_received: arrived.elapsed().as_secs_f64(),
        };
        try_out!(out).write(c);
        try_out!(age).write(a);
        Ok(())
    })
}

/// Publishes the robot loop core's per-cycle messages. Ownership: tsk_lcm_robot_publisher_new,
/// then tsk_lcm_robot_publisher_free (which publishes what is still queued).
/// tsk_lcm_robot_publisher_push is for one thread (the control loop); stats and flush may be
/// called from any thread.
pub struct tsk_lcm_robot_publisher {
    /// Only tsk_lcm_robot_publisher_push (one thread) forms a reference to it.
    inner: std::cell::UnsafeCell<LcmOutput>,
    /// The same publisher thread, for stats and flush from any thread (shared references only).
    queue: Arc<SlotPublisher>,
}

/// Starts liblcm on `url` (NULL: LCM_DEFAULT_URL, else LCM's default) and a publisher thread for
/// `<channel_prefix>ROBOT_STATE`, `<channel_prefix>CONTROLLER_STATUS` and `<channel_prefix>WRENCH`
/// (prefix may be "" but not NULL; each name at most TSK_LCM_MAX_CHANNEL bytes), with
/// `queue_capacity` message slots (1..=TSK_LCM_MAX_QUEUE; three per cycle) allocated now.
/// `period` is the controller period [s] (> 0): a step whose compute time exceeds it is a late
/// cycle, a robot-clock gap of Δt adds round(Δt / period) − 1 missed cycles. Errors:
/// TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_UTF8, TSK_ERR_SIZE_MISMATCH (capacity, channel length),
/// TSK_ERR_INVALID_PARAMETER (period), TSK_ERR_LCM.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_robot_publisher_new(url: *const c_char, channel_prefix: *const c_char, queue_capacity: usize, period: f64, out: *mut *mut tsk_lcm_robot_publisher) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        // SAFETY: forwarded ABI contract (NULL or a NUL-terminated URL).
        let url = unsafe { opt_url(url) }?;
        let prefix = try_str!(channel_prefix);
        if queue_capacity == 0 || queue_capacity > TSK_LCM_MAX_QUEUE {
            return fail_with(tsk_status::TSK_ERR_SIZE_MISMATCH, format!("queue_capacity {queue_capacity}: must be 1..={TSK_LCM_MAX_QUEUE}"));
        }
        if !(period.is_finite() && period > 0.0 && period <= 1.0) {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("period {period} s: must be in (0, 1]"));
        }
        for s in teleskill_robot::lcm_out::CHANNEL_SUFFIXES {
            channel_ok(&format!("{prefix}{s}"))?;
        }
        let o = LcmOutput::new(url, prefix, queue_capacity, period).map_err(lcm_error)?;
        let queue = o.publisher();
        out.write(tsk_lcm_robot_publisher { inner: std::cell::UnsafeCell::new(o), queue }.into_raw());
        Ok(())
    })
}

/// Publishes what is queued, stops the thread and frees the handle. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_robot_publisher_free(publisher: *mut tsk_lcm_robot_publisher) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_lcm_robot_publisher_new).
    unsafe { tsk_lcm_robot_publisher::free(publisher) }
}

fn phase_of(v: i32) -> Option<Phase> {
    Some(match v {
        0 => Phase::Idle,
        1 => Phase::Running,
        2 => Phase::CompliantStop,
        3 => Phase::Error,
        4 => Phase::Recovered,
        _ => return None,
    })
}

fn mode_of(v: i32) -> Option<ModeKind> {
    Some(match v {
        0 => ModeKind::Hold,
        1 => ModeKind::Impedance,
        2 => ModeKind::Hybrid,
        3 => ModeKind::Skill,
        4 => ModeKind::Follow,
        _ => return None,
    })
}

/// Queues one cycle: `state` as given to tsk_robot_step and the `output` it wrote. Messages:
/// - `robot_state_t`: q, dq, tau_J, O_T_EE, O_F_ext_hat_K from `state`; tau_j_d = `output->tau`
///   (the torque sent); q_d and tau_ext_hat NaN (not known to the loop core); controller_mode
///   from phase and mode; status_code = `output->controller_status`; safety bits mapped;
/// - `controller_status_t`: cycles, late and missed cycles, saturated / rate-limited cycles,
///   dropped messages, compute_time_last/max = `output->compute_ns` (the step's monotonic-clock
///   compute time) [s];
/// - `wrench_t` (frame "base"): raw = filtered = O_F_ext_hat_K, covariance NaN.
///
/// `utime` [µs since the Unix epoch] stamps all three; 0 takes the wall clock. Never blocks,
/// never allocates. Returns TSK_OK, TSK_ERR_LCM_QUEUE_FULL (some dropped, counted),
/// TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_PARAMETER (phase or mode not a TSK_ROBOT_* value).
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_robot_publisher_push(publisher: *mut tsk_lcm_robot_publisher, utime: i64, state: *const tsk_robot_state, output: *const tsk_robot_output) -> tsk_status {
    guard(|| {
        require!(publisher, state, output);
        let (s, o) = (*try_ref!(state), *try_ref!(output)); // copied out first
        let (Some(phase), Some(mode)) = (phase_of(o.phase), mode_of(o.mode)) else {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("phase {} / mode {}: not TSK_ROBOT_* values", o.phase, o.mode));
        };
        let rs = RobotState { time: s.time, q: s.q, dq: s.dq, tau_j: s.tau_J, tau_j_d: s.tau_J_d, o_t_ee: s.O_T_EE, o_f_ext_hat_k: s.O_F_ext_hat_K };
        let report = CycleReport { tau: o.tau, phase, mode, controller_status: o.controller_status, safety_flags: o.safety_flags, compute_ns: o.compute_ns };
        let h = try_ref!(publisher);
        // SAFETY: one pushing thread by contract; stats and flush use `queue`, never `inner`.
        let p = unsafe { &mut *h.inner.get() };
        p.set_utime(if utime == 0 { None } else { Some(utime) });
        ensure!(p.publish(&rs, &report), TSK_ERR_LCM_QUEUE_FULL);
        Ok(())
    })
}

/// Copies the publisher's counters (messages) into `*out`. Thread-safe, allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_robot_publisher_stats(publisher: *const tsk_lcm_robot_publisher, out: *mut tsk_lcm_stats) -> tsk_status {
    guard(|| {
        require!(publisher, out);
        try_out!(out).write(try_ref!(publisher).queue.stats().into());
        Ok(())
    })
}

/// Waits until every queued message was handed to liblcm, at most `timeout_ms`
/// (0..=TSK_LCM_MAX_TIMEOUT_MS). Not for the control loop. Errors: TSK_ERR_NULL_POINTER,
/// TSK_ERR_INVALID_PARAMETER, TSK_ERR_LCM_TIMEOUT.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_robot_publisher_flush(publisher: *const tsk_lcm_robot_publisher, timeout_ms: i32) -> tsk_status {
    guard(|| {
        require!(publisher);
        flush_slots(&try_ref!(publisher).queue, timeout_ms)
    })
}

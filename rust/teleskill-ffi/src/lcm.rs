//! LCM through the C ABI: a publisher that turns one controller step into `robot_state_t`,
//! `controller_status_t` and `wrench_t` messages (encoded on the calling thread into
//! preallocated buffers, handed to a publisher thread through lock-free queues), a subscriber
//! for `cartesian_target_t` that reports the age of the newest target, and liblcm event-log
//! files (write an encoded message, read the next event into caller buffers).
//!
//! Transport and log format are liblcm's own (crate `teleskill-lcm`, bound with bindgen), so
//! any LCM peer (lcm-logger, lcm-spy, Python `lcm`, lcm-gen C/C++ types) reads what this
//! publishes. URLs are liblcm's: `udpm://239.255.76.67:7667?ttl=0`, `file:///path.lcmlog?mode=w`,
//! or NULL for `LCM_DEFAULT_URL` (else LCM's default).

use crate::control::{tsk_control_input, tsk_control_output, tsk_controller, tsk_controller_counters, tsk_controller_counters_get, TSK_MODE_HYBRID, TSK_MODE_IMPEDANCE};
use crate::control::{TSK_SAFETY_CONTACT_FORCE, TSK_SAFETY_JOINT_LIMIT, TSK_SAFETY_NON_FINITE, TSK_SAFETY_RATE_LIMITED, TSK_SAFETY_SATURATED, TSK_SAFETY_STALE_TARGET};
use crate::boundary::{fail_with, guard, AbiResult, Handle};
use crate::errors::lcm_error;
use crate::{set_last_error, tsk_status};
use std::cell::UnsafeCell;
use std::ffi::{c_char, CString};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use teleskill_lcm::{CartesianTarget, ControllerStatus, Lcm, Log, LogEvent, RobotState, SlotPublisher, Wrench};

/// Longest channel name LCM accepts (`LCM_MAX_CHANNEL_NAME_LENGTH` in lcm.h), without the NUL.
pub const TSK_LCM_MAX_CHANNEL: usize = 63;
/// Largest `queue_capacity` of tsk_lcm_publisher_new (messages; each slot holds 1 KiB).
pub const TSK_LCM_MAX_QUEUE: usize = 1 << 16;
/// Largest message tsk_lcm_log_write accepts [bytes] (bounds what a reader has to allocate).
pub const TSK_LCM_MAX_MESSAGE: usize = 64 << 20;
/// Largest timeout of the waiting calls [ms].
pub const TSK_LCM_MAX_TIMEOUT_MS: i32 = 60_000;

/// Channel suffixes of tsk_lcm_publisher (appended to the prefix given at construction).
const SUFFIXES: [&str; 3] = ["ROBOT_STATE", "CONTROLLER_STATUS", "WRENCH"];
/// Counters of a tsk_lcm_publisher (messages, not controller steps: one step makes three).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_lcm_stats {
    /// Accepted into the queue.
    pub queued: u64,
    /// Handed to liblcm and published.
    pub published: u64,
    /// Dropped because the queue was full.
    pub dropped: u64,
    /// liblcm refused to publish them.
    pub failed: u64,
}

/// Publishes controller steps over LCM from a thread of its own. Ownership:
/// tsk_lcm_publisher_new, then tsk_lcm_publisher_free (which publishes what is still queued).
/// tsk_lcm_publisher_push_control is for one thread (the control loop); stats and flush may be
/// called from any thread.
pub struct tsk_lcm_publisher {
    /// The slot queues and the publisher thread (teleskill-lcm's SlotPublisher: messages encoded
    /// into preallocated 1 KiB slots on the calling thread, published by its own thread).
    queue: SlotPublisher,
    /// The control thread's message buffers. Only tsk_lcm_publisher_push_control (one thread)
    /// touches them; stats/flush from other threads read only the queue's counters, so no `&mut`
    /// to the whole handle is ever formed while they run.
    scratch: UnsafeCell<Scratch>,
}

struct Scratch {
    state: RobotState,
    status: ControllerStatus,
    wrench: Wrench,
    cycles: i64,
    saturated: i64,
    rate_limited: i64,
}

pub(crate) fn channel_ok(name: &str) -> Result<(), tsk_status> {
    if name.is_empty() || name.len() > TSK_LCM_MAX_CHANNEL {
        set_last_error(format!("LCM channel '{name}': length {} (1..={TSK_LCM_MAX_CHANNEL} bytes)", name.len()));
        return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
    }
    Ok(())
}

/// Borrows an optional URL (NULL: LCM_DEFAULT_URL or LCM's default).
pub(crate) unsafe fn opt_url<'a>(url: *const c_char) -> AbiResult<Option<&'a str>> {
    Ok(if url.is_null() { None } else { Some(try_str!(url)) })
}

impl_handle!(tsk_lcm_publisher, tsk_lcm_target_subscriber, tsk_lcm_log);

/// Starts liblcm on `url` (NULL: `LCM_DEFAULT_URL`, else LCM's default) and a publisher thread.
/// Channels are `<channel_prefix>ROBOT_STATE`, `<channel_prefix>CONTROLLER_STATUS` and
/// `<channel_prefix>WRENCH` (prefix may be "" but not NULL; each name at most
/// TSK_LCM_MAX_CHANNEL bytes). `queue_capacity` messages (1..=TSK_LCM_MAX_QUEUE) are allocated
/// now, once. Errors: TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_UTF8, TSK_ERR_SIZE_MISMATCH (capacity
/// or channel length), TSK_ERR_LCM (liblcm could not start: for udpm:// usually no multicast
/// route, see `teleskill lcm doctor`).
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_publisher_new(url: *const c_char, channel_prefix: *const c_char, queue_capacity: usize, out: *mut *mut tsk_lcm_publisher) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        // SAFETY: forwarded ABI contract (NULL or a NUL-terminated URL).
        let url = unsafe { opt_url(url) }?;
        let prefix = try_str!(channel_prefix);
        if queue_capacity == 0 || queue_capacity > TSK_LCM_MAX_QUEUE {
            return fail_with(tsk_status::TSK_ERR_SIZE_MISMATCH, format!("queue_capacity {queue_capacity}: must be 1..={TSK_LCM_MAX_QUEUE}"));
        }
        let mut names = Vec::with_capacity(SUFFIXES.len());
        for s in SUFFIXES {
            let name = format!("{prefix}{s}");
            channel_ok(&name)?;
            names.push(CString::new(name).map_err(|_| tsk_status::TSK_ERR_INVALID_PARAMETER)?);
        }
        let names: Vec<&str> = names.iter().map(|n| n.to_str().unwrap_or_default()).collect();
        let queue = SlotPublisher::spawn(url, &names, queue_capacity).map_err(lcm_error)?;
        let wrench = Wrench { frame_id: "base".into(), ..Default::default() };
        let p = tsk_lcm_publisher {
            queue,
            scratch: UnsafeCell::new(Scratch {
                state: RobotState::default(),
                status: ControllerStatus::default(),
                wrench,
                cycles: 0,
                saturated: 0,
                rate_limited: 0,
            }),
        };
        out.write(p.into_raw());
        Ok(())
    })
}

/// Publishes what is queued, stops the thread and frees the handle. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_publisher_free(publisher: *mut tsk_lcm_publisher) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_lcm_publisher_new / _open_*).
    unsafe { tsk_lcm_publisher::free(publisher) }
}

/// Homogeneous 4×4 pose, column-major (libfranka's O_T_EE layout), of position p and unit
/// quaternion q = (w, x, y, z): the standard rotation matrix of a unit quaternion
/// (Siciliano et al., Robotics, eq. 2.33), normalised first.
fn pose_column_major(p: &[f64; 3], q: &[f64; 4]) -> [f64; 16] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let (w, x, y, z) = if n > 0.0 && n.is_finite() { (q[0] / n, q[1] / n, q[2] / n, q[3] / n) } else { (f64::NAN, f64::NAN, f64::NAN, f64::NAN) };
    let r = [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ];
    let mut t = [0.0; 16];
    for c in 0..3 {
        for (row, rr) in r.iter().enumerate() {
            t[c * 4 + row] = rr[c];
        }
    }
    t[12] = p[0];
    t[13] = p[1];
    t[14] = p[2];
    t[15] = 1.0;
    t
}

/// robot_state_t's SAFETY_* bits from the controller's TSK_SAFETY_* bits.
fn safety_bits(tsk: u32) -> i32 {
    let map = [
        (TSK_SAFETY_JOINT_LIMIT, RobotState::SAFETY_JOINT_LIMIT_REPULSION),
        (TSK_SAFETY_SATURATED, RobotState::SAFETY_TORQUE_SATURATED),
        (TSK_SAFETY_RATE_LIMITED, RobotState::SAFETY_TORQUE_RATE_LIMITED),
        (TSK_SAFETY_STALE_TARGET, RobotState::SAFETY_WATCHDOG_EXPIRED),
        (TSK_SAFETY_CONTACT_FORCE, RobotState::SAFETY_FORCE_LIMITED),
        (TSK_SAFETY_NON_FINITE, RobotState::SAFETY_NON_FINITE_INPUT),
    ];
    map.iter().filter(|(t, _)| tsk & t != 0).fold(0, |acc, (_, b)| acc | b)
}

/// Queues one controller step as three messages, `utime` [µs since the Unix epoch] in each:
/// - `robot_state_t`: q, dq and O_F_ext_hat_K = `input->wrench_ext`; O_T_EE from
///   `output->position`/`orientation`; tau_J_d = `output->tau`; q_d = `input->posture` when
///   `use_posture` is set, else q; tau_J and tau_ext_hat are NaN (a controller step does not
///   measure them); controller_mode MODE_CARTESIAN_IMPEDANCE or MODE_HYBRID_FORCE_POSITION from
///   `input->mode`; status_code = `output->status`; safety_flags mapped from the TSK_SAFETY_* bits.
/// - `controller_status_t`: status, steps pushed so far, steps with the saturation / rate-limit
///   bits, messages dropped so far; late/missed cycles 0 and compute times NaN: this call sees no
///   controller, so nothing measured them (tsk_lcm_publisher_push_controller fills them).
/// - `wrench_t` (frame "base"): raw = filtered = `input->wrench_ext`, covariance NaN (unknown).
///
/// Never blocks, never allocates (the messages are encoded into preallocated slots). Returns
/// TSK_OK when all three were queued, TSK_ERR_LCM_QUEUE_FULL when some were dropped (counted in
/// tsk_lcm_publisher_stats), TSK_ERR_NULL_POINTER.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_publisher_push_control(publisher: *mut tsk_lcm_publisher, utime: i64, input: *const tsk_control_input, output: *const tsk_control_output) -> tsk_status {
    guard(|| {
        require!(publisher, input, output);
        // inputs are copied out first
        let (p, i, o) = (try_ref!(publisher), *try_ref!(input), *try_ref!(output));
        push_step(p, utime, &i, &o, None)
    })
}

/// tsk_lcm_publisher_push_control for the step `controller` just made (`input` and `output` as
/// given to and written by tsk_controller_step): `controller_status_t` then carries the
/// controller's own loop health from tsk_controller_counters — cycles = steps run, late and
/// missed cycles, saturated and rate-limited steps, and compute_time_last / compute_time_max [s]
/// measured by the controller around its step (monotonic clock). Same messages, queueing and
/// errors otherwise; never blocks, never allocates.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_publisher_push_controller(
    publisher: *mut tsk_lcm_publisher,
    utime: i64,
    controller: *const tsk_controller,
    input: *const tsk_control_input,
    output: *const tsk_control_output,
) -> tsk_status {
    guard(|| {
        require!(publisher, controller, input, output);
        let (p, i, o) = (try_ref!(publisher), *try_ref!(input), *try_ref!(output));
        let mut c = tsk_controller_counters::default();
        // SAFETY: forwarded ABI contract (a live controller handle); `c` is a local.
        let st = unsafe { tsk_controller_counters_get(controller, &mut c) };
        if st != tsk_status::TSK_OK {
            return Err(st);
        }
        push_step(p, utime, &i, &o, Some(&c))
    })
}

/// The body of both push calls: fills the three scratch messages and queues them.
fn push_step(p: &tsk_lcm_publisher, utime: i64, i: &tsk_control_input, o: &tsk_control_output, counters: Option<&tsk_controller_counters>) -> AbiResult<()> {
    // SAFETY: one pushing thread by contract; nothing else reads the scratch buffers.
    let sc = unsafe { &mut *p.scratch.get() };
    sc.cycles += 1;
    sc.saturated += (o.safety_flags & TSK_SAFETY_SATURATED != 0) as i64;
    sc.rate_limited += (o.safety_flags & TSK_SAFETY_RATE_LIMITED != 0) as i64;

    let s = &mut sc.state;
    s.utime = utime;
    s.q = i.q;
    s.q_d = if i.use_posture != 0 { i.posture } else { i.q };
    s.dq = i.dq;
    s.tau_j = [f64::NAN; 7];
    s.tau_j_d = o.tau;
    s.tau_ext_hat = [f64::NAN; 7];
    s.o_t_ee = pose_column_major(&o.position, &o.orientation);
    s.o_f_ext_hat_k = i.wrench_ext;
    s.controller_mode = match i.mode {
        TSK_MODE_IMPEDANCE => RobotState::MODE_CARTESIAN_IMPEDANCE,
        TSK_MODE_HYBRID => RobotState::MODE_HYBRID_FORCE_POSITION,
        _ => RobotState::MODE_IDLE,
    };
    s.status_code = o.status;
    s.safety_flags = safety_bits(o.safety_flags);

    let st = &mut sc.status;
    st.utime = utime;
    st.status = o.status;
    st.dropped_messages = p.queue.stats().dropped as i64;
    match counters {
        Some(c) => {
            let count = |v: u64| v.min(i64::MAX as u64) as i64;
            st.cycles = count(c.steps);
            st.late_cycles = count(c.late_cycles);
            st.missed_cycles = count(c.missed_cycles);
            st.saturated_cycles = count(c.saturated);
            st.rate_limited_cycles = count(c.rate_limited);
            // Before the first step the controller has measured nothing.
            let (last, max) = if c.steps == 0 { (f64::NAN, f64::NAN) } else { (c.last_compute_ns as f64 * 1e-9, c.max_compute_ns as f64 * 1e-9) };
            st.compute_time_last = last;
            st.compute_time_max = max;
        }
        None => {
            st.cycles = sc.cycles;
            st.late_cycles = 0;
            st.missed_cycles = 0;
            st.saturated_cycles = sc.saturated;
            st.rate_limited_cycles = sc.rate_limited;
            st.compute_time_last = f64::NAN;
            st.compute_time_max = f64::NAN;
        }
    }

    let w = &mut sc.wrench;
    w.utime = utime;
    w.raw = i.wrench_ext;
    w.filtered = i.wrench_ext;
    w.covariance_diagonal = [f64::NAN; 6];

    let a = p.queue.push(0, &sc.state);
    let b = p.queue.push(1, &sc.status);
    let c = p.queue.push(2, &sc.wrench);
    ensure!(a && b && c, TSK_ERR_LCM_QUEUE_FULL);
    Ok(())
}

/// Pins the publisher thread to CPU `cpu` (0-based), or with `cpu` = −1 to the CPU the calling
/// thread runs on now (call it from the control thread once that is pinned). A push hands the
/// encoded message's cache lines to the publisher thread; on another core the control thread
/// waits for them to come back, on the same core it does not (measured in BENCHMARKS.md: a push
/// pinned this way added 0.4–0.7× the time it added unpinned). A loop that sleeps between cycles
/// leaves its core idle enough for the publisher, and a SCHED_FIFO control thread preempts it. Errors: TSK_ERR_NULL_POINTER,
/// TSK_ERR_INVALID_PARAMETER (cpu < −1, beyond the kernel's CPU set, or refused by the OS: the
/// message says why). On error the affinity is unchanged.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_publisher_pin_cpu(publisher: *mut tsk_lcm_publisher, cpu: i32) -> tsk_status {
    guard(|| {
        require!(publisher);
        if cpu < -1 {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("cpu {cpu}: expected -1 (the caller's CPU) or a CPU number"));
        }
        let p = try_ref!(publisher);
        match p.queue.pin_to_cpu(if cpu == -1 { None } else { Some(cpu as usize) }) {
            Ok(_) => Ok(()),
            Err(e) => fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("LCM publisher thread: {e}")),
        }
    })
}

impl From<teleskill_lcm::SlotStats> for tsk_lcm_stats {
    fn from(c: teleskill_lcm::SlotStats) -> Self {
        tsk_lcm_stats { queued: c.queued, published: c.published, dropped: c.dropped, failed: c.failed }
    }
}

/// The flush of both slot publishers: waits for `q` at most `timeout_ms`
/// (0..=TSK_LCM_MAX_TIMEOUT_MS, else TSK_ERR_INVALID_PARAMETER; TSK_ERR_LCM_TIMEOUT when it runs out).
pub(crate) fn flush_slots(q: &SlotPublisher, timeout_ms: i32) -> AbiResult<()> {
    ensure!((0..=TSK_LCM_MAX_TIMEOUT_MS).contains(&timeout_ms), TSK_ERR_INVALID_PARAMETER);
    ensure!(q.flush(Duration::from_millis(timeout_ms as u64)), TSK_ERR_LCM_TIMEOUT);
    Ok(())
}

/// Copies the publisher's counters into `*out`. Thread-safe, allocation-free.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_publisher_stats(publisher: *const tsk_lcm_publisher, out: *mut tsk_lcm_stats) -> tsk_status {
    guard(|| {
        require!(publisher, out);
        try_out!(out).write(try_ref!(publisher).queue.stats().into());
        Ok(())
    })
}

/// Waits until every queued message has been handed to liblcm (published or failed), at most
/// `timeout_ms` (0..=TSK_LCM_MAX_TIMEOUT_MS). Not for the control loop. Errors:
/// TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_PARAMETER (timeout), TSK_ERR_LCM_TIMEOUT.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_publisher_flush(publisher: *const tsk_lcm_publisher, timeout_ms: i32) -> tsk_status {
    guard(|| {
        require!(publisher);
        flush_slots(&try_ref!(publisher).queue, timeout_ms)
    })
}

/// Lets liblcm deliver: waits up to `timeout_ms` for a first message, then takes what else is
/// pending (at most 1000 messages). `ended` latches when liblcm stops handling (the end of a
/// `file://` replay, or a broken socket); after that nothing waits.
pub(crate) fn pump(lcm: &mut Lcm, ended: &mut bool, timeout_ms: i32) {
    let mut wait = timeout_ms;
    for _ in 0..1000 {
        if *ended {
            break;
        }
        match lcm.handle_timeout(wait) {
            Ok(true) => wait = 0,
            Ok(false) => break,
            Err(_) => *ended = true,
        }
    }
}

/// A Cartesian target received over LCM (`cartesian_target_t`; fields as in lcm_types/).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_lcm_target {
    /// Time the target was produced, since the Unix epoch [µs].
    pub utime: i64,
    /// Position in the base frame [m].
    pub position: [f64; 3],
    /// Orientation quaternion w, x, y, z [-].
    pub orientation: [f64; 4],
    /// Twist: linear then angular [m/s, rad/s].
    pub twist: [f64; 6],
    /// Acceleration: linear then angular [m/s², rad/s²].
    pub acceleration: [f64; 6],
    /// 1: use `stiffness` instead of the controller's own.
    pub override_stiffness: crate::tsk_bool,
    /// Stiffness diagonal [N/m ×3, N·m/rad ×3].
    pub stiffness: [f64; 6],
}

#[derive(Default)]
struct Inbox {
    latest: Option<CartesianTarget>,
    received: u64,
    rejected: u64,
    last_reject: Option<teleskill_lcm::DecodeError>,
    non_finite: bool,
}

/// Receives `cartesian_target_t` on one channel. Ownership: tsk_lcm_target_subscriber_new,
/// then tsk_lcm_target_subscriber_free. Not thread-safe.
pub struct tsk_lcm_target_subscriber {
    lcm: Lcm,
    inbox: Arc<Mutex<Inbox>>,
    /// liblcm's handle failed once (end of a replayed log): no further waiting.
    ended: bool,
}

/// Starts liblcm on `url` (NULL: LCM_DEFAULT_URL, else LCM's default; `file:///x.lcmlog?speed=0`
/// replays a log) and subscribes to `channel` (an exact name or an LCM regular expression, at
/// most TSK_LCM_MAX_CHANNEL bytes). Errors: TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_UTF8,
/// TSK_ERR_SIZE_MISMATCH (channel length), TSK_ERR_LCM.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_target_subscriber_new(url: *const c_char, channel: *const c_char, out: *mut *mut tsk_lcm_target_subscriber) -> tsk_status {
    guard(|| {
        let out = try_out!(out);
        // SAFETY: forwarded ABI contract (NULL or a NUL-terminated URL).
        let url = unsafe { opt_url(url) }?;
        let channel = try_str!(channel);
        channel_ok(channel)?;
        let mut lcm = Lcm::new(url).map_err(lcm_error)?;
        let inbox = Arc::new(Mutex::new(Inbox::default()));
        let ib = inbox.clone();
        let sub = lcm.subscribe_message::<CartesianTarget, _>(channel, move |_, msg, _| {
            let mut ib = ib.lock().unwrap_or_else(|p| p.into_inner());
            match msg {
                Ok(t) => {
                    let finite = t.position.iter().chain(&t.orientation).chain(&t.twist).chain(&t.acceleration).chain(&t.stiffness).all(|v| v.is_finite());
                    if finite {
                        ib.latest = Some(t);
                        ib.received += 1;
                    } else {
                        ib.rejected += 1;
                        ib.non_finite = true;
                    }
                }
                Err(e) => {
                    ib.rejected += 1;
                    ib.last_reject = Some(e);
                }
            }
        });
        sub.map_err(lcm_error)?;
        out.write(tsk_lcm_target_subscriber { lcm, inbox, ended: false }.into_raw());
        Ok(())
    })
}

/// Frees the subscriber (NULL is a no-op).
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_target_subscriber_free(subscriber: *mut tsk_lcm_target_subscriber) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_lcm_target_subscriber_new / _open_*).
    unsafe { tsk_lcm_target_subscriber::free(subscriber) }
}

fn now_us() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros() as i64)
}

/// Waits up to `timeout_ms` (0..=TSK_LCM_MAX_TIMEOUT_MS) for a message, then handles what else
/// is already pending (at most 1000 messages), and writes the newest valid target to `*out` and
/// its age, now − utime [s] by the wall clock, to `*age_s` (a caller compares it with its own
/// stale limit). Messages that fail to decode (wrong type, truncated) or hold NaN/infinity are
/// refused and counted (`*rejected` when not NULL; the last reason in tsk_last_error_message) and
/// never replace the newest valid target. Errors: TSK_ERR_NULL_POINTER (sub, out, age_s),
/// TSK_ERR_INVALID_PARAMETER (timeout), TSK_ERR_LCM_NO_MESSAGE (no valid target yet: nothing
/// written), TSK_ERR_LCM (liblcm stopped before any valid target arrived).
/// When liblcm stops handling (the end of a `file://` replay, or a broken transport) the
/// subscriber no longer waits: later polls return the newest target at once, its age growing.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_target_subscriber_poll(subscriber: *mut tsk_lcm_target_subscriber, timeout_ms: i32, out: *mut tsk_lcm_target, age_s: *mut f64, rejected: *mut u64) -> tsk_status {
    guard(|| {
        require!(subscriber, out, age_s);
        ensure!((0..=TSK_LCM_MAX_TIMEOUT_MS).contains(&timeout_ms), TSK_ERR_INVALID_PARAMETER);
        let sub = try_mut!(subscriber);
        pump(&mut sub.lcm, &mut sub.ended, timeout_ms);
        let mut ib = sub.inbox.lock().unwrap_or_else(|p| p.into_inner());
        if sub.ended && ib.latest.is_none() {
            return fail_with(
                tsk_status::TSK_ERR_LCM,
                "liblcm stopped handling messages (end of a replayed log, or a transport failure) before any valid target arrived",
            );
        }
        // written even when no target has arrived yet (the count of refused messages)
        if let Some(r) = opt_out!(rejected) {
            r.write(ib.rejected);
        }
        if let Some(e) = ib.last_reject.take() {
            set_last_error(format!("refused an LCM message: {e}"));
        } else if std::mem::take(&mut ib.non_finite) {
            set_last_error("refused a cartesian_target_t holding NaN or infinity".into());
        }
        let t = ib.latest.as_ref().ok_or(tsk_status::TSK_ERR_LCM_NO_MESSAGE)?;
        let c = tsk_lcm_target {
            utime: t.utime,
            position: t.position,
            orientation: t.orientation,
            twist: t.twist,
            acceleration: t.acceleration,
            override_stiffness: t.override_stiffness as u8,
            stiffness: t.stiffness,
        };
        let age = (now_us().saturating_sub(t.utime)) as f64 * 1e-6;
        try_out!(out).write(c);
        try_out!(age_s).write(age);
        Ok(())
    })
}

/// An LCM log file (liblcm's eventlog format, read by lcm-logplayer, lcm-spy, Python
/// `lcm.EventLog`). Ownership: tsk_lcm_log_open_write / _read, then tsk_lcm_log_free. Not
/// thread-safe.
pub struct tsk_lcm_log {
    log: Log,
    writable: bool,
    /// An event read but not yet delivered (the caller's buffers were too small).
    pending: Option<LogEvent>,
}

unsafe fn open_log(path: *const c_char, write: bool, out: *mut *mut tsk_lcm_log) -> AbiResult {
    let out = try_out!(out);
    let path = try_str!(path);
    let log = if write { Log::create(path) } else { Log::open_read(path) };
    let log = log.or_else(|e| fail_with(tsk_status::TSK_ERR_IO, e.to_string()))?;
    out.write(tsk_lcm_log { log, writable: write, pending: None }.into_raw());
    Ok(())
}

/// Creates (truncates) an LCM log at `path` for writing. Errors: TSK_ERR_NULL_POINTER,
/// TSK_ERR_INVALID_UTF8, TSK_ERR_IO.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_log_open_write(path: *const c_char, out: *mut *mut tsk_lcm_log) -> tsk_status {
    // SAFETY: forwarded ABI contract.
    guard(|| unsafe { open_log(path, true, out) })
}

/// Opens an LCM log at `path` for reading. Errors: TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_UTF8,
/// TSK_ERR_IO.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_log_open_read(path: *const c_char, out: *mut *mut tsk_lcm_log) -> tsk_status {
    // SAFETY: forwarded ABI contract.
    guard(|| unsafe { open_log(path, false, out) })
}

/// Closes the log (NULL is a no-op).
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_log_free(log: *mut tsk_lcm_log) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_lcm_log_new / _open_*).
    unsafe { tsk_lcm_log::free(log) }
}

/// Appends one event: `len` bytes of an encoded LCM message (checked to start with the
/// fingerprint of a teleskill type unless `any_type` is non-zero) on `channel` with
/// `timestamp_us`. Errors: TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_UTF8, TSK_ERR_SIZE_MISMATCH
/// (channel length, `len` 0 or above TSK_LCM_MAX_MESSAGE), TSK_ERR_LCM_DECODE (unknown
/// fingerprint), TSK_ERR_INVALID_PARAMETER (a log opened for reading), TSK_ERR_IO.
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_log_write(log: *mut tsk_lcm_log, channel: *const c_char, timestamp_us: i64, data: *const u8, len: usize, any_type: crate::tsk_bool) -> tsk_status {
    guard(|| {
        require!(log, data);
        let channel = try_str!(channel);
        channel_ok(channel)?;
        if len == 0 || len > TSK_LCM_MAX_MESSAGE {
            return fail_with(tsk_status::TSK_ERR_SIZE_MISMATCH, format!("message length {len}: must be 1..={TSK_LCM_MAX_MESSAGE} bytes"));
        }
        let l = try_mut!(log);
        if !l.writable {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, "tsk_lcm_log_write: the log was opened for reading");
        }
        let bytes = try_slice!(data, len);
        if any_type == 0 {
            let known = teleskill_lcm::codec::peek_fingerprint(bytes).ok().and_then(teleskill_lcm::type_name_for_fingerprint);
            if known.is_none() {
                return fail_with(
                    tsk_status::TSK_ERR_LCM_DECODE,
                    format!("tsk_lcm_log_write: {len} bytes do not start with the fingerprint of a teleskill type (pass any_type to log other types)"),
                );
            }
        }
        l.log.write(channel, timestamp_us, bytes).or_else(|e| fail_with(tsk_status::TSK_ERR_IO, e.to_string()))
    })
}

/// Reads the next event into caller buffers: the channel (NUL-terminated, `channel_cap` bytes
/// including the NUL), the log's timestamp [µs], and the message bytes (`data_cap` bytes).
/// `*channel_len` (without NUL) and `*data_len` receive the event's sizes whenever an event is
/// there, also when a buffer is too small: then nothing else is written, the event is kept, and
/// TSK_ERR_LCM_BUFFER_TOO_SMALL asks for a retry with larger buffers. Errors:
/// TSK_ERR_NULL_POINTER, TSK_ERR_INVALID_PARAMETER (a log opened for writing),
/// TSK_ERR_LCM_END_OF_LOG (no further event, or a corrupt tail, which liblcm stops at).
#[no_mangle]
pub unsafe extern "C" fn tsk_lcm_log_read_next(
    log: *mut tsk_lcm_log,
    channel: *mut c_char,
    channel_cap: usize,
    channel_len: *mut usize,
    timestamp_us: *mut i64,
    data: *mut u8,
    data_cap: usize,
    data_len: *mut usize,
) -> tsk_status {
    guard(|| {
        require!(log, channel, channel_len, timestamp_us, data_len);
        ensure!(!data.is_null() || data_cap == 0, TSK_ERR_NULL_POINTER);
        let l = try_mut!(log);
        if l.writable {
            return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, "tsk_lcm_log_read_next: the log was opened for writing");
        }
        if l.pending.is_none() {
            l.pending = l.log.read_next();
        }
        let ev = l.pending.as_ref().ok_or(tsk_status::TSK_ERR_LCM_END_OF_LOG)?;
        // the needed sizes are written even when the buffers are too small (documented)
        try_out!(channel_len).write(ev.channel.len());
        try_out!(data_len).write(ev.data.len());
        if ev.channel.len() + 1 > channel_cap || ev.data.len() > data_cap {
            set_last_error(format!(
                "LCM log event on '{}': needs {} bytes for the channel (with NUL) and {} for the data; got {channel_cap} and {data_cap}",
                ev.channel,
                ev.channel.len() + 1,
                ev.data.len()
            ));
            return Err(tsk_status::TSK_ERR_LCM_BUFFER_TOO_SMALL);
        }
        let name = try_slice_mut!(channel as *mut u8, ev.channel.len() + 1);
        name[..ev.channel.len()].copy_from_slice(ev.channel.as_bytes());
        name[ev.channel.len()] = 0;
        if !ev.data.is_empty() {
            try_slice_mut!(data, ev.data.len()).copy_from_slice(&ev.data);
        }
        try_out!(timestamp_us).write(ev.timestamp);
        l.pending = None;
        Ok(())
    })
}

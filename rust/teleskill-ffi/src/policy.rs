//! Learned policies (thesis Ch. 8) over the C ABI: `tsk_policy` (an ONNX model checked against
//! its spec, run in the caller's policy thread), and the 1 kHz side `tsk_policy_executor`
//! (bounds, N-step buffer, watchdog, target bridge) fed through `tsk_policy_feed` — the two
//! ends of one lock-free slot.
//!
//! Threads: a `tsk_policy` is used by one thread at a time (inference allocates: never call it
//! from the 1 kHz loop). `tsk_policy_feed_push` (policy thread) and `tsk_policy_executor_step`
//! (loop thread) may run concurrently on the feed/executor pair made together; each handle
//! itself is single-threaded. `tsk_policy_executor_step` never blocks or allocates.

use crate::{c_str, caller_slice, guard, set_last_error, tsk_bridge_config, tsk_reference, tsk_status};
use teleskill_control::bridge::BridgeConfig;
use teleskill_policy::executor::{ActionExecutor, ExecutorConfig};
use teleskill_policy::slot::{slot, SlotWriter};
use teleskill_policy::{ActionChunk, BufferMode, Observation, OnnxPolicy, PolicyError, PolicySpec, Waypoint};

/// Most waypoints a chunk carries.
pub const TSK_POLICY_MAX_STEPS: usize = 64;
const _: () = assert!(TSK_POLICY_MAX_STEPS == teleskill_policy::MAX_STEPS);

/// Buffer policy: ACT temporal ensembling (weights exp(−m·i), i = 0 the oldest chunk).
pub const TSK_POLICY_ENSEMBLE: i32 = 0;
/// Buffer policy: the newest chunk replaces the older ones.
pub const TSK_POLICY_REPLACE: i32 = 1;

/// What the policy sees: tip pose, twist, filtered wrench (base frame), joint state.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_observation {
    /// Robot clock [s].
    pub time: f64,
    /// [m, base]
    pub position: [f64; 3],
    /// w, x, y, z
    pub orientation: [f64; 4],
    /// [m/s, rad/s, base]
    pub twist: [f64; 6],
    /// [N, N·m, base], environment on the tip
    pub wrench: [f64; 6],
    /// [rad]
    pub q: [f64; 7],
    /// [rad/s]
    pub dq: [f64; 7],
}

/// One absolute target pose.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_waypoint {
    /// [m, base]
    pub position: [f64; 3],
    /// w, x, y, z
    pub orientation: [f64; 4],
}

/// N waypoints of one inference; waypoint i is the target for `observation_time + (i+1)·period`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_action_chunk {
    pub observation_time: f64,
    pub period: f64,
    /// Waypoints used, 1..TSK_POLICY_MAX_STEPS.
    pub len: usize,
    pub waypoints: [tsk_waypoint; 64],
}

/// Steps, rate and image size of a loaded policy.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_policy_info {
    /// Waypoints per chunk N.
    pub steps: usize,
    /// Policy rate [Hz].
    pub rate_hz: f64,
    /// Pixels all image inputs take together (C·H·W summed; 0 = no image input).
    pub image_len: usize,
}

/// Limits and timing of the executor (see teleskill_policy::executor).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_policy_executor_config {
    pub bridge: tsk_bridge_config,
    /// TSK_POLICY_ENSEMBLE or TSK_POLICY_REPLACE.
    pub mode: i32,
    /// Ensembling weight exponent m ≥ 0.
    pub ensemble_m: f64,
    /// Policy period T [s] and waypoints per chunk N.
    pub period: f64,
    pub steps: usize,
    /// Hold after this many periods without an accepted chunk.
    pub stale_periods: u32,
    /// Workspace box [m, base].
    pub workspace_min: [f64; 3],
    pub workspace_max: [f64; 3],
    /// Largest step between consecutive waypoints [m], [rad].
    pub max_step: f64,
    pub max_rotation_step: f64,
}

/// Cumulative executor counters.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_policy_counters {
    pub accepted: u64,
    pub rejected_non_finite: u64,
    pub rejected_workspace: u64,
    pub rejected_step: u64,
    pub holds: u64,
    pub hold_ticks: u64,
    pub goal_clamped: u64,
}

/// A loaded ONNX policy. Ownership: `tsk_policy_load`, released by `tsk_policy_free`.
pub struct tsk_policy {
    inner: OnnxPolicy,
}

/// The 1 kHz side. Ownership: `tsk_policy_executor_new`, released by `tsk_policy_executor_free`.
pub struct tsk_policy_executor {
    inner: ActionExecutor,
}

/// The policy-thread side of an executor's slot. Ownership: `tsk_policy_executor_new`,
/// released by `tsk_policy_feed_free` (independently of the executor).
pub struct tsk_policy_feed {
    inner: SlotWriter<ActionChunk>,
}

fn policy_status(e: PolicyError) -> tsk_status {
    let s = match &e {
        PolicyError::Spec(_) => tsk_status::TSK_ERR_POLICY_SPEC,
        PolicyError::Model(_) => tsk_status::TSK_ERR_POLICY_MODEL,
        PolicyError::Mismatch(_) => tsk_status::TSK_ERR_POLICY_MISMATCH,
        PolicyError::Input(_) => tsk_status::TSK_ERR_SIZE_MISMATCH,
        PolicyError::Inference(_) => tsk_status::TSK_ERR_POLICY_INFERENCE,
        PolicyError::Config(_) => tsk_status::TSK_ERR_CONFIG,
        PolicyError::Io(_) => tsk_status::TSK_ERR_IO,
    };
    set_last_error(e.to_string());
    s
}

/// Loads the ONNX model at `model_path` and checks it against the spec at `spec_path` (both
/// UTF-8 paths): inputs and outputs by name and shape, normalisation statistics, action layout.
/// Errors: TSK_ERR_POLICY_SPEC, TSK_ERR_POLICY_MODEL, TSK_ERR_POLICY_MISMATCH (details in
/// tsk_last_error_message).
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_load(model_path: *const std::ffi::c_char, spec_path: *const std::ffi::c_char, out: *mut *mut tsk_policy) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let (m, s) = match (unsafe { c_str(model_path) }, unsafe { c_str(spec_path) }) {
            (Ok(m), Ok(s)) => (m, s),
            (Err(e), _) | (_, Err(e)) => return e,
        };
        let spec = match PolicySpec::from_path(s) {
            Ok(spec) => spec,
            Err(e) => return policy_status(PolicyError::Spec(e.0)),
        };
        match OnnxPolicy::load(m, spec) {
            Ok(p) => {
                unsafe { *out = crate::into_handle(tsk_policy { inner: p }) };
                tsk_status::TSK_OK
            }
            Err(e) => policy_status(e),
        }
    })
}

/// Releases a policy. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_free(policy: *mut tsk_policy) {
    unsafe { crate::free_handle(policy) }
}

/// Steps, rate and image size of `policy`.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_info_get(policy: *const tsk_policy, out: *mut tsk_policy_info) -> tsk_status {
    guard(|| {
        if policy.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let p = unsafe { &(*policy).inner };
        unsafe { *out = tsk_policy_info { steps: p.spec().action.steps, rate_hz: p.spec().rate_hz, image_len: p.image_len() } };
        tsk_status::TSK_OK
    })
}

/// One inference (policy thread only: allocates, takes milliseconds): `observation` and the
/// frames `images` (`images_len` floats in [0, 1]: every image input's C·H·W pixels in input
/// order; NULL/0 when the model has none) → absolute waypoints in `out`. Inputs are
/// normalised with the spec's statistics, outputs de-normalised, delta actions composed with
/// the observed pose. Non-finite or mis-sized inputs give TSK_ERR_SIZE_MISMATCH; `out` is
/// written only on success (the waypoints may still be non-finite if the model says so: the
/// executor's bounds refuse them).
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_infer(
    policy: *mut tsk_policy,
    observation: *const tsk_observation,
    images: *const f32,
    images_len: usize,
    out: *mut tsk_action_chunk,
) -> tsk_status {
    guard(|| {
        if policy.is_null() || observation.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let img = match unsafe { caller_slice(images, images_len) } {
            Ok(s) => s,
            Err(e) => return e,
        };
        let o = unsafe { &*observation };
        let obs = Observation { time: o.time, position: o.position, orientation: o.orientation, twist: o.twist, wrench: o.wrench, q: o.q, dq: o.dq };
        let p = unsafe { &mut (*policy).inner };
        let mut chunk = ActionChunk::default();
        let images = if p.image_len() > 0 || images_len > 0 { Some(img) } else { None };
        match p.infer_with_images(&obs, images, &mut chunk) {
            Ok(()) => {
                unsafe { *out = chunk_out(&chunk) };
                tsk_status::TSK_OK
            }
            Err(e) => policy_status(e),
        }
    })
}

fn chunk_out(c: &ActionChunk) -> tsk_action_chunk {
    let mut out = tsk_action_chunk { observation_time: c.observation_time, period: c.period, len: c.len, waypoints: [tsk_waypoint::default(); TSK_POLICY_MAX_STEPS] };
    for (o, w) in out.waypoints.iter_mut().zip(&c.waypoints) {
        *o = tsk_waypoint { position: w.position, orientation: w.orientation };
    }
    out
}

/// The defaults for period T [s] and N steps: ensembling m = 0.01, hold after 3 periods,
/// 2 cm / 0.1 rad per period, a Panda-sized workspace box, the bridge's defaults.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_config_default(period: f64, steps: usize, out: *mut tsk_policy_executor_config) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let c = ExecutorConfig::new(period, steps);
        let b = &c.bridge;
        let m = match c.mode {
            BufferMode::TemporalEnsemble { m } => m,
            BufferMode::Replace => 0.0,
        };
        unsafe {
            *out = tsk_policy_executor_config {
                bridge: tsk_bridge_config {
                    gain: b.gain,
                    velocity_gain: b.velocity_gain,
                    max_velocity: b.max_velocity,
                    max_acceleration: b.max_acceleration,
                    max_jerk: b.max_jerk,
                },
                mode: TSK_POLICY_ENSEMBLE,
                ensemble_m: m,
                period: c.period,
                steps: c.steps,
                stale_periods: c.stale_periods,
                workspace_min: c.workspace_min,
                workspace_max: c.workspace_max,
                max_step: c.max_step,
                max_rotation_step: c.max_rotation_step,
            }
        };
        tsk_status::TSK_OK
    })
}

/// An executor holding the start pose (`start_position` 3, `start_orientation` 4 w x y z) from
/// robot time `t0` [s], and the feed that hands it chunks. Bad limits give TSK_ERR_CONFIG.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_new(
    config: *const tsk_policy_executor_config,
    start_position: *const f64,
    start_orientation: *const f64,
    t0: f64,
    executor: *mut *mut tsk_policy_executor,
    feed: *mut *mut tsk_policy_feed,
) -> tsk_status {
    guard(|| {
        if config.is_null() || executor.is_null() || feed.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let (p, q) = match (unsafe { crate::finite_array::<3>(start_position, 3) }, unsafe { crate::finite_array::<4>(start_orientation, 4) }) {
            (Ok(p), Ok(q)) => (p, q),
            (Err(e), _) | (_, Err(e)) => return e,
        };
        let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if n < 1e-9 || !t0.is_finite() {
            return tsk_status::TSK_ERR_INVALID_PARAMETER;
        }
        let c = unsafe { &*config };
        let mode = match c.mode {
            TSK_POLICY_ENSEMBLE => BufferMode::TemporalEnsemble { m: c.ensemble_m },
            TSK_POLICY_REPLACE => BufferMode::Replace,
            _ => {
                set_last_error(format!("mode must be TSK_POLICY_ENSEMBLE or TSK_POLICY_REPLACE, got {}", c.mode));
                return tsk_status::TSK_ERR_CONFIG;
            }
        };
        let cfg = ExecutorConfig {
            bridge: BridgeConfig {
                gain: c.bridge.gain,
                velocity_gain: c.bridge.velocity_gain,
                max_velocity: c.bridge.max_velocity,
                max_acceleration: c.bridge.max_acceleration,
                max_jerk: c.bridge.max_jerk,
            },
            mode,
            period: c.period,
            steps: c.steps,
            stale_periods: c.stale_periods,
            workspace_min: c.workspace_min,
            workspace_max: c.workspace_max,
            max_step: c.max_step,
            max_rotation_step: c.max_rotation_step,
        };
        let (w, r) = slot(ActionChunk::default());
        let start = Waypoint { position: p, orientation: q.map(|v| v / n) };
        match ActionExecutor::new(cfg, r, start, t0) {
            Ok(e) => {
                unsafe {
                    *executor = crate::into_handle(tsk_policy_executor { inner: e });
                    *feed = crate::into_handle(tsk_policy_feed { inner: w });
                }
                tsk_status::TSK_OK
            }
            Err(e) => policy_status(e),
        }
    })
}

/// Releases an executor. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_free(executor: *mut tsk_policy_executor) {
    unsafe { crate::free_handle(executor) }
}

/// Releases a feed. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_feed_free(feed: *mut tsk_policy_feed) {
    unsafe { crate::free_handle(feed) }
}

/// Hands a chunk to the executor (policy thread; never blocks, never allocates). The chunk is
/// checked by the executor's bounds when it takes it; a `len` outside 1..TSK_POLICY_MAX_STEPS
/// is refused here with TSK_ERR_SIZE_MISMATCH.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_feed_push(feed: *mut tsk_policy_feed, chunk: *const tsk_action_chunk) -> tsk_status {
    guard(|| {
        if feed.is_null() || chunk.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let c = unsafe { &*chunk };
        if c.len == 0 || c.len > TSK_POLICY_MAX_STEPS {
            return tsk_status::TSK_ERR_SIZE_MISMATCH;
        }
        let mut a = ActionChunk { observation_time: c.observation_time, period: c.period, len: c.len, ..Default::default() };
        for (w, o) in a.waypoints.iter_mut().zip(&c.waypoints) {
            *w = Waypoint { position: o.position, orientation: o.orientation };
        }
        unsafe { (*feed).inner.write(&a) };
        tsk_status::TSK_OK
    })
}

/// One 1 kHz tick at robot time `t` [s], advancing the bridge by `dt` [s] (> 0, finite):
/// takes a pending chunk (bounds), reads the buffer, runs the watchdog, steps the bridge;
/// writes the controller's reference to `out` and the executor status (0 waiting, 1 following,
/// 2 holding) to `status` (may be NULL). Never blocks, never allocates.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_step(executor: *mut tsk_policy_executor, t: f64, dt: f64, out: *mut tsk_reference, status: *mut i32) -> tsk_status {
    guard(|| {
        if executor.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        if !(t.is_finite() && dt.is_finite() && dt > 0.0) {
            return tsk_status::TSK_ERR_NON_FINITE;
        }
        let e = unsafe { &mut (*executor).inner };
        let r = *e.step(t, dt);
        let c = r.orientation.quaternion().coords;
        unsafe {
            *out = tsk_reference {
                position: [r.position.x, r.position.y, r.position.z],
                orientation: [c[3], c[0], c[1], c[2]],
                velocity: r.velocity.into(),
                acceleration: r.acceleration.into(),
            };
            if !status.is_null() {
                *status = e.status() as i32;
            }
        }
        tsk_status::TSK_OK
    })
}

/// The executor's cumulative counters.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_counters(executor: *const tsk_policy_executor, out: *mut tsk_policy_counters) -> tsk_status {
    guard(|| {
        if executor.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let c = unsafe { (*executor).inner.counters() };
        unsafe {
            *out = tsk_policy_counters {
                accepted: c.accepted,
                rejected_non_finite: c.rejected_non_finite,
                rejected_workspace: c.rejected_workspace,
                rejected_step: c.rejected_step,
                holds: c.holds,
                hold_ticks: c.hold_ticks,
                goal_clamped: c.goal_clamped,
            }
        };
        tsk_status::TSK_OK
    })
}


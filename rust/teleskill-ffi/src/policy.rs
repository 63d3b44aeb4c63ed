//! Learned policies over the C ABI (thesis Ch. 8): an ONNX model checked against its spec
//! (`tsk_policy`), and the 1 kHz side that turns its N-step action chunks into a smooth,
//! bounded controller target (`tsk_policy_executor`): bounds → N-step buffer (temporal
//! ensembling or replacement) → stale-policy watchdog → jerk-limited target bridge. The
//! executor either runs a `tsk_policy` in its own thread at the policy rate
//! (tsk_policy_executor_start), or takes chunks from any policy the caller runs itself
//! (tsk_policy_executor_submit), so a lab's own inference (another runtime, another process)
//! gets the same safety path.

use crate::{c_str, caller_slice, guard, set_last_error, tsk_status};
use std::cell::UnsafeCell;
use std::sync::atomic::Ordering;
use std::sync::Mutex;
use teleskill_policy::executor::Refusal;
use teleskill_policy::runner::PolicyRunner;
use teleskill_policy::slot::{slot, SlotWriter};
use teleskill_policy::{ActionChunk, ActionExecutor, BufferMode, ExecutorConfig, ExecutorStatus, Observation, OnnxPolicy, PolicyError, PolicySpec, Waypoint};

/// Most waypoints one action chunk carries (equals the runtime's MAX_STEPS).
pub const TSK_POLICY_MAX_STEPS: usize = 64;
const _: () = assert!(TSK_POLICY_MAX_STEPS == teleskill_policy::MAX_STEPS);

/// Executor buffer policy: temporal ensembling of overlapping chunks (ACT, Zhao et al. 2023:
/// weights exp(−m·i), i = 0 for the oldest prediction).
pub const TSK_POLICY_ENSEMBLE: i32 = 0;
/// Executor buffer policy: each new chunk replaces the buffer.
pub const TSK_POLICY_REPLACE: i32 = 1;

/// Executor status: no chunk accepted yet, holding the start pose.
pub const TSK_POLICY_WAITING: i32 = 0;
/// Executor status: following the action buffer.
pub const TSK_POLICY_FOLLOWING: i32 = 1;
/// Executor status: the watchdog fired (stale policy or buffer ran out): holding.
pub const TSK_POLICY_HOLDING: i32 = 2;
const _: () = assert!(TSK_POLICY_WAITING == ExecutorStatus::Waiting as i32);
const _: () = assert!(TSK_POLICY_FOLLOWING == ExecutorStatus::Following as i32);
const _: () = assert!(TSK_POLICY_HOLDING == ExecutorStatus::Holding as i32);

/// What the policy sees at one instant (SI units, base frame, quaternion w x y z).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_policy_observation {
    /// Robot clock [s].
    pub time: f64,
    /// Tip position [m].
    pub position: [f64; 3],
    /// Tip orientation (w, x, y, z), unit.
    pub orientation: [f64; 4],
    /// Tip twist [m/s, rad/s].
    pub twist: [f64; 6],
    /// Filtered external wrench at the tip [N, N·m].
    pub wrench: [f64; 6],
    /// Joint positions [rad].
    pub q: [f64; 7],
    /// Joint velocities [rad/s].
    pub dq: [f64; 7],
}

impl From<&tsk_policy_observation> for Observation {
    fn from(o: &tsk_policy_observation) -> Self {
        Observation { time: o.time, position: o.position, orientation: o.orientation, twist: o.twist, wrench: o.wrench, q: o.q, dq: o.dq }
    }
}

impl From<&Observation> for tsk_policy_observation {
    fn from(o: &Observation) -> Self {
        tsk_policy_observation { time: o.time, position: o.position, orientation: o.orientation, twist: o.twist, wrench: o.wrench, q: o.q, dq: o.dq }
    }
}

/// One absolute target pose: position [m] and orientation (w, x, y, z), base frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_policy_waypoint {
    pub position: [f64; 3],
    pub orientation: [f64; 4],
}

/// N absolute waypoints from one inference: waypoint i is the target for
/// `observation_time + (i + 1)·period`.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_policy_action {
    /// Time of the observation the policy answered [s, robot clock].
    pub observation_time: f64,
    /// Waypoint spacing = policy period [s].
    pub period: f64,
    /// Waypoints used (1 … TSK_POLICY_MAX_STEPS).
    pub len: usize,
    pub waypoints: [tsk_policy_waypoint; TSK_POLICY_MAX_STEPS],
}

impl From<&ActionChunk> for tsk_policy_action {
    fn from(c: &ActionChunk) -> Self {
        let mut w = [tsk_policy_waypoint::default(); TSK_POLICY_MAX_STEPS];
        for (d, s) in w.iter_mut().zip(c.waypoints.iter()) {
            *d = tsk_policy_waypoint { position: s.position, orientation: s.orientation };
        }
        tsk_policy_action { observation_time: c.observation_time, period: c.period, len: c.len, waypoints: w }
    }
}

impl From<&tsk_policy_action> for ActionChunk {
    fn from(c: &tsk_policy_action) -> Self {
        let mut out = ActionChunk { observation_time: c.observation_time, period: c.period, len: c.len, ..Default::default() };
        for (d, s) in out.waypoints.iter_mut().zip(c.waypoints.iter()) {
            *d = Waypoint { position: s.position, orientation: s.orientation };
        }
        out
    }
}

/// What a loaded policy takes and returns.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_policy_info {
    /// Policy rate [Hz] and period [s].
    pub rate_hz: f64,
    pub period: f64,
    /// Waypoints per action chunk N (1 = single-step).
    pub steps: usize,
    /// Pixels the image inputs take together (Σ C·H·W; 0 = no image input).
    pub image_len: usize,
    /// Model inputs.
    pub n_inputs: usize,
    /// 1 when actions are deltas relative to the observed pose, 0 when absolute poses.
    pub delta: crate::tsk_bool,
}

/// Fills the `n` pixels (Σ C·H·W of the image inputs, in [0, 1], input order) for an
/// observation; returns non-zero when a frame was written, 0 when none is available (the
/// inference then fails and is counted). Called on the thread that runs the inference.
pub type tsk_policy_image_fn = Option<unsafe extern "C" fn(user: *mut std::ffi::c_void, obs: *const tsk_policy_observation, pixels: *mut f32, n: usize) -> i32>;

/// A learned policy: an ONNX model (through tract, pure Rust) checked against its spec file at
/// load time (input and output names, shapes, modalities; normalisation statistics; action
/// representation). Thread safety: not thread-safe; once given to tsk_policy_executor_start it
/// belongs to the executor's policy thread. Ownership: tsk_policy_load, tsk_policy_free.
pub struct tsk_policy {
    inner: OnnxPolicy,
}

struct ImageCallback {
    f: unsafe extern "C" fn(*mut std::ffi::c_void, *const tsk_policy_observation, *mut f32, usize) -> i32,
    user: *mut std::ffi::c_void,
}

// SAFETY: the callback and its user pointer are handed to the policy thread at the caller's
// explicit request (tsk_policy_set_image_callback documents that the callback runs on the
// inference thread); Rust never dereferences `user`.
unsafe impl Send for ImageCallback {}

impl ImageCallback {
    fn call(&self, obs: &Observation, px: &mut [f32]) -> bool {
        let o = tsk_policy_observation::from(obs);
        // SAFETY: the caller registered `f` to be called with a valid observation and a writable
        // buffer of `px.len()` floats; both live for this call.
        unsafe { (self.f)(self.user, &o, px.as_mut_ptr(), px.len()) != 0 }
    }
}

fn policy_error(e: &PolicyError) -> tsk_status {
    set_last_error(e.to_string());
    match e {
        PolicyError::Spec(_) | PolicyError::Model(_) | PolicyError::Mismatch(_) => tsk_status::TSK_ERR_POLICY_MODEL,
        PolicyError::Input(_) => tsk_status::TSK_ERR_POLICY_INPUT,
        PolicyError::Inference(_) => tsk_status::TSK_ERR_POLICY_INFERENCE,
        PolicyError::Config(_) => tsk_status::TSK_ERR_POLICY_CONFIG,
        PolicyError::Io(_) => tsk_status::TSK_ERR_IO,
    }
}

fn fail(status: tsk_status, msg: impl Into<String>) -> tsk_status {
    set_last_error(msg.into());
    status
}

/// Loads the ONNX model at `model_path` and checks it against the spec file at `spec_path`
/// (JSON, format `teleskill-policy-spec/1`; unknown keys are errors). A model or spec that
/// cannot be read, parsed or that disagree give TSK_ERR_POLICY_MODEL with the tensor named in
/// tsk_last_error_message. Slow (loads and optimises the model): never in the 1 kHz loop.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_load(model_path: *const std::ffi::c_char, spec_path: *const std::ffi::c_char, out: *mut *mut tsk_policy) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        // SAFETY: pointers checked non-NULL above; the caller's contract makes them valid for this call.
        let (model, spec) = match unsafe { (c_str(model_path), c_str(spec_path)) } {
            (Ok(m), Ok(s)) => (m, s),
            (Err(e), _) | (_, Err(e)) => return e,
        };
        let spec = match PolicySpec::from_path(spec) {
            Ok(s) => s,
            Err(e) => return fail(tsk_status::TSK_ERR_POLICY_MODEL, e.to_string()),
        };
        match OnnxPolicy::load(model, spec) {
            Ok(p) => {
                // SAFETY: `out` was checked non-NULL; the caller provides a writable pointer slot.
                unsafe { *out = crate::into_handle(tsk_policy { inner: p }) };
                tsk_status::TSK_OK
            }
            Err(e) => policy_error(&e),
        }
    })
}

/// Releases a policy. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_free(policy: *mut tsk_policy) {
    // SAFETY: `policy` is NULL or a handle from tsk_policy_load (free_handle checks it is live).
    unsafe { crate::free_handle(policy) }
}

/// Fills `*out` with what the policy takes and returns.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_get_info(policy: *const tsk_policy, out: *mut tsk_policy_info) -> tsk_status {
    guard(|| {
        if policy.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        // SAFETY: non-NULL, a live handle by the caller's contract.
        let p = unsafe { &(*policy).inner };
        let spec = p.spec();
        let info = tsk_policy_info {
            rate_hz: spec.rate_hz,
            period: spec.period(),
            steps: spec.action.steps,
            image_len: p.image_len(),
            n_inputs: spec.inputs.len(),
            delta: (spec.action.representation == teleskill_policy::spec::Representation::Delta) as crate::tsk_bool,
        };
        // SAFETY: `out` checked non-NULL.
        unsafe { *out = info };
        tsk_status::TSK_OK
    })
}

/// Sets where image inputs come from when tsk_policy_infer is given no pixels, and in the
/// executor's policy thread: `callback(user, obs, pixels, n)` fills `n` pixels (see
/// tsk_policy_image_fn). It runs on the thread that runs the inference (the policy thread once
/// started), so `user` must be safe to use there. NULL `callback` removes the source.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_set_image_callback(policy: *mut tsk_policy, callback: tsk_policy_image_fn, user: *mut std::ffi::c_void) -> tsk_status {
    guard(|| {
        if policy.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        // SAFETY: non-NULL, a live handle, not used by another thread (the handle's contract).
        let p = unsafe { &mut (*policy).inner };
        match callback {
            None => p.clear_image_source(),
            Some(f) => {
                let cb = ImageCallback { f, user };
                p.set_image_source(Box::new(move |obs: &Observation, px: &mut [f32]| cb.call(obs, px)));
            }
        }
        tsk_status::TSK_OK
    })
}

/// One inference: the observation (and, when `image` is not NULL, `image_len` pixels of every
/// image input, Σ C·H·W in input order, in [0, 1]; with `image` NULL the image callback is
/// used) → `*out`, the de-normalised absolute waypoints. Allocates (tract): run it in a policy
/// thread, never in the 1 kHz loop. A wrong pixel count or a non-finite input gives
/// TSK_ERR_POLICY_INPUT; `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_infer(
    policy: *mut tsk_policy,
    obs: *const tsk_policy_observation,
    image: *const f32,
    image_len: usize,
    out: *mut tsk_policy_action,
) -> tsk_status {
    guard(|| {
        if policy.is_null() || obs.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        // SAFETY: non-NULL live handle, used by one thread (the handle's contract).
        let p = unsafe { &mut (*policy).inner };
        // SAFETY: `obs` non-NULL, points at one observation.
        let o = Observation::from(unsafe { &*obs });
        let pixels = if image.is_null() {
            if image_len != 0 {
                return tsk_status::TSK_ERR_NULL_POINTER;
            }
            None
        } else {
            // SAFETY: the caller guarantees `image_len` readable floats at `image`.
            match unsafe { caller_slice(image, image_len) } {
                Ok(s) => Some(s),
                Err(e) => return e,
            }
        };
        let mut chunk = ActionChunk::default();
        match p.infer_with_images(&o, pixels, &mut chunk) {
            Ok(()) => {
                // SAFETY: `out` checked non-NULL.
                unsafe { *out = tsk_policy_action::from(&chunk) };
                tsk_status::TSK_OK
            }
            Err(e) => policy_error(&e),
        }
    })
}

/// Limits and timing of a policy executor (defaults from tsk_policy_executor_config_default).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_policy_executor_config {
    /// Policy period T = waypoint spacing [s].
    pub period: f64,
    /// Waypoints per chunk N (1 … TSK_POLICY_MAX_STEPS).
    pub steps: usize,
    /// TSK_POLICY_ENSEMBLE or TSK_POLICY_REPLACE.
    pub buffer_mode: i32,
    /// Ensembling rate m ≥ 0 (ignored for replacement).
    pub ensemble_m: f64,
    /// Watchdog: hold after this many policy periods without an accepted chunk (≥ 1).
    pub stale_periods: u32,
    /// Workspace box every waypoint must lie in [m, base].
    pub workspace_min: [f64; 3],
    pub workspace_max: [f64; 3],
    /// Largest translation [m] and rotation [rad] between consecutive waypoints (one period);
    /// the first waypoint may be twice that from the current goal.
    pub max_step: f64,
    pub max_rotation_step: f64,
    /// Target bridge limits: translational and rotational speed [m/s, rad/s], acceleration
    /// [m/s², rad/s²] and jerk [m/s³, rad/s³].
    pub max_velocity: f64,
    pub max_acceleration: f64,
    pub max_jerk: f64,
    pub max_angular_velocity: f64,
    pub max_angular_acceleration: f64,
    pub max_angular_jerk: f64,
}

fn config_from_c(c: &tsk_policy_executor_config) -> Result<ExecutorConfig, tsk_status> {
    let mut cfg = ExecutorConfig::new(c.period, c.steps);
    cfg.mode = match c.buffer_mode {
        TSK_POLICY_ENSEMBLE => BufferMode::TemporalEnsemble { m: c.ensemble_m },
        TSK_POLICY_REPLACE => BufferMode::Replace,
        other => return Err(fail(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("buffer_mode {other}: use TSK_POLICY_ENSEMBLE or TSK_POLICY_REPLACE"))),
    };
    if c.buffer_mode == TSK_POLICY_ENSEMBLE && !(c.ensemble_m.is_finite() && c.ensemble_m >= 0.0) {
        return Err(fail(tsk_status::TSK_ERR_POLICY_CONFIG, format!("ensemble_m must be finite and ≥ 0, got {}", c.ensemble_m)));
    }
    cfg.stale_periods = c.stale_periods;
    cfg.workspace_min = c.workspace_min;
    cfg.workspace_max = c.workspace_max;
    cfg.max_step = c.max_step;
    cfg.max_rotation_step = c.max_rotation_step;
    let b = &mut cfg.bridge;
    b.max_velocity = [c.max_velocity, c.max_angular_velocity];
    b.max_acceleration = [c.max_acceleration, c.max_angular_acceleration];
    b.max_jerk = [c.max_jerk, c.max_angular_jerk];
    cfg.validate().map_err(|e| policy_error(&e))?;
    Ok(cfg)
}

/// The defaults for a policy at period `period` [s] with `steps` waypoints per chunk: temporal
/// ensembling with m = 0.01, hold after 3 periods, a ±0.9 m × ±0.9 m × 0 … 1.2 m workspace, 2 cm
/// and 0.1 rad per period, the target bridge's default limits. Values are not validated here
/// (tsk_policy_executor_new does).
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_config_default(period: f64, steps: usize, out: *mut tsk_policy_executor_config) -> tsk_status {
    guard(|| {
        if out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        let cfg = ExecutorConfig::new(period, steps);
        let m = match cfg.mode {
            BufferMode::TemporalEnsemble { m } => m,
            BufferMode::Replace => 0.0,
        };
        let b = &cfg.bridge;
        let c = tsk_policy_executor_config {
            period,
            steps,
            buffer_mode: TSK_POLICY_ENSEMBLE,
            ensemble_m: m,
            stale_periods: cfg.stale_periods,
            workspace_min: cfg.workspace_min,
            workspace_max: cfg.workspace_max,
            max_step: cfg.max_step,
            max_rotation_step: cfg.max_rotation_step,
            max_velocity: b.max_velocity[0],
            max_acceleration: b.max_acceleration[0],
            max_jerk: b.max_jerk[0],
            max_angular_velocity: b.max_velocity[1],
            max_angular_acceleration: b.max_acceleration[1],
            max_angular_jerk: b.max_jerk[1],
        };
        // SAFETY: `out` checked non-NULL.
        unsafe { *out = c };
        tsk_status::TSK_OK
    })
}

/// The controller target for this tick: pose, twist and acceleration, to be copied into
/// tsk_control_input's target fields.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_policy_reference {
    /// [m], (w, x, y, z), [m/s, rad/s], [m/s², rad/s²], base frame.
    pub position: [f64; 3],
    pub orientation: [f64; 4],
    pub velocity: [f64; 6],
    pub acceleration: [f64; 6],
    /// The goal the bridge is moving towards (position [m]).
    pub goal_position: [f64; 3],
    /// TSK_POLICY_WAITING, TSK_POLICY_FOLLOWING or TSK_POLICY_HOLDING.
    pub status: i32,
}

/// Cumulative counters of an executor and its policy thread.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_policy_counters {
    /// Chunks accepted, and refused by reason (non-finite or non-unit quaternion, outside the
    /// workspace, a step larger than allowed).
    pub accepted: u64,
    pub rejected_non_finite: u64,
    pub rejected_workspace: u64,
    pub rejected_step: u64,
    /// Times the watchdog started a hold, and ticks spent holding.
    pub holds: u64,
    pub hold_ticks: u64,
    /// Ticks whose goal motion was clipped by the per-tick bound.
    pub goal_clamped: u64,
    /// Chunks submitted with tsk_policy_executor_submit.
    pub submitted: u64,
    /// Policy thread (0 until started): observations handed over, answered, chunks published,
    /// inferences that failed.
    pub observations: u64,
    pub answered: u64,
    pub published: u64,
    pub policy_errors: u64,
    /// Mean and largest inference time [s] of the policy thread.
    pub inference_mean: f64,
    pub inference_max: f64,
}

struct LoopSide {
    exec: ActionExecutor,
    observations: Option<SlotWriter<Observation>>,
    runner: Option<PolicyRunner>,
    last_observation: f64,
    observations_sent: u64,
    period: f64,
}

/// The 1 kHz side of a learned policy. Thread safety: tsk_policy_executor_submit may be called
/// from one other thread (the caller's policy thread) while the loop steps; every other call
/// on an executor must come from one thread (the loop's). tsk_policy_executor_step never
/// blocks or allocates. Ownership: tsk_policy_executor_new, tsk_policy_executor_free (which
/// stops and joins a started policy thread).
pub struct tsk_policy_executor {
    /// The chunk slot's writing end, for tsk_policy_executor_submit; taken by the policy thread
    /// on start. The loop never locks it.
    writer: Mutex<Option<SlotWriter<ActionChunk>>>,
    submitted: std::sync::atomic::AtomicU64,
    loop_side: UnsafeCell<LoopSide>,
}

// SAFETY: `loop_side` is only reached from the loop thread (the handle's documented contract);
// the only call allowed from another thread, submit, touches `writer` (a Mutex) and `submitted`
// (atomic) alone, so no data is shared without synchronisation.
unsafe impl Sync for tsk_policy_executor {}

fn waypoint7(p: &[f64; 7]) -> Result<Waypoint, tsk_status> {
    if p.iter().any(|v| !v.is_finite()) {
        return Err(tsk_status::TSK_ERR_NON_FINITE);
    }
    let n = (p[3] * p[3] + p[4] * p[4] + p[5] * p[5] + p[6] * p[6]).sqrt();
    if (n - 1.0).abs() > 1e-6 {
        return Err(fail(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("start orientation is not a unit quaternion (norm {n})")));
    }
    Ok(Waypoint { position: [p[0], p[1], p[2]], orientation: [p[3] / n, p[4] / n, p[5] / n, p[6] / n] })
}

/// A new executor holding `start_pose` (7 doubles: position [m] then quaternion w x y z; the
/// robot's current pose) from robot time `t0` [s]. Invalid limits give TSK_ERR_POLICY_CONFIG
/// (details: tsk_last_error_message).
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_new(
    config: *const tsk_policy_executor_config,
    start_pose: *const f64,
    t0: f64,
    out: *mut *mut tsk_policy_executor,
) -> tsk_status {
    guard(|| {
        if config.is_null() || start_pose.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        if !t0.is_finite() {
            return tsk_status::TSK_ERR_NON_FINITE;
        }
        // SAFETY: non-NULL; the caller provides one config.
        let cfg = match config_from_c(unsafe { &*config }) {
            Ok(c) => c,
            Err(e) => return e,
        };
        // SAFETY: the caller provides 7 readable doubles at `start_pose`.
        let pose: [f64; 7] = match unsafe { caller_slice(start_pose, 7) } {
            Ok(s) => s.try_into().expect("7 elements"),
            Err(e) => return e,
        };
        let start = match waypoint7(&pose) {
            Ok(w) => w,
            Err(e) => return e,
        };
        let period = cfg.period;
        let (writer, reader) = slot(ActionChunk::default());
        let exec = match ActionExecutor::new(cfg, reader, start, t0) {
            Ok(e) => e,
            Err(e) => return policy_error(&e),
        };
        let h = tsk_policy_executor {
            writer: Mutex::new(Some(writer)),
            submitted: Default::default(),
            loop_side: UnsafeCell::new(LoopSide {
                exec,
                observations: None,
                runner: None,
                last_observation: f64::NEG_INFINITY,
                observations_sent: 0,
                period,
            }),
        };
        // SAFETY: `out` checked non-NULL.
        unsafe { *out = crate::into_handle(h) };
        tsk_status::TSK_OK
    })
}

/// Stops and joins the policy thread (if started) and releases the executor. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_free(executor: *mut tsk_policy_executor) {
    // SAFETY: `executor` is NULL or a handle from tsk_policy_executor_new (checked live).
    unsafe { crate::free_handle(executor) }
}

/// Hands a chunk computed by the caller's own policy to the executor (any one thread, while
/// the loop steps). The chunk is checked against the bounds at the next tick, not here: a
/// refused chunk is counted (tsk_policy_executor_get_counters), never followed. A newer
/// submit before that tick replaces this one. TSK_ERR_POLICY_BUSY once a policy thread owns the
/// slot (tsk_policy_executor_start).
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_submit(executor: *const tsk_policy_executor, action: *const tsk_policy_action) -> tsk_status {
    guard(|| {
        if executor.is_null() || action.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        // SAFETY: non-NULL live handle; only `writer` and `submitted` are touched (see Sync).
        let ex = unsafe { &*executor };
        // SAFETY: `action` non-NULL, one chunk.
        let chunk = ActionChunk::from(unsafe { &*action });
        let mut w = ex.writer.lock().unwrap_or_else(|p| p.into_inner());
        match w.as_mut() {
            Some(w) => {
                w.write(&chunk);
                ex.submitted.fetch_add(1, Ordering::Relaxed);
                tsk_status::TSK_OK
            }
            None => fail(tsk_status::TSK_ERR_POLICY_BUSY, "a policy thread owns this executor (tsk_policy_executor_start)"),
        }
    })
}

/// Starts the policy thread: `*policy` is moved into the executor (set to NULL on success; on
/// failure it stays the caller's). From then on every tsk_policy_executor_step hands its
/// observation to the thread once per policy period, the thread runs the inference and its
/// chunk reaches the loop through a lock-free slot. Call from the loop thread, before or
/// between steps. TSK_ERR_POLICY_BUSY when already started; TSK_ERR_POLICY_CONFIG when the
/// policy's period or N differs from the executor's.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_start(executor: *mut tsk_policy_executor, policy: *mut *mut tsk_policy) -> tsk_status {
    guard(|| {
        if executor.is_null() || policy.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        // SAFETY: `policy` non-NULL, points at a pointer slot.
        let p = unsafe { *policy };
        if p.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        // SAFETY: non-NULL live handle, called from the loop thread (contract).
        let ex = unsafe { &*executor };
        // SAFETY: the loop side is only reached from this (the loop) thread.
        let side = unsafe { &mut *ex.loop_side.get() };
        if side.runner.is_some() {
            return fail(tsk_status::TSK_ERR_POLICY_BUSY, "the policy thread is already running");
        }
        {
            // SAFETY: `p` is a live tsk_policy handle (checked by take_handle below before use).
            let spec = unsafe { (*p).inner.spec() };
            if (spec.period() - side.period).abs() > 1e-9 || spec.action.steps > side.exec_steps() {
                return fail(
                    tsk_status::TSK_ERR_POLICY_CONFIG,
                    format!("policy period {} s / N {} do not match the executor's {} s / N {}", spec.period(), spec.action.steps, side.period, side.exec_steps()),
                );
            }
        }
        let mut wguard = ex.writer.lock().unwrap_or_else(|e| e.into_inner());
        let Some(writer) = wguard.take() else {
            return fail(tsk_status::TSK_ERR_POLICY_BUSY, "the chunk slot is already taken");
        };
        // SAFETY: `p` came from tsk_policy_load; take_handle checks it is live and unregisters it.
        let owned = match unsafe { crate::take_handle(p) } {
            Some(b) => b,
            None => {
                *wguard = Some(writer);
                return fail(tsk_status::TSK_ERR_INVALID_PARAMETER, "not a live tsk_policy handle");
            }
        };
        let (ow, or) = slot(Observation::default());
        match PolicyRunner::spawn(Box::new(owned.inner), or, writer) {
            Ok(r) => {
                side.runner = Some(r);
                side.observations = Some(ow);
                // SAFETY: `policy` non-NULL (checked).
                unsafe { *policy = std::ptr::null_mut() };
                tsk_status::TSK_OK
            }
            Err(e) => policy_error(&e),
        }
    })
}

impl LoopSide {
    fn exec_steps(&self) -> usize {
        self.exec.steps()
    }
}

/// One 1 kHz tick: hands `obs` to the policy thread when a policy period has passed since the
/// last hand-over (only once started), takes a new chunk if one arrived (checked against the
/// bounds before anything follows it), advances the buffer, watchdog and target bridge by `dt`
/// [s], and writes the controller target to `*out`. `obs->time` is the robot clock. Never
/// blocks or allocates. NaN in `obs` gives TSK_ERR_NON_FINITE and changes nothing.
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_step(
    executor: *mut tsk_policy_executor,
    obs: *const tsk_policy_observation,
    dt: f64,
    out: *mut tsk_policy_reference,
) -> tsk_status {
    guard(|| {
        if executor.is_null() || obs.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        // SAFETY: `obs` non-NULL, one observation.
        let o = unsafe { &*obs };
        let finite = [o.time, dt].iter().chain(&o.position).chain(&o.orientation).chain(&o.twist).chain(&o.wrench).chain(&o.q).chain(&o.dq).all(|v| v.is_finite());
        if !finite {
            return tsk_status::TSK_ERR_NON_FINITE;
        }
        if !(dt > 0.0 && dt <= 0.1) {
            return tsk_status::TSK_ERR_INVALID_PARAMETER;
        }
        // SAFETY: non-NULL live handle; the loop side is only reached from the loop thread.
        let side = unsafe { &mut *(*executor).loop_side.get() };
        if let Some(w) = side.observations.as_mut() {
            if o.time - side.last_observation >= side.period - 0.5 * dt {
                w.write(&Observation::from(o));
                side.last_observation = o.time;
                side.observations_sent += 1;
            }
        }
        let r = *side.exec.step(o.time, dt);
        let c = r.orientation.quaternion().coords; // (x, y, z, w)
        let reference = tsk_policy_reference {
            position: [r.position.x, r.position.y, r.position.z],
            orientation: [c[3], c[0], c[1], c[2]],
            velocity: r.velocity.into(),
            acceleration: r.acceleration.into(),
            goal_position: side.exec.goal().position,
            status: side.exec.status() as i32,
        };
        // SAFETY: `out` checked non-NULL.
        unsafe { *out = reference };
        tsk_status::TSK_OK
    })
}

/// Fills `*out` with the executor's and its policy thread's counters (loop thread).
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_get_counters(executor: *const tsk_policy_executor, out: *mut tsk_policy_counters) -> tsk_status {
    guard(|| {
        if executor.is_null() || out.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        // SAFETY: non-NULL live handle; read from the loop thread (contract).
        let ex = unsafe { &*executor };
        // SAFETY: as above.
        let side = unsafe { &*ex.loop_side.get() };
        let k = side.exec.counters();
        let mut c = tsk_policy_counters {
            accepted: k.accepted,
            rejected_non_finite: k.rejected_non_finite,
            rejected_workspace: k.rejected_workspace,
            rejected_step: k.rejected_step,
            holds: k.holds,
            hold_ticks: k.hold_ticks,
            goal_clamped: k.goal_clamped,
            submitted: ex.submitted.load(Ordering::Relaxed),
            observations: side.observations_sent,
            ..Default::default()
        };
        if let Some(r) = &side.runner {
            let st = r.stats();
            c.answered = st.answered.load(Ordering::Acquire);
            c.published = st.published.load(Ordering::Acquire);
            c.policy_errors = st.errors.load(Ordering::Acquire);
            let total = st.total_ns.load(Ordering::Acquire) as f64 * 1e-9;
            c.inference_mean = if c.answered > 0 { total / c.answered as f64 } else { 0.0 };
            c.inference_max = st.max_ns.load(Ordering::Acquire) as f64 * 1e-9;
        }
        // SAFETY: `out` checked non-NULL.
        unsafe { *out = c };
        tsk_status::TSK_OK
    })
}

/// Checks a chunk against the executor's bounds now, without submitting it: TSK_OK, or
/// TSK_ERR_POLICY_REFUSED with the reason in tsk_last_error_message (loop thread).
#[no_mangle]
pub unsafe extern "C" fn tsk_policy_executor_check(executor: *const tsk_policy_executor, action: *const tsk_policy_action) -> tsk_status {
    guard(|| {
        if executor.is_null() || action.is_null() {
            return tsk_status::TSK_ERR_NULL_POINTER;
        }
        // SAFETY: non-NULL live handle, loop thread.
        let side = unsafe { &*(*executor).loop_side.get() };
        // SAFETY: `action` non-NULL.
        let chunk = ActionChunk::from(unsafe { &*action });
        match side.exec.check(&chunk) {
            Ok(()) => tsk_status::TSK_OK,
            Err(Refusal::NonFinite) => fail(tsk_status::TSK_ERR_POLICY_REFUSED, "a waypoint is not finite, a quaternion is not unit, or len/period/time is invalid"),
            Err(Refusal::Workspace) => fail(tsk_status::TSK_ERR_POLICY_REFUSED, "a waypoint lies outside the workspace box"),
            Err(Refusal::Step) => fail(tsk_status::TSK_ERR_POLICY_REFUSED, "a step between waypoints (or from the current goal) exceeds max_step / max_rotation_step"),
        }
    })
}

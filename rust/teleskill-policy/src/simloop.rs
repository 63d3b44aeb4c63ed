//! Closed loop in the built-in simulator, and scripted demonstrations to learn from.
//!
//! The demonstrated task ([`DemoTask`]) is a curved move of the tip from its start pose,
//! commanded the way a teleoperator would: a command pose moving along the path (trapezoidal
//! speed with smooth ramps), fed to the target bridge every tick; the robot follows through
//! the impedance controller and its safety layer. [`record_demonstrations`] records such runs
//! (from perturbed starts) with the [`Recorder`]; [`run_policy`] closes the loop through a
//! policy thread, the [`ActionExecutor`] and the same controller.
//!
//! The simulated camera ([`render_tip_image`]) looks down on the workspace: a 0.4 m × 0.4 m
//! field centred on the task's start, the tip drawn as a Gaussian spot (σ = 2 px), quantised
//! to 8 bits as the recorded PGM frames are.
//!
//! Simulation runs in lock step: the loop publishes an observation every policy period and,
//! `latency_ticks` later, waits (wall clock, bounded) for the policy thread's answer before
//! simulating on — so a run is reproducible whatever the machine's load. The executor itself
//! only ever polls.

use crate::executor::{ActionExecutor, ExecutorConfig, ExecutorCounters, ExecutorStatus};
use crate::recorder::{write_pgm, Recorder, Sample};
use crate::runner::PolicyRunner;
use crate::slot::slot;
use crate::{ActionChunk, Observation, Policy, PolicyError, Waypoint};
use nalgebra::Vector3;
use std::time::{Duration, Instant};
use teleskill_control::bridge::{BridgeConfig, TargetBridge};
use teleskill_control::orientation::quaternion_from_matrix;
use teleskill_control::{ControlInput, ControlOutput, ControllerConfig, SafetyCounters, SimConfig, Simulator, TaskController, Vector7};

/// Control period of the simulated loop [s].
pub const DT: f64 = 1e-3;
/// Side of the simulated camera field [m].
pub const CAMERA_FIELD: f64 = 0.4;

/// The demonstrated task.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoTask {
    /// End minus start of the path [m, base].
    pub displacement: [f64; 3],
    /// Sideways bulge: added as arc·sin(π·s) along the path [m].
    pub arc: [f64; 3],
    /// Time to travel the path [s] and length of the speed ramps [s].
    pub duration: f64,
    pub ramp: f64,
}

impl Default for DemoTask {
    fn default() -> Self {
        DemoTask { displacement: [0.12, 0.0, -0.08], arc: [0.0, 0.06, 0.0], duration: 4.0, ramp: 0.3 }
    }
}

impl DemoTask {
    /// Path progress s ∈ [0, 1] at time t: trapezoidal speed, smoothstep-shaped ramps.
    pub fn progress(&self, t: f64) -> f64 {
        let (tf, r) = (self.duration, self.ramp.min(self.duration / 2.0));
        if t <= 0.0 {
            return 0.0;
        }
        if t >= tf {
            return 1.0;
        }
        let v = 1.0 / (tf - r); // cruise speed so that the area is 1
        // ramp: speed v·σ(τ), σ = 3τ² − 2τ³, integral r·v·(τ³ − τ⁴/2)
        let ramp_dist = |tau: f64| r * v * (tau.powi(3) - 0.5 * tau.powi(4));
        if t < r {
            ramp_dist(t / r)
        } else if t <= tf - r {
            ramp_dist(1.0) + v * (t - r)
        } else {
            1.0 - ramp_dist((tf - t) / r)
        }
    }

    /// Commanded position at time t for a path starting at `start`.
    pub fn position(&self, start: &Vector3<f64>, t: f64) -> Vector3<f64> {
        let s = self.progress(t);
        start + Vector3::from(self.displacement) * s + Vector3::from(self.arc) * (std::f64::consts::PI * s).sin()
    }
}

/// Renders the simulated camera frame for a tip position into `out` ([H·W], values in [0, 1]).
pub fn render_tip_image(centre: &[f64; 3], position: &[f64; 3], width: usize, height: usize, out: &mut [f32]) {
    let px = (position[0] - centre[0]) / CAMERA_FIELD * width as f64 + width as f64 / 2.0;
    let py = (position[1] - centre[1]) / CAMERA_FIELD * height as f64 + height as f64 / 2.0;
    let inv = 1.0 / (2.0 * 2.0 * 2.0);
    for r in 0..height {
        for c in 0..width {
            let d2 = (c as f64 + 0.5 - px).powi(2) + (r as f64 + 0.5 - py).powi(2);
            out[r * width + c] = (((-d2 * inv).exp() * 255.0).round() / 255.0) as f32;
        }
    }
}

struct Plant {
    sim: Simulator,
    ctrl: TaskController,
    input: ControlInput,
    out: ControlOutput,
}

impl Plant {
    fn new(q0: &[f64; 7]) -> Result<Self, PolicyError> {
        let model = teleskill::panda::panda();
        let cfgc = ControllerConfig::panda(&model);
        let ctrl = TaskController::new(&model, cfgc).map_err(|e| PolicyError::Config(e.to_string()))?;
        let sim = Simulator::new(&model, SimConfig::default(), q0).map_err(|e| PolicyError::Config(e.to_string()))?;
        let (r, p) = sim.tip();
        let input = ControlInput::at_rest(q0, *p, quaternion_from_matrix(r));
        Ok(Plant { sim, ctrl, input, out: ControlOutput::default() })
    }

    fn observation(&self) -> Observation {
        let (r, p) = self.sim.tip();
        let q = quaternion_from_matrix(r).quaternion().coords;
        let twist = self.sim.dynamics().jacobian.matrix * self.sim.dq;
        let w = self.sim.measured_wrench();
        let mut o = Observation {
            time: self.sim.time,
            position: [p.x, p.y, p.z],
            orientation: [q[3], q[0], q[1], q[2]],
            ..Default::default()
        };
        for k in 0..6 {
            o.twist[k] = twist[k];
            o.wrench[k] = w[k];
        }
        for k in 0..7 {
            o.q[k] = self.sim.q[k];
            o.dq[k] = self.sim.dq[k];
        }
        o
    }

    /// One control tick toward the reference; allocation-free.
    fn tick(&mut self, reference: &teleskill_control::bridge::Reference) -> Result<(), PolicyError> {
        let t = self.sim.time;
        self.input.time = t;
        self.input.q = Vector7::from_column_slice(self.sim.q.as_slice());
        self.input.dq = Vector7::from_column_slice(self.sim.dq.as_slice());
        self.input.wrench_ext = self.sim.measured_wrench();
        self.input.target_position = reference.position;
        self.input.target_orientation = reference.orientation;
        self.input.target_velocity = reference.velocity;
        self.input.target_acceleration = reference.acceleration;
        self.input.target_time = t;
        self.ctrl.step(&self.input, &mut self.out);
        self.sim.step(&self.out.tau).map_err(|e| PolicyError::Inference(format!("simulator: {e}")))
    }
}

/// Perturbed start configuration of demonstration `episode` (episode 0 = `base`).
pub fn perturbed_start(base: &[f64; 7], episode: usize, amplitude: f64) -> [f64; 7] {
    let mut q = *base;
    if episode == 0 {
        return q;
    }
    // a fixed low-discrepancy pattern (no RNG dependency): golden-ratio sequence per joint
    for (j, qj) in q.iter_mut().enumerate() {
        let x = ((episode * 7 + j) as f64 * 0.618_033_988_749_895).fract();
        *qj += amplitude * (2.0 * x - 1.0);
    }
    q
}

/// Demonstration settings.
#[derive(Debug, Clone)]
pub struct DemoConfig {
    pub task: DemoTask,
    pub episodes: usize,
    /// Joint perturbation of the starts [rad].
    pub start_perturbation: f64,
    /// Extra time after the path ends [s].
    pub settle: f64,
    pub rate_hz: f64,
    pub horizon: usize,
    pub image_size: usize,
    pub bridge: BridgeConfig,
}

impl Default for DemoConfig {
    fn default() -> Self {
        DemoConfig {
            task: DemoTask::default(),
            episodes: 6,
            start_perturbation: 0.04,
            settle: 1.0,
            rate_hz: 20.0,
            horizon: 10,
            image_size: 64,
            bridge: BridgeConfig::default(),
        }
    }
}

/// The tip position at `Q_READY` (the nominal start; the camera's centre).
pub fn nominal_start() -> [f64; 3] {
    let sim = Simulator::new(&teleskill::panda::panda(), SimConfig::default(), &teleskill::panda::Q_READY).expect("the built-in Panda loads");
    let p = sim.tip().1;
    [p.x, p.y, p.z]
}

/// Runs and records the demonstrations into `dir`. Each perturbed start is blended into the
/// nominal path over the first half of the move (cmd = nominal + (1 − σ)·(start − nominal start)).
pub fn record_demonstrations(dir: &std::path::Path, cfg: &DemoConfig) -> Result<Vec<std::path::PathBuf>, PolicyError> {
    let total = cfg.task.duration + cfg.settle;
    let mut rec = Recorder::new(dir, cfg.rate_hz, cfg.horizon, total + 1.0)?;
    let centre = nominal_start();
    let nominal = Vector3::from(centre);
    let n = cfg.image_size;
    let mut frame = vec![0.0f32; n * n];
    let mut out = Vec::new();
    for e in 0..cfg.episodes {
        let q0 = perturbed_start(&teleskill::panda::Q_READY, e, cfg.start_perturbation);
        let mut plant = Plant::new(&q0)?;
        let obs0 = plant.observation();
        let start = Vector3::from(obs0.position);
        let orientation = plant.input.target_orientation;
        let mut bridge = TargetBridge::new(cfg.bridge.clone(), start, orientation).map_err(|e| PolicyError::Config(e.to_string()))?;
        rec.start(0.0)?;
        let mut frames = 0u32;
        let steps = (total / DT).round() as usize;
        for _ in 0..steps {
            let t = plant.sim.time;
            let half = (t / (cfg.task.duration / 2.0)).clamp(0.0, 1.0);
            let sigma = half * half * (3.0 - 2.0 * half);
            let cmd = cfg.task.position(&nominal, t) + (start - nominal) * (1.0 - sigma);
            bridge.set_target(cmd, orientation);
            let reference = bridge.step(DT);
            if rec.due(t) {
                let obs = plant.observation();
                render_tip_image(&centre, &obs.position, n, n, &mut frame);
                let ep = rec.episode_dir();
                write_pgm(&ep.join(format!("frames/{frames:06}.pgm")), n, n, &frame)?;
                let c = orientation.quaternion().coords;
                let command = [cmd.x, cmd.y, cmd.z, c[3], c[0], c[1], c[2]];
                rec.push(&Sample { observation: obs, command, frame: Some((frames, t)) });
                frames += 1;
            }
            plant.tick(&reference)?;
        }
        out.push(rec.stop()?);
    }
    Ok(out)
}

/// Closed-loop run settings.
#[derive(Debug, Clone)]
pub struct RunConfig {
    pub executor: ExecutorConfig,
    pub duration: f64,
    /// Ticks between publishing an observation and the policy's answer becoming visible.
    pub latency_ticks: usize,
    /// Wall-clock bound on waiting for an answer (then the loop simulates on without it).
    pub answer_timeout: Duration,
    pub q0: [f64; 7],
    /// Keep one trace row every this many ticks.
    pub trace_every: usize,
}

impl RunConfig {
    pub fn new(period: f64, steps: usize, duration: f64) -> Self {
        RunConfig {
            executor: ExecutorConfig::new(period, steps),
            duration,
            latency_ticks: 5,
            answer_timeout: Duration::from_secs(2),
            q0: teleskill::panda::Q_READY,
            trace_every: 10,
        }
    }
}

/// One trace row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    pub time: f64,
    pub position: [f64; 3],
    pub goal: [f64; 3],
    pub reference: [f64; 3],
    pub status: ExecutorStatus,
    pub safety_flags: u32,
}

/// What a closed-loop run did.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub trace: Vec<TraceRow>,
    pub executor: ExecutorCounters,
    pub safety: SafetyCounters,
    pub answered: u64,
    pub published: u64,
    pub policy_errors: u64,
    pub last_policy_error: String,
    /// Mean and largest inference time [s].
    pub inference_mean: f64,
    pub inference_max: f64,
    /// Mean and largest time the executor's step added to a tick [s].
    pub executor_mean: f64,
    pub executor_max: f64,
    /// Allocations the loop thread made during the run's ticks (only counted with a counting
    /// global allocator installed; otherwise 0).
    pub loop_allocations: u64,
    pub timeouts: u64,
}

/// Runs `policy` in the simulator: the policy thread beside the 1 kHz loop.
/// `count_allocations` reads the calling thread's allocation count (pass `|| 0` without a counter).
pub fn run_policy(policy: Box<dyn Policy>, cfg: &RunConfig, count_allocations: &dyn Fn() -> u64) -> Result<RunResult, PolicyError> {
    let period = cfg.executor.period;
    let period_ticks = ((period / DT).round() as usize).max(1);
    let mut plant = Plant::new(&cfg.q0)?;
    let obs0 = plant.observation();
    let start = Waypoint { position: obs0.position, orientation: obs0.orientation };
    let (aw, ar) = slot(ActionChunk::default());
    let (mut ow, or) = slot(Observation::default());
    let mut exec = ActionExecutor::new(cfg.executor.clone(), ar, start, 0.0)?;
    let runner = PolicyRunner::spawn(policy, or, aw)?;
    let steps = (cfg.duration / DT).round() as usize;
    let mut trace = Vec::with_capacity(steps / cfg.trace_every.max(1) + 2);
    let (mut published_obs, mut timeouts) = (0u64, 0u64);
    let (mut exec_total, mut exec_max) = (0.0f64, 0.0f64);
    let mut allocations = 0u64;
    for k in 0..steps {
        let a0 = count_allocations();
        let t = plant.sim.time;
        if k % period_ticks == 0 {
            ow.write(&plant.observation());
            published_obs += 1;
        }
        if k % period_ticks == cfg.latency_ticks.min(period_ticks - 1) && !runner.wait_answered(published_obs, cfg.answer_timeout) {
            timeouts += 1;
        }
        let started = Instant::now();
        let reference = *exec.step(t, DT);
        let el = started.elapsed().as_secs_f64();
        plant.tick(&reference)?;
        exec_total += el;
        exec_max = exec_max.max(el);
        if k % cfg.trace_every.max(1) == 0 {
            let p = plant.sim.tip().1;
            trace.push(TraceRow {
                time: t,
                position: [p.x, p.y, p.z],
                goal: exec.goal().position,
                reference: [reference.position.x, reference.position.y, reference.position.z],
                status: exec.status(),
                safety_flags: plant.out.safety_flags,
            });
        }
        allocations += count_allocations() - a0;
    }
    let st = runner.stats();
    let answered = st.answered.load(std::sync::atomic::Ordering::Acquire);
    let total_ns = st.total_ns.load(std::sync::atomic::Ordering::Acquire) as f64;
    Ok(RunResult {
        trace,
        executor: *exec.counters(),
        safety: plant.out.safety_counters,
        answered,
        published: st.published.load(std::sync::atomic::Ordering::Acquire),
        policy_errors: st.errors.load(std::sync::atomic::Ordering::Acquire),
        last_policy_error: st.last_error.lock().map(|s| s.clone()).unwrap_or_default(),
        inference_mean: if answered > 0 { total_ns * 1e-9 / answered as f64 } else { 0.0 },
        inference_max: st.max_ns.load(std::sync::atomic::Ordering::Acquire) as f64 * 1e-9,
        executor_mean: exec_total / steps.max(1) as f64,
        executor_max: exec_max,
        loop_allocations: allocations,
        timeouts,
    })
}

/// An image source for [`crate::OnnxPolicy`] drawing the simulated camera (single channel).
pub fn sim_camera(width: usize, height: usize) -> crate::model::ImageSource {
    let centre = nominal_start();
    Box::new(move |obs: &Observation, out: &mut [f32]| {
        if out.len() != width * height {
            return false;
        }
        render_tip_image(&centre, &obs.position, width, height, out);
        true
    })
}

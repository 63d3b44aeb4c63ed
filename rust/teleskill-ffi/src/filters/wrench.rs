//! Force/torque processing over the C ABI: the F/T Kalman configuration (constant or
//! constant-rate model, thesis §5.4: "we adopted the Kalman filter to reduce the noise"), its
//! counters, the wrench pipeline (tare, tool gravity, sensor/EE/base frames with covariances),
//! the front-end for libfranka's `O_F_ext_hat_K`, and tool identification from static readings.
//!
//! Poses cross the ABI as 4×4 homogeneous matrices in column-major order, exactly like
//! libfranka's `RobotState::O_T_EE` / `F_T_EE` arrays and Eigen's default storage: element
//! `(row r, column c)` is at index `4c + r`, the translation [m] at indices 12, 13, 14 and the
//! last row (indices 3, 7, 11, 15) is (0, 0, 0, 1). A matrix whose last row is not (0, 0, 0, 1)
//! or whose rotation is not orthonormal with determinant +1 gives TSK_ERR_NOT_A_TRANSFORM — a
//! row-major matrix with a non-zero translation is caught by the last-row test. Set-up calls
//! (configuration, tare, identification) require orthonormality to 1e-9 (the filters crate's
//! tolerance), the per-cycle steps to 1e-6 (poses computed by forward kinematics).
//!
//! Wrenches are `[f; τ]` (N, N·m), forces first; 6×6 covariances are column-major (they are
//! symmetric, so the layout only matters to callers who check it).

use crate::boundary::{guard, Handle};
use crate::errors::filter_error;
use super::kalman::{tsk_ft_filter, FtKalman};
use crate::{set_last_error, tsk_status};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector6};
use teleskill_filters::kalman::{ft_constant_model, ft_constant_rate_model, Gate, KalmanFilter, KalmanState};
use teleskill_filters::wrench::{
    identify_tool, FrankaWrenchFilter, StaticReading, ToolPayload, Transform, WrenchInput, WrenchOutput, WrenchPipeline, WrenchPipelineConfig,
    STANDARD_GRAVITY,
};
use teleskill_filters::Status;

/// `tsk_ft_kalman_config.model`: constant wrench, x = w (6 states), F = H = I, Q = diag(q)·dt.
pub const TSK_FT_MODEL_CONSTANT: i32 = 0;
/// `tsk_ft_kalman_config.model`: constant rate, x = (w, ẇ) (12 states), F = [[I, dt·I], [0, I]],
/// white-noise rate change of spectral density q per axis (Bar-Shalom et al. 2001 eq. 6.2.2-12).
pub const TSK_FT_MODEL_CONSTANT_RATE: i32 = 1;
/// The χ² 0.999 quantile for 6 degrees of freedom (scipy `chi2.ppf(0.999, 6)`): as a gate, a
/// correct 6-axis sample is rejected once in a thousand.
pub const TSK_FT_GATE_CHI2_999: f64 = 22.457744;
/// `sample_status` of a step: the sample was fused.
pub const TSK_SAMPLE_FUSED: i32 = 0;
/// `sample_status` of a step: the sample (or pose) was non-finite and not fused; the time
/// update ran, so the estimate is the prediction.
pub const TSK_SAMPLE_REJECTED_NON_FINITE: i32 = 1;
/// `sample_status` of a step: the sample failed the χ² innovation gate and was not fused.
pub const TSK_SAMPLE_REJECTED_OUTLIER: i32 = 2;

/// Default F/T noise: 0.1 N and 0.01 N·m standard deviation (a 1 kHz strain-gauge sensor).
const DEFAULT_FORCE_VARIANCE: f64 = 1e-2;
const DEFAULT_TORQUE_VARIANCE: f64 = 1e-4;
/// Default random-walk intensity per unit of measurement variance [1/s]: with dt = 1 ms the
/// steady-state gain is ≈ 0.095, a ≈ 16 Hz first-order response.
const DEFAULT_PROCESS_PER_VARIANCE: f64 = 10.0;
/// Default initial variance of every state.
const DEFAULT_INITIAL_VARIANCE: f64 = 1.0;
const SETUP_ROTATION_TOLERANCE: f64 = 1e-9;
const STEP_ROTATION_TOLERANCE: f64 = 1e-6;
const LAST_ROW_TOLERANCE: f64 = 1e-9;

/// Configuration of an F/T Kalman filter (used by `tsk_ft_filter_new_with_config`, the wrench
/// pipeline and the `O_F_ext_hat_K` front-end). Fill with `tsk_ft_kalman_config_default`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_ft_kalman_config {
    /// Sample time [s] > 0 (default 0.001, the Franka control period).
    pub sample_time: f64,
    /// TSK_FT_MODEL_CONSTANT (default) or TSK_FT_MODEL_CONSTANT_RATE.
    pub model: i32,
    /// Process noise per axis ≥ 0: random-walk intensity [N²/s ×3, (N·m)²/s ×3] for the constant
    /// model (default 10 × measurement_noise), rate-change spectral density [N²/s³, (N·m)²/s³]
    /// for the constant-rate model (choose it afresh when switching models).
    pub process_noise: [f64; 6],
    /// Measurement noise variance per axis > 0 [N² ×3, (N·m)² ×3] (default 0.01 and 1e-4).
    pub measurement_noise: [f64; 6],
    /// Initial variance of every state, P₀ = p0·I, > 0 (default 1).
    pub initial_variance: f64,
    /// Gate on the squared Mahalanobis distance of the innovation; ≤ 0 disables it (default 0).
    /// TSK_FT_GATE_CHI2_999 rejects one correct sample in a thousand.
    pub gate: f64,
}

impl Default for tsk_ft_kalman_config {
    fn default() -> Self {
        let (f, t) = (DEFAULT_FORCE_VARIANCE, DEFAULT_TORQUE_VARIANCE);
        let r = [f, f, f, t, t, t];
        Self {
            sample_time: teleskill_filters::lowpass::FRANKA_SAMPLE_TIME_S,
            model: TSK_FT_MODEL_CONSTANT,
            process_noise: r.map(|v| v * DEFAULT_PROCESS_PER_VARIANCE),
            measurement_noise: r,
            initial_variance: DEFAULT_INITIAL_VARIANCE,
            gate: 0.0,
        }
    }
}

fn config_error(message: &str) -> tsk_status {
    set_last_error(message.to_string());
    tsk_status::TSK_ERR_FILTER_CONFIG
}

impl_handle!(tsk_wrench_pipeline, tsk_franka_wrench_filter);

fn build_kalman(c: &tsk_ft_kalman_config) -> Result<FtKalman, tsk_status> {
    if c.model != TSK_FT_MODEL_CONSTANT && c.model != TSK_FT_MODEL_CONSTANT_RATE {
        return Err(tsk_status::TSK_ERR_INVALID_PARAMETER);
    }
    let all = [c.sample_time, c.initial_variance, c.gate].into_iter().chain(c.process_noise).chain(c.measurement_noise);
    if all.into_iter().any(|v| !v.is_finite()) {
        set_last_error("F/T Kalman configuration: a value is NaN or infinite".into());
        return Err(tsk_status::TSK_ERR_NON_FINITE);
    }
    if c.sample_time <= 0.0 {
        return Err(config_error("sample_time must be > 0"));
    }
    if c.process_noise.iter().any(|&q| q < 0.0) {
        return Err(config_error("process_noise must be ≥ 0"));
    }
    if c.measurement_noise.iter().any(|&r| r <= 0.0) {
        return Err(config_error("measurement_noise must be > 0"));
    }
    if c.initial_variance <= 0.0 {
        return Err(config_error("initial_variance must be > 0"));
    }
    let gate = if c.gate > 0.0 { Gate::Mahalanobis(c.gate) } else { Gate::Off };
    let built = if c.model == TSK_FT_MODEL_CONSTANT {
        ft_constant_model(c.sample_time, &c.process_noise, &c.measurement_noise).and_then(|m| {
            KalmanFilter::new(m, KalmanState { x: SVector::zeros(), p: SMatrix::identity() * c.initial_variance }, gate).map(FtKalman::Constant)
        })
    } else {
        ft_constant_rate_model(c.sample_time, &c.process_noise, &c.measurement_noise).and_then(|m| {
            KalmanFilter::new(m, KalmanState { x: SVector::zeros(), p: SMatrix::identity() * c.initial_variance }, gate).map(FtKalman::ConstantRate)
        })
    };
    built.map_err(filter_error)
}

/// Fills `*out` with the defaults documented on each field of `tsk_ft_kalman_config`.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_ft_kalman_config_default(out: *mut tsk_ft_kalman_config) -> tsk_status {
    guard(|| {
        try_out!(out).write(tsk_ft_kalman_config::default());
        Ok(())
    })
}

/// Creates an F/T Kalman filter from a configuration (either model). Bad values give
/// TSK_ERR_FILTER_CONFIG or TSK_ERR_NON_FINITE (reason in tsk_last_error_message), an unknown
/// `model` TSK_ERR_INVALID_PARAMETER. `*out` is written only on success; step it with
/// `tsk_ft_filter_step` (the estimate is the wrench part of the state).
#[no_mangle]
pub unsafe extern "C" fn tsk_ft_filter_new_with_config(config: *const tsk_ft_kalman_config, out: *mut *mut tsk_ft_filter) -> tsk_status {
    guard(|| {
        require!(config, out);
        let k = build_kalman(try_ref!(config))?;
        try_out!(out).write(tsk_ft_filter { inner: k }.into_raw());
        Ok(())
    })
}

/// What a Kalman filter did with the samples offered to it, and the last innovation test.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_kalman_diagnostics {
    /// Samples fused.
    pub updated: u64,
    /// Samples (or poses) rejected as non-finite.
    pub rejected_non_finite: u64,
    /// Samples rejected by the χ² gate.
    pub rejected_outlier: u64,
    /// Squared Mahalanobis distance νᵀS⁻¹ν of the last finite sample (NaN before the first).
    pub last_mahalanobis_sq: f64,
    /// State size: 6 (constant model) or 12 (constant-rate model).
    pub state_size: usize,
}

fn diagnostics_of<const NX: usize>(k: &KalmanFilter<NX, 6>) -> tsk_kalman_diagnostics {
    let c = k.counters();
    tsk_kalman_diagnostics {
        updated: c.updated,
        rejected_non_finite: c.rejected_non_finite,
        rejected_outlier: c.rejected_outlier,
        last_mahalanobis_sq: k.last_mahalanobis_sq(),
        state_size: NX,
    }
}

fn wrench_covariance_of<const NX: usize>(k: &KalmanFilter<NX, 6>, out: &mut [f64]) {
    let p = k.state().p.fixed_view::<6, 6>(0, 0);
    for c in 0..6 {
        for r in 0..6 {
            out[c * 6 + r] = p[(r, c)];
        }
    }
}

impl FtKalman {
    fn diagnostics(&self) -> tsk_kalman_diagnostics {
        match self {
            FtKalman::Constant(k) => diagnostics_of(k),
            FtKalman::ConstantRate(k) => diagnostics_of(k),
        }
    }
}

/// Copies the filter's counters and last Mahalanobis distance into `*out`.
#[no_mangle]
pub unsafe extern "C" fn tsk_ft_filter_diagnostics(filter: *const tsk_ft_filter, out: *mut tsk_kalman_diagnostics) -> tsk_status {
    guard(|| {
        require!(filter, out);
        try_out!(out).write(try_ref!(filter).inner.diagnostics());
        Ok(())
    })
}

/// Copies the 6×6 covariance of the wrench estimate (column-major, [N², N²·m, N²·m²]) into
/// `cov` (36 doubles).
#[no_mangle]
pub unsafe extern "C" fn tsk_ft_filter_covariance(filter: *const tsk_ft_filter, cov: *mut f64) -> tsk_status {
    guard(|| {
        let f = try_ref!(filter);
        let out = try_slice_mut!(cov, 36);
        match &f.inner {
            FtKalman::Constant(k) => wrench_covariance_of(k, out),
            FtKalman::ConstantRate(k) => wrench_covariance_of(k, out),
        }
        Ok(())
    })
}

/// Copies the estimated wrench rate ẇ [N/s ×3, N·m/s ×3] (6 doubles) of a constant-rate
/// filter into `rate`. A constant-model filter has no rate state: TSK_ERR_INVALID_PARAMETER,
/// `rate` not written.
#[no_mangle]
pub unsafe extern "C" fn tsk_ft_filter_rate(filter: *const tsk_ft_filter, rate: *mut f64) -> tsk_status {
    guard(|| {
        let f = try_ref!(filter);
        let out = try_slice_mut!(rate, 6);
        match &f.inner {
            FtKalman::Constant(_) => Err(tsk_status::TSK_ERR_INVALID_PARAMETER),
            FtKalman::ConstantRate(k) => {
                out.copy_from_slice(&k.state().x.as_slice()[6..]);
                Ok(())
            }
        }
    })
}

/// Reads a column-major 4×4 homogeneous matrix (module docs). Non-finite entries give
/// TSK_ERR_NON_FINITE; a last row other than (0, 0, 0, 1) or a rotation that is not proper
/// orthonormal to `tolerance` gives TSK_ERR_NOT_A_TRANSFORM.
fn transform_from(m: &[f64], tolerance: f64) -> Result<Transform, tsk_status> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(tsk_status::TSK_ERR_NON_FINITE);
    }
    if [m[3], m[7], m[11], m[15] - 1.0].iter().any(|v| v.abs() > LAST_ROW_TOLERANCE) {
        return Err(tsk_status::TSK_ERR_NOT_A_TRANSFORM);
    }
    let rotation = Matrix3::new(m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]);
    if (rotation.transpose() * rotation - Matrix3::identity()).amax() > tolerance || rotation.determinant() <= 0.0 {
        return Err(tsk_status::TSK_ERR_NOT_A_TRANSFORM);
    }
    Ok(Transform { rotation, translation: Vector3::new(m[12], m[13], m[14]) })
}

fn identity_pose() -> [f64; 16] {
    let mut m = [0.0; 16];
    for i in 0..4 {
        m[i * 5] = 1.0;
    }
    m
}

/// Static configuration of a wrench pipeline. Fill with `tsk_wrench_config_default`, then edit.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_wrench_config {
    /// Sensor pose in the flange frame F_T_S, 4×4 column-major (default identity).
    pub flange_t_sensor: [f64; 16],
    /// End-effector pose in the flange frame F_T_EE, 4×4 column-major, libfranka's
    /// `RobotState::F_T_EE` (default identity). Torques in the EE and base outputs are about
    /// the EE origin, like libfranka's `O_F_ext_hat_K` with EE_T_K = I.
    pub flange_t_ee: [f64; 16],
    /// Mass of the tool beyond the sensor [kg] ≥ 0 (default 0).
    pub tool_mass: f64,
    /// Tool centre of mass in the flange frame F_x_Cee [m] (libfranka's payload convention).
    pub tool_com_in_flange: [f64; 3],
    /// Gravity in the base frame [m/s²] (default (0, 0, −9.81)).
    pub gravity_in_base: [f64; 3],
    /// The Kalman filter after compensation (default `tsk_ft_kalman_config_default`).
    pub kalman: tsk_ft_kalman_config,
}

impl Default for tsk_wrench_config {
    fn default() -> Self {
        Self {
            flange_t_sensor: identity_pose(),
            flange_t_ee: identity_pose(),
            tool_mass: 0.0,
            tool_com_in_flange: [0.0; 3],
            gravity_in_base: [0.0, 0.0, -STANDARD_GRAVITY],
            kalman: tsk_ft_kalman_config::default(),
        }
    }
}

fn pipeline_config(c: &tsk_wrench_config) -> Result<WrenchPipelineConfig, tsk_status> {
    let named = |field: &str, e: tsk_status| {
        if e == tsk_status::TSK_ERR_NON_FINITE {
            set_last_error(format!("{field} is NaN or infinite"));
        } else {
            set_last_error(format!(
                "{field}: not a column-major homogeneous transform (rotation orthonormal to {SETUP_ROTATION_TOLERANCE:e} \
                 with det +1, last row 0 0 0 1)"
            ));
        }
        e
    };
    let flange_t_sensor = transform_from(&c.flange_t_sensor, SETUP_ROTATION_TOLERANCE).map_err(|e| named("flange_t_sensor", e))?;
    let flange_t_ee = transform_from(&c.flange_t_ee, SETUP_ROTATION_TOLERANCE).map_err(|e| named("flange_t_ee", e))?;
    let cfg = WrenchPipelineConfig {
        flange_t_sensor,
        flange_t_ee,
        tool: ToolPayload { mass: c.tool_mass, com_in_flange: Vector3::from(c.tool_com_in_flange) },
        gravity_in_base: Vector3::from(c.gravity_in_base),
    };
    cfg.validate().map_err(filter_error)?;
    Ok(cfg)
}

/// Fills `*out` with the defaults documented on each field of `tsk_wrench_config`: sensor and
/// end effector at the flange, no tool, standard gravity, default Kalman filter.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_config_default(out: *mut tsk_wrench_config) -> tsk_status {
    guard(|| {
        try_out!(out).write(tsk_wrench_config::default());
        Ok(())
    })
}

/// One cycle's input to the wrench pipeline.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_wrench_input {
    /// Raw sensor reading [f; τ] in the sensor frame (tool weight + contact + bias) [N, N·m].
    pub raw_in_sensor: [f64; 6],
    /// End-effector pose O_T_EE, 4×4 column-major (libfranka `RobotState::O_T_EE`); only its
    /// rotation is used.
    pub o_t_ee: [f64; 16],
}

/// The filtered contact wrench in three frames with its covariances.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_wrench_output {
    /// Contact wrench in the sensor frame, about the sensor origin [N, N·m].
    pub in_sensor: [f64; 6],
    /// In end-effector axes, about the EE origin.
    pub in_ee: [f64; 6],
    /// In base axes, about the EE origin (the convention of libfranka's `O_F_ext_hat_K`).
    pub in_base: [f64; 6],
    /// 6×6 covariance of `in_sensor`, column-major [N², N²·m, N²·m²].
    pub cov_sensor: [f64; 36],
    /// 6×6 covariance of `in_ee`, column-major.
    pub cov_ee: [f64; 36],
    /// 6×6 covariance of `in_base`, column-major.
    pub cov_base: [f64; 36],
    /// TSK_SAMPLE_FUSED, TSK_SAMPLE_REJECTED_NON_FINITE or TSK_SAMPLE_REJECTED_OUTLIER.
    pub sample_status: i32,
}

fn write_output(o: &WrenchOutput, status: Status, out: &mut tsk_wrench_output) {
    out.in_sensor.copy_from_slice(o.in_sensor.as_slice());
    out.in_ee.copy_from_slice(o.in_ee.as_slice());
    out.in_base.copy_from_slice(o.in_base.as_slice());
    // nalgebra stores column-major, the ABI layout.
    out.cov_sensor.copy_from_slice(o.cov_sensor.as_slice());
    out.cov_ee.copy_from_slice(o.cov_ee.as_slice());
    out.cov_base.copy_from_slice(o.cov_base.as_slice());
    out.sample_status = status as i32;
}

/// The rotation of a per-cycle pose: all-NaN when any entry is non-finite (the crate then treats
/// the sample as missing), an error when it is finite but not a transform.
fn step_rotation(m: &[f64; 16]) -> Result<Matrix3<f64>, tsk_status> {
    if m.iter().any(|v| !v.is_finite()) {
        return Ok(Matrix3::repeat(f64::NAN));
    }
    transform_from(m, STEP_ROTATION_TOLERANCE).map(|t| t.rotation)
}

// Both variants live inside the boxed handle, so the size difference costs nothing.
#[allow(clippy::large_enum_variant)]
enum Pipeline {
    Constant(WrenchPipeline<6>),
    ConstantRate(WrenchPipeline<12>),
}

macro_rules! with_pipeline {
    ($p:expr, $f:ident => $body:expr) => {
        match $p {
            Pipeline::Constant($f) => $body,
            Pipeline::ConstantRate($f) => $body,
        }
    };
}

/// Wrench pipeline for a 6-axis F/T sensor at the flange: finite check → bias removal (tare) →
/// tool-gravity compensation `f = m·S_R_O·g`, `τ = S_c × f` → Kalman filter → output in the
/// sensor, end-effector and base frames, each with its covariance (wrench transform
/// `[[R, 0], [p×R, R]]`, Featherstone 2008 eq. 2.25, applied to the estimate and as X·P·Xᵀ to
/// its covariance). Not thread-safe (one handle per thread); `tsk_wrench_pipeline_step`
/// allocates nothing. Ownership: `tsk_wrench_pipeline_new`, released by `tsk_wrench_pipeline_free`.
pub struct tsk_wrench_pipeline {
    inner: Pipeline,
}

/// Creates a pipeline with zero bias (tare it, or set the bias, before use). Invalid transforms
/// give TSK_ERR_NOT_A_TRANSFORM, other bad values TSK_ERR_FILTER_CONFIG / TSK_ERR_NON_FINITE /
/// TSK_ERR_INVALID_PARAMETER (reason in tsk_last_error_message). `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_pipeline_new(config: *const tsk_wrench_config, out: *mut *mut tsk_wrench_pipeline) -> tsk_status {
    guard(|| {
        require!(config, out);
        let c = try_ref!(config);
        let cfg = pipeline_config(c)?;
        let pipe = match build_kalman(&c.kalman)? {
            FtKalman::Constant(k) => WrenchPipeline::new(cfg, k).map(Pipeline::Constant),
            FtKalman::ConstantRate(k) => WrenchPipeline::new(cfg, k).map(Pipeline::ConstantRate),
        };
        let p = pipe.map_err(filter_error)?;
        try_out!(out).write(tsk_wrench_pipeline { inner: p }.into_raw());
        Ok(())
    })
}

/// Releases the pipeline. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_pipeline_free(pipeline: *mut tsk_wrench_pipeline) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_wrench_pipeline_new).
    unsafe { tsk_wrench_pipeline::free(pipeline) }
}

/// One cycle: compensates and filters `input->raw_in_sensor` at pose `input->o_t_ee` and writes
/// `*out`. A non-finite reading or pose, or a gated outlier, is not fused: the call still
/// succeeds, the time update runs, `out->sample_status` says why, and with a non-finite pose
/// the base-frame output keeps its last value. A finite pose that is not a transform (module
/// docs) gives TSK_ERR_NOT_A_TRANSFORM with the state unchanged and `*out` not written.
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_pipeline_step(
    pipeline: *mut tsk_wrench_pipeline,
    input: *const tsk_wrench_input,
    out: *mut tsk_wrench_output,
) -> tsk_status {
    guard(|| {
        require!(pipeline, input, out);
        let i = try_ref!(input);
        let w = WrenchInput { raw_in_sensor: Vector6::from(i.raw_in_sensor), o_r_ee: step_rotation(&i.o_t_ee)? };
        let out = try_mut!(out);
        with_pipeline!(&mut try_mut!(pipeline).inner, p => {
            let s = p.step(&w);
            write_output(p.output(), s, out);
        });
        Ok(())
    })
}

/// Tares at a contact-free pose: bias = raw − tool gravity at `input->o_t_ee` (pass a reading
/// averaged over a few hundred samples); the wrench estimate restarts at zero. Non-finite input
/// gives TSK_ERR_NON_FINITE, a pose that is not a transform TSK_ERR_NOT_A_TRANSFORM; nothing
/// changes on failure.
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_pipeline_tare(pipeline: *mut tsk_wrench_pipeline, input: *const tsk_wrench_input) -> tsk_status {
    guard(|| {
        require!(pipeline, input);
        let i = try_ref!(input);
        ensure!(i.raw_in_sensor.iter().all(|v| v.is_finite()), TSK_ERR_NON_FINITE);
        let pose = transform_from(&i.o_t_ee, SETUP_ROTATION_TOLERANCE)?;
        let w = WrenchInput { raw_in_sensor: Vector6::from(i.raw_in_sensor), o_r_ee: pose.rotation };
        with_pipeline!(&mut try_mut!(pipeline).inner, p => p.tare(&w)).map_err(filter_error)
    })
}

/// Sets the sensor bias [f; τ] (6 doubles, sensor frame), e.g. from `tsk_identify_tool`.
/// Non-finite values give TSK_ERR_NON_FINITE and keep the old bias.
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_pipeline_set_bias(pipeline: *mut tsk_wrench_pipeline, bias: *const f64) -> tsk_status {
    guard(|| {
        let p = try_mut!(pipeline);
        let b = Vector6::from(try_array!(bias; 6));
        with_pipeline!(&mut p.inner, p => p.set_bias(b)).map_err(filter_error)
    })
}

/// Copies the current sensor bias [f; τ] (sensor frame) into `bias` (6 doubles).
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_pipeline_bias(pipeline: *const tsk_wrench_pipeline, bias: *mut f64) -> tsk_status {
    guard(|| {
        let p = try_ref!(pipeline);
        let out = try_out!(bias as *mut [f64; 6]);
        out.write(with_pipeline!(&p.inner, p => (*p.bias()).into()));
        Ok(())
    })
}

/// Copies the pipeline's Kalman counters and last Mahalanobis distance into `*out`.
#[no_mangle]
pub unsafe extern "C" fn tsk_wrench_pipeline_diagnostics(pipeline: *const tsk_wrench_pipeline, out: *mut tsk_kalman_diagnostics) -> tsk_status {
    guard(|| {
        require!(pipeline, out);
        try_out!(out).write(with_pipeline!(&try_ref!(pipeline).inner, p => diagnostics_of(p.kalman())));
        Ok(())
    })
}

#[allow(clippy::large_enum_variant)]
enum Franka {
    Constant(FrankaWrenchFilter<6>),
    ConstantRate(FrankaWrenchFilter<12>),
}

macro_rules! with_franka {
    ($p:expr, $f:ident => $body:expr) => {
        match $p {
            Franka::Constant($f) => $body,
            Franka::ConstantRate($f) => $body,
        }
    };
}

/// Filter for libfranka's `O_F_ext_hat_K` (external wrench estimated from the joint torque
/// sensors, base frame, about the stiffness frame K). Its pose-dependent offset (torque sensor
/// offsets, model error: typically a few newtons without contact) is removed by
/// `tsk_franka_wrench_filter_tare`, exact near the tare pose only. No tool gravity is removed:
/// libfranka already subtracts the configured payload. Output frames: `in_base` is the filtered
/// estimate, `in_ee` the same rotated into EE axes, `in_sensor` equals `in_ee` (K = EE).
/// Not thread-safe; `tsk_franka_wrench_filter_step` allocates nothing. Ownership:
/// `tsk_franka_wrench_filter_new`, released by `tsk_franka_wrench_filter_free`.
pub struct tsk_franka_wrench_filter {
    inner: Franka,
}

/// Creates the front-end with the Kalman filter `config` (errors as in
/// `tsk_ft_filter_new_with_config`). The offset starts at zero.
#[no_mangle]
pub unsafe extern "C" fn tsk_franka_wrench_filter_new(config: *const tsk_ft_kalman_config, out: *mut *mut tsk_franka_wrench_filter) -> tsk_status {
    guard(|| {
        require!(config, out);
        let f = match build_kalman(try_ref!(config))? {
            FtKalman::Constant(k) => FrankaWrenchFilter::new(k).map(Franka::Constant),
            FtKalman::ConstantRate(k) => FrankaWrenchFilter::new(k).map(Franka::ConstantRate),
        };
        let f = f.map_err(filter_error)?;
        try_out!(out).write(tsk_franka_wrench_filter { inner: f }.into_raw());
        Ok(())
    })
}

/// Releases the filter. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_franka_wrench_filter_free(filter: *mut tsk_franka_wrench_filter) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_franka_wrench_filter_new).
    unsafe { tsk_franka_wrench_filter::free(filter) }
}

/// Records a contact-free `O_F_ext_hat_K` (6 doubles, ideally averaged) as the offset; the
/// estimate restarts at zero. Non-finite values give TSK_ERR_NON_FINITE and change nothing.
#[no_mangle]
pub unsafe extern "C" fn tsk_franka_wrench_filter_tare(filter: *mut tsk_franka_wrench_filter, o_f_ext_hat_k: *const f64) -> tsk_status {
    guard(|| {
        let f = try_mut!(filter);
        let w = Vector6::from(try_array!(o_f_ext_hat_k; 6));
        with_franka!(&mut f.inner, f => f.tare(&w)).map_err(filter_error)
    })
}

/// One cycle: filters `o_f_ext_hat_k` (6 doubles, libfranka `RobotState::O_F_ext_hat_K`) minus
/// the offset, and rotates it into EE axes with `o_t_ee` (16 doubles, column-major
/// `RobotState::O_T_EE`), writing `*out`. Sample handling as in `tsk_wrench_pipeline_step`
/// (a non-finite pose keeps the EE-frame output; a finite non-transform pose gives
/// TSK_ERR_NOT_A_TRANSFORM with nothing changed).
#[no_mangle]
pub unsafe extern "C" fn tsk_franka_wrench_filter_step(
    filter: *mut tsk_franka_wrench_filter,
    o_f_ext_hat_k: *const f64,
    o_t_ee: *const f64,
    out: *mut tsk_wrench_output,
) -> tsk_status {
    guard(|| {
        require!(filter, out);
        let (w, m) = (Vector6::from(try_array!(o_f_ext_hat_k; 6)), try_array!(o_t_ee; 16));
        let o_r_ee = step_rotation(&m)?;
        let out = try_mut!(out);
        with_franka!(&mut try_mut!(filter).inner, f => {
            let s = f.step(&w, &o_r_ee);
            write_output(f.output(), s, out);
        });
        Ok(())
    })
}

/// Copies the front-end's Kalman counters and last Mahalanobis distance into `*out`.
#[no_mangle]
pub unsafe extern "C" fn tsk_franka_wrench_filter_diagnostics(
    filter: *const tsk_franka_wrench_filter,
    out: *mut tsk_kalman_diagnostics,
) -> tsk_status {
    guard(|| {
        require!(filter, out);
        try_out!(out).write(with_franka!(&try_ref!(filter).inner, f => diagnostics_of(f.kalman())));
        Ok(())
    })
}

/// Tool mass, centre of mass and sensor bias identified from static readings.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct tsk_identified_tool {
    /// Tool mass [kg].
    pub mass: f64,
    /// Centre of mass in the sensor frame [m].
    pub com_in_sensor: [f64; 3],
    /// Centre of mass in the flange frame, F_p_S + F_R_S·S_c [m] (`tsk_wrench_config.tool_com_in_flange`).
    pub com_in_flange: [f64; 3],
    /// Sensor bias [f; τ] in the sensor frame (`tsk_wrench_pipeline_set_bias`) [N, N·m].
    pub bias: [f64; 6],
    /// RMS force residual of the fit [N].
    pub rms_force_residual: f64,
    /// RMS torque residual of the fit [N·m].
    pub rms_torque_residual: f64,
}

/// Identifies the tool from `n_samples` static, contact-free readings at different
/// orientations by the two-stage linear least squares of Kubus, Kröger & Wahl (ICRA 2008,
/// static case): forces `f_i = m·g_i + b_f`, then torques `τ_i = c × (m·g_i) + b_τ`, with
/// `g_i = S_R_O,i·g`. `raw_in_sensor` holds n_samples rows of 6 doubles [f; τ] (row-major);
/// `o_t_ee` n_samples column-major 4×4 poses O_T_EE (16 doubles each). `mounting` gives F_T_S,
/// F_T_EE and gravity (its tool and Kalman fields are ignored); NULL means the defaults (sensor
/// at the flange, EE = flange, standard gravity). Fewer than 3 samples, or orientations that
/// do not excite every parameter (e.g. rotations about one vertical axis), give
/// TSK_ERR_DEGENERATE; `*out` is written only on success. Offline call: it allocates.
/// Thread-safe: the call keeps no state.
#[no_mangle]
pub unsafe extern "C" fn tsk_identify_tool(
    mounting: *const tsk_wrench_config,
    raw_in_sensor: *const f64,
    o_t_ee: *const f64,
    n_samples: usize,
    out: *mut tsk_identified_tool,
) -> tsk_status {
    guard(|| {
        require!(out, raw_in_sensor, o_t_ee);
        let (Some(n_raw), Some(n_pose)) = (n_samples.checked_mul(6), n_samples.checked_mul(16)) else {
            return Err(tsk_status::TSK_ERR_SIZE_MISMATCH);
        };
        let (raw, poses) = (try_slice!(raw_in_sensor, n_raw), try_slice!(o_t_ee, n_pose));
        let defaults = tsk_wrench_config::default();
        let m = if mounting.is_null() { &defaults } else { try_ref!(mounting) };
        let cfg = pipeline_config(m)?;
        let ee_to_sensor = cfg.flange_t_ee.rotation.transpose() * cfg.flange_t_sensor.rotation;
        let mut readings = Vec::new(); // grows with what is read: no reservation from a caller count
        for (w, pose) in raw.chunks_exact(6).zip(poses.chunks_exact(16)) {
            let o_t_ee = transform_from(pose, SETUP_ROTATION_TOLERANCE)?;
            readings.push(StaticReading { raw_in_sensor: Vector6::from_column_slice(w), o_r_s: o_t_ee.rotation * ee_to_sensor });
        }
        let id = identify_tool(&readings, &cfg.gravity_in_base).map_err(filter_error)?;
        let com_f = cfg.flange_t_sensor.translation + cfg.flange_t_sensor.rotation * id.com_in_sensor;
        try_out!(out).write(tsk_identified_tool {
            mass: id.mass,
            com_in_sensor: id.com_in_sensor.into(),
            com_in_flange: com_f.into(),
            bias: id.bias.into(),
            rms_force_residual: id.rms_force_residual,
            rms_torque_residual: id.rms_torque_residual,
        });
        Ok(())
    })
}

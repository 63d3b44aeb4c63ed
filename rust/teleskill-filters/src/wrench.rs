//! Wrench pipeline for a 6-axis force/torque sensor at the flange: finite check → bias
//! removal (tare) → tool-gravity compensation → Kalman filter → output in the sensor,
//! end-effector and base frames, each with its covariance. A second front-end wraps
//! libfranka's model-based estimate `O_F_ext_hat_K`, and [`identify_tool`] estimates the tool
//! mass, centre of mass and sensor bias from static readings at three or more orientations.
//!
//! Conventions: wrenches are `[f; τ]` (N, N·m), forces first. "Sensor" readings are what the
//! sensor reports (tool weight + contact + bias). Frames follow libfranka: `O` base, `F` flange,
//! `EE` end effector (`F_T_EE`), `S` sensor (`F_T_S`, the mounting). Torques in the EE and base
//! outputs are taken about the EE origin (libfranka's stiffness frame `K` when `EE_T_K = I`),
//! exactly like `O_F_ext_hat_K`.

use crate::error::{check_finite, Error, Result, Status};
use crate::kalman::{Gate, KalmanFilter, KalmanModel, KalmanState};
use nalgebra::{Matrix3, Matrix4, Matrix6, SMatrix, SVector, Vector3, Vector4, Vector6};

/// Gravity magnitude used by the dynamics model (`teleskill::model::STANDARD_GRAVITY`) \[m/s²\].
pub const STANDARD_GRAVITY: f64 = 9.81;
/// Orthonormality tolerance for rotation matrices given in configurations.
const ROTATION_TOLERANCE: f64 = 1e-9;
/// Smallest admissible ratio of singular values in [`identify_tool`]'s normal equations.
const IDENTIFICATION_MIN_CONDITION: f64 = 1e-6;

/// A rigid transform: rotation (orthonormal, det +1) and translation \[m\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Transform {
    pub fn identity() -> Self {
        Self { rotation: Matrix3::identity(), translation: Vector3::zeros() }
    }
    fn validate(&self, field: &'static str) -> Result<()> {
        validate_rotation(&self.rotation, field)?;
        if self.translation.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field });
        }
        Ok(())
    }
}

fn validate_rotation(r: &Matrix3<f64>, field: &'static str) -> Result<()> {
    if r.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFinite { field });
    }
    if (r.transpose() * r - Matrix3::identity()).amax() > ROTATION_TOLERANCE || r.determinant() < 0.0 {
        return Err(Error::OutOfRange { field, reason: "not a rotation matrix" });
    }
    Ok(())
}

/// The tool beyond the sensor, in the dynamics model's (libfranka's) payload convention:
/// mass \[kg\] and centre of mass in the flange frame `F_x_Cee` \[m\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolPayload {
    pub mass: f64,
    pub com_in_flange: Vector3<f64>,
}

/// Static configuration of [`WrenchPipeline`], validated by [`WrenchPipeline::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct WrenchPipelineConfig {
    /// Sensor pose in the flange frame `F_T_S`.
    pub flange_t_sensor: Transform,
    /// End-effector pose in the flange frame `F_T_EE` (libfranka `F_T_EE`).
    pub flange_t_ee: Transform,
    /// Tool mass and centre of mass (flange frame).
    pub tool: ToolPayload,
    /// Gravity acceleration in the base frame \[m/s²\], normally `(0, 0, −9.81)`.
    pub gravity_in_base: Vector3<f64>,
}

impl WrenchPipelineConfig {
    /// Sensor at the flange, EE at the flange, standard gravity.
    pub fn new(tool: ToolPayload) -> Self {
        Self {
            flange_t_sensor: Transform::identity(),
            flange_t_ee: Transform::identity(),
            tool,
            gravity_in_base: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
        }
    }

    pub fn validate(&self) -> Result<()> {
        self.flange_t_sensor.validate("flange_t_sensor")?;
        self.flange_t_ee.validate("flange_t_ee")?;
        check_finite(self.tool.mass, "tool.mass")?;
        if self.tool.mass < 0.0 {
            return Err(Error::OutOfRange { field: "tool.mass", reason: "must be ≥ 0" });
        }
        if self.tool.com_in_flange.iter().chain(self.gravity_in_base.iter()).any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "tool.com_in_flange / gravity_in_base" });
        }
        Ok(())
    }

    /// Centre of mass in the sensor frame: `S_c = S_R_F (F_c − F_p_S)`.
    pub fn com_in_sensor(&self) -> Vector3<f64> {
        self.flange_t_sensor.rotation.transpose() * (self.tool.com_in_flange - self.flange_t_sensor.translation)
    }

    /// The wrench the tool's weight exerts on the sensor, in the sensor frame, at flange
    /// orientation `o_r_ee` (rotation of the EE in the base, libfranka `O_T_EE`):
    /// `f = m · S_R_O g`, `τ = S_c × f`.
    pub fn tool_gravity_in_sensor(&self, o_r_ee: &Matrix3<f64>) -> Vector6<f64> {
        let o_r_s = o_r_ee * self.flange_t_ee.rotation.transpose() * self.flange_t_sensor.rotation;
        let f = o_r_s.transpose() * self.gravity_in_base * self.tool.mass;
        let tau = self.com_in_sensor().cross(&f);
        Vector6::new(f.x, f.y, f.z, tau.x, tau.y, tau.z)
    }
}

/// Per-cycle input of [`WrenchPipeline::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchInput {
    /// Raw sensor reading `[f; τ]` in the sensor frame.
    pub raw_in_sensor: Vector6<f64>,
    /// Orientation of the end effector in the base frame (rotation part of `O_T_EE`).
    pub o_r_ee: Matrix3<f64>,
}

/// Filtered contact wrench in three frames, with covariances (6×6, same frames, \[N², N²m, N²m²\]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchOutput {
    pub in_sensor: Vector6<f64>,
    pub in_ee: Vector6<f64>,
    pub in_base: Vector6<f64>,
    pub cov_sensor: Matrix6<f64>,
    pub cov_ee: Matrix6<f64>,
    pub cov_base: Matrix6<f64>,
}

impl Default for WrenchOutput {
    fn default() -> Self {
        Self {
            in_sensor: Vector6::zeros(),
            in_ee: Vector6::zeros(),
            in_base: Vector6::zeros(),
            cov_sensor: Matrix6::zeros(),
            cov_ee: Matrix6::zeros(),
            cov_base: Matrix6::zeros(),
        }
    }
}

/// `[[R, 0], [p× R, R]]`: maps a wrench in frame B about B's origin to frame A about A's origin,
/// given `A_R_B` and the position of B's origin in A (Featherstone 2008, eq. 2.25 dual form).
fn wrench_transform(a_r_b: &Matrix3<f64>, a_p_b: &Vector3<f64>) -> Matrix6<f64> {
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 0).copy_from(a_r_b);
    x.fixed_view_mut::<3, 3>(3, 3).copy_from(a_r_b);
    x.fixed_view_mut::<3, 3>(3, 0).copy_from(&(a_p_b.cross_matrix() * a_r_b));
    x
}

fn rotation_block(r: &Matrix3<f64>) -> Matrix6<f64> {
    wrench_transform(r, &Vector3::zeros())
}

/// Sensor pipeline. `NX` is the Kalman state size: 6 (constant model) or 12 (constant-rate);
/// the first six states are the contact wrench in the sensor frame.
#[derive(Debug, Clone)]
pub struct WrenchPipeline<const NX: usize> {
    config: WrenchPipelineConfig,
    /// `EE ← S` wrench transform (constant).
    ee_x_s: Matrix6<f64>,
    bias: Vector6<f64>,
    kalman: KalmanFilter<NX, 6>,
    output: WrenchOutput,
}

impl<const NX: usize> WrenchPipeline<NX> {
    /// `kalman` must observe the wrench as its first six states (`H = [I 0]`). The bias starts
    /// at zero until [`Self::tare`] or [`Self::set_bias`].
    pub fn new(config: WrenchPipelineConfig, kalman: KalmanFilter<NX, 6>) -> Result<Self> {
        config.validate()?;
        if NX < 6 {
            return Err(Error::OutOfRange { field: "Kalman state size", reason: "must be ≥ 6" });
        }
        let s = &config.flange_t_sensor;
        let e = &config.flange_t_ee;
        let ee_r_s = e.rotation.transpose() * s.rotation;
        let ee_p_s = e.rotation.transpose() * (s.translation - e.translation);
        Ok(Self { ee_x_s: wrench_transform(&ee_r_s, &ee_p_s), config, bias: Vector6::zeros(), kalman, output: WrenchOutput::default() })
    }

    pub fn config(&self) -> &WrenchPipelineConfig {
        &self.config
    }
    pub fn bias(&self) -> &Vector6<f64> {
        &self.bias
    }
    pub fn kalman(&self) -> &KalmanFilter<NX, 6> {
        &self.kalman
    }
    /// Last output.
    pub fn output(&self) -> &WrenchOutput {
        &self.output
    }

    /// Sets the sensor bias directly (e.g. from [`identify_tool`]).
    pub fn set_bias(&mut self, bias: Vector6<f64>) -> Result<()> {
        if bias.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "bias" });
        }
        self.bias = bias;
        Ok(())
    }

    /// Tares at a known, contact-free pose: `bias = raw − tool_gravity(o_r_ee)`. Pass a reading
    /// averaged over a few hundred samples. The filter state's wrench part is reset to zero.
    pub fn tare(&mut self, input: &WrenchInput) -> Result<()> {
        if input.raw_in_sensor.iter().chain(input.o_r_ee.iter()).any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "tare reading" });
        }
        validate_rotation(&input.o_r_ee, "o_r_ee")?;
        let mut state = self.kalman.state().clone();
        state.x.fill(0.0);
        self.kalman.set_state(state)?; // first, so a refused state leaves the bias as it was
        self.bias = input.raw_in_sensor - self.config.tool_gravity_in_sensor(&input.o_r_ee);
        Ok(())
    }

    /// Contact wrench in the sensor frame before filtering: `raw − bias − tool_gravity`.
    pub fn compensate(&self, input: &WrenchInput) -> Vector6<f64> {
        input.raw_in_sensor - self.bias - self.config.tool_gravity_in_sensor(&input.o_r_ee)
    }

    /// One cycle; the result is stored in [`Self::output`]. A non-finite reading or pose, or
    /// an outlier, is not fused (see [`KalmanFilter::step`]: the time update still runs) and is
    /// counted by the filter. With a non-finite pose the base-frame output keeps its last value.
    pub fn step(&mut self, input: &WrenchInput) -> Status {
        let pose_ok = input.o_r_ee.iter().all(|v| v.is_finite());
        let status = if pose_ok {
            let z = self.compensate(input);
            self.kalman.step(&z)
        } else {
            self.kalman.step(&Vector6::repeat(f64::NAN))
        };
        let o_r_ee = if pose_ok { Some(input.o_r_ee) } else { None };
        let st = self.kalman.state();
        let w_s: Vector6<f64> = st.x.fixed_rows::<6>(0).into_owned();
        let cov_s: Matrix6<f64> = st.p.fixed_view::<6, 6>(0, 0).into_owned();
        let out = &mut self.output;
        out.in_sensor = w_s;
        out.cov_sensor = cov_s;
        out.in_ee = self.ee_x_s * w_s;
        out.cov_ee = self.ee_x_s * cov_s * self.ee_x_s.transpose();
        if let Some(r) = o_r_ee {
            let o_x_ee = rotation_block(&r);
            out.in_base = o_x_ee * out.in_ee;
            out.cov_base = o_x_ee * out.cov_ee * o_x_ee.transpose();
        }
        status
    }
}

/// Front-end for libfranka's `O_F_ext_hat_K` (external wrench estimated from the joint torque
/// sensors and the dynamic model, base frame, about the stiffness frame K).
///
/// Its offset: the estimate is not zero without contact. Joint torque sensor offsets and
/// payload/model errors leave a pose-dependent residual of typically a few newtons. [`Self::tare`]
/// subtracts the residual at one pose; it is exact only near that pose, so re-tare before each
/// contact phase. No tool-gravity term is removed here: libfranka already subtracts the
/// configured payload (`m_ee`, `F_x_Cee`) and load in its model.
#[derive(Debug, Clone)]
pub struct FrankaWrenchFilter<const NX: usize> {
    offset_in_base: Vector6<f64>,
    kalman: KalmanFilter<NX, 6>,
    output: WrenchOutput,
}

impl<const NX: usize> FrankaWrenchFilter<NX> {
    pub fn new(kalman: KalmanFilter<NX, 6>) -> Result<Self> {
        if NX < 6 {
            return Err(Error::OutOfRange { field: "Kalman state size", reason: "must be ≥ 6" });
        }
        Ok(Self { offset_in_base: Vector6::zeros(), kalman, output: WrenchOutput::default() })
    }

    /// Records the current estimate (contact-free, ideally averaged) as the offset.
    pub fn tare(&mut self, o_f_ext_hat_k: &Vector6<f64>) -> Result<()> {
        if o_f_ext_hat_k.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "O_F_ext_hat_K" });
        }
        let mut state = self.kalman.state().clone();
        state.x.fill(0.0);
        self.kalman.set_state(state)?; // first, so a refused state leaves the offset as it was
        self.offset_in_base = *o_f_ext_hat_k;
        Ok(())
    }

    pub fn offset_in_base(&self) -> &Vector6<f64> {
        &self.offset_in_base
    }
    /// The Kalman filter (counters, last Mahalanobis distance, state).
    pub fn kalman(&self) -> &KalmanFilter<NX, 6> {
        &self.kalman
    }
    pub fn output(&self) -> &WrenchOutput {
        &self.output
    }

    /// Filters `O_F_ext_hat_K − offset` in the base frame; the EE-frame output is
    /// `EE_R_O`-rotated and "sensor" is the K frame, equal to EE here.
    pub fn step(&mut self, o_f_ext_hat_k: &Vector6<f64>, o_r_ee: &Matrix3<f64>) -> Status {
        let status = self.kalman.step(&(o_f_ext_hat_k - self.offset_in_base));
        let st = self.kalman.state();
        let out = &mut self.output;
        out.in_base = st.x.fixed_rows::<6>(0).into_owned();
        out.cov_base = st.p.fixed_view::<6, 6>(0, 0).into_owned();
        if o_r_ee.iter().all(|v| v.is_finite()) {
            let ee_x_o = rotation_block(&o_r_ee.transpose());
            out.in_ee = ee_x_o * out.in_base;
            out.cov_ee = ee_x_o * out.cov_base * ee_x_o.transpose();
            out.in_sensor = out.in_ee;
            out.cov_sensor = out.cov_ee;
        }
        status
    }
}

/// A convenient constant-model Kalman filter for the pipelines: zero initial wrench with
/// variance `initial_variance`, no gate, `q`/`r` as in [`crate::kalman::ft_constant_model`].
pub fn default_ft_kalman(dt: f64, q: &[f64; 6], r: &[f64; 6], gate: Gate) -> Result<KalmanFilter<6, 6>> {
    let model: KalmanModel<6, 6> = crate::kalman::ft_constant_model(dt, q, r)?;
    let p0 = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::<f64, 6>::from_column_slice(r));
    KalmanFilter::new(model, KalmanState { x: SVector::zeros(), p: p0 }, gate)
}

/// One static, contact-free reading for [`identify_tool`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticReading {
    pub raw_in_sensor: Vector6<f64>,
    /// Orientation of the *sensor* in the base frame, `O_R_S`.
    pub o_r_s: Matrix3<f64>,
}

/// Result of [`identify_tool`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentifiedTool {
    pub mass: f64,
    /// Centre of mass in the sensor frame \[m\].
    pub com_in_sensor: Vector3<f64>,
    /// Sensor bias `[f; τ]` in the sensor frame.
    pub bias: Vector6<f64>,
    /// RMS force and torque residuals of the fit \[N\], \[N·m\].
    pub rms_force_residual: f64,
    pub rms_torque_residual: f64,
}

/// Identifies tool mass, centre of mass and sensor bias by linear least squares from static
/// readings at `K ≥ 3` orientations that are not all rotations about one vertical axis.
///
/// With `g_i = S_R_O,i · g`: forces `f_i = m g_i + b_f` (4 unknowns), then with `m` known
/// torques `τ_i = c × (m g_i) + b_τ = −[m g_i]× c + b_τ` (6 unknowns) — the two-stage linear
/// form of Kubus, Kröger & Wahl (ICRA 2008) for the static case.
pub fn identify_tool(readings: &[StaticReading], gravity_in_base: &Vector3<f64>) -> Result<IdentifiedTool> {
    if readings.len() < 3 {
        return Err(Error::TooFew { field: "static readings", needed: 3, got: readings.len() });
    }
    for r in readings {
        if r.raw_in_sensor.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "raw_in_sensor" });
        }
        validate_rotation(&r.o_r_s, "o_r_s")?;
    }
    let g_s = |r: &StaticReading| r.o_r_s.transpose() * gravity_in_base;
    // Force stage: rows [g_i | I₃] · (m, b_f) = f_i.
    let mut ata = Matrix4::<f64>::zeros();
    let mut atb = Vector4::<f64>::zeros();
    for r in readings {
        let g = g_s(r);
        for axis in 0..3 {
            let mut row = Vector4::zeros();
            row[0] = g[axis];
            row[1 + axis] = 1.0;
            ata += row * row.transpose();
            atb += row * r.raw_in_sensor[axis];
        }
    }
    let theta = solve_normal(ata, atb, "orientations for mass/force bias")?;
    let mass = theta[0];
    let b_f = Vector3::new(theta[1], theta[2], theta[3]);
    // Torque stage: rows [−[m g_i]× | I₃] · (c, b_τ) = τ_i.
    let mut ata6 = Matrix6::<f64>::zeros();
    let mut atb6 = Vector6::<f64>::zeros();
    for r in readings {
        let weight = g_s(r) * mass;
        let a_c = -weight.cross_matrix();
        let tau = Vector3::new(r.raw_in_sensor[3], r.raw_in_sensor[4], r.raw_in_sensor[5]);
        let mut a = SMatrix::<f64, 3, 6>::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&a_c);
        a.fixed_view_mut::<3, 3>(0, 3).copy_from(&Matrix3::identity());
        ata6 += a.transpose() * a;
        atb6 += a.transpose() * tau;
    }
    let phi = solve_normal(ata6, atb6, "orientations for centre of mass/torque bias")?;
    let com = Vector3::new(phi[0], phi[1], phi[2]);
    let b_t = Vector3::new(phi[3], phi[4], phi[5]);
    let (mut sf, mut st) = (0.0, 0.0);
    for r in readings {
        let f_model = g_s(r) * mass + b_f;
        let t_model = com.cross(&(g_s(r) * mass)) + b_t;
        sf += (r.raw_in_sensor.fixed_rows::<3>(0) - f_model).norm_squared();
        st += (r.raw_in_sensor.fixed_rows::<3>(3) - t_model).norm_squared();
    }
    let k = readings.len() as f64;
    Ok(IdentifiedTool {
        mass,
        com_in_sensor: com,
        bias: Vector6::new(b_f.x, b_f.y, b_f.z, b_t.x, b_t.y, b_t.z),
        rms_force_residual: (sf / (3.0 * k)).sqrt(),
        rms_torque_residual: (st / (3.0 * k)).sqrt(),
    })
}

/// Solves the normal equations of an identification stage (not a loop path: a dynamic SVD
/// reports the conditioning).
fn solve_normal<const N: usize>(ata: SMatrix<f64, N, N>, atb: SVector<f64, N>, what: &'static str) -> Result<SVector<f64, N>> {
    let svd = nalgebra::DMatrix::from_column_slice(N, N, ata.as_slice()).svd(true, true);
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if !(smax > 0.0) || smin / smax < IDENTIFICATION_MIN_CONDITION {
        return Err(Error::Degenerate { what, reason: "readings do not excite every parameter (too few distinct orientations)" });
    }
    let x = svd
        .solve(&nalgebra::DVector::from_column_slice(atb.as_slice()), 0.0)
        .map_err(|_| Error::Degenerate { what, reason: "least-squares solve failed" })?;
    Ok(SVector::from_column_slice(x.as_slice()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    /// Deterministic pseudo-random numbers (SplitMix64) so tests need no dependency.
    pub(crate) struct Rng(u64);
    impl Rng {
        pub fn uniform(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        }
        pub fn normal(&mut self) -> f64 {
            let u1 = self.uniform().max(1e-300);
            let u2 = self.uniform();
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        }
        pub fn rotation(&mut self) -> Matrix3<f64> {
            let axis = Vector3::new(self.normal(), self.normal(), self.normal());
            let angle = std::f64::consts::PI * self.uniform();
            *Rotation3::from_scaled_axis(axis.normalize() * angle).matrix()
        }
    }

    struct SyntheticSensor {
        mass: f64,
        com_in_sensor: Vector3<f64>,
        bias: Vector6<f64>,
        noise_std: f64,
    }
    impl SyntheticSensor {
        fn read(&self, o_r_s: &Matrix3<f64>, rng: &mut Rng) -> Vector6<f64> {
            let f = o_r_s.transpose() * Vector3::new(0.0, 0.0, -STANDARD_GRAVITY) * self.mass;
            let t = self.com_in_sensor.cross(&f);
            let mut w = Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z) + self.bias;
            for v in w.iter_mut() {
                *v += self.noise_std * rng.normal();
            }
            w
        }
    }

    fn mounted_config(tool: ToolPayload) -> WrenchPipelineConfig {
        let mut cfg = WrenchPipelineConfig::new(tool);
        cfg.flange_t_sensor = Transform { rotation: *Rotation3::from_euler_angles(0.0, 0.0, 0.3).matrix(), translation: Vector3::new(0.0, 0.0, 0.02) };
        cfg.flange_t_ee = Transform { rotation: *Rotation3::from_euler_angles(0.0, 0.0, -std::f64::consts::FRAC_PI_4).matrix(), translation: Vector3::new(0.0, 0.0, 0.1034) };
        cfg
    }

    #[test]
    fn tared_tool_reads_zero_at_twenty_orientations() {
        let mut rng = Rng(7);
        let tool = ToolPayload { mass: 0.7, com_in_flange: Vector3::new(0.01, -0.005, 0.06) };
        let cfg = mounted_config(tool);
        let sensor = SyntheticSensor { mass: 0.7, com_in_sensor: cfg.com_in_sensor(), bias: Vector6::new(3.1, -2.4, 5.7, 0.12, -0.08, 0.05), noise_std: 0.05 };
        let o_r_s_of = |o_r_ee: &Matrix3<f64>| o_r_ee * cfg.flange_t_ee.rotation.transpose() * cfg.flange_t_sensor.rotation;
        let kf = default_ft_kalman(0.001, &[1e-2; 6], &[0.05f64.powi(2); 6], Gate::Off).unwrap();
        let mut pipe = WrenchPipeline::new(cfg.clone(), kf).unwrap();
        // Tare at a tilted pose with a 200-sample average.
        let tilted = *Rotation3::from_euler_angles(0.6, -0.4, 1.1).matrix();
        let mut mean = Vector6::zeros();
        for _ in 0..200 {
            mean += sensor.read(&o_r_s_of(&tilted), &mut rng) / 200.0;
        }
        pipe.tare(&WrenchInput { raw_in_sensor: mean, o_r_ee: tilted }).unwrap();
        assert!((pipe.bias() - sensor.bias).fixed_rows::<3>(0).norm() < 0.02);
        let mut worst = 0.0f64;
        for _ in 0..20 {
            let o_r_ee = rng.rotation();
            for _ in 0..500 {
                let raw = sensor.read(&o_r_s_of(&o_r_ee), &mut rng);
                pipe.step(&WrenchInput { raw_in_sensor: raw, o_r_ee });
            }
            let out = pipe.output();
            for w in [out.in_sensor, out.in_ee, out.in_base] {
                assert!(w.fixed_rows::<3>(0).amax() <= 0.05, "force {w}");
                worst = worst.max(w.fixed_rows::<3>(0).amax());
            }
            // Uncompensated, the weight alone would read ~6.9 N.
            assert!((pipe.compensate(&WrenchInput { raw_in_sensor: sensor.read(&o_r_s_of(&o_r_ee), &mut rng), o_r_ee }) - (sensor.read(&o_r_s_of(&o_r_ee), &mut rng) - sensor.bias)).norm() > 1.0);
        }
        eprintln!("tared 0.7 kg tool, 20 orientations: worst |f| component {worst:.4} N");
    }

    #[test]
    fn identification_recovers_tool_and_compensates() {
        let mut rng = Rng(11);
        let sensor = SyntheticSensor { mass: 0.7, com_in_sensor: Vector3::new(0.012, -0.004, 0.055), bias: Vector6::new(-1.5, 0.8, 4.2, 0.03, -0.06, 0.02), noise_std: 0.02 };
        let readings: Vec<StaticReading> = (0..12)
            .map(|_| {
                let o_r_s = rng.rotation();
                StaticReading { raw_in_sensor: sensor.read(&o_r_s, &mut rng), o_r_s }
            })
            .collect();
        let id = identify_tool(&readings, &Vector3::new(0.0, 0.0, -STANDARD_GRAVITY)).unwrap();
        assert!((id.mass - 0.7).abs() < 0.01, "{}", id.mass);
        assert!((id.com_in_sensor - sensor.com_in_sensor).norm() < 0.005, "{}", id.com_in_sensor);
        assert!((id.bias - sensor.bias).amax() < 0.03);
        assert!(id.rms_force_residual < 0.05 && id.rms_force_residual > 0.005);
        // The identified values drive the pipeline (sensor == flange frame here).
        let cfg = WrenchPipelineConfig::new(ToolPayload { mass: id.mass, com_in_flange: id.com_in_sensor });
        let mut pipe = WrenchPipeline::new(cfg, default_ft_kalman(0.001, &[1e-2; 6], &[4e-4; 6], Gate::Off).unwrap()).unwrap();
        pipe.set_bias(id.bias).unwrap();
        for _ in 0..20 {
            let o_r_ee = rng.rotation();
            for _ in 0..300 {
                pipe.step(&WrenchInput { raw_in_sensor: sensor.read(&o_r_ee, &mut rng), o_r_ee });
            }
            assert!(pipe.output().in_base.fixed_rows::<3>(0).amax() <= 0.05, "{}", pipe.output().in_base);
        }
    }

    #[test]
    fn identification_rejects_degenerate_sets() {
        let r = StaticReading { raw_in_sensor: Vector6::repeat(1.0), o_r_s: Matrix3::identity() };
        let g = Vector3::new(0.0, 0.0, -STANDARD_GRAVITY);
        assert!(matches!(identify_tool(&[r, r], &g), Err(Error::TooFew { .. })));
        assert!(matches!(identify_tool(&[r, r, r, r], &g), Err(Error::Degenerate { .. })));
        let mut bad = r;
        bad.raw_in_sensor[0] = f64::NAN;
        assert!(matches!(identify_tool(&[r, bad, r], &g), Err(Error::NonFinite { .. })));
    }

    #[test]
    fn frames_and_covariance_transform_consistently() {
        let cfg = mounted_config(ToolPayload { mass: 0.0, com_in_flange: Vector3::zeros() });
        let mut pipe = WrenchPipeline::new(cfg.clone(), default_ft_kalman(0.001, &[1.0; 6], &[1e-8; 6], Gate::Off).unwrap()).unwrap();
        let o_r_ee = *Rotation3::from_euler_angles(0.2, 0.5, -0.7).matrix();
        // A pure force along sensor z applied at the sensor origin.
        let w_s = Vector6::new(0.0, 0.0, 10.0, 0.0, 0.0, 0.0);
        for _ in 0..50 {
            pipe.step(&WrenchInput { raw_in_sensor: w_s, o_r_ee });
        }
        let out = pipe.output();
        assert!((out.in_sensor - w_s).amax() < 1e-6);
        // Moment about the EE origin: (p_S − p_EE) × f, in EE axes.
        let ee_r_s = cfg.flange_t_ee.rotation.transpose() * cfg.flange_t_sensor.rotation;
        let f_ee = ee_r_s * Vector3::new(0.0, 0.0, 10.0);
        let lever = cfg.flange_t_ee.rotation.transpose() * (cfg.flange_t_sensor.translation - cfg.flange_t_ee.translation);
        let t_ee = lever.cross(&f_ee);
        assert!((out.in_ee.fixed_rows::<3>(0) - f_ee).amax() < 1e-6);
        assert!((out.in_ee.fixed_rows::<3>(3) - t_ee).amax() < 1e-6);
        assert!((out.in_base.fixed_rows::<3>(0) - o_r_ee * f_ee).amax() < 1e-6);
        // Force-norm invariance and covariance trace of the force block under rotation.
        let tr = |m: &Matrix6<f64>| m[(0, 0)] + m[(1, 1)] + m[(2, 2)];
        assert!((tr(&out.cov_base) - tr(&out.cov_sensor)).abs() < 1e-12 * tr(&out.cov_sensor).max(1e-30));
        let mut nan = WrenchInput { raw_in_sensor: w_s, o_r_ee };
        nan.raw_in_sensor[4] = f64::NAN;
        assert_eq!(pipe.step(&nan), Status::RejectedNonFinite);
        assert!((pipe.output().in_sensor - w_s).amax() < 1e-6);
    }

    #[test]
    fn constant_rate_pipeline_tracks_a_force_ramp_in_base_frame() {
        let model = crate::kalman::ft_constant_rate_model(0.001, &[50.0; 6], &[0.01; 6]).unwrap();
        let kf = KalmanFilter::new(model, KalmanState { x: SVector::zeros(), p: SMatrix::identity() }, Gate::Mahalanobis(crate::kalman::CHI2_999[5])).unwrap();
        let tool = ToolPayload { mass: 0.7, com_in_flange: Vector3::new(0.0, 0.0, 0.04) };
        let cfg = WrenchPipelineConfig::new(tool);
        let mut pipe = WrenchPipeline::<12>::new(cfg.clone(), kf).unwrap();
        let o_r_ee = *Rotation3::from_euler_angles(std::f64::consts::PI, 0.0, 0.0).matrix();
        let bias = Vector6::new(0.5, -0.3, 1.0, 0.01, 0.02, -0.01);
        pipe.tare(&WrenchInput { raw_in_sensor: cfg.tool_gravity_in_sensor(&o_r_ee) + bias, o_r_ee }).unwrap();
        // Pressing down on a surface: base-frame contact force −z growing at 5 N/s.
        let mut last = Vector6::zeros();
        for k in 1..=2000 {
            let contact_base = Vector3::new(0.0, 0.0, -5.0 * k as f64 * 0.001);
            let contact_sensor = o_r_ee.transpose() * contact_base;
            let c = Vector6::new(contact_sensor.x, contact_sensor.y, contact_sensor.z, 0.0, 0.0, 0.0);
            // Contact applied at the sensor origin: no moment.
            let raw = cfg.tool_gravity_in_sensor(&o_r_ee) + bias + c;
            assert_eq!(pipe.step(&WrenchInput { raw_in_sensor: raw, o_r_ee }), Status::Updated);
            last = Vector6::new(0.0, 0.0, contact_base.z, 0.0, 0.0, 0.0);
        }
        assert!((pipe.output().in_base - last).amax() < 1e-3, "{}", pipe.output().in_base);
        assert!((pipe.kalman().state().x[8] - 5.0).abs() < 0.05); // sensor z points down: +5 N/s
    }

    #[test]
    fn franka_offset_is_removed() {
        let mut ff = FrankaWrenchFilter::new(default_ft_kalman(0.001, &[1e-2; 6], &[0.01; 6], Gate::Off).unwrap()).unwrap();
        let offset = Vector6::new(1.2, -0.7, 2.5, 0.1, 0.0, -0.2);
        ff.tare(&offset).unwrap();
        let contact = Vector6::new(0.0, 0.0, -10.0, 0.0, 0.0, 0.0);
        let o_r_ee = *Rotation3::from_euler_angles(std::f64::consts::PI, 0.0, 0.0).matrix();
        for _ in 0..2000 {
            ff.step(&(offset + contact), &o_r_ee);
        }
        assert!((ff.output().in_base - contact).amax() < 1e-3);
        // Flipped EE: base −z is EE +z.
        assert!((ff.output().in_ee[2] - 10.0).abs() < 1e-3);
    }
}

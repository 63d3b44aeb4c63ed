//! Learning forcing-term weights from a demonstration.
//!
//! Batch: the demonstration is resampled on a uniform grid, smoothed by a zero-phase low-pass
//! (2nd-order Butterworth run forward and backward) and differentiated by central differences —
//! the smoothing differentiator that keeps 1 mm-noise demos from producing metre-per-second²
//! accelerations. The desired forcing term (thesis eqs. 4.27–4.28, written on the error e = g − y)
//! `f_d = τ_d² ë + α_z(β_z e + τ_d ė)` is then fitted by one ridge regression over the normalised,
//! phase-gated basis (the minimiser of eq. 4.29 over all samples), with a sparse Gram accumulation.
//!
//! Online: the gradient law of eqs. 4.30–4.34, `w_i ← w_i + λ (f_d − f) ∂f/∂w_i`.

use crate::basis::{Basis, MAX_ACTIVE};
use crate::cartesian::{CartesianModel, DmpGains, Pose};
use crate::demo::Demo;
use crate::error::Error;
use crate::quat;
use crate::transform::{displacement_is_scalable, min_jerk, ScalingMode, MIN_DISPLACEMENT};
use nalgebra::{DMatrix, Quaternion, SVector, Vector3, Vector6};

/// Default number of basis functions per DoF.
pub const DEFAULT_BASIS: usize = 50;
/// Default smoothing cutoff, in basis functions per demonstrated second (`f_c = k · N / T_d`):
/// the basis cannot represent faster content anyway, so filtering above it only removes noise.
pub const DEFAULT_CUTOFF_PER_BASIS_RATE: f64 = 0.5;

/// Length of the rest tail appended to every regression, in demonstrated durations.
pub const REST_TAIL: f64 = 0.5;
/// Weight of the rest tail relative to a demonstrated sample (3: the skill settles at its goal
/// within 0.1 mm after the end instead of drifting by ~1 mm; measured on the peer-test demos).
pub const REST_TAIL_WEIGHT: f64 = 3.0;
/// Samples representing the rest tail (weighted to the demo's sample density).
const TAIL_SAMPLES: usize = 256;

/// Whether the learned primitive ends at rest or keeps the demonstrated end (junction) velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndVelocity {
    /// Keep the demonstrated end velocity if it exceeds 10 % of the peak speed, else rest.
    Auto,
    /// Always end at rest.
    Rest,
    /// Always keep the (smoothed) demonstrated end velocity.
    FromDemo,
}

/// Learning settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnConfig {
    /// Basis functions per DoF N (≥ 2).
    pub n_basis: usize,
    /// Gains of the transformation and canonical systems and the scaling mode.
    pub gains: DmpGains,
    /// Smoothing cutoff \[Hz\]; `None` = `DEFAULT_CUTOFF_PER_BASIS_RATE · N / T_d`; `Some(0.0)` = no smoothing.
    pub cutoff_hz: Option<f64>,
    /// Ridge factor relative to the mean diagonal of the Gram matrix.
    pub ridge: f64,
    /// End velocity handling.
    pub end_velocity: EndVelocity,
}

impl Default for LearnConfig {
    fn default() -> Self {
        LearnConfig { n_basis: DEFAULT_BASIS, gains: DmpGains::default(), cutoff_hz: None, ridge: 1e-9, end_velocity: EndVelocity::Auto }
    }
}

impl LearnConfig {
    /// Validates every field.
    pub fn validate(&self) -> Result<(), Error> {
        self.gains.validate()?;
        Basis::new(self.n_basis, self.gains.alpha_x)?;
        if let Some(c) = self.cutoff_hz {
            if !(c.is_finite() && c >= 0.0) {
                return Err(Error::InvalidConfig { field: "cutoff_hz", reason: format!("must be ≥ 0, got {c}") });
            }
        }
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(Error::InvalidConfig { field: "ridge", reason: format!("must be ≥ 0, got {}", self.ridge) });
        }
        Ok(())
    }
}

/// Zero-phase 2nd-order Butterworth low-pass (bilinear transform with pre-warping), applied
/// forward then backward with odd-reflection padding (so linear trends pass unchanged at the ends).
pub fn zero_phase_lowpass(signal: &mut [f64], cutoff_hz: f64, sample_rate_hz: f64) {
    zero_phase_lowpass_with(signal, cutoff_hz, sample_rate_hz, &mut Vec::new());
}

/// [`zero_phase_lowpass`] with a caller-kept padding buffer (reused across channels: no
/// allocation once it has grown to `signal.len()` plus the padding).
pub fn zero_phase_lowpass_with(signal: &mut [f64], cutoff_hz: f64, sample_rate_hz: f64, buf: &mut Vec<f64>) {
    let n = signal.len();
    if n < 3 || cutoff_hz <= 0.0 || cutoff_hz >= 0.45 * sample_rate_hz {
        return;
    }
    let k = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
    let sq2 = std::f64::consts::SQRT_2;
    let norm = 1.0 / (1.0 + sq2 * k + k * k);
    let b0 = k * k * norm;
    let (b1, b2) = (2.0 * b0, b0);
    let a1 = 2.0 * (k * k - 1.0) * norm;
    let a2 = (1.0 - sq2 * k + k * k) * norm;
    let pad = ((3.0 * sample_rate_hz / cutoff_hz) as usize).clamp(3, n - 1);
    // Reflect about a local linear fit of the end (one cutoff period long), not about the end
    // sample itself: odd reflection about a noisy sample would pin the output to that sample.
    let window = ((sample_rate_hz / cutoff_hz) as usize).clamp(2, n);
    let (head, _) = edge_line(signal.iter().copied().take(window));
    let (tail, _) = edge_line(signal.iter().rev().copied().take(window));
    buf.clear();
    buf.reserve(n + 2 * pad);
    for i in (1..=pad).rev() {
        buf.push(2.0 * head - signal[i]);
    }
    buf.extend_from_slice(signal);
    for i in 1..=pad {
        buf.push(2.0 * tail - signal[n - 1 - i]);
    }
    let run = |buf: &mut Vec<f64>, forward: bool| {
        let len = buf.len();
        let first = if forward { buf[0] } else { buf[len - 1] };
        // Start at the steady state for a constant input equal to the first sample.
        let mut z2 = (b2 - a2) * first;
        let mut z1 = (b1 - a1) * first + z2;
        for j in 0..len {
            let i = if forward { j } else { len - 1 - j };
            let x = buf[i];
            let y = b0 * x + z1;
            z1 = b1 * x - a1 * y + z2;
            z2 = b2 * x - a2 * y;
            buf[i] = y;
        }
    };
    run(buf, true);
    run(buf, false);
    signal.copy_from_slice(&buf[pad..pad + n]);
}

/// Least-squares line through samples `y_0, y_1, …` (unit spacing): value and slope at sample 0.
pub fn edge_line(samples: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, y) in samples.enumerate() {
        let x = i as f64;
        n += 1.0;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let det = n * sxx - sx * sx;
    if det.abs() < 1e-300 {
        return (sy / n.max(1.0), 0.0);
    }
    let slope = (n * sxy - sx * sy) / det;
    ((sy - slope * sx) / n, slope)
}

/// First and second derivatives of a uniformly sampled signal by central differences
/// (second-order one-sided at the ends).
pub fn differentiate(y: &[f64], dt: f64, yd: &mut [f64], ydd: &mut [f64]) {
    let n = y.len();
    for i in 1..n - 1 {
        yd[i] = (y[i + 1] - y[i - 1]) / (2.0 * dt);
        ydd[i] = (y[i + 1] - 2.0 * y[i] + y[i - 1]) / (dt * dt);
    }
    yd[0] = (-3.0 * y[0] + 4.0 * y[1] - y[2]) / (2.0 * dt);
    yd[n - 1] = (3.0 * y[n - 1] - 4.0 * y[n - 2] + y[n - 3]) / (2.0 * dt);
    ydd[0] = if n > 3 { 2.0 * ydd[1] - ydd[2] } else { ydd[1] };
    ydd[n - 1] = if n > 3 { 2.0 * ydd[n - 2] - ydd[n - 3] } else { ydd[n - 2] };
}

/// Linear resampling of vector channels onto a uniform grid with the same number of samples:
/// `channels` is replaced by its resampled copy (made in `scratch`, then swapped in) unless the
/// grid is already uniform.
fn resample_uniform(t: &[f64], channels: &mut Vec<[f64; 6]>, scratch: &mut Vec<[f64; 6]>) {
    let n = t.len();
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    let uniform = t.windows(2).all(|w| ((w[1] - w[0]) - dt).abs() <= 1e-6 * dt);
    if uniform {
        return;
    }
    scratch.clear();
    let mut j = 0;
    for k in 0..n {
        let tk = t[0] + dt * k as f64;
        while j + 2 < n && t[j + 1] < tk {
            j += 1;
        }
        let a = ((tk - t[j]) / (t[j + 1] - t[j])).clamp(0.0, 1.0);
        let mut v = [0.0; 6];
        for c in 0..6 {
            v[c] = channels[j][c] * (1.0 - a) + channels[j + 1][c] * a;
        }
        scratch.push(v);
    }
    std::mem::swap(channels, scratch);
}

/// Makes a sequence of rotation vectors (channels 3..6, relative to the final orientation)
/// continuous: the shortest-path log is ambiguous at 180°, where `θu` and `(θ − 2π)u` describe
/// the same rotation. Walking back from the end (where the error is ≈ 0), each sample takes the
/// representative closest to its successor, so a demo passing through 180° from its goal has no
/// jump in its error signal.
fn unwrap_rotation_vectors(v: &mut [[f64; 6]]) {
    for i in (0..v.len().saturating_sub(1)).rev() {
        let next = Vector3::new(v[i + 1][3], v[i + 1][4], v[i + 1][5]);
        let cur = Vector3::new(v[i][3], v[i][4], v[i][5]);
        let theta = cur.norm();
        if theta < 1e-9 {
            continue;
        }
        let alt = cur * ((theta - 2.0 * std::f64::consts::PI) / theta);
        if (alt - next).norm() < (cur - next).norm() {
            v[i][3] = alt.x;
            v[i][4] = alt.y;
            v[i][5] = alt.z;
        }
    }
}

/// Learns a composite Cartesian DMP from `demo` (batch regression with a smoothing differentiator).
pub fn fit_cartesian(demo: &Demo, cfg: &LearnConfig) -> Result<CartesianModel, Error> {
    fit_cartesian_with(demo, cfg, &mut LearnWorkspace::default())
}

/// The per-sample buffers of [`fit_cartesian_with`] (about 350 bytes per demonstrated sample).
/// Kept by a caller that learns again and again (the passes of an iterative correction, a
/// skill library re-fitted online), they are reused: no buffer is allocated, and no fresh
/// memory is faulted in, once they have grown to the longest demo. `Default` is empty.
#[derive(Debug, Default, Clone)]
pub struct LearnWorkspace {
    raw: Vec<[f64; 6]>,
    resampled: Vec<[f64; 6]>,
    col: Vec<f64>,
    pad: Vec<f64>,
    q_s: Vec<Quaternion<f64>>,
    to_goal: Vec<[f64; 6]>,
    e: Vec<[f64; 6]>,
    d1: Vec<[f64; 6]>,
    d2: Vec<[f64; 6]>,
    yd: Vec<f64>,
    ydd: Vec<f64>,
    transport: Vec<Vector3<f64>>,
    targets: Vec<Vector6<f64>>,
}

fn refill<T: Clone>(v: &mut Vec<T>, n: usize, value: T) {
    v.clear();
    v.resize(n, value);
}

/// [`fit_cartesian`] with caller-kept buffers (same result, bit for bit).
pub fn fit_cartesian_with(demo: &Demo, cfg: &LearnConfig, ws: &mut LearnWorkspace) -> Result<CartesianModel, Error> {
    cfg.validate()?;
    let n = demo.len();
    let duration = demo.duration();
    let basis = Basis::new(cfg.n_basis, cfg.gains.alpha_x)?;
    let q_last = demo.orientation.as_ref().map(|q| q[n - 1]).unwrap_or_else(Quaternion::identity);

    let LearnWorkspace { raw, resampled, col, pad: pad_buf, q_s, to_goal, e, d1, d2, yd, ydd, transport: transport_rotation, targets } = ws;
    // Raw channels: position and orientation relative to the last sample, 2 log(q_last q̄).
    raw.clear();
    for i in 0..n {
        let p = demo.position[i];
        let e = match &demo.orientation {
            Some(q) => quat::orientation_error(&q_last, &q[i]),
            None => Vector3::zeros(),
        };
        raw.push([p.x, p.y, p.z, e.x, e.y, e.z]);
    }
    unwrap_rotation_vectors(raw);
    // Resampled (a uniform demo is kept as it is) and smoothed in place, channel by channel,
    // through one column buffer and one padding buffer.
    resample_uniform(&demo.t, raw, resampled);
    let smooth = raw;
    let dt = duration / (n - 1) as f64;
    let cutoff = cfg.cutoff_hz.unwrap_or(DEFAULT_CUTOFF_PER_BASIS_RATE * cfg.n_basis as f64 / duration);
    refill(col, n, 0.0);
    for c in 0..6 {
        for (v, s) in col.iter_mut().zip(smooth.iter()) {
            *v = s[c];
        }
        zero_phase_lowpass_with(col, cutoff, 1.0 / dt, pad_buf);
        for (s, v) in smooth.iter_mut().zip(col.iter()) {
            s[c] = *v;
        }
    }

    // Smoothed orientation, its goal/start, and the orientation error to the smoothed goal.
    q_s.clear();
    q_s.extend(smooth.iter().map(|s| quat::orientation_from_error(&Vector3::new(s[3], s[4], s[5]), &q_last)));
    let q_goal = q_s[n - 1];
    let q_start = q_s[0];
    refill(e, n, [0.0f64; 6]);
    let p_start = Vector3::new(smooth[0][0], smooth[0][1], smooth[0][2]);
    let p_goal = Vector3::new(smooth[n - 1][0], smooth[n - 1][1], smooth[n - 1][2]);

    refill(d1, n, [0.0f64; 6]);
    refill(d2, n, [0.0f64; 6]);
    refill(yd, n, 0.0);
    refill(ydd, n, 0.0);
    for c in 0..3 {
        for i in 0..n {
            col[i] = smooth[i][c];
        }
        differentiate(col, dt, yd, ydd);
        for i in 0..n {
            d1[i][c] = yd[i];
            d2[i][c] = ydd[i];
        }
    }
    let v_end = Vector3::new(d1[n - 1][0], d1[n - 1][1], d1[n - 1][2]);
    let v_peak = d1.iter().map(|d| Vector3::new(d[0], d[1], d[2]).norm()).fold(0.0, f64::max);
    let keep_end = |end: Vector3<f64>, peak: f64| match cfg.end_velocity {
        EndVelocity::Rest => Vector3::zeros(),
        EndVelocity::FromDemo => end,
        EndVelocity::Auto => {
            if end.norm() > 0.1 * peak {
                end
            } else {
                Vector3::zeros()
            }
        }
    };
    let v_f = keep_end(v_end, v_peak);
    // End angular velocity of the smoothed demo: its orientation is q = exp(−e/2) q_last with e
    // the smoothed channels 3..6, so ω = J_l(−e)(−ė) (second-order one-sided ė at the end). The
    // peak uses |ė| (≈ |ω| for the small errors near the end; only a 10 % threshold needs it).
    let omega_f = if demo.orientation.is_some() && cfg.end_velocity != EndVelocity::Rest {
        let rot = |i: usize| Vector3::new(smooth[i][3], smooth[i][4], smooth[i][5]);
        let e_end = rot(n - 1);
        let e_dot = (rot(n - 1) * 3.0 - rot(n - 2) * 4.0 + rot(n - 3)) / (2.0 * dt);
        let w_end = quat::left_jacobian(&(-e_end)) * (-e_dot);
        let w_peak = (1..n - 1).map(|i| (rot(i + 1) - rot(i - 1)).norm() / (2.0 * dt)).fold(0.0, f64::max);
        keep_end(w_end, w_peak)
    } else {
        Vector3::zeros()
    };
    // Demonstrated rotation on the branch the demo took: the unwrapped error to the goal at s = 0.
    // Unwrapping only needs successive samples less than π apart, so ~1000 of them suffice.
    let stride = (n / 1000).max(1);
    to_goal.clear();
    to_goal.extend(q_s.iter().step_by(stride).map(|q| {
        let eo = quat::orientation_error(&q_goal, q);
        [0.0, 0.0, 0.0, eo.x, eo.y, eo.z]
    }));
    unwrap_rotation_vectors(to_goal);
    let demo_rot = Vector3::new(to_goal[0][3], to_goal[0][4], to_goal[0][5]);

    // Error to the minimum-jerk transport (the rollout's attractor, see `CartesianDmp::step`):
    // position e = g_v − y with g_v = p₀ + m(s)(g_m − p₀), g_m = g + v_f (t − T); orientation
    // e_o = 2 log(q_v q̄) with q_v = exp(m(s) r(t)/2) q₀, r(t) = 2 log(q_m q̄₀) towards the junction
    // goal q_m = exp(ω_f (t − T)/2) q_g (r = demo_rot when the demo ends at rest), on the branch
    // the demo took: walked back from the end, each r stays next to its successor.
    let tau = duration;
    refill(transport_rotation, if omega_f == Vector3::zeros() { 0 } else { n }, demo_rot);
    let mut reference = demo_rot;
    for i in (0..transport_rotation.len()).rev() {
        let q_m = quat::exp_half(&(omega_f * (0.5 * (dt * i as f64 - duration)))) * q_goal;
        reference = quat::rotation_near(&q_m, &q_start, &reference);
        transport_rotation[i] = reference;
    }
    for i in 0..n {
        let t = dt * i as f64;
        let (m, m1, m2) = min_jerk(t / tau);
        let g_m = p_goal + v_f * (t - duration);
        let d = g_m - p_start;
        let g_v = p_start + d * m;
        let g_v_dot = v_f * m + d * (m1 / tau);
        let g_v_dd = v_f * (2.0 * m1 / tau) + d * (m2 / (tau * tau));
        for c in 0..3 {
            e[i][c] = g_v[c] - smooth[i][c];
            d1[i][c] = g_v_dot[c] - d1[i][c];
            d2[i][c] = g_v_dd[c] - d2[i][c];
        }
        let r = transport_rotation.get(i).unwrap_or(&demo_rot);
        let q_v = quat::exp_half(&(r * (0.5 * m))) * q_start;
        let eo = quat::orientation_error(&q_v, &q_s[i]);
        e[i][3] = eo.x;
        e[i][4] = eo.y;
        e[i][5] = eo.z;
    }
    unwrap_rotation_vectors(e);
    for c in 3..6 {
        for i in 0..n {
            col[i] = e[i][c];
        }
        differentiate(col, dt, yd, ydd);
        for i in 0..n {
            d1[i][c] = yd[i];
            d2[i][c] = ydd[i];
        }
    }

    // Desired forcing term f_d = τ² ë + α(β e + τ ė), in the demo frame.
    let alpha = cfg.gains.alpha_z;
    let beta = 0.25 * alpha;
    let demo_disp = p_goal - p_start;
    let position_excursion = smooth.iter().map(|v| (Vector3::new(v[0], v[1], v[2]) - p_start).norm()).fold(0.0, f64::max);
    let rotation_excursion = q_s.iter().step_by(stride).map(|q| quat::orientation_error(q, &q_start).norm()).fold(0.0, f64::max);
    let position_scalable = displacement_is_scalable(demo_disp.norm(), position_excursion);
    let orientation_scalable = displacement_is_scalable(demo_rot.norm(), rotation_excursion);
    let mut divisor = [1.0f64; 6];
    if cfg.gains.scaling == ScalingMode::Diagonal {
        for c in 0..3 {
            if demo_disp[c].abs() > MIN_DISPLACEMENT {
                divisor[c] = demo_disp[c];
            }
            if demo_rot[c].abs() > MIN_DISPLACEMENT {
                divisor[c + 3] = demo_rot[c];
            }
        }
    }

    targets.clear();
    targets.extend((0..n).map(|i| Vector6::from_fn(|c, _| (tau * tau * d2[i][c] + alpha * (beta * e[i][c] + tau * d1[i][c])) / divisor[c])));
    let weights = ridge_fit(&basis, cfg.gains.alpha_x, targets, cfg.ridge)?;
    if weights.iter().any(|w| !w.iter().all(|v| v.is_finite())) {
        return Err(Error::InvalidDemo { reason: "learning produced non-finite weights".into() });
    }
    let model = CartesianModel {
        gains: cfg.gains,
        basis,
        weights,
        demo_start: Pose { position: p_start, orientation: q_start },
        demo_goal: Pose { position: p_goal, orientation: q_goal },
        demo_duration: duration,
        demo_goal_velocity: v_f,
        demo_goal_angular_velocity: omega_f,
        demo_rotation: demo_rot,
        has_orientation: demo.orientation.is_some(),
        position_scalable,
        orientation_scalable,
    };
    // What is saved must load again: the same checks as a skill file.
    model.validate().map_err(|e| Error::InvalidDemo { reason: format!("the learned skill is unusable: {e}") })?;
    Ok(model)
}

/// Ridge regression of forcing targets sampled uniformly over the demonstrated duration onto the
/// phase-gated normalised basis `x ψ_i(x)/Σψ` (minimiser of eq. 4.29 over all samples, plus
/// `ridge · mean(diag G)` on the diagonal). The Gram matrix is accumulated only over each sample's
/// non-negligible band of basis functions, so the cost is O(n·band²), not O(n·N²).
pub fn ridge_fit<const D: usize>(basis: &Basis, alpha_x: f64, targets: &[SVector<f64, D>], ridge: f64) -> Result<Vec<SVector<f64, D>>, Error> {
    let n = targets.len();
    let nb = basis.len();
    // Only the lower triangle of column-major G is accumulated: column a, rows a..hi. Every
    // sample's non-negligible basis functions form one window of ≤ MAX_ACTIVE, so G is banded and
    // each update is a few short slice runs (no per-element bounds checks, nothing zeroed).
    let mut gram = vec![0.0f64; nb * nb];
    let mut rhs = vec![SVector::<f64, D>::zeros(); nb];
    let mut phi = [0.0f64; MAX_ACTIVE];
    let accumulate = |gram: &mut [f64], phi: &[f64], lo: usize, scale: f64| {
        for (a, &pa) in phi.iter().enumerate() {
            let pa = pa * scale;
            let start = (lo + a) * nb + lo + a;
            for (g, &pb) in gram[start..start + phi.len() - a].iter_mut().zip(&phi[a..]) {
                *g += pa * pb;
            }
        }
    };
    let step = -alpha_x / (n - 1) as f64;
    for (i, f) in targets.iter().enumerate() {
        let x = (step * i as f64).exp();
        let (lo, hi) = basis.active_into(x, &mut phi);
        let active = &phi[..hi - lo];
        accumulate(&mut gram, active, lo, x * x);
        for (r, &p) in rhs[lo..hi].iter_mut().zip(active) {
            *r += f * (p * x);
        }
    }
    // Rest tail: after the demonstrated end the skill is at its goal (e = ė = ë = 0, so f_d = 0)
    // for half a duration. Without it the last weights are unconstrained beyond s = 1 and can
    // grow large with opposite signs, and the forcing term keeps pushing after the end.
    let tail = TAIL_SAMPLES.min(n);
    let tail_weight = REST_TAIL_WEIGHT * REST_TAIL * (n - 1) as f64 / tail as f64;
    for j in 1..=tail {
        let s = 1.0 + REST_TAIL * j as f64 / tail as f64;
        let x = (-alpha_x * s).exp();
        let (lo, hi) = basis.active_into(x, &mut phi);
        accumulate(&mut gram, &phi[..hi - lo], lo, x * x * tail_weight);
    }
    let mut gram = DMatrix::<f64>::from_vec(nb, nb, gram);
    for a in 0..nb {
        for b in 0..a {
            gram[(b, a)] = gram[(a, b)];
        }
    }
    let mean_diag = (0..nb).map(|a| gram[(a, a)]).sum::<f64>() / nb as f64;
    let lambda = ridge.max(1e-12) * mean_diag.max(1e-300);
    for a in 0..nb {
        gram[(a, a)] += lambda;
    }
    let chol = gram.cholesky().ok_or(Error::InvalidDemo { reason: "regression is singular (too few samples for the basis count?)".into() })?;
    let rhs = DMatrix::<f64>::from_fn(nb, D, |a, c| rhs[a][c]);
    let w = chol.solve(&rhs);
    Ok((0..nb).map(|a| SVector::<f64, D>::from_fn(|c, _| w[(a, c)])).collect())
}

/// Smoothed samples with their first and second derivatives.
pub type Smoothed<const D: usize> = (Vec<SVector<f64, D>>, Vec<SVector<f64, D>>, Vec<SVector<f64, D>>);

/// Smooths each channel of uniformly sampled vectors with [`zero_phase_lowpass`] and returns the
/// smoothed values with their first and second derivatives (the smoothing differentiator).
pub fn smooth_differentiate<const D: usize>(y: &[SVector<f64, D>], dt: f64, cutoff_hz: f64) -> Smoothed<D> {
    let n = y.len();
    let (mut s, mut d1, mut d2) = (vec![SVector::<f64, D>::zeros(); n], vec![SVector::<f64, D>::zeros(); n], vec![SVector::<f64, D>::zeros(); n]);
    let (mut col, mut yd, mut ydd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for c in 0..D {
        for i in 0..n {
            col[i] = y[i][c];
        }
        zero_phase_lowpass(&mut col, cutoff_hz, 1.0 / dt);
        differentiate(&col, dt, &mut yd, &mut ydd);
        for i in 0..n {
            s[i][c] = col[i];
            d1[i][c] = yd[i];
            d2[i][c] = ydd[i];
        }
    }
    (s, d1, d2)
}

/// Online weight adaptation by the RBF-network gradient law (thesis eqs. 4.30–4.34):
/// `w_i ← w_i + λ (f_d(x) − f(x)) · x ψ_i(x)/Σψ` per DoF, with separate rates for position (λ₁)
/// and orientation (λ₂). The activation buffer is allocated once; `update` does not allocate.
#[derive(Debug, Clone)]
pub struct IncrementalLearner {
    /// Learning rate for the position DoFs λ₁.
    pub rate_position: f64,
    /// Learning rate for the orientation DoFs λ₂.
    pub rate_orientation: f64,
    activations: Vec<f64>,
}

impl IncrementalLearner {
    /// A learner for `basis` with rates λ₁, λ₂ (thesis Table 4.1: 0.1, 0.15).
    pub fn new(basis: &Basis, rate_position: f64, rate_orientation: f64) -> Result<IncrementalLearner, Error> {
        for (field, r) in [("rate_position", rate_position), ("rate_orientation", rate_orientation)] {
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::InvalidConfig { field, reason: format!("must be > 0, got {r}") });
            }
        }
        Ok(IncrementalLearner { rate_position, rate_orientation, activations: vec![0.0; basis.len()] })
    }

    /// One gradient step at phase `x` towards the desired forcing `target`; updates `weights` in
    /// place and returns the prediction error before the update.
    pub fn update(&mut self, basis: &Basis, weights: &mut [Vector6<f64>], x: f64, target: &Vector6<f64>) -> Vector6<f64> {
        let err = target - basis.forcing(x, weights);
        let (lo, hi) = basis.normalized_into(x, &mut self.activations);
        for i in lo..hi {
            let g = self.activations[i] * x;
            for c in 0..6 {
                let rate = if c < 3 { self.rate_position } else { self.rate_orientation };
                weights[i][c] += rate * err[c] * g;
            }
        }
        err
    }
}

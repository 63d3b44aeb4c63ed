//! Fixed-size scalar/vector signal filters: libfranka's first-order low-pass, a second-order
//! Butterworth low-pass and a moving average. Each works on `N` independent channels
//! (`N = 6` for a wrench, `N = 8` for the Myo EMG armband) and never allocates per sample.
//!
//! NaN policy (all three): a sample with any non-finite channel is rejected as a whole, the
//! state is left untouched, the last output is returned and [`Status::RejectedNonFinite`] reported.

use crate::error::{check_finite, check_positive, Error, Result, Status};
use std::f64::consts::{PI, SQRT_2};

/// libfranka's default cutoff frequency `kDefaultCutoffFrequency` \[Hz\].
pub const DEFAULT_CUTOFF_HZ: f64 = 100.0;
/// libfranka's maximum cutoff frequency `kMaxCutoffFrequency` \[Hz\].
pub const MAX_CUTOFF_HZ: f64 = 1000.0;
/// The Franka control period \[s\].
pub const FRANKA_SAMPLE_TIME_S: f64 = 0.001;

/// Gain of libfranka's first-order low-pass, `gain = T / (T + 1/(2π f_c))`
/// (libfranka `src/lowpass_filter.cpp`; it is the backward-Euler RC filter with RC = 1/(2π f_c)).
pub fn franka_lowpass_gain(sample_time: f64, cutoff_hz: f64) -> f64 {
    sample_time / (sample_time + 1.0 / (2.0 * PI * cutoff_hz))
}

/// One libfranka low-pass step: `gain·y + (1 − gain)·y_last` (libfranka `lowpassFilter`).
/// Same argument order as libfranka; no validation (see [`FrankaLowPass`] for the checked form).
pub fn franka_lowpass(sample_time: f64, y: f64, y_last: f64, cutoff_hz: f64) -> f64 {
    let gain = franka_lowpass_gain(sample_time, cutoff_hz);
    gain * y + (1.0 - gain) * y_last
}

fn validate_rates(sample_time: f64, cutoff_hz: f64) -> Result<()> {
    check_positive(sample_time, "sample_time")?;
    check_positive(cutoff_hz, "cutoff_hz")?;
    if cutoff_hz >= 0.5 / sample_time {
        return Err(Error::OutOfRange { field: "cutoff_hz", reason: "must be below the Nyquist frequency 1/(2·sample_time)" });
    }
    Ok(())
}

/// libfranka-convention first-order low-pass on `N` channels. The first accepted sample
/// initialises the output (libfranka callers seed `y_last` with the first measurement).
#[derive(Debug, Clone)]
pub struct FrankaLowPass<const N: usize> {
    gain: f64,
    y: [f64; N],
    initialised: bool,
}

impl<const N: usize> FrankaLowPass<N> {
    /// `sample_time` \[s\] > 0, `0 < cutoff_hz ≤` [`MAX_CUTOFF_HZ`] (libfranka's limit).
    pub fn new(sample_time: f64, cutoff_hz: f64) -> Result<Self> {
        check_positive(sample_time, "sample_time")?;
        check_positive(cutoff_hz, "cutoff_hz")?;
        if cutoff_hz > MAX_CUTOFF_HZ {
            return Err(Error::OutOfRange { field: "cutoff_hz", reason: "must be ≤ 1000 Hz (libfranka kMaxCutoffFrequency)" });
        }
        Ok(Self { gain: franka_lowpass_gain(sample_time, cutoff_hz), y: [0.0; N], initialised: false })
    }

    /// The gain used at every step.
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// Filters one sample; the result is stored in [`Self::output`].
    pub fn step(&mut self, x: &[f64; N]) -> Status {
        if x.iter().any(|v| !v.is_finite()) {
            return Status::RejectedNonFinite;
        }
        if !self.initialised {
            self.y = *x;
            self.initialised = true;
        } else {
            for (y, &xi) in self.y.iter_mut().zip(x) {
                *y = self.gain * xi + (1.0 - self.gain) * *y;
            }
        }
        Status::Updated
    }

    /// Last output.
    pub fn output(&self) -> &[f64; N] {
        &self.y
    }

    /// Forgets the history; the next sample re-initialises.
    pub fn reset(&mut self) {
        self.initialised = false;
    }
}

/// Coefficients of a digital biquad `H(z) = (b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    pub b: [f64; 3],
    /// `a[0]` is 1; stored for symmetry with scipy's `(b, a)`.
    pub a: [f64; 3],
}

impl Biquad {
    /// Second-order Butterworth low-pass by the bilinear transform with frequency prewarping,
    /// `K = tan(π f_c / f_s)`, `H(s) = 1/(s² + √2 s + 1)` (Butterworth 1930; the same design
    /// as scipy.signal `butter(2, f_c/(f_s/2))`).
    pub fn butterworth_lowpass(sample_time: f64, cutoff_hz: f64) -> Result<Self> {
        validate_rates(sample_time, cutoff_hz)?;
        let k = (PI * cutoff_hz * sample_time).tan();
        let k2 = k * k;
        let norm = 1.0 / (1.0 + SQRT_2 * k + k2);
        let b0 = k2 * norm;
        Ok(Self { b: [b0, 2.0 * b0, b0], a: [1.0, 2.0 * (k2 - 1.0) * norm, (1.0 - SQRT_2 * k + k2) * norm] })
    }

    /// DC gain `Σb / Σa` (1 for a low-pass).
    pub fn dc_gain(&self) -> f64 {
        self.b.iter().sum::<f64>() / self.a.iter().sum::<f64>()
    }
}

/// How a [`BiquadFilter`] starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BiquadInit {
    /// Zero initial conditions (scipy `lfilter` without `zi`).
    Zero,
    /// Steady state at the first accepted sample (scipy `lfilter_zi(b, a) * x[0]`), no start-up transient.
    FirstSample,
}

/// A biquad in direct form II transposed on `N` channels (the structure of scipy `lfilter`).
#[derive(Debug, Clone)]
pub struct BiquadFilter<const N: usize> {
    coeffs: Biquad,
    init: BiquadInit,
    z1: [f64; N],
    z2: [f64; N],
    y: [f64; N],
    started: bool,
}

impl<const N: usize> BiquadFilter<N> {
    /// A filter with the given coefficients; they must be finite with `a[0] = 1`.
    pub fn new(coeffs: Biquad, init: BiquadInit) -> Result<Self> {
        for &c in coeffs.b.iter().chain(coeffs.a.iter()) {
            check_finite(c, "biquad coefficient")?;
        }
        if coeffs.a[0] != 1.0 {
            return Err(Error::OutOfRange { field: "a[0]", reason: "must be 1 (normalised)" });
        }
        Ok(Self { coeffs, init, z1: [0.0; N], z2: [0.0; N], y: [0.0; N], started: false })
    }

    /// Second-order Butterworth low-pass, see [`Biquad::butterworth_lowpass`].
    pub fn butterworth(sample_time: f64, cutoff_hz: f64, init: BiquadInit) -> Result<Self> {
        Self::new(Biquad::butterworth_lowpass(sample_time, cutoff_hz)?, init)
    }

    /// The coefficients.
    pub fn coeffs(&self) -> &Biquad {
        &self.coeffs
    }

    /// Filters one sample; the result is stored in [`Self::output`].
    pub fn step(&mut self, x: &[f64; N]) -> Status {
        if x.iter().any(|v| !v.is_finite()) {
            return Status::RejectedNonFinite;
        }
        let [b0, b1, b2] = self.coeffs.b;
        let [_, a1, a2] = self.coeffs.a;
        if !self.started {
            self.started = true;
            if self.init == BiquadInit::FirstSample {
                // Steady state for a constant input u with output y = dc·u:
                // z2 = (b2 − a2·dc)·u, z1 = (b1 − a1·dc)·u + z2.
                let dc = self.coeffs.dc_gain();
                for i in 0..N {
                    self.z2[i] = (b2 - a2 * dc) * x[i];
                    self.z1[i] = (b1 - a1 * dc) * x[i] + self.z2[i];
                }
            }
        }
        for i in 0..N {
            let y = b0 * x[i] + self.z1[i];
            self.z1[i] = b1 * x[i] - a1 * y + self.z2[i];
            self.z2[i] = b2 * x[i] - a2 * y;
            self.y[i] = y;
        }
        Status::Updated
    }

    /// Last output.
    pub fn output(&self) -> &[f64; N] {
        &self.y
    }

    /// Clears the delay line; the next sample starts again according to the [`BiquadInit`].
    pub fn reset(&mut self) {
        self.z1 = [0.0; N];
        self.z2 = [0.0; N];
        self.started = false;
    }
}

/// Moving average over the last `window` accepted samples on `N` channels. Until the window
/// has filled, the mean of the samples seen so far is returned. The running sum is recomputed
/// from the buffer once per window length so rounding error does not accumulate.
#[derive(Debug, Clone)]
pub struct MovingAverage<const N: usize> {
    buffer: Vec<[f64; N]>,
    next: usize,
    count: usize,
    sum: [f64; N],
    y: [f64; N],
}

impl<const N: usize> MovingAverage<N> {
    /// `window ≥ 1` samples; the buffer is allocated here, once.
    pub fn new(window: usize) -> Result<Self> {
        if window == 0 {
            return Err(Error::OutOfRange { field: "window", reason: "must be ≥ 1" });
        }
        Ok(Self { buffer: vec![[0.0; N]; window], next: 0, count: 0, sum: [0.0; N], y: [0.0; N] })
    }

    /// Window length in samples.
    pub fn window(&self) -> usize {
        self.buffer.len()
    }

    /// Adds one sample; the mean is stored in [`Self::output`].
    pub fn step(&mut self, x: &[f64; N]) -> Status {
        if x.iter().any(|v| !v.is_finite()) {
            return Status::RejectedNonFinite;
        }
        let w = self.buffer.len();
        let old = self.buffer[self.next];
        self.buffer[self.next] = *x;
        self.next = (self.next + 1) % w;
        if self.count < w {
            self.count += 1;
            for i in 0..N {
                self.sum[i] += x[i];
            }
        } else if self.next == 0 {
            // Once per window: exact resummation bounds the drift of the running sum.
            self.sum = [0.0; N];
            for sample in &self.buffer {
                for i in 0..N {
                    self.sum[i] += sample[i];
                }
            }
        } else {
            for i in 0..N {
                self.sum[i] += x[i] - old[i];
            }
        }
        let inv = 1.0 / self.count as f64;
        for i in 0..N {
            self.y[i] = self.sum[i] * inv;
        }
        Status::Updated
    }

    /// Last output.
    pub fn output(&self) -> &[f64; N] {
        &self.y
    }

    /// Empties the window (the buffer is kept, nothing is allocated); the output keeps its last
    /// value until the next sample, which starts a fresh mean.
    pub fn reset(&mut self) {
        self.next = 0;
        self.count = 0;
        self.sum = [0.0; N];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn franka_pinned_values() {
        // libfranka test/lowpass_filter_tests.cpp, "DoesFilter" (tolerance 1e-4 there).
        assert!((franka_lowpass(0.001, 1.0, 0.0, 100.0) - 0.3859).abs() < 1e-4);
        assert!((franka_lowpass(0.001, 1.0, 0.0, 500.0) - 0.7585).abs() < 1e-4);
        assert!((franka_lowpass(0.001, 1.0, 0.0, 900.0) - 0.8497).abs() < 1e-4);
        // "KeepsValueIfNoChange"
        for fc in [100.0, 500.0, 1000.0] {
            assert_eq!(franka_lowpass(0.001, 1.0, 1.0, fc), 1.0);
        }
        // Exact closed form at 100 Hz: 2π·0.1 / (1 + 2π·0.1).
        let g = 2.0 * PI * 0.1 / (1.0 + 2.0 * PI * 0.1);
        assert!((franka_lowpass_gain(0.001, 100.0) - g).abs() < 1e-15);
    }

    #[test]
    fn franka_struct_matches_function_and_rejects_nan() {
        let mut f = FrankaLowPass::<2>::new(0.001, DEFAULT_CUTOFF_HZ).unwrap();
        assert_eq!(f.step(&[0.0, 1.0]), Status::Updated);
        assert_eq!(f.step(&[1.0, 1.0]), Status::Updated);
        assert!((f.output()[0] - franka_lowpass(0.001, 1.0, 0.0, 100.0)).abs() < 1e-15);
        let before = *f.output();
        assert_eq!(f.step(&[f64::NAN, 0.0]), Status::RejectedNonFinite);
        assert_eq!(*f.output(), before);
        assert_eq!(f.step(&[1.0, 1.0]), Status::Updated);
        let expect = franka_lowpass(0.001, 1.0, before[0], 100.0);
        assert!((f.output()[0] - expect).abs() < 1e-15);
        assert!(FrankaLowPass::<1>::new(0.001, 0.0).is_err());
        assert!(FrankaLowPass::<1>::new(0.001, 2000.0).is_err());
        assert!(FrankaLowPass::<1>::new(f64::NAN, 10.0).is_err());
    }

    #[test]
    fn butterworth_response() {
        let fs = 1000.0;
        let fc = 50.0;
        let c = Biquad::butterworth_lowpass(1.0 / fs, fc).unwrap();
        assert!((c.dc_gain() - 1.0).abs() < 1e-12);
        // |H(e^{jω})| at the cutoff is 1/√2 (−3 dB), the defining Butterworth property.
        let w = 2.0 * PI * fc / fs;
        let (re_n, im_n) = (c.b[0] + c.b[1] * w.cos() + c.b[2] * (2.0 * w).cos(), -(c.b[1] * w.sin() + c.b[2] * (2.0 * w).sin()));
        let (re_d, im_d) = (1.0 + c.a[1] * w.cos() + c.a[2] * (2.0 * w).cos(), -(c.a[1] * w.sin() + c.a[2] * (2.0 * w).sin()));
        let mag = ((re_n * re_n + im_n * im_n) / (re_d * re_d + im_d * im_d)).sqrt();
        assert!((mag - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12, "{mag}");
        assert!(Biquad::butterworth_lowpass(0.001, 500.0).is_err());
    }

    #[test]
    fn butterworth_first_sample_init_has_no_transient_and_rejects_nan() {
        let mut f = BiquadFilter::<1>::butterworth(0.001, 20.0, BiquadInit::FirstSample).unwrap();
        for _ in 0..50 {
            f.step(&[3.5]);
            assert!((f.output()[0] - 3.5).abs() < 1e-12);
        }
        let mut g = BiquadFilter::<1>::butterworth(0.001, 20.0, BiquadInit::Zero).unwrap();
        g.step(&[1.0]);
        let y1 = g.output()[0];
        assert!((y1 - g.coeffs().b[0]).abs() < 1e-15); // impulse response starts at b0
        let (z1, z2) = (g.z1, g.z2);
        assert_eq!(g.step(&[f64::INFINITY]), Status::RejectedNonFinite);
        assert_eq!((g.z1, g.z2, g.output()[0]), (z1, z2, y1));
    }

    #[test]
    fn moving_average_exact() {
        let mut m = MovingAverage::<1>::new(3).unwrap();
        let xs = [1.0, 2.0, 6.0, 10.0, -2.0, 5.0, 7.0];
        let expect = [1.0, 1.5, 3.0, 6.0, 14.0 / 3.0, 13.0 / 3.0, 10.0 / 3.0];
        for (x, e) in xs.iter().zip(expect) {
            m.step(&[*x]);
            assert!((m.output()[0] - e).abs() < 1e-12, "{} vs {e}", m.output()[0]);
        }
        assert_eq!(m.step(&[f64::NAN]), Status::RejectedNonFinite);
        assert!((m.output()[0] - 10.0 / 3.0).abs() < 1e-12);
        assert!(MovingAverage::<1>::new(0).is_err());
        m.reset();
        m.step(&[4.0]);
        assert_eq!(m.output()[0], 4.0);
        m.step(&[8.0]);
        assert_eq!(m.output()[0], 6.0);
    }
}

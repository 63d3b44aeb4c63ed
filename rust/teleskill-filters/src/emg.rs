//! Surface EMG for teleimpedance: 8 channels at 200 Hz (Myo armband, thesis §3.2.1) →
//! full-wave rectification → second-order Butterworth envelope → normalisation against rest
//! and maximum voluntary contraction (MVC) → co-contraction of an agonist/antagonist pair →
//! stiffness scale for the impedance controller.
//!
//! Co-contraction is the common activation `c = min(a_ag, a_ant)` of the two normalised
//! muscle-group activations (the "co-activation" of Thoroughman & Shadmehr 1999; Ajoudani et
//! al. 2012 map the same antagonistic co-activation to arm-endpoint stiffness for teleimpedance).

use crate::error::{check_positive, Error, Result, Status};
use crate::lowpass::{BiquadFilter, BiquadInit};

/// Myo armband channel count.
pub const MYO_CHANNELS: usize = 8;
/// Myo armband sample rate \[Hz\].
pub const MYO_SAMPLE_RATE_HZ: f64 = 200.0;
/// Envelope cutoff \[Hz\]; 2–6 Hz is the usual linear-envelope range for muscle force.
pub const DEFAULT_ENVELOPE_CUTOFF_HZ: f64 = 4.0;

/// Static configuration, validated by [`EmgProcessor::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct EmgConfig {
    pub sample_time: f64,
    pub envelope_cutoff_hz: f64,
    /// Envelope at rest per channel (same units as the raw signal).
    pub rest: [f64; MYO_CHANNELS],
    /// Envelope at maximum voluntary contraction per channel; must exceed `rest`.
    pub mvc: [f64; MYO_CHANNELS],
    /// Channels over the agonist group (e.g. wrist flexors).
    pub agonist: [bool; MYO_CHANNELS],
    /// Channels over the antagonist group (e.g. wrist extensors).
    pub antagonist: [bool; MYO_CHANNELS],
    /// Co-contraction at or below which the stiffness scale is `min_scale`.
    pub cocontraction_low: f64,
    /// Co-contraction at or above which the stiffness scale is `max_scale`.
    pub cocontraction_high: f64,
    pub min_scale: f64,
    pub max_scale: f64,
}

impl EmgConfig {
    pub fn validate(&self) -> Result<()> {
        check_positive(self.sample_time, "sample_time")?;
        check_positive(self.envelope_cutoff_hz, "envelope_cutoff_hz")?;
        for i in 0..MYO_CHANNELS {
            if !(self.rest[i].is_finite() && self.mvc[i].is_finite()) {
                return Err(Error::NonFinite { field: "rest/mvc" });
            }
            if self.mvc[i] <= self.rest[i] {
                return Err(Error::OutOfRange { field: "mvc", reason: "every channel's MVC envelope must exceed its rest envelope" });
            }
        }
        if !self.agonist.iter().any(|&b| b) || !self.antagonist.iter().any(|&b| b) {
            return Err(Error::OutOfRange { field: "agonist/antagonist", reason: "each group needs at least one channel" });
        }
        let (low, high) = (self.cocontraction_low, self.cocontraction_high);
        if !((0.0..1.0).contains(&low) && high > low && high <= 1.0) {
            return Err(Error::OutOfRange { field: "cocontraction_low/high", reason: "need 0 ≤ low < high ≤ 1" });
        }
        check_positive(self.min_scale, "min_scale")?;
        if !(self.max_scale.is_finite() && self.max_scale >= self.min_scale) {
            return Err(Error::OutOfRange { field: "max_scale", reason: "must be finite and ≥ min_scale" });
        }
        Ok(())
    }
}

/// Per-sample output of [`EmgProcessor::step`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EmgOutput {
    /// Low-passed rectified signal per channel.
    pub envelope: [f64; MYO_CHANNELS],
    /// `(envelope − rest)/(mvc − rest)` clamped to \[0, 1\].
    pub normalised: [f64; MYO_CHANNELS],
    /// Mean normalised activation of the agonist / antagonist channels.
    pub agonist: f64,
    pub antagonist: f64,
    /// `min(agonist, antagonist)` ∈ \[0, 1\].
    pub cocontraction: f64,
    /// Linear map of the co-contraction onto `[min_scale, max_scale]`.
    pub stiffness_scale: f64,
}

/// The EMG chain; allocation-free per sample.
#[derive(Debug, Clone)]
pub struct EmgProcessor {
    config: EmgConfig,
    envelope: BiquadFilter<MYO_CHANNELS>,
    output: EmgOutput,
}

impl EmgProcessor {
    pub fn new(config: EmgConfig) -> Result<Self> {
        config.validate()?;
        let envelope = BiquadFilter::butterworth(config.sample_time, config.envelope_cutoff_hz, BiquadInit::Zero)?;
        let output = EmgOutput { stiffness_scale: config.min_scale, ..EmgOutput::default() };
        Ok(Self { config, envelope, output })
    }

    pub fn config(&self) -> &EmgConfig {
        &self.config
    }
    pub fn output(&self) -> &EmgOutput {
        &self.output
    }

    /// Processes one raw 8-channel sample; a non-finite channel rejects the sample.
    pub fn step(&mut self, raw: &[f64; MYO_CHANNELS]) -> Status {
        if raw.iter().any(|v| !v.is_finite()) {
            return Status::RejectedNonFinite;
        }
        let mut rectified = [0.0; MYO_CHANNELS];
        for (r, x) in rectified.iter_mut().zip(raw) {
            *r = x.abs();
        }
        self.envelope.step(&rectified);
        let c = &self.config;
        let out = &mut self.output;
        out.envelope = *self.envelope.output();
        let (mut ag, mut n_ag, mut ant, mut n_ant) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..MYO_CHANNELS {
            let a = ((out.envelope[i] - c.rest[i]) / (c.mvc[i] - c.rest[i])).clamp(0.0, 1.0);
            out.normalised[i] = a;
            if c.agonist[i] {
                ag += a;
                n_ag += 1.0;
            }
            if c.antagonist[i] {
                ant += a;
                n_ant += 1.0;
            }
        }
        out.agonist = ag / n_ag;
        out.antagonist = ant / n_ant;
        out.cocontraction = out.agonist.min(out.antagonist);
        let s = ((out.cocontraction - c.cocontraction_low) / (c.cocontraction_high - c.cocontraction_low)).clamp(0.0, 1.0);
        out.stiffness_scale = c.min_scale + (c.max_scale - c.min_scale) * s;
        Status::Updated
    }
}

/// Per-channel peak of the rectified, low-passed signal of a calibration recording (use it on
/// an MVC trial for `mvc`; the mean of [`envelope_of`] over a relaxed trial gives `rest`).
pub fn envelope_peak(recording: &[[f64; MYO_CHANNELS]], sample_time: f64, cutoff_hz: f64) -> Result<[f64; MYO_CHANNELS]> {
    let env = envelope_of(recording, sample_time, cutoff_hz)?;
    let mut peak = [f64::NEG_INFINITY; MYO_CHANNELS];
    for e in &env {
        for i in 0..MYO_CHANNELS {
            peak[i] = peak[i].max(e[i]);
        }
    }
    Ok(peak)
}

/// Envelope of a whole recording, the same chain as [`EmgProcessor::step`] (zero initial state).
pub fn envelope_of(recording: &[[f64; MYO_CHANNELS]], sample_time: f64, cutoff_hz: f64) -> Result<Vec<[f64; MYO_CHANNELS]>> {
    if recording.is_empty() {
        return Err(Error::TooFew { field: "EMG samples", needed: 1, got: 0 });
    }
    let mut filter = BiquadFilter::<MYO_CHANNELS>::butterworth(sample_time, cutoff_hz, BiquadInit::Zero)?;
    let mut out = Vec::with_capacity(recording.len());
    for x in recording {
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFinite { field: "EMG sample" });
        }
        filter.step(&x.map(f64::abs));
        out.push(*filter.output());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(mvc: f64) -> EmgConfig {
        let mut agonist = [false; 8];
        let mut antagonist = [false; 8];
        agonist[..4].fill(true);
        antagonist[4..].fill(true);
        EmgConfig {
            sample_time: 1.0 / MYO_SAMPLE_RATE_HZ,
            envelope_cutoff_hz: DEFAULT_ENVELOPE_CUTOFF_HZ,
            rest: [0.0; 8],
            mvc: [mvc; 8],
            agonist,
            antagonist,
            cocontraction_low: 0.1,
            cocontraction_high: 0.6,
            min_scale: 0.2,
            max_scale: 1.0,
        }
    }

    /// Carrier well above the envelope band: |A sin(2π·47 t)| averages to 2A/π.
    fn burst(k: usize, amp: [f64; 8]) -> [f64; 8] {
        let s = (2.0 * std::f64::consts::PI * 47.0 * k as f64 / MYO_SAMPLE_RATE_HZ + 0.3).sin();
        amp.map(|a| a * s)
    }

    #[test]
    fn envelope_normalisation_and_stiffness() {
        let amp = 60.0;
        let mean_rect = 2.0 * amp / std::f64::consts::PI;
        let mut emg = EmgProcessor::new(config(mean_rect)).unwrap();
        // Only the agonist group active: no co-contraction, minimum stiffness.
        let mut a = [0.0; 8];
        a[..4].fill(amp);
        for k in 0..2000 {
            emg.step(&burst(k, a));
        }
        let out = *emg.output();
        for i in 0..4 {
            assert!((out.envelope[i] - mean_rect).abs() < 0.06 * mean_rect, "{}", out.envelope[i]);
        }
        assert!(out.antagonist == 0.0 && out.cocontraction == 0.0 && out.stiffness_scale == 0.2);
        // Both groups at ~40 % of MVC: c ≈ 0.4 → scale 0.2 + 0.8·(0.3/0.5) = 0.68.
        for k in 0..2000 {
            emg.step(&burst(k, [0.4 * amp; 8]));
        }
        let out = *emg.output();
        assert!((out.cocontraction - 0.4).abs() < 0.03, "{}", out.cocontraction);
        assert!((out.stiffness_scale - 0.68).abs() < 0.05, "{}", out.stiffness_scale);
        let before = *emg.output();
        let mut bad = [1.0; 8];
        bad[2] = f64::NAN;
        assert_eq!(emg.step(&bad), Status::RejectedNonFinite);
        assert_eq!(*emg.output(), before);
    }

    #[test]
    fn calibration_and_validation() {
        let rec: Vec<[f64; 8]> = (0..1000).map(|k| burst(k, [50.0; 8])).collect();
        let peak = envelope_peak(&rec, 0.005, 4.0).unwrap();
        assert!(peak.iter().all(|&p| (p - 100.0 / std::f64::consts::PI).abs() < 4.0), "{peak:?}");
        assert!(envelope_peak(&[], 0.005, 4.0).is_err());
        let mut c = config(10.0);
        c.mvc[3] = 0.0;
        assert!(EmgProcessor::new(c).is_err());
        let mut c = config(10.0);
        c.antagonist = [false; 8];
        assert!(EmgProcessor::new(c).is_err());
        let mut c = config(10.0);
        c.envelope_cutoff_hz = 150.0; // above Nyquist at 200 Hz
        assert!(EmgProcessor::new(c).is_err());
    }
}

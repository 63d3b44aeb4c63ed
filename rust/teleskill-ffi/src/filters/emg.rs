//! `tsk_emg`: the EMG chain of an 8-channel armband (filters crate `emg`).

use crate::boundary::{guard, Handle};
use crate::errors::filter_error;
use crate::tsk_status;

impl_handle!(tsk_emg);

/// EMG chain configuration for an 8-channel armband (Myo: 200 Hz): rectification, envelope
/// low-pass, normalisation between rest and MVC envelopes, co-contraction of the agonist and
/// antagonist channel groups mapped linearly onto a stiffness scale.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_emg_config {
    /// Sample time [s] (Myo: 0.005).
    pub sample_time: f64,
    /// Cut-off of the envelope low-pass [Hz] (2–6 Hz usual).
    pub envelope_cutoff_hz: f64,
    /// Envelope at rest per channel (units of the raw signal).
    pub rest: [f64; 8],
    /// Envelope at maximum voluntary contraction per channel (> rest).
    pub mvc: [f64; 8],
    /// Non-zero: channel belongs to the agonist group (e.g. wrist flexors).
    pub agonist: [crate::tsk_bool; 8],
    /// Non-zero: channel belongs to the antagonist group (e.g. wrist extensors).
    pub antagonist: [crate::tsk_bool; 8],
    /// Co-contraction at or below which the stiffness scale is `min_scale`, in [0, 1).
    pub cocontraction_low: f64,
    /// Co-contraction at or above which the stiffness scale is `max_scale`, in (low, 1].
    pub cocontraction_high: f64,
    /// Smallest stiffness scale (> 0).
    pub min_scale: f64,
    /// Largest stiffness scale (≥ min_scale).
    pub max_scale: f64,
}

/// One EMG sample's result.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct tsk_emg_output {
    /// Low-passed rectified signal per channel.
    pub envelope: [f64; 8],
    /// (envelope − rest)/(mvc − rest), clamped to [0, 1].
    pub normalised: [f64; 8],
    /// Mean normalised activation of the agonist channels.
    pub agonist: f64,
    /// Mean normalised activation of the antagonist channels.
    pub antagonist: f64,
    /// min(agonist, antagonist) ∈ [0, 1].
    pub cocontraction: f64,
    /// Stiffness scale for the impedance controller.
    pub stiffness_scale: f64,
}

/// The EMG processor. Not thread-safe; `tsk_emg_step` allocates nothing. Ownership:
/// `tsk_emg_new`, released by `tsk_emg_free`.
pub struct tsk_emg {
    inner: teleskill_filters::emg::EmgProcessor,
}

/// Creates the EMG chain; an invalid configuration gives TSK_ERR_FILTER_CONFIG (or
/// TSK_ERR_NON_FINITE) with the field named in tsk_last_error_message.
#[no_mangle]
pub unsafe extern "C" fn tsk_emg_new(config: *const tsk_emg_config, out: *mut *mut tsk_emg) -> tsk_status {
    guard(|| {
        require!(config, out);
        let c = try_ref!(config);
        let cfg = teleskill_filters::emg::EmgConfig {
            sample_time: c.sample_time,
            envelope_cutoff_hz: c.envelope_cutoff_hz,
            rest: c.rest,
            mvc: c.mvc,
            agonist: c.agonist.map(|b| b != 0),
            antagonist: c.antagonist.map(|b| b != 0),
            cocontraction_low: c.cocontraction_low,
            cocontraction_high: c.cocontraction_high,
            min_scale: c.min_scale,
            max_scale: c.max_scale,
        };
        let p = teleskill_filters::emg::EmgProcessor::new(cfg).map_err(filter_error)?;
        try_out!(out).write(tsk_emg { inner: p }.into_raw());
        Ok(())
    })
}

/// Releases the processor. NULL is a no-op.
#[no_mangle]
pub unsafe extern "C" fn tsk_emg_free(emg: *mut tsk_emg) {
    // SAFETY: forwarded contract (NULL or a handle from tsk_emg_new).
    unsafe { tsk_emg::free(emg) }
}

/// Processes one raw sample (8 doubles). A non-finite sample is rejected with
/// TSK_ERR_NON_FINITE, the state kept and `out` not written.
#[no_mangle]
pub unsafe extern "C" fn tsk_emg_step(emg: *mut tsk_emg, raw: *const f64, out: *mut tsk_emg_output) -> tsk_status {
    guard(|| {
        require!(emg, out);
        let x = try_array!(raw);
        let p = &mut try_mut!(emg).inner;
        ensure!(p.step(&x) == teleskill_filters::Status::Updated, TSK_ERR_NON_FINITE);
        let o = p.output();
        try_out!(out).write(tsk_emg_output {
            envelope: o.envelope,
            normalised: o.normalised,
            agonist: o.agonist,
            antagonist: o.antagonist,
            cocontraction: o.cocontraction,
            stiffness_scale: o.stiffness_scale,
        });
        Ok(())
    })
}

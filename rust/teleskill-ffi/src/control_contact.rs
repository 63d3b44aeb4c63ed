//! Guarded approach and contact transitions of `tsk_controller` (the control crate's
//! `ContactConfig` / `ContactReport`), and read-back of the controller's effective model
//! (payloads, g(q)). New functions and structs only: `tsk_control_input` / `tsk_control_output`
//! and `tsk_controller_config` are unchanged.

use crate::control::tsk_controller;
use crate::boundary::{fail_with, guard};
use crate::tsk_status;
use nalgebra::Matrix6;
use teleskill_control::{ContactConfig, ContactState, LossAction, StopCause};

/// `tsk_contact_config.on_loss`: approach again along the desired force direction.
pub const TSK_CONTACT_LOSS_REAPPROACH: i32 = 0;
/// `tsk_contact_config.on_loss`: hold the pose where the contact was lost.
pub const TSK_CONTACT_LOSS_HOLD: i32 = 1;

/// `tsk_contact_status.state`: not in hybrid mode; nothing supervised.
pub const TSK_CONTACT_FREE: i32 = 0;
/// `tsk_contact_status.state`: moving along the desired force direction towards the surface.
pub const TSK_CONTACT_APPROACHING: i32 = 1;
/// `tsk_contact_status.state`: in contact; the force law acts (ramping to the target first).
pub const TSK_CONTACT_IN_CONTACT: i32 = 2;
/// `tsk_contact_status.state`: contact lost and held (TSK_CONTACT_LOSS_HOLD).
pub const TSK_CONTACT_HOLDING: i32 = 3;
/// `tsk_contact_status.state`: the approach found no surface within max_approach_distance; holding.
pub const TSK_CONTACT_NO_SURFACE: i32 = 4;

/// `tsk_contact_status.stop_cause`: no stop.
pub const TSK_STOP_CAUSE_NONE: i32 = 0;
/// `tsk_contact_status.stop_cause`: a stop was requested (`tsk_control_input.stop`).
pub const TSK_STOP_CAUSE_REQUESTED: i32 = 1;
/// `tsk_contact_status.stop_cause`: |f_ext| exceeded max_contact_force (`stop_value` in N).
pub const TSK_STOP_CAUSE_CONTACT_FORCE: i32 = 2;
/// `tsk_contact_status.stop_cause`: |m_ext| exceeded max_contact_torque (`stop_value` in N·m).
pub const TSK_STOP_CAUSE_CONTACT_TORQUE: i32 = 3;
/// `tsk_contact_status.stop_cause`: the external wrench was not finite.
pub const TSK_STOP_CAUSE_NON_FINITE_WRENCH: i32 = 4;

/// Guarded approach and contact settings of a controller (hybrid mode's force axes).
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_contact_config {
    /// Non-zero: entering hybrid mode out of contact approaches along the desired force
    /// direction until contact is detected, then ramps the force (zero: the force law at once).
    pub guarded_approach: crate::tsk_bool,
    /// Approach speed [m/s] and acceleration [m/s²] of the approach reference.
    pub approach_speed: f64,
    pub approach_acceleration: f64,
    /// Travel after which an approach that found nothing holds [m].
    pub max_approach_distance: f64,
    /// Largest lead of the approach reference over the tip [m] (a blocked tool is pushed with
    /// at most stiffness × this).
    pub max_lead: f64,
    /// Contact threshold: max(detect_force [N], detect_sigma × σ), σ the standard deviation of
    /// the measured force along the desired direction (tsk_controller_set_wrench_covariance).
    pub detect_force: f64,
    pub detect_sigma: f64,
    /// Time constant of the filter on the measured force [s].
    pub filter_time: f64,
    /// Duration of the force ramp from the measured to the desired force after contact [s].
    pub force_ramp_time: f64,
    /// Contact is lost when the filtered force stays below release_fraction × threshold [-]
    /// for loss_time [s].
    pub release_fraction: f64,
    pub loss_time: f64,
    /// TSK_CONTACT_LOSS_REAPPROACH or TSK_CONTACT_LOSS_HOLD.
    pub on_loss: i32,
}

/// Contact state of a controller, as of its last step.
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct tsk_contact_status {
    /// TSK_CONTACT_FREE … TSK_CONTACT_NO_SURFACE.
    pub state: i32,
    /// TSK_STOP_CAUSE_*: why the controller stopped (latched until tsk_controller_reset).
    pub stop_cause: i32,
    /// The value that tripped the stop [N or N·m].
    pub stop_value: f64,
    /// Filtered force the robot applies along the desired force direction [N].
    pub force: f64,
    /// Current contact threshold [N].
    pub threshold: f64,
    /// Largest filtered force since the last contact was made (the impact peak) [N].
    pub peak_force: f64,
    /// Progress of the force ramp after contact, 0 … 1.
    pub ramp: f64,
    /// Distance the approach reference travelled [m].
    pub approach_distance: f64,
    /// Contacts made and lost since the controller was created.
    pub contacts: u64,
    pub losses: u64,
}

fn to_c(c: &ContactConfig) -> tsk_contact_config {
    tsk_contact_config {
        guarded_approach: c.guarded_approach as crate::tsk_bool,
        approach_speed: c.approach_speed,
        approach_acceleration: c.approach_acceleration,
        max_approach_distance: c.max_approach_distance,
        max_lead: c.max_lead,
        detect_force: c.detect_force,
        detect_sigma: c.detect_sigma,
        filter_time: c.filter_time,
        force_ramp_time: c.force_ramp_time,
        release_fraction: c.release_fraction,
        loss_time: c.loss_time,
        on_loss: c.on_loss as i32,
    }
}

fn from_c(c: &tsk_contact_config) -> Result<ContactConfig, tsk_status> {
    let on_loss = match c.on_loss {
        TSK_CONTACT_LOSS_REAPPROACH => LossAction::Reapproach,
        TSK_CONTACT_LOSS_HOLD => LossAction::Hold,
        v => return fail_with(tsk_status::TSK_ERR_INVALID_PARAMETER, format!("contact.on_loss: unknown value {v}")),
    };
    Ok(ContactConfig {
        guarded_approach: c.guarded_approach != 0,
        approach_speed: c.approach_speed,
        approach_acceleration: c.approach_acceleration,
        max_approach_distance: c.max_approach_distance,
        max_lead: c.max_lead,
        detect_force: c.detect_force,
        detect_sigma: c.detect_sigma,
        filter_time: c.filter_time,
        force_ramp_time: c.force_ramp_time,
        release_fraction: c.release_fraction,
        loss_time: c.loss_time,
        on_loss,
    })
}

/// Fills `out` with the defaults (guarded approach on, 20 mm/s, 0.5 m/s², 0.15 m, 5 mm lead,
/// 1.5 N / 5σ threshold, 2 ms filter, 0.3 s ramp, release at half the threshold for 30 ms,
/// re-approach on loss).
#[no_mangle]
pub unsafe extern "C" fn tsk_contact_config_default(out: *mut tsk_contact_config) -> tsk_status {
    guard(|| {
        try_out!(out).write(to_c(&ContactConfig::default()));
        Ok(())
    })
}

/// Replaces the controller's contact settings. A value out of range gives TSK_ERR_CONFIG with
/// the field's name in tsk_last_error_message; an unknown `on_loss` TSK_ERR_INVALID_PARAMETER.
/// Unchanged on error; call between cycles.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_set_contact_config(controller: *mut tsk_controller, config: *const tsk_contact_config) -> tsk_status {
    guard(|| {
        require!(controller, config);
        let cfg = from_c(try_ref!(config))?;
        let c = try_mut!(controller);
        c.ctrl.set_contact_config(cfg).or_else(|e| fail_with(tsk_status::TSK_ERR_CONFIG, e.to_string()))
    })
}

/// Copies the controller's contact settings into `out`.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_contact_config_get(controller: *const tsk_controller, out: *mut tsk_contact_config) -> tsk_status {
    guard(|| {
        require!(controller, out);
        try_out!(out).write(to_c(try_ref!(controller).ctrl.contact_config()));
        Ok(())
    })
}

/// Covariance of the measured wrench, base axes (36 doubles, column-major; e.g.
/// tsk_wrench_output.cov_base of the F/T pipeline): its force block sets the contact
/// threshold. Allocation-free; may be called every cycle. TSK_ERR_NON_FINITE for non-finite
/// values, TSK_ERR_SIZE_MISMATCH unless `len` is 36.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_set_wrench_covariance(controller: *mut tsk_controller, cov: *const f64, len: usize) -> tsk_status {
    guard(|| {
        require!(controller);
        let c: [f64; 36] = try_finite!(cov, len);
        try_mut!(controller).ctrl.set_wrench_covariance(&Matrix6::from_column_slice(&c));
        Ok(())
    })
}

/// The contact state and stop cause as of the last tsk_controller_step.
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_contact_status(controller: *const tsk_controller, out: *mut tsk_contact_status) -> tsk_status {
    guard(|| {
        require!(controller, out);
        let r = try_ref!(controller).ctrl.contact_report();
        let state = match r.state {
            ContactState::Free => TSK_CONTACT_FREE,
            ContactState::Approaching => TSK_CONTACT_APPROACHING,
            ContactState::InContact => TSK_CONTACT_IN_CONTACT,
            ContactState::Holding => TSK_CONTACT_HOLDING,
            ContactState::NoSurface => TSK_CONTACT_NO_SURFACE,
        };
        let stop_cause = match r.stop_cause {
            StopCause::None => TSK_STOP_CAUSE_NONE,
            StopCause::Requested => TSK_STOP_CAUSE_REQUESTED,
            StopCause::ContactForce => TSK_STOP_CAUSE_CONTACT_FORCE,
            StopCause::ContactTorque => TSK_STOP_CAUSE_CONTACT_TORQUE,
            StopCause::NonFiniteWrench => TSK_STOP_CAUSE_NON_FINITE_WRENCH,
        };
        try_out!(out).write(tsk_contact_status {
            state,
            stop_cause,
            stop_value: r.stop_value,
            force: r.force,
            threshold: r.threshold,
            peak_force: r.peak_force,
            ramp: r.ramp,
            approach_distance: r.approach_distance,
            contacts: r.contacts,
            losses: r.losses,
        });
        Ok(())
    })
}

/// Read-back of the controller's effective model: the load payload (mass [kg], centre of mass
/// in the tip frame, 3 doubles [m]) set with tsk_controller_set_load, and the gravity torque
/// g(q) of its model at the last step (7 doubles [N·m], whether or not the controller adds it).
/// Any output pointer may be NULL (not written).
#[no_mangle]
pub unsafe extern "C" fn tsk_controller_effective_model(controller: *const tsk_controller, load_mass: *mut f64, load_com: *mut f64, gravity: *mut f64) -> tsk_status {
    guard(|| {
        let c = &try_ref!(controller).ctrl;
        let load = c.model().load();
        if let Some(p) = opt_out!(load_mass) {
            p.write(load.mass);
        }
        write_to!(load_com, load.com.as_slice());
        write_to!(gravity, c.gravity_torque().as_slice());
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_config_round_trips() {
        let mut c = ContactConfig { approach_speed: 0.04, on_loss: LossAction::Hold, ..ContactConfig::default() };
        c.detect_sigma = 3.0;
        assert_eq!(from_c(&to_c(&c)).unwrap(), c);
        let mut bad = to_c(&c);
        bad.on_loss = 9;
        assert_eq!(from_c(&bad).unwrap_err(), tsk_status::TSK_ERR_INVALID_PARAMETER);
    }
}

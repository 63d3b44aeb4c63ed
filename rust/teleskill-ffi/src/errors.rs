//! Every error-to-status map of the C ABI in one place: a crate's error becomes its
//! `tsk_status` (and, where the detail matters, the message for tsk_last_error_message).
//! Construction and offline calls only: the per-sample paths never format a message.

use crate::{set_last_error, tsk_status};

impl From<&teleskill_core::Error> for tsk_status {
    fn from(e: &teleskill_core::Error) -> Self {
        use teleskill_core::Error as E;
        match e {
            E::SizeMismatch { .. } => tsk_status::TSK_ERR_SIZE_MISMATCH,
            E::NonFinite { .. } => tsk_status::TSK_ERR_NON_FINITE,
            E::Urdf { .. } => tsk_status::TSK_ERR_URDF,
            E::Model { .. } => tsk_status::TSK_ERR_MODEL,
            E::NotPositiveDefinite { .. } => tsk_status::TSK_ERR_NOT_POSITIVE_DEFINITE,
            E::InvalidParameter { .. } => tsk_status::TSK_ERR_INVALID_PARAMETER,
        }
    }
}

/// A dynamics-core error as its status, without a message (the status says it all).
pub(crate) fn core_status(e: teleskill_core::Error) -> tsk_status {
    tsk_status::from(&e)
}

/// A dynamics-core error as its status, keeping the message.
pub(crate) fn core_fail(e: teleskill_core::Error) -> tsk_status {
    let status = tsk_status::from(&e);
    set_last_error(e.to_string());
    status
}

/// A refused controller configuration or gain: TSK_ERR_CONFIG with the reason.
pub(crate) fn config_fail(e: impl std::fmt::Display) -> tsk_status {
    set_last_error(e.to_string());
    tsk_status::TSK_ERR_CONFIG
}

/// A robot-loop error as its status, keeping the message.
pub(crate) fn loop_error(e: teleskill_robot::LoopError) -> tsk_status {
    use teleskill_robot::LoopError;
    let status = match &e {
        LoopError::Config(_) => tsk_status::TSK_ERR_CONFIG,
        LoopError::Frame(teleskill_robot::FrameError::Transform(_)) => tsk_status::TSK_ERR_NOT_A_TRANSFORM,
        LoopError::Frame(_) | LoopError::Model(_) => tsk_status::TSK_ERR_MODEL,
        LoopError::WrongPhase(_) => tsk_status::TSK_ERR_ROBOT_PHASE,
        LoopError::InvalidInput(_) => tsk_status::TSK_ERR_INVALID_PARAMETER,
        LoopError::NoSkill => tsk_status::TSK_ERR_ROBOT_NO_SKILL,
        LoopError::Skill(_) => tsk_status::TSK_ERR_SKILL_CONFIG,
    };
    set_last_error(e.to_string());
    status
}

/// A filters-crate error as its status, keeping the message.
pub(crate) fn filter_error(e: teleskill_filters::Error) -> tsk_status {
    use teleskill_filters::Error as E;
    let status = match &e {
        E::NonFinite { .. } => tsk_status::TSK_ERR_NON_FINITE,
        E::SizeMismatch { .. } => tsk_status::TSK_ERR_SIZE_MISMATCH,
        E::Degenerate { .. } | E::TooFew { .. } => tsk_status::TSK_ERR_DEGENERATE,
        E::NotPositiveDefinite { .. } => tsk_status::TSK_ERR_NOT_POSITIVE_DEFINITE,
        _ => tsk_status::TSK_ERR_FILTER_CONFIG,
    };
    set_last_error(e.to_string());
    status
}

/// Statistics errors: a value out of range is an invalid argument, too few samples a size error.
pub(crate) fn metric_error(e: teleskill_filters::Error) -> tsk_status {
    use teleskill_filters::Error as E;
    match &e {
        E::OutOfRange { .. } => {
            set_last_error(e.to_string());
            tsk_status::TSK_ERR_INVALID_PARAMETER
        }
        E::TooFew { .. } => {
            set_last_error(e.to_string());
            tsk_status::TSK_ERR_SIZE_MISMATCH
        }
        _ => filter_error(e),
    }
}

/// A liblcm failure: TSK_ERR_LCM with liblcm's message.
pub(crate) fn lcm_error(e: teleskill_lcm::LcmError) -> tsk_status {
    set_last_error(e.to_string());
    tsk_status::TSK_ERR_LCM
}

/// Keeps `message` for tsk_last_error_message and returns `status`.
pub(crate) fn fail(status: tsk_status, message: impl Into<String>) -> tsk_status {
    set_last_error(message.into());
    status
}

/// A skills-crate error as its status, keeping the message.
pub(crate) fn skill_error(e: teleskill_skills::Error) -> tsk_status {
    use teleskill_skills::Error as E;
    let status = match &e {
        E::SkillFile { .. } | E::UnsupportedVersion { .. } => tsk_status::TSK_ERR_SKILL_FILE,
        E::Io { .. } => tsk_status::TSK_ERR_IO,
        E::NonFinite { .. } => tsk_status::TSK_ERR_NON_FINITE,
        E::SizeMismatch { .. } => tsk_status::TSK_ERR_SIZE_MISMATCH,
        E::Geometry { .. } => tsk_status::TSK_ERR_SKILL_GEOMETRY,
        _ => tsk_status::TSK_ERR_SKILL_CONFIG,
    };
    set_last_error(e.to_string());
    status
}

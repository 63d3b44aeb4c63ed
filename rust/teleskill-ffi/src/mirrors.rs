//! Compile-time proof that every `TSK_*` constant mirroring a core value equals its source:
//! the header keeps plain numbers (cbindgen cannot follow a path into another crate), and a
//! core change that renumbers a flag, status or mode stops the build here instead of drifting.

use crate::*;
use teleskill_control::controller::Status as CtrlStatus;
use teleskill_control::safety::flags;
use teleskill_control::Mode;
use teleskill_filters::Status as SampleStatus;
use teleskill_lcm::OperatorCommand;
use teleskill_robot::operator::OperatorMode;
use teleskill_robot::{GravityConvention, ModeKind, Phase};
use teleskill_skills::sequence::SequenceStatus;
use teleskill_skills::Status as DmpStatus;

/// `assert_mirrors!(A => B, …)`: each pair is checked at compile time.
macro_rules! assert_mirrors {
    ($($c:expr => $core:expr),+ $(,)?) => {
        $(const _: () = assert!($c == $core, concat!(stringify!($c), " != ", stringify!($core)));)+
    };
}

assert_mirrors! {
    TSK_SAFETY_NON_FINITE => flags::NON_FINITE,
    TSK_SAFETY_JOINT_LIMIT => flags::JOINT_LIMIT,
    TSK_SAFETY_SATURATED => flags::SATURATED,
    TSK_SAFETY_RATE_LIMITED => flags::RATE_LIMITED,
    TSK_SAFETY_STALE_TARGET => flags::STALE_TARGET,
    TSK_SAFETY_CONTACT_FORCE => flags::CONTACT_FORCE,
    TSK_SAFETY_WORKSPACE => flags::WORKSPACE,
    TSK_SAFETY_RAMP_DOWN => flags::RAMP_DOWN,
    TSK_SAFETY_SINGULAR => flags::SINGULAR,
    TSK_SAFETY_JOINT_VELOCITY => flags::JOINT_VELOCITY,
    TSK_SAFETY_CARTESIAN_SPEED => flags::CARTESIAN_SPEED,
    TSK_SAFETY_FEEDFORWARD => flags::FEEDFORWARD,
    TSK_SAFETY_POSE_ERROR => flags::POSE_ERROR,
    TSK_CTRL_WORKING => CtrlStatus::Working as i32,
    TSK_CTRL_STOPPED => CtrlStatus::Stopped as i32,
    TSK_CTRL_HOLDING => CtrlStatus::Holding as i32,
    TSK_CTRL_COMPLIANT_STOP => CtrlStatus::CompliantStop as i32,
    TSK_CTRL_NON_FINITE => CtrlStatus::NonFinite as i32,
    TSK_CTRL_RAMPING_DOWN => CtrlStatus::RampingDown as i32,
    TSK_MODE_IMPEDANCE => Mode::Impedance as i32,
    TSK_MODE_HYBRID => Mode::Hybrid as i32,
    TSK_GRAVITY_ROBOT_ADDS => GravityConvention::RobotAddsGravity as i32,
    TSK_GRAVITY_IN_COMMAND => GravityConvention::CommandIncludesGravity as i32,
    TSK_ROBOT_IDLE => Phase::Idle as i32,
    TSK_ROBOT_RUNNING => Phase::Running as i32,
    TSK_ROBOT_COMPLIANT_STOP => Phase::CompliantStop as i32,
    TSK_ROBOT_ERROR => Phase::Error as i32,
    TSK_ROBOT_RECOVERED => Phase::Recovered as i32,
    TSK_ROBOT_MODE_HOLD => ModeKind::Hold as i32,
    TSK_ROBOT_MODE_IMPEDANCE => ModeKind::Impedance as i32,
    TSK_ROBOT_MODE_HYBRID => ModeKind::Hybrid as i32,
    TSK_ROBOT_MODE_SKILL => ModeKind::Skill as i32,
    TSK_ROBOT_MODE_FOLLOW => ModeKind::Follow as i32,
    TSK_DMP_RUNNING => DmpStatus::Working as i32,
    TSK_DMP_FINISHED => DmpStatus::Finished as i32,
    TSK_DMP_NON_FINITE => DmpStatus::NonFinite as i32,
    TSK_SEQUENCE_RUNNING => SequenceStatus::Working as i32,
    TSK_SEQUENCE_FINISHED => SequenceStatus::Finished as i32,
    TSK_SEQUENCE_NON_FINITE => SequenceStatus::NonFinite as i32,
    TSK_SAMPLE_FUSED => SampleStatus::Updated as i32,
    TSK_SAMPLE_REJECTED_NON_FINITE => SampleStatus::RejectedNonFinite as i32,
    TSK_SAMPLE_REJECTED_OUTLIER => SampleStatus::RejectedOutlier as i32,
}

// The status enum is `repr(C)` with explicit numbers; a C `int` must hold it.
const _: () = assert!(std::mem::size_of::<tsk_status>() == std::mem::size_of::<i32>());

assert_mirrors! {
    TSK_OPERATOR_STIFFNESS => OperatorCommand::KIND_STIFFNESS as i32,
    TSK_OPERATOR_FORCE_SCALE => OperatorCommand::KIND_FORCE_SCALE as i32,
    TSK_OPERATOR_MODE => OperatorCommand::KIND_MODE as i32,
    TSK_OPERATOR_RECORD => OperatorCommand::KIND_RECORD as i32,
    TSK_OPERATOR_STOP => OperatorCommand::KIND_STOP as i32,
    TSK_OPERATOR_MODE_TELEOPERATION => OperatorCommand::MODE_TELEOPERATION as i32,
    TSK_OPERATOR_MODE_AUTONOMOUS => OperatorCommand::MODE_AUTONOMOUS as i32,
    TSK_OPERATOR_MODE_COLLABORATION => OperatorCommand::MODE_COLLABORATION as i32,
    TSK_OPERATOR_MODE_TELEOPERATION => OperatorMode::Teleoperation as i32,
    TSK_OPERATOR_MODE_AUTONOMOUS => OperatorMode::Autonomous as i32,
    TSK_OPERATOR_MODE_COLLABORATION => OperatorMode::Collaboration as i32,
}

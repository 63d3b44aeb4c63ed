//! Status codes, numbered in blocks per subsystem. Retired numbers stay reserved.

use std::ffi::c_char;

/// Result of every fallible call. 0 = success; 100s: arguments; 200s: models and files;
/// 300s: dynamics; 400s: control; 500s: skills; 600s: filters; 700s: robot loop; 800s: LCM; 900s: learned policies. Numbers never change meaning.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum tsk_status {
    /// Success.
    TSK_OK = 0,
    /// A required pointer was NULL.
    TSK_ERR_NULL_POINTER = 100,
    /// An array had the wrong number of elements.
    TSK_ERR_SIZE_MISMATCH = 101,
    /// An input contained NaN or infinity.
    TSK_ERR_NON_FINITE = 102,
    /// A parameter or enum value was out of range.
    TSK_ERR_INVALID_PARAMETER = 103,
    /// A string was not valid UTF-8.
    TSK_ERR_INVALID_UTF8 = 104,
    /// A handle was used with a model it was not made for.
    TSK_ERR_WRONG_MODEL = 105,
    /// Internal error: a Rust panic was stopped at the boundary (please report it).
    TSK_ERR_PANIC = 199,
    /// The URDF was malformed or unsupported (details: tsk_last_error_message).
    TSK_ERR_URDF = 200,
    /// A model request was inconsistent (unknown frame, invalid payload, …).
    TSK_ERR_MODEL = 201,
    /// A file could not be read or written (which, and why: tsk_last_error_message).
    TSK_ERR_IO = 202,
    /// A matrix that must be positive definite was not (M(q), J·M⁻¹·Jᵀ).
    TSK_ERR_NOT_POSITIVE_DEFINITE = 300,
    /// The quantity was not computed by the last successful call on the workspace (run
    /// tsk_dynamics_pipeline; a failed call leaves nothing readable).
    TSK_ERR_NOT_COMPUTED = 301,
    /// A controller configuration or gain was invalid (details: tsk_last_error_message).
    TSK_ERR_CONFIG = 400,
    /// A skill file was corrupt, truncated, of another format or of a newer version.
    TSK_ERR_SKILL_FILE = 500,
    /// A skill parameter or demonstration was invalid (non-unit quaternion, dt ≤ 0, non-monotonic time, …).
    TSK_ERR_SKILL_CONFIG = 501,
    /// No skill of that name in the library.
    TSK_ERR_SKILL_NOT_FOUND = 502,
    /// A behaviour-tree leaf callback returned a value that is not a tsk_bt_status for its leaf
    /// kind, or panicked (the tree was reset; details: tsk_last_error_message).
    TSK_ERR_BT_LEAF = 503,
    /// Coverage geometry was degenerate or not planar (details: tsk_last_error_message).
    TSK_ERR_SKILL_GEOMETRY = 504,
    /// A filter parameter was out of range (details: tsk_last_error_message).
    TSK_ERR_FILTER_CONFIG = 600,
    /// Geometry with no unique answer (collinear points, zero-area contour).
    TSK_ERR_DEGENERATE = 601,
    /// A pose was not a homogeneous transform: rotation not orthonormal with det +1, or last row
    /// not (0, 0, 0, 1) — often a row-major matrix where column-major is expected.
    TSK_ERR_NOT_A_TRANSFORM = 602,
    /// The robot loop core is not in a phase that allows the call (e.g. a mode command during a
    /// compliant stop: recover first; start when not idle).
    TSK_ERR_ROBOT_PHASE = 700,
    /// Skill playback was asked for, but no skill is loaded (tsk_robot_load_skill).
    TSK_ERR_ROBOT_NO_SKILL = 701,
    /// An operator command was refused by tsk_operator_gate_apply (reason:
    /// tsk_last_error_message); nothing but the gate's last answer changed.
    TSK_ERR_OPERATOR_REFUSED = 702,
    /// liblcm failed: could not start on the URL (for udpm:// usually no multicast route; run
    /// `teleskill lcm doctor`), subscribe or handle (details: tsk_last_error_message).
    TSK_ERR_LCM = 800,
    /// No valid LCM message has been received yet (nothing was written).
    TSK_ERR_LCM_NO_MESSAGE = 801,
    /// A caller buffer was too small for the LCM event; the needed sizes were written and the
    /// event is kept for a retry.
    TSK_ERR_LCM_BUFFER_TOO_SMALL = 802,
    /// The LCM log has no further event.
    TSK_ERR_LCM_END_OF_LOG = 803,
    /// Bytes were not a message of the expected LCM type (fingerprint, truncated, …).
    TSK_ERR_LCM_DECODE = 804,
    /// The LCM publisher queue was full: messages were dropped and counted.
    TSK_ERR_LCM_QUEUE_FULL = 805,
    /// The LCM publisher did not publish its queue within the timeout.
    TSK_ERR_LCM_TIMEOUT = 806,
    /// A policy model or spec could not be read or parsed, or they disagree (names, shapes;
    /// details: tsk_last_error_message).
    TSK_ERR_POLICY_MODEL = 900,
    /// A policy input had the wrong size, was not finite, or no image frame was available.
    TSK_ERR_POLICY_INPUT = 901,
    /// The policy's inference failed (details: tsk_last_error_message).
    TSK_ERR_POLICY_INFERENCE = 902,
    /// A policy executor limit was invalid (details: tsk_last_error_message).
    TSK_ERR_POLICY_CONFIG = 903,
    /// An action chunk failed the executor's bounds (reason: tsk_last_error_message).
    TSK_ERR_POLICY_REFUSED = 904,
    /// The executor's chunk slot already has a writer (a started policy thread).
    TSK_ERR_POLICY_BUSY = 905,
}

/// A static, NUL-terminated description of `status` ("unknown status" for unassigned numbers).
#[no_mangle]
pub extern "C" fn tsk_status_str(status: i32) -> *const c_char {
    let s: &'static str = match status {
        0 => "ok\0",
        100 => "a required pointer was NULL\0",
        101 => "an array had the wrong number of elements\0",
        102 => "an input contained NaN or infinity\0",
        103 => "a parameter was out of range\0",
        104 => "a string was not valid UTF-8\0",
        105 => "handle used with a different model than it was made for\0",
        199 => "internal error (panic caught at the ABI boundary)\0",
        200 => "malformed or unsupported URDF\0",
        201 => "inconsistent model request\0",
        202 => "file could not be read or written\0",
        300 => "matrix is not positive definite\0",
        301 => "quantity not computed by the last successful call\0",
        400 => "invalid controller configuration\0",
        500 => "corrupt, truncated or unsupported skill file\0",
        501 => "invalid skill parameter or demonstration\0",
        502 => "no skill of that name\0",
        503 => "behaviour-tree leaf callback failed\0",
        504 => "degenerate or non-planar coverage geometry\0",
        600 => "filter parameter out of range\0",
        601 => "degenerate geometry\0",
        602 => "pose is not a homogeneous transform (check the column-major layout)\0",
        700 => "not allowed in the robot loop's current phase\0",
        701 => "no skill loaded for playback\0",
        702 => "operator command refused (reason in tsk_last_error_message)\0",
        800 => "liblcm failed (see tsk_last_error_message; for udpm:// run `teleskill lcm doctor`)\0",
        801 => "no LCM message received yet\0",
        802 => "buffer too small for the LCM event (sizes written; event kept)\0",
        803 => "end of the LCM log\0",
        804 => "not a message of the expected LCM type\0",
        805 => "LCM publisher queue full (messages dropped and counted)\0",
        806 => "LCM publisher did not drain its queue in time\0",
        900 => "policy model or spec unreadable or mismatched\0",
        901 => "invalid policy input\0",
        902 => "policy inference failed\0",
        903 => "invalid policy executor configuration\0",
        904 => "action chunk refused by the executor's bounds\0",
        905 => "the executor's chunk slot already has a writer\0",
        _ => "unknown status\0",
    };
    s.as_ptr() as *const c_char
}

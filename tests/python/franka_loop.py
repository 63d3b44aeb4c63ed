"""The 1 kHz loop of the Franka tests: the loop core (teleskill.RobotLoop → tsk_robot_*) driven
through the real libfranka 0.21 (pip pylibfranka: `start_torque_control`, then `readOnce` /
`writeOnce` every cycle), shared by the franky-sim and franka-sim tests.

A session records what the checks need per cycle (pose, reference, torque, phase, ramp, the
robot clock and libfranka's reported period) and, when libfranka aborts the motion with a
ControlException (a reflex: `controller_torque_discontinuity`,
`communication_constraints_violation`, …), hands it to the core (`report_error`) and returns it
in `Log.error` instead of raising, so a test can decide what is expected.
"""
import time

import numpy as np
# imported here, not on first use: a first import inside the 1 kHz loop costs ~0.25 s, which
# franka-sim (like the robot) sees as 250 lost cycles
from scipy.spatial.transform import Rotation

import teleskill

TAU_RATE_LIMIT = 1000.0  # N·m/s, Franka's limit (frankaemika docs control-parameters)
JOINT_LIMIT_BIT = 1 << 1  # TSK_SAFETY_JOINT_LIMIT
SATURATED_BIT = 1 << 2  # TSK_SAFETY_SATURATED
PHASE_RUNNING, PHASE_STOP, PHASE_ERROR, PHASE_RECOVERED = 1, 2, 3, 4


class Log:
    def __init__(self, n):
        self.t = np.zeros(n)
        self.p = np.zeros((n, 3))
        self.o = np.zeros((n, 4))
        self.p_ref = np.zeros((n, 3))
        self.o_ref = np.zeros((n, 4))
        self.tau = np.zeros((n, 7))
        self.flags = np.zeros(n, dtype=np.int64)
        self.phase = np.zeros(n, dtype=np.int64)
        self.ramp = np.zeros(n)
        self.track = np.zeros(n)
        self.period = np.zeros(n)
        self.n = 0
        self.error = None  # the ControlException's message when libfranka aborted the motion
        self.tau_prev0 = np.zeros(7)

    def trim(self):
        """Views of the recorded cycles only."""
        for name in ("t", "p", "o", "p_ref", "o_ref", "tau", "flags", "phase", "ramp", "track", "period"):
            setattr(self, name, getattr(self, name)[: self.n])
        return self


def run(pylibfranka, robot, core, cycles, on_cycle=None, stall=None, recover=False):
    """One torque-control session: the core starts (or, with `recover`, recovers) on the first
    state, then `cycles` cycles. The first command is seeded from tau_J_d, so the session starts
    without a jump. `stall` = (cycle, seconds): the loop sleeps that long between readOnce and
    writeOnce of that cycle (a descheduled control process). Returns the trimmed Log."""
    log = Log(cycles)
    ctrl = robot.start_torque_control()
    try:
        state, _ = ctrl.readOnce()
        if recover:
            core.recover(state)
        else:
            core.shutdown()
            core.start(state)
        log.tau_prev0 = np.array(state.tau_J_d)
        out = core.output
        for k in range(cycles):
            state, period = ctrl.readOnce()
            if on_cycle is not None:
                on_cycle(k, core, state)
            tau = core.step(state)
            if stall is not None and k == stall[0]:
                time.sleep(stall[1])
            cmd = pylibfranka.Torques(tau)
            if k == cycles - 1:
                cmd.motion_finished = True
            ctrl.writeOnce(cmd)
            log.t[k] = state.time.to_sec()
            log.period[k] = period.to_sec()
            log.p[k] = list(out.position)
            log.o[k] = list(out.orientation)
            log.p_ref[k] = list(out.reference_position)
            log.o_ref[k] = list(out.reference_orientation)
            log.tau[k] = tau
            log.flags[k] = out.safety_flags
            log.phase[k] = out.phase
            log.ramp[k] = out.ramp
            log.track[k] = out.tracking_error
            log.n = k + 1
    except pylibfranka.ControlException as e:
        log.error = str(e)
        core.report_error()  # what the libfranka adapter does on a ControlException
    finally:
        # release the active control (libfranka refuses a new one while it lives)
        del ctrl
    if log.error is None:
        core.shutdown()
    return log.trim()


def torque_rate(log):
    """max |Δτ|/Δt over the session [N·m/s], Δt from the robot clock (≥ 1 ms), including the
    step from the robot's last command (tau_J_d) to the first one."""
    tau = np.vstack([log.tau_prev0, log.tau])
    dt = np.diff(np.concatenate([[log.t[0] - 1e-3], log.t]))
    dt = np.maximum(dt, 1e-3)
    return float((np.abs(np.diff(tau, axis=0)).max(axis=1) / dt).max())


def max_torque_step(log):
    """max |Δτ| between two consecutive commands [N·m], the first one against tau_J_d."""
    tau = np.vstack([log.tau_prev0, log.tau])
    return float(np.abs(np.diff(tau, axis=0)).max())


def controlled_pose(core, state):
    """Position and quaternion (w, x, y, z) of the controlled frame at the state's q, from the
    core's model (franka-sim's O_T_EE is link 7's frame, not the flange, and lags q by a cycle)."""
    m = np.array(core.controlled_pose(list(state.q))).reshape(4, 4, order="F")
    return m[:3, 3], rotation_to_wxyz(m[:3, :3])


def rotation_to_wxyz(r):
    x, y, z, w = Rotation.from_matrix(r).as_quat()
    return np.array([w, x, y, z])


def quat_angle(a, b):
    return 2.0 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0))


def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def rot_z(deg):
    """Quaternion (w, x, y, z) of a rotation by `deg` degrees about base z."""
    h = np.radians(deg) / 2
    return np.array([np.cos(h), 0.0, 0.0, np.sin(h)])


def min_jerk_demo_skill(workdir, run_teleskill, tag):
    """A demonstration (min-jerk, 10 cm along y, 4 s) fitted by `teleskill dmp fit`."""
    t = np.arange(0, 4.0005, 1e-3)
    s = t / 4.0
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    demo = np.column_stack([t, 0.3 + 0.0 * mj, 0.10 * mj, 0.5 + 0.0 * mj, np.ones_like(t), 0 * t, 0 * t, 0 * t])
    csv = workdir / f"{tag}_demo.csv"
    np.savetxt(csv, demo, delimiter=",", header="t,x,y,z,qw,qx,qy,qz", comments="")
    skill_path = workdir / f"{tag}_skill.json"
    run_teleskill("dmp", "fit", "--demo", csv, "--out", skill_path)
    return teleskill.Skill(skill_path)

"""Closed loop at 1 kHz through the real libfranka 0.21 (pip pylibfranka) against franky-sim, an
FCI-protocol simulator of an FR3 (pip franky-sim, MuJoCo backend), with the loop core driven by
the Python bindings (teleskill.RobotLoop → tsk_robot_*): `start_torque_control`, then
`readOnce` / `writeOnce` every cycle.

Checks (issue 11): the pose is held for 10 s with < 1 mm drift; a 5 cm / 20° impedance step
settles with no limit trip and the commanded torque rate never above 1000 N·m/s; a skill fitted
by `teleskill dmp fit` plays back with < 2 mm tracking error; a compliant stop mid-motion ramps
the torque down without a jump. The simulator is a subprocess bound to loopback that the
module starts and always stops. The loop core runs the built-in FR3 model (the plant is an
FR3) and controls libfranka's end-effector frame (F_T_EE from the robot state).

Gains: the library defaults, plus the documented preset ROBOT_PRESET below (see
cpp/franka/README.md): franky-sim models joint friction (MJCF `frictionloss` up to 1.14 N·m),
which a pure impedance law leaves as a steady-state error; the preset adds the impedance law's
integral term (eqs 7.29–7.30). Without it the 5 cm / 20° step ends several mm off.
"""
import os
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest

import teleskill
from conftest import run_teleskill

pylibfranka = pytest.importorskip("pylibfranka") if not os.environ.get("CI") else __import__("pylibfranka")

HOST = "127.0.0.1"
TAU_RATE_LIMIT = 1000.0  # N·m/s, Franka's limit (frankaemika docs control-parameters)
JOINT_LIMIT_BIT = 1 << 1  # TSK_SAFETY_JOINT_LIMIT
SATURATED_BIT = 1 << 2  # TSK_SAFETY_SATURATED

# the one preset the checks run with (defaults otherwise); see the module docstring
ROBOT_PRESET = {
    "stiffness": [2000.0, 2000.0, 2000.0, 150.0, 150.0, 150.0],
    "integral_gain": [10000.0, 10000.0, 10000.0, 300.0, 300.0, 300.0],
    "integral_limit": [15.0, 15.0, 15.0, 3.0, 3.0, 3.0],
}


def _config(model):
    cfg = teleskill.ffi.new("tsk_controller_config *")
    teleskill._core._check(teleskill.lib.tsk_controller_config_default(model._h, cfg))
    cfg.impedance.stiffness = ROBOT_PRESET["stiffness"]
    cfg.impedance.integral_gain = ROBOT_PRESET["integral_gain"]
    cfg.impedance.integral_limit = ROBOT_PRESET["integral_limit"]
    return cfg


@pytest.fixture(scope="module")
def franky_sim():
    exe = shutil.which("franky-sim")
    if exe is None:
        if os.environ.get("CI"):
            pytest.fail("franky-sim is not installed (pip install franky-sim)")
        pytest.skip("franky-sim is not installed")
    proc = subprocess.Popen([exe, "-s", "mujoco", "--hostname", HOST], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    robot = None
    try:
        deadline = time.monotonic() + 120
        while robot is None:
            if proc.poll() is not None:
                raise AssertionError(f"franky-sim exited ({proc.returncode}): {proc.stderr.read().decode()[-2000:]}")
            try:
                robot = pylibfranka.Robot(HOST, pylibfranka.RealtimeConfig.kIgnore)
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        yield robot
    finally:
        del robot
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(10)


@pytest.fixture(scope="module")
def core(franky_sim):
    model = teleskill.fr3_model()
    state = franky_sim.read_once()
    c = teleskill.RobotLoop(model, f_t_ee=list(state.F_T_EE), config=_config(model))
    return c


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


def run(robot, core, cycles, on_cycle=None):
    """One torque-control session: start the core on the first state, then `cycles` cycles.
    The first command is seeded from tau_J_d, so the session starts without a jump."""
    log = Log(cycles)
    ctrl = robot.start_torque_control()
    state, _ = ctrl.readOnce()
    core.shutdown()
    core.start(state)
    tau0 = np.array(state.tau_J_d)
    out = core.output
    try:
        for k in range(cycles):
            state, period = ctrl.readOnce()
            if on_cycle is not None:
                on_cycle(k, core, state)
            tau = core.step(state)
            cmd = pylibfranka.Torques(list(tau))
            if k == cycles - 1:
                cmd.motion_finished = True
            ctrl.writeOnce(cmd)
            log.t[k] = state.time.to_sec()
            log.period[k] = period.to_sec()
            log.p[k] = list(out.position)
            log.o[k] = list(out.orientation)
            log.p_ref[k] = list(out.reference_position)
            log.o_ref[k] = list(out.reference_orientation)
            log.tau[k] = list(tau)
            log.flags[k] = out.safety_flags
            log.phase[k] = out.phase
            log.ramp[k] = out.ramp
            log.track[k] = out.tracking_error
            log.n = k + 1
    finally:
        core.shutdown()
    log.tau_prev0 = tau0
    return log


def torque_rate(log):
    """max |Δτ|/Δt over the session [N·m/s], Δt from the robot clock (≥ 1 ms), including the
    step from the robot's last command (tau_J_d) to the first one."""
    tau = np.vstack([log.tau_prev0, log.tau[: log.n]])
    dt = np.diff(np.concatenate([[log.t[0] - 1e-3], log.t[: log.n]]))
    dt = np.maximum(dt, 1e-3)
    return float((np.abs(np.diff(tau, axis=0)).max(axis=1) / dt).max())


def pose_of(state):
    """Position and quaternion (w, x, y, z) of libfranka's O_T_EE (column-major)."""
    from scipy.spatial.transform import Rotation

    pose = np.array(state.O_T_EE).reshape(4, 4, order="F")
    x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()
    return pose[:3, 3], np.array([w, x, y, z])


def quat_angle(a, b):
    return 2.0 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0))


def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def test_hold_pose_10s(franky_sim, core):
    log = run(franky_sim, core, 10_000)
    assert core.start_frame_mismatch() < 1e-4  # the controlled frame is the robot's O_T_EE
    drift = np.linalg.norm(log.p - log.p[0], axis=1).max()
    print(f"hold: drift {drift * 1e3:.3f} mm over {log.t[-1] - log.t[0]:.1f} s robot time")
    assert drift < 1e-3, f"drift {drift * 1e3:.3f} mm"
    assert torque_rate(log) <= TAU_RATE_LIMIT
    assert (log.phase == 1).all()


def test_impedance_step_5cm_20deg(franky_sim, core):
    goal = {}

    def command(k, c, state):
        if k == 0:
            p0, q0 = pose_of(state)
            rz = np.array([np.cos(np.radians(10)), 0.0, 0.0, np.sin(np.radians(10))])  # 20° about base z
            goal["p"] = p0 + np.array([0.05, 0.0, 0.0])
            goal["o"] = quat_mul(rz, q0)
            goal["o0"] = q0
            c.set_impedance_target(goal["p"], goal["o"])

    log = run(franky_sim, core, 4000, command)
    e_p = np.linalg.norm(log.p[-1] - goal["p"])
    e_o = quat_angle(log.o[-1], goal["o"])
    rate = torque_rate(log)
    print(f"step: final error {e_p * 1e3:.2f} mm / {e_o:.4f} rad, torque rate max {rate:.0f} N·m/s")
    assert quat_angle(goal["o0"], goal["o"]) == pytest.approx(np.radians(20), abs=1e-9)
    assert e_p < 2e-3, f"position error {e_p * 1e3:.2f} mm"
    assert e_o < 0.01, f"orientation error {e_o:.4f} rad"
    # settled: the last 0.5 s stays within the band
    assert np.linalg.norm(log.p[-500:] - goal["p"], axis=1).max() < 2e-3
    assert not (log.flags & (JOINT_LIMIT_BIT | SATURATED_BIT)).any(), "a joint or torque limit was hit"
    assert rate <= TAU_RATE_LIMIT


def test_dmp_playback(franky_sim, core, workdir):
    # a demonstration (min-jerk, 10 cm, 4 s) fitted by the CLI
    t = np.arange(0, 4.0005, 1e-3)
    s = t / 4.0
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    demo = np.column_stack([t, 0.3 + 0.0 * mj, 0.10 * mj, 0.5 + 0.0 * mj,
                            np.ones_like(t), 0 * t, 0 * t, 0 * t])
    csv = workdir / "franka_sim_demo.csv"
    np.savetxt(csv, demo, delimiter=",", header="t,x,y,z,qw,qx,qy,qz", comments="")
    skill_path = workdir / "franka_sim_skill.json"
    run_teleskill("dmp", "fit", "--demo", csv, "--out", skill_path)
    skill = teleskill.Skill(skill_path)
    core.load_skill(skill)
    goal = {}

    def command(k, c, state):
        if k == 0:
            p0, q0 = pose_of(state)
            goal["p"] = p0 + np.array([0.0, 0.10, 0.0])
            # the demo's displacement, from where the robot is, keeping its orientation
            c.set_skill(goal["p"], q0)

    log = run(franky_sim, core, 4600, command)
    worst = log.track[1:].max()
    final = np.linalg.norm(log.p[-1] - goal["p"])
    travel = np.linalg.norm(log.p[-1] - log.p[0])
    print(f"dmp: tracking error max {worst * 1e3:.2f} mm at {log.track[1:].argmax() + 1} ms, final {final * 1e3:.2f} mm, travelled {travel * 1e3:.1f} mm")
    print(f"dmp: longest cycle {log.period.max() * 1e3:.0f} ms, safety flags {np.unique(log.flags)}")
    assert travel > 0.09
    assert worst < 2e-3, f"tracking error {worst * 1e3:.2f} mm"
    assert final < 2e-3
    assert torque_rate(log) <= TAU_RATE_LIMIT


def test_compliant_stop_mid_motion(franky_sim, core):
    def command(k, c, state):
        if k == 0:
            p0, q0 = pose_of(state)
            c.set_impedance_target(p0 + np.array([0.0, -0.12, 0.0]), q0)
        elif k == 500:
            c.request_stop()

    log = run(franky_sim, core, 1400, command)
    v = np.linalg.norm(np.diff(log.p, axis=0), axis=1) / 1e-3
    assert v[490:500].mean() > 0.05, f"not moving at the stop: {v[490:500].mean():.3f} m/s"
    dtau = np.abs(np.diff(log.tau, axis=0)).max(axis=1)
    stop = slice(499, 1399)
    print(f"stop: speed at stop {v[490:500].mean():.3f} m/s, max |Δτ| per cycle in the ramp {dtau[stop].max():.3f} N·m, "
          f"|τ| {np.abs(log.tau[499]).max():.2f} → {np.abs(log.tau[-1]).max():.2f} N·m")
    assert (log.phase[500:] == 2).all()  # compliant stop, latched
    assert log.ramp[-1] == 0.0 and np.all(np.diff(log.ramp[500:]) <= 0)
    assert dtau[stop].max() <= 1.0, "torque jumped during the stop"
    assert torque_rate(log) <= TAU_RATE_LIMIT
    # down to the damping-only hold: no pose spring left
    assert np.abs(log.tau[-1]).max() < 0.5 * np.abs(log.tau[495:505]).max()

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

Gains: the library defaults with the one documented preset `teleskill.FRICTION_PRESET`
(`teleskill.friction_preset_config`, cpp/franka/README.md's preset.conf; a test checks the two
agree): franky-sim models joint friction (MJCF `frictionloss` up to 1.14 N·m), which a pure
impedance law leaves as a steady-state error; the preset adds the impedance law's integral term
(eqs 7.29–7.30). Without it the 5 cm / 20° step ends several mm off. The same runs against
franka-sim with its reflexes on are in test_franka_sim_reflexes.py.
"""
import os
import re
import shutil
import signal
import subprocess
import time

import numpy as np
import pytest

import teleskill
from conftest import REPO, run_teleskill
from franka_loop import (JOINT_LIMIT_BIT, SATURATED_BIT, TAU_RATE_LIMIT, min_jerk_demo_skill, quat_angle, quat_mul,
                         rot_z, rotation_to_wxyz, torque_rate)
from franka_loop import run as run_session

pylibfranka = pytest.importorskip("pylibfranka") if not os.environ.get("CI") else __import__("pylibfranka")

HOST = "127.0.0.1"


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
    return teleskill.RobotLoop(model, f_t_ee=list(state.F_T_EE), config=teleskill.friction_preset_config(model))


def run(robot, core, cycles, on_cycle=None):
    log = run_session(pylibfranka, robot, core, cycles, on_cycle)
    assert log.error is None, f"libfranka aborted the motion: {log.error}"
    return log


def pose_of(state):
    """Position and quaternion (w, x, y, z) of libfranka's O_T_EE (column-major)."""
    pose = np.array(state.O_T_EE).reshape(4, 4, order="F")
    return pose[:3, 3], rotation_to_wxyz(pose[:3, :3])


def test_preset_is_the_documented_one():
    """The preset the checks run with is the one cpp/franka/README.md's preset.conf documents."""
    text = (REPO / "cpp" / "franka" / "README.md").read_text()
    block = text.split("# preset.conf", 1)[1].split("```", 1)[0]
    doc = {k: tuple(float(v) for v in vals.split()) for k, vals in re.findall(r"^(\w+) = ([-\d. ]+)$", block, re.M)}
    assert doc == teleskill.FRICTION_PRESET
    cfg = teleskill.friction_preset_config(teleskill.fr3_model())
    assert tuple(cfg.impedance.integral_gain) == teleskill.FRICTION_PRESET["integral_gain"]
    with pytest.raises(ValueError, match="accepted"):
        teleskill.friction_preset_config(teleskill.fr3_model(), {"integral_gains": [0] * 6})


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
            goal["p"] = p0 + np.array([0.05, 0.0, 0.0])
            goal["o"] = quat_mul(rot_z(20), q0)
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
    skill = min_jerk_demo_skill(workdir, run_teleskill, "franky_sim")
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

"""The franky-sim runs again, against franka-sim (pip `franka-sim`) with the real robot's
reflexes on: `enforce_motion_limits` (a torque step of 1 N·m or more between two commands —
1000 N·m/s — aborts with `controller_torque_discontinuity`, as on the robot) and
`enforce_comm_constraints` (20 consecutive lost command cycles abort with
`communication_constraints_violation`, as libfranka's documentation states for the FCI). The
client is the real libfranka 0.21 (pip pylibfranka) at 1 kHz, the loop core behind it
(teleskill.RobotLoop → tsk_robot_*, built-in FR3 model, the one documented gain preset
teleskill.FRICTION_PRESET).

Checks: hold 10 s < 1 mm drift; a 5 cm / 20° impedance step settles; a DMP from `teleskill dmp
fit` plays back < 2 mm; a compliant stop ramps down without a jump — each without a reflex.
Then a stalled control process:

- a 15 ms stall (15 lost cycles, under the 20 the robot tolerates; the robot re-applies the last
  torque meanwhile) is survived: no reflex, and on resume neither the torque (the rate limiter
  compares with the last command, which is what the robot applied) nor the reference (the bridge
  advances one period per cycle, not by the clock gap) jumps;
- a 30 ms stall is 30 lost cycles: the robot aborts with `communication_constraints_violation`
  exactly as a real FR3 does, so it is recovered: the driver reports the error to the core
  (phase error), runs `automatic_error_recovery`, re-seeds the core from a fresh state
  (`recover`: rate limiter from tau_J_d, target = the pose where the arm is) and starts a new
  torque session, which holds the pose without a reflex and without a jump.

franka-sim runs from its own virtual environment (franka_sim_env.py), bound to loopback, with an
offline FR3 model; the module starts it and always stops it. Its O_T_EE is link 7's frame (0.107 m
short of the flange) and lags q by one cycle, so poses here come from the core's own model.
"""
import numpy as np
import pytest

import teleskill
from conftest import run_teleskill
from franka_loop import (JOINT_LIMIT_BIT, PHASE_ERROR, PHASE_RECOVERED, PHASE_RUNNING, PHASE_STOP, SATURATED_BIT,
                         TAU_RATE_LIMIT, controlled_pose, max_torque_step, min_jerk_demo_skill, quat_angle, quat_mul,
                         rot_z, run, torque_rate)
from franka_sim_env import FrankaSim, ensure_venv

pylibfranka = pytest.importorskip("pylibfranka")  # a skip is a failure in CI (conftest)

# franka-sim trips at a one-cycle step of 1 N·m (1000 N·m/s, "even at exactly" the limit)
DISCONTINUITY_STEP = 1.0


@pytest.fixture(scope="module")
def franka_sim(workdir):
    python, seconds = ensure_venv()
    if seconds is not None:
        print(f"franka-sim venv installed in {seconds:.1f} s")
    sim = FrankaSim(python, workdir)
    robot = None
    try:
        robot = sim.connect(pylibfranka)
        yield robot, sim
    finally:
        del robot
        sim.stop()


@pytest.fixture(scope="module")
def robot(franka_sim):
    return franka_sim[0]


@pytest.fixture(scope="module")
def core(robot):
    model = teleskill.fr3_model()
    return teleskill.RobotLoop(model, config=teleskill.friction_preset_config(model))


def checked(log, sim):
    assert log.error is None, f"franka-sim aborted the motion: {log.error}\n{sim.log_tail()}"
    assert max_torque_step(log) < DISCONTINUITY_STEP
    assert torque_rate(log) <= TAU_RATE_LIMIT
    return log


def test_impedance_step_5cm_20deg(franka_sim, core):
    robot, sim = franka_sim
    goal = {}

    def command(k, c, state):
        if k == 0:
            p0, q0 = controlled_pose(c, state)
            goal["p"] = p0 + np.array([0.05, 0.0, 0.0])
            goal["o"] = quat_mul(rot_z(20), q0)
            c.set_impedance_target(goal["p"], goal["o"])

    log = checked(run(pylibfranka, robot, core, 4000, command), sim)
    e_p = np.linalg.norm(log.p[-1] - goal["p"])
    e_o = quat_angle(log.o[-1], goal["o"])
    print(f"franka-sim step: final error {e_p * 1e3:.2f} mm / {e_o:.4f} rad, torque rate max {torque_rate(log):.0f} N·m/s")
    assert e_p < 2e-3, f"position error {e_p * 1e3:.2f} mm"
    assert e_o < 0.01, f"orientation error {e_o:.4f} rad"
    assert np.linalg.norm(log.p[-500:] - goal["p"], axis=1).max() < 2e-3
    assert not (log.flags & (JOINT_LIMIT_BIT | SATURATED_BIT)).any(), "a joint or torque limit was hit"


def test_hold_pose_10s(franka_sim, core):
    """After the step (a pose away from the start-up pose, the integral term loaded)."""
    robot, sim = franka_sim
    log = checked(run(pylibfranka, robot, core, 10_000), sim)
    drift = np.linalg.norm(log.p - log.p[0], axis=1).max()
    print(f"franka-sim hold: drift {drift * 1e3:.3f} mm over {log.t[-1] - log.t[0]:.1f} s robot time, "
          f"largest command step {max_torque_step(log):.3f} N·m")
    assert log.t[-1] - log.t[0] > 9.9
    assert drift < 1e-3, f"drift {drift * 1e3:.3f} mm"
    assert (log.phase == PHASE_RUNNING).all()


def test_dmp_playback(franka_sim, core, workdir):
    robot, sim = franka_sim
    core.load_skill(min_jerk_demo_skill(workdir, run_teleskill, "franka_sim"))
    goal = {}

    def command(k, c, state):
        if k == 0:
            p0, q0 = controlled_pose(c, state)
            goal["p"] = p0 + np.array([0.0, 0.10, 0.0])
            c.set_skill(goal["p"], q0)

    log = checked(run(pylibfranka, robot, core, 4600, command), sim)
    worst = log.track[1:].max()
    final = np.linalg.norm(log.p[-1] - goal["p"])
    travel = np.linalg.norm(log.p[-1] - log.p[0])
    print(f"franka-sim dmp: tracking error max {worst * 1e3:.2f} mm, final {final * 1e3:.2f} mm, travelled {travel * 1e3:.1f} mm")
    assert travel > 0.09
    assert worst < 2e-3, f"tracking error {worst * 1e3:.2f} mm"
    assert final < 2e-3


def test_compliant_stop_mid_motion(franka_sim, core):
    robot, sim = franka_sim

    def command(k, c, state):
        if k == 0:
            p0, q0 = controlled_pose(c, state)
            c.set_impedance_target(p0 + np.array([0.0, -0.12, 0.0]), q0)
        elif k == 500:
            c.request_stop()

    log = checked(run(pylibfranka, robot, core, 1400, command), sim)
    v = np.linalg.norm(np.diff(log.p, axis=0), axis=1) / np.maximum(np.diff(log.t), 1e-3)
    dtau = np.abs(np.diff(log.tau, axis=0)).max(axis=1)
    print(f"franka-sim stop: speed at stop {v[490:500].mean():.3f} m/s, max |Δτ| per cycle in the ramp "
          f"{dtau[499:].max():.3f} N·m, |τ| {np.abs(log.tau[499]).max():.2f} → {np.abs(log.tau[-1]).max():.2f} N·m")
    assert v[490:500].mean() > 0.05, "not moving at the stop"
    assert (log.phase[500:] == PHASE_STOP).all()
    assert log.ramp[-1] == 0.0 and np.all(np.diff(log.ramp[500:]) <= 0)
    assert np.abs(log.tau[-1]).max() < 0.5 * np.abs(log.tau[495:505]).max()


def _moving_with_stall(robot, core, stall_s):
    """An impedance move of 8 cm along base y with the control process stalled `stall_s` at
    cycle 600 (mid-motion, between readOnce and writeOnce)."""
    goal = {}

    def command(k, c, state):
        if k == 0:
            p0, q0 = controlled_pose(c, state)
            goal["p"], goal["o"] = p0 + np.array([0.0, 0.08, 0.0]), q0
            c.set_impedance_target(goal["p"], goal["o"])

    return run(pylibfranka, robot, core, 3000, command, stall=(600, stall_s)), goal


def test_stall_15ms_is_survived(franka_sim, core):
    robot, sim = franka_sim
    log, goal = _moving_with_stall(robot, core, 0.015)
    gap = np.diff(log.t)
    k = int(gap.argmax())
    ref_step = np.linalg.norm(np.diff(log.p_ref, axis=0), axis=1)
    print(f"franka-sim 15 ms stall: robot-clock gap {gap.max() * 1e3:.0f} ms at cycle {k}, reference step there "
          f"{ref_step[k] * 1e3:.3f} mm (largest {ref_step.max() * 1e3:.3f} mm), largest command step "
          f"{max_torque_step(log):.3f} N·m, final error {np.linalg.norm(log.p[-1] - goal['p']) * 1e3:.2f} mm")
    checked(log, sim)
    assert gap.max() >= 0.005, "the stall did not show on the robot clock"
    assert (log.phase == PHASE_RUNNING).all()  # a gap under max_state_gap is not a stale state
    # the bridge moves one period per cycle: no reference jump on resume
    assert ref_step[k] <= 1.5 * np.median(ref_step[k - 20:k]) + 1e-6
    assert np.linalg.norm(log.p[-1] - goal["p"]) < 2e-3


def test_stall_30ms_is_recovered_or_survived(franka_sim, core):
    robot, sim = franka_sim
    log, goal = _moving_with_stall(robot, core, 0.030)
    print(f"franka-sim 30 ms stall: {log.error!r} after {log.n} cycles")
    if log.error is None:
        # franka-sim counts lost cycles in its own (simulated) time: a simulator running well
        # below real time loses fewer than 20 cycles in 30 ms of wall time, and the stall is then
        # a short one — it must be survived as one (never seen here at ≈0.9× real time)
        checked(log, sim)
        assert np.diff(log.t).max() < 0.020
        assert (log.phase == PHASE_RUNNING).all() and np.linalg.norm(log.p[-1] - goal["p"]) < 2e-3
        return
    # 30 lost cycles ≥ 20: the robot's communication reflex, as on a real FR3 — not a torque jump
    assert "communication_constraints_violation" in log.error, log.error
    assert "discontinuity" not in log.error
    assert 590 <= log.n <= 602
    assert max_torque_step(log) < DISCONTINUITY_STEP
    robot.automatic_error_recovery()
    state = robot.read_once()
    assert not state.current_errors.communication_constraints_violation
    assert state.last_motion_errors.communication_constraints_violation
    assert not state.last_motion_errors.controller_torque_discontinuity
    # the driver reported the error: the core is latched in phase error (a mode is refused)
    core.step(state)
    assert (core.output.phase, core.output.stop_reason) == (PHASE_ERROR, 6)
    with pytest.raises(teleskill.TeleskillError):
        core.set_hold()
    # a new session from a fresh state: the core recovers (holds where the arm is), no jump;
    # after 1.5 s a mode command makes it running again: a 2 cm move
    p_start, q_start = controlled_pose(core, state)
    target = p_start + np.array([0.02, 0.0, 0.0])

    def command(k, c, s):
        if k == 1500:
            c.set_impedance_target(target, q_start)

    rec = checked(run(pylibfranka, robot, core, 3500, command, recover=True), sim)
    drift = np.linalg.norm(rec.p[:1500] - rec.p[0], axis=1).max()
    print(f"franka-sim recovery: first command step {np.abs(rec.tau[0] - rec.tau_prev0).max():.3f} N·m, "
          f"largest {max_torque_step(rec):.3f} N·m, hold drift {drift * 1e3:.3f} mm over 1.5 s, "
          f"then 2 cm move final error {np.linalg.norm(rec.p[-1] - target) * 1e3:.2f} mm")
    assert (rec.phase[:1500] == PHASE_RECOVERED).all()
    assert (rec.phase[1500:] == PHASE_RUNNING).all()
    assert np.linalg.norm(rec.p_ref[0] - p_start) < 2e-3  # target = where the arm is
    assert drift < 1e-3
    assert np.linalg.norm(rec.p[-1] - target) < 2e-3

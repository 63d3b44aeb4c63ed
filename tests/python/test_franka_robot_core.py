"""teleskill.RobotLoop (tsk_robot_* from Python) on the built-in simulator: argument checks,
phases, the tau_J_d start-up seed, the controlled TCP frame and a skill fitted in memory.
(The same bindings against the real libfranka and franky-sim: test_franka_sim.py.)"""
import numpy as np
import pytest

import teleskill

Q0 = [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.785]


class State:
    """A stand-in with pylibfranka RobotState's field names (time in seconds)."""

    def __init__(self, sim):
        q, dq, t, _ = sim.state()
        self.time, self.q, self.dq = t, list(q), list(dq)
        self.tau_J = [0.0] * 7
        self.tau_J_d = [0.0] * 7
        self.O_T_EE = list(sim.tip_pose().flatten(order="F"))
        self.O_F_ext_hat_K = [0.0] * 6


def rig():
    model = teleskill.fr3_model()
    return model, teleskill.RobotLoop(model), teleskill.Simulator(model, Q0)


def test_arguments_and_phases():
    model, core, sim = rig()
    with pytest.raises(ValueError):
        teleskill.RobotLoop(model, gravity="sometimes")
    with pytest.raises(ValueError):
        teleskill.RobotLoop(model, f_t_ee=[1.0] * 15)
    with pytest.raises(teleskill.TeleskillError) as e:
        teleskill.RobotLoop(model, f_t_ee=[1.0] * 16)
    assert "transform" in str(e.value)
    s = State(sim)
    assert list(core.step(s)) == [0.0] * 7 and core.phase == "idle"
    with pytest.raises(teleskill.TeleskillError):
        core.set_hold()  # idle
    core.start(s)
    with pytest.raises(teleskill.TeleskillError):
        core.start(s)
    with pytest.raises(ValueError):
        core.set_impedance_target([0.4, 0.0], [1, 0, 0, 0])
    with pytest.raises(teleskill.TeleskillError):
        core.set_impedance_target([np.nan, 0.0, 0.4], [1, 0, 0, 0])
    with pytest.raises(teleskill.TeleskillError):
        core.set_skill()  # nothing loaded
    core.request_stop()
    sim.step(core.step(State(sim)))
    assert core.phase == "compliant_stop" and teleskill.STOP_REASONS[core.output.stop_reason] == "requested"
    core.recover(State(sim))
    core.report_error()
    core.step(State(sim))
    assert core.phase == "error"
    core.recover(State(sim))
    assert core.step(State(sim)) is not None and core.phase == "recovered"
    core.shutdown()
    assert core.step(State(sim)) is not None and core.phase == "idle"


def test_start_seeds_from_tau_j_d_and_tracks_a_step():
    model, core, sim = rig()
    s = State(sim)
    s.tau_J_d = [1.5, -2.0, 0.5, 3.0, 0.2, -0.4, 0.1]
    s.tau_J = [x + g for x, g in zip(s.tau_J_d, [0, -25, 0, 20, 1, 2, 0])]  # gravity-laden measurement
    core.start(s)
    tau = np.array(core.step(s))
    assert np.abs(tau - s.tau_J_d).max() <= 0.9 + 1e-12
    assert abs(tau[1] - s.tau_J[1]) > 20
    pose = np.array(core.controlled_pose(Q0)).reshape(4, 4, order="F")
    np.testing.assert_allclose(pose, sim.tip_pose(), atol=1e-12)
    q = list(core.output.orientation)
    goal = pose[:3, 3] + [0.0, 0.03, -0.02]
    core.set_impedance_target(goal, q)
    last = tau
    for _ in range(2500):
        tau = np.array(core.step(State(sim)))
        assert np.abs(tau - last).max() <= 0.9 + 1e-12
        last = tau
        sim.step(tau)
    assert np.linalg.norm(np.array(list(core.output.position)) - goal) < 2e-3
    assert teleskill.MODES[core.output.mode] == "impedance"


def test_tcp_frame_and_skill_playback():
    model, flange, sim = rig()
    f_t_ee = np.eye(4)
    f_t_ee[2, 3] = 0.1034
    core = teleskill.RobotLoop(model, f_t_ee=list(f_t_ee.flatten(order="F")))
    a = np.array(core.controlled_pose(Q0)).reshape(4, 4, order="F")
    b = np.array(flange.controlled_pose(Q0)).reshape(4, 4, order="F")
    np.testing.assert_allclose(a, b @ f_t_ee, atol=1e-12)
    s = State(sim)  # O_T_EE of the flange: a 0.1034 m mismatch with the controlled TCP
    core.start(s)
    assert core.start_frame_mismatch() == pytest.approx(0.1034, abs=1e-9)
    t = np.arange(0, 1.0005, 1e-3)
    u = t / 1.0
    mj = 10 * u**3 - 15 * u**4 + 6 * u**5
    skill = teleskill.Skill.fit(np.column_stack([t, 0 * t, 0.05 * mj, 0 * t]), name="line")
    core.load_skill(skill)
    start = a[:3, 3]  # the TCP at the start state
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(a[:3, :3]).as_quat()
    core.set_skill(start + [0, 0.05, 0], [w, x, y, z])  # the demo's displacement from here
    worst = 0.0
    for _ in range(1600):
        sim.step(core.step(State(sim)))
        worst = max(worst, core.output.tracking_error)
    assert teleskill.MODES[core.output.mode] == "skill" and core.output.skill_time > 1.0
    assert np.linalg.norm(np.array(list(core.output.position)) - (start + [0, 0.05, 0])) < 2e-3
    assert worst < 2e-3

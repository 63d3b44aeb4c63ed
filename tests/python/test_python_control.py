"""Control through the Python bindings (cffi over the C ABI): the full controller
configuration, the target bridge against ruckig's time-optimal trajectories, the teleoperation
laws and mapping, and a teleoperated closed loop in MuJoCo (robosuite's Panda) driven from
Python with a configured teleskill.Controller."""
import math

import numpy as np
import pytest

import mujoco
import teleskill
from teleskill import TeleskillError

from test_control_mujoco import Q_READY, build_model, quat_wxyz

C = teleskill.constants
TAU_MAX = np.array([87, 87, 87, 87, 12, 12, 12], dtype=float)


@pytest.fixture(scope="module")
def panda():
    return teleskill.Model.panda()


def test_config_defaults_round_trip_and_errors(panda):
    cfg = teleskill.ControllerConfig.default(panda)
    assert np.array_equal(cfg.impedance.stiffness, [2000, 2000, 2000, 150, 150, 150])
    assert cfg.impedance.gain_frame == C["TSK_FRAME_BASE"]
    assert list(cfg.hybrid.position_axes) == [True, True, False, True, True, True]
    assert np.array_equal(cfg.safety.tau_max, TAU_MAX) and cfg.safety.tau_rate_max == 0.9
    cfg.impedance.stiffness = [1500, 1500, 900, 100, 100, 100]
    cfg.impedance.gain_frame = C["TSK_FRAME_TASK"]
    r = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    cfg.impedance.task_rotation = r.ravel(order="F")
    cfg.nullspace.centring_gain = 4.0
    ctrl = teleskill.Controller(panda, cfg)
    back = ctrl.config.to_dict()
    assert back == cfg.to_dict()
    assert np.array_equal(ctrl.config.impedance.task_rotation.reshape(3, 3, order="F"), r)

    with pytest.raises(TeleskillError) as e:
        cfg.impedance.stiffness = [1, 2, 3]
    assert e.value.status == teleskill.lib.TSK_ERR_SIZE_MISMATCH
    bad = teleskill.ControllerConfig.default(panda)
    bad.safety.max_contact_force = -1.0
    with pytest.raises(TeleskillError, match=r"safety\.max_contact_force") as e:
        teleskill.Controller(panda, bad)
    assert e.value.status == teleskill.lib.TSK_ERR_CONFIG
    bad = teleskill.ControllerConfig.default(panda)
    bad.impedance.damping_mode = 5
    with pytest.raises(TeleskillError) as e:
        teleskill.Controller(panda, bad)
    assert e.value.status == teleskill.lib.TSK_ERR_INVALID_PARAMETER
    with pytest.raises(AttributeError):
        bad.impedance.stifness = [0] * 6  # a typo is an error, not a new attribute
    with pytest.raises(TeleskillError):
        ctrl.set_damping_ratio([1, 1, 1, 1, 1, math.nan])


def test_limits_hold_a_5m_reach_and_a_far_target_through_python(panda):
    """A 5 m min-jerk reach (4.7 m/s peak feed-forward) and a target far outside the workspace on
    the built-in simulator: joint speeds stay within the Panda's 2.175/2.61 rad/s, nothing
    becomes non-finite, and the flags and counters name the limits that acted."""
    cfg = teleskill.ControllerConfig.default(panda)
    vmax = np.array([2.175] * 4 + [2.61] * 3)
    assert np.array_equal(cfg.safety.joint_velocity_max, vmax)
    for case in ("reach", "far"):
        ctrl = teleskill.Controller(panda, cfg)
        sim = teleskill.Simulator(panda, Q_READY)
        p0 = sim.tip_pose()[:3, 3].copy()
        out = ctrl.step(q=Q_READY, target_position=p0)
        quat = out["orientation"]
        acted, worst = 0, 0.0
        for _ in range(3000):
            q, dq, t, w = sim.state()
            if case == "reach":
                x = min(t / 2.0, 1.0)
                s = x ** 3 * (10 - 15 * x + 6 * x * x)
                ds = 30 * x * x * (1 - x) ** 2 / 2.0 if t < 2.0 else 0.0
                dds = 60 * x * (1 - x) * (1 - 2 * x) / 4.0 if t < 2.0 else 0.0
                target, v, a = p0 + [0, 5.0 * s, 0], [0, 5.0 * ds, 0, 0, 0, 0], [0, 5.0 * dds, 0, 0, 0, 0]
            else:
                target, v, a = [3.0, -2.0, 2.5], [0] * 6, [0] * 6
            out = ctrl.step(time=t, target_time=t, q=q, dq=dq, wrench_ext=w, target_position=target,
                            target_orientation=quat, target_velocity=v, target_acceleration=a)
            assert out["status"] != C["TSK_CTRL_NON_FINITE"]
            assert np.all(np.isfinite(out["tau"])) and np.all(np.abs(out["tau"]) <= TAU_MAX + 1e-9)
            acted |= out["safety_flags"]
            sim.step(out["tau"])
            worst = max(worst, float(np.max(np.abs(dq) / vmax)))
        assert worst < 1.0, (case, worst)
        assert acted & C["TSK_SAFETY_WORKSPACE"] and acted & C["TSK_SAFETY_POSE_ERROR"], case
        if case == "reach":
            assert acted & C["TSK_SAFETY_FEEDFORWARD"]
            assert ctrl.counters()["feedforward"] > 0
    bad = teleskill.ControllerConfig.default(panda)
    bad.safety.joint_velocity_max = [2.0] * 6 + [0.0]
    with pytest.raises(TeleskillError, match=r"safety\.joint_velocity_max\[6\]"):
        teleskill.Controller(panda, bad)


def test_safety_flag_constants_match_the_output(panda):
    ctrl = teleskill.Controller(panda)
    ctrl.set_last_sent([20, 0, 0, 0, 0, 0, 0])
    out = ctrl.step(q=Q_READY, target_orientation=[1, 0, 0, 0])
    assert out["safety_flags"] & C["TSK_SAFETY_RATE_LIMITED"]
    assert abs(out["tau"][0] - 20.0) <= 0.9 + 1e-12
    assert ctrl.counters()["rate_limited"] == 1


def _bridge_1d(distance, limits, axis=0, tol=1e-4, duration=8.0):
    """Runs the bridge on a pure translation along `axis`; returns the settling time (after
    which the reference stays within `tol` of the goal), the peak speed, acceleration and jerk
    norms, the overshoot along the axis and the final position."""
    cfg = teleskill.BridgeConfig.default()
    v, a, j = limits
    cfg.max_velocity = [v, 1.0]
    cfg.max_acceleration = [a, 4.0]
    cfg.max_jerk = [j, 80.0]
    b = teleskill.Bridge([0, 0, 0], [1, 0, 0, 0], cfg)
    goal = np.zeros(3)
    goal[axis] = distance
    b.set_target(goal, [1, 0, 0, 0])
    dt = 1e-3
    peak = np.zeros(3)
    prev_a = np.zeros(3)
    t_settle, overshoot = 0.0, 0.0
    for k in range(int(duration / dt)):
        p, q, tw, acc = b.step(dt)
        peak = np.maximum(peak, [np.linalg.norm(tw[:3]), np.linalg.norm(acc[:3]), np.linalg.norm(acc[:3] - prev_a) / dt])
        prev_a = acc[:3]
        overshoot = max(overshoot, p[axis] - distance)
        if np.linalg.norm(p - goal) > tol:
            t_settle = (k + 1) * dt
    return t_settle, peak, overshoot, p


@pytest.mark.parametrize("distance,limits", [(0.10, (0.5, 2.0, 40.0)), (0.30, (0.25, 1.0, 10.0)), (0.02, (0.5, 2.0, 40.0))])
def test_bridge_respects_limits_and_is_close_to_ruckig_time_optimal(distance, limits):
    """ruckig (Berscheid & Kröger 2021) gives the time-optimal jerk-limited motion under the
    same limits: the bridge can never be faster, and its feedback cascade should not be much
    slower."""
    import ruckig
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [distance], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [limits[0]], [limits[1]], [limits[2]]
    traj = ruckig.Trajectory(1)
    assert ruckig.Ruckig(1).calculate(inp, traj) in (ruckig.Result.Working, ruckig.Result.Finished)
    t_bridge, peak, overshoot, p = _bridge_1d(distance, limits)
    ratio = t_bridge / traj.duration
    print(f"{distance} m, limits {limits}: bridge settles (0.1 mm) in {t_bridge:.3f} s, ruckig {traj.duration:.3f} s, "
          f"ratio {ratio:.2f}; peaks v {peak[0]:.3f} a {peak[1]:.3f} j {peak[2]:.2f}; overshoot {overshoot * 1e3:.3f} mm")
    assert peak[0] <= limits[0] + 1e-12 and peak[1] <= limits[1] + 1e-12 and peak[2] <= limits[2] * (1 + 1e-9)
    assert ratio >= 1.0 - 1e-3
    assert ratio < 3.0
    assert overshoot < 0.01 * distance
    assert np.linalg.norm(p - [distance, 0, 0]) < 1e-6


def test_bridge_rejects_non_finite_targets_and_keeps_going():
    b = teleskill.Bridge([0.3, 0, 0.4], [1, 0, 0, 0])
    b.set_target([0.35, 0, 0.4], [1, 0, 0, 0])
    with pytest.raises(TeleskillError) as e:
        b.set_target([math.nan, 0, 0.4], [1, 0, 0, 0])
    assert e.value.status == teleskill.lib.TSK_ERR_NON_FINITE
    assert b.rejected == 1
    for _ in range(3000):
        p, *_ = b.step()
    assert np.linalg.norm(p - [0.35, 0, 0.4]) < 1e-6


def test_teleop_laws_equal_eqs_3_18_and_3_19():
    rng = np.random.default_rng(3)
    k, d, xm, xr, vr = (rng.uniform(-1, 1, 6) * s for s in (100, 10, 0.2, 0.2, 0.5))
    np.testing.assert_allclose(teleskill.follower_force(k, d, 0.7, xm, xr, vr), k * (0.7 * xm - xr) - d * vr, rtol=0, atol=1e-13)
    f_e, vm = rng.normal(size=6) * 10, rng.normal(size=6)
    np.testing.assert_allclose(teleskill.leader_feedback(k, d, f_e, vm), k * f_e - d * vm, rtol=0, atol=1e-12)  # restoring: f_e is the environment on the follower
    with pytest.raises(TeleskillError):
        teleskill.follower_force(k, d, 0.7, xm, xr, vr[:5])


def test_spacemouse_dead_band_and_rotation():
    cfg = teleskill.SpaceMouseConfig.default()
    cfg.device_rotation = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=float).ravel(order="F")  # device x → robot y
    sm = teleskill.SpaceMouse([0.4, 0, 0.3], [1, 0, 0, 0], cfg)
    for _ in range(100):
        p, q = sm.update([0.04, 0, 0, 0, 0, 0.25], 0.01)  # x inside the dead-band
    np.testing.assert_allclose(p, [0.4, 0, 0.3], atol=0)
    angle = 0.2 * 0.5 * 1.0  # (0.25 − 0.05)·0.5 rad/s for 1 s about z
    np.testing.assert_allclose(q, [math.cos(angle / 2), 0, 0, math.sin(angle / 2)], atol=1e-12)
    for _ in range(100):
        p, q = sm.update([0.55, 0, 0, 0, 0, 0], 0.01)
    np.testing.assert_allclose(p, [0.4, 0.05, 0.3], atol=1e-12)


def _leader_path(t):
    """A scripted haptic-device operator (leader base, metres): a 4 cm circle in the leader's
    x–y plane over 4 s, with a 0.5 s re-grip (clutch open, hand moved 5 cm back) at t = 2 s."""
    s = min(t / 4.0, 1.0)
    p = np.array([0.04 * math.sin(2 * math.pi * s), 0.04 * (1 - math.cos(2 * math.pi * s)), 0.0])
    engaged = not (2.0 <= t < 2.5)
    if t >= 2.0:
        p = p + np.array([-0.05, 0.0, 0.0]) * min((t - 2.0) / 0.5, 1.0)
    return p, engaged


def test_teleoperated_mujoco_panda_follows_the_mapped_leader(panda):
    """Leader pose → TeleopMapping (base turned 90°, half scale, clutch) → Bridge (targets at
    25 Hz) → configured Controller → MuJoCo. The tip tracks the mapped target, the re-grip does
    not move the robot, and every torque is finite and within the torque and rate limits."""
    m = build_model()
    d = mujoco.MjData(m)
    d.qpos[:7] = Q_READY
    mujoco.mj_forward(m, d)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tsk_tip")
    p0 = d.site_xpos[site].copy()
    q0 = quat_wxyz(d.site_xmat[site].copy())

    cfg = teleskill.ControllerConfig.default(panda)
    cfg.impedance.stiffness = [3000, 3000, 3000, 200, 200, 200]
    cfg.impedance.nominal_inertia = [3, 3, 3, 0.1, 0.1, 0.1]
    cfg.impedance.integral_gain = [20000, 20000, 20000, 500, 500, 500]
    cfg.impedance.integral_limit = [15, 15, 15, 2, 2, 2]
    ctrl = teleskill.Controller(panda, cfg)
    rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    mapping = teleskill.TeleopMapping(rz, 0.5, 1.0, p0, q0)
    bridge = teleskill.Bridge(p0, q0)
    tau_prev = np.zeros(7)
    worst_track, worst_rate = 0.0, 0.0
    engaged_motion = np.zeros(3)  # leader displacement summed over engaged update pairs
    prev_lp, prev_engaged = None, False
    frozen, at_reengage, tip_end_of_grip = None, None, None
    for k in range(6000):
        t = d.time
        if k % 40 == 0:  # the leader's pose reaches the robot at 25 Hz
            lp, engaged = _leader_path(t)
            if engaged and prev_engaged:
                engaged_motion += lp - prev_lp
            target, tq = mapping.update(lp, [1, 0, 0, 0], engaged)
            if not engaged:
                frozen = target.copy()
            elif frozen is not None and at_reengage is None:
                at_reengage = target.copy()
            prev_lp, prev_engaged = lp, engaged
            bridge.set_target(target, tq)
        rp, rq, rv, ra = bridge.step(1e-3)
        out = ctrl.step(time=t, q=d.qpos[:7], dq=d.qvel[:7], target_position=rp, target_orientation=rq,
                        target_velocity=rv, target_acceleration=ra, target_time=t)
        tau = out["tau"]
        assert out["status"] == 0 and np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= TAU_MAX + 1e-9)
        worst_rate = max(worst_rate, float(np.max(np.abs(tau - tau_prev))))
        tau_prev = tau
        d.ctrl[:7] = tau
        mujoco.mj_step(m, d)
        tip = d.site_xpos[site]
        if k >= 300:
            worst_track = max(worst_track, float(np.linalg.norm(tip - rp)))
        if k == 2480:  # end of the re-grip: the robot rests at the frozen target
            tip_end_of_grip = tip.copy()
    final = d.site_xpos[site].copy()
    expected = p0 + 0.5 * rz @ engaged_motion
    print(f"teleop MuJoCo: tip vs reference {worst_track * 1e3:.2f} mm, at re-grip {np.linalg.norm(tip_end_of_grip - frozen) * 1e3:.3f} mm "
          f"from the frozen target, final {np.linalg.norm(final - expected) * 1e3:.3f} mm, max |Δτ| {worst_rate:.3f} N·m")
    assert worst_rate <= 0.9 + 1e-9
    assert worst_track < 3e-3
    assert np.linalg.norm(at_reengage - frozen) < 1e-12  # re-indexing: no jump
    assert np.linalg.norm(tip_end_of_grip - frozen) < 1e-3  # the hand's 5 cm move back did not reach the robot
    assert np.linalg.norm(engaged_motion) > 0.02  # the operator did move
    assert np.linalg.norm(target - expected) < 1e-12
    assert np.linalg.norm(final - expected) < 1e-3


def test_load_on_the_controller_and_simulator_copies(panda):
    """Controller and simulator copy the model: a load reaches them through their own
    set_load. With gravity compensation the controller's torque at rest changes by the g(q)
    change a loaded model predicts; a loaded simulated arm (its firmware compensating the load)
    stays put."""
    cfg = teleskill.ControllerConfig.default(panda)
    cfg.gravity_compensation = True
    cfg.safety.tau_rate_max = 100.0
    ctrl = teleskill.Controller(panda, cfg)
    out = ctrl.step(q=Q_READY, target_orientation=[1, 0, 0, 0])
    rest = dict(q=Q_READY, target_position=out["position"], target_orientation=out["orientation"])
    tau0 = ctrl.step(**rest)["tau"]
    com, inertia = [0.01, 0.0, 0.04], np.diag([1e-3, 2e-3, 1e-3])
    ctrl.set_load(1.5, com, inertia)
    tau1 = ctrl.step(**rest)["tau"]
    loaded = teleskill.Model.panda()
    dyn = teleskill.Dynamics(loaded)
    dyn.pipeline(Q_READY, np.zeros(7))
    g0 = dyn.gravity
    loaded.set_load(1.5, com, inertia)
    dyn.pipeline(Q_READY, np.zeros(7))
    np.testing.assert_allclose(tau1 - tau0, dyn.gravity - g0, rtol=0, atol=1e-9)
    assert np.max(np.abs(dyn.gravity - g0)) > 1.0
    with pytest.raises(TeleskillError):
        ctrl.set_load(-1.0, com, inertia)

    sim = teleskill.Simulator(panda, Q_READY)
    sim.set_load(1.5, com, inertia)
    for _ in range(200):
        sim.step(np.zeros(7))
    q, dq, t, w = sim.state()
    assert np.max(np.abs(q - Q_READY)) < 1e-6


def test_matrix_fields_take_a_3x3_array_as_is_and_integers_are_range_checked(panda):
    """A 3×3 NumPy rotation assigned to a column-major struct field is stored as itself (not
    transposed), and an integer out of the C field's range raises before anything is written."""
    r = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    cfg = teleskill.ControllerConfig.default(panda)
    cfg.impedance.task_rotation = r
    np.testing.assert_array_equal(cfg.impedance.task_rotation.reshape(3, 3, order="F"), r)
    mc = teleskill.SpaceMouseConfig.default()
    mc.device_rotation = r  # device x → robot y
    sm = teleskill.SpaceMouse([0, 0, 0], [1, 0, 0, 0], mc)
    p, _ = sm.update([1.05, 0, 0, 0, 0, 0], 1.0)
    np.testing.assert_allclose(p, [0.0, 0.1, 0.0], atol=1e-15)
    ctrl = teleskill.Controller(panda)
    with pytest.raises(TeleskillError):
        ctrl.step(q=Q_READY, target_orientation=[1, 0, 0, 0], mode=2**40)
    out = ctrl.step(q=Q_READY, target_orientation=[1, 0, 0, 0])
    assert out["status"] == 0

"""Skills online (issue 16) through Python, against the generating truth:

- a force skill drives the hybrid controller's desired wrench through `WrenchDrive.step(controller)`
  (one call per period) while the built-in simulated Panda presses on a plane: the contact force
  follows the generating profile;
- the thesis' multi-pass human correction with H applied online (`OnlineCorrection`): a simulated
  operator wants a 3 cm bump; the correction shrinks pass by pass and H alone then follows the
  intended path; the folded skill reproduces it.
"""
import math

import numpy as np
import pytest

import teleskill
from teleskill.skills import Dmp, OnlineCorrection, Skill, WrenchDrive

Q_READY = [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]
DT = 1e-3


def profile(t):
    """Desired wrench z [N] (negative = pressing down): 3 → 12 N with a 1.5 N ripple → 5 N over 4 s."""
    up = 1 / (1 + np.exp(-(t - 0.8) * 6))
    down = 1 / (1 + np.exp(-(t - 3.0) * 6))
    return -(3 + 9 * up * (1 - down) + 2 * down + 1.5 * np.sin(2 * np.pi * 0.8 * t) * up * (1 - down))


def min_jerk(s):
    s = np.clip(s, 0, 1)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def test_force_skill_drives_the_hybrid_controller_pressing_in_the_simulator():
    model = teleskill.Model.panda()
    cfg = teleskill.ControllerConfig.default(model)
    cfg.hybrid.position_axes = [True, True, False, True, True, True]
    ctrl = teleskill.Controller(model, cfg)
    t_demo = np.arange(4001) * DT
    with pytest.raises(teleskill.TeleskillError):
        WrenchDrive(profile(t_demo), DT, axes=[1], position_axes=cfg.hybrid.position_axes)
    drive = WrenchDrive(profile(t_demo), DT, axes=[2], position_axes=[True, True, False, True, True, True])
    q0 = np.array(Q_READY)
    tip0 = teleskill.Simulator(model, q0).tip_pose()
    p0, z_plane = tip0[:3, 3].copy(), tip0[2, 3] - 0.01
    sim = teleskill.Simulator(model, q0, plane_z=z_plane)
    # Target orientation: the start tip orientation (w, x, y, z) from the rotation matrix.
    r = tip0[:3, :3]
    w = math.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = math.copysign(math.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2, r[2, 1] - r[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2, r[0, 2] - r[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2, r[1, 0] - r[0, 1])
    out = ctrl.new_output()

    def tick(**fields):
        q, dq, t, wrench = sim.state()
        ctrl.step(out, time=t, q=q, dq=dq, wrench_ext=wrench, target_time=t, **fields)
        sim.step(out.tau)
        return t

    ctrl.step(out, target_orientation=[w, x, y, z], q=q0, dq=np.zeros(7))
    for k in range(1500):  # impedance approach to 1 mm below the plane
        s = min_jerk(k * DT / 1.0)
        tick(target_position=p0 + np.array([0, 0, -0.011]) * s)
    ctrl.step(out, mode=1, desired_wrench=[0, 0, profile(0.0), 0, 0, 0])
    for _ in range(800):
        tick()
    errs, cmd = [], []
    for k in range(4500):
        drive.step(ctrl)  # the one call: the force DMP writes the controller's desired wrench
        t = (k + 1) * DT
        cmd.append(abs(ctrl.input.desired_wrench[2] - profile(min(t, 4.0))))
        assert ctrl.input.desired_wrench[0] == 0 and ctrl.input.desired_wrench[1] == 0
        tick()
        if t > 0.2:
            applied = -sim.state()[3][2]  # what the robot applies = −(environment on the robot)
            errs.append(abs(applied - profile(min(t, 4.0))))
    print(f"force skill → hybrid (Python): command max {max(cmd):.3f} N, contact vs profile mean {np.mean(errs):.3f} N, max {max(errs):.3f} N")
    assert max(cmd) < 0.1
    assert np.mean(errs) < 0.5 and max(errs) < 1.5


def reach_demo():
    t = np.arange(2001) * DT
    s = min_jerk(t / 2.0)
    a, b = np.array([0.4, -0.2, 0.2]), np.array([0.6, 0.1, 0.25])
    p = a + (b - a) * s[:, None] + np.array([0, 0, 0.05]) * np.sin(np.pi * s)[:, None]
    half = 0.5 * 0.6 * s
    q = np.stack([np.cos(half), 0 * s, 0 * s, np.sin(half)], axis=1)
    return np.hstack([t[:, None], p, q])


def bump(t):
    """Intended offset Δ_z [m]: 3 cm sin² bump over 0.5–1.5 s."""
    return np.where((t >= 0.5) & (t < 1.5), 0.03 * np.sin(np.pi * (t - 0.5)) ** 2, 0.0)


def test_multi_pass_online_correction_converges_and_folds():
    skill = Skill.fit(reach_demo())
    alpha_z = skill.info["alpha_z"]
    steps = 2500
    nominal = Dmp(skill)
    path = nominal.rollout(steps)[:, :3]
    t = (np.arange(steps) + 1) * DT
    intended = path + np.stack([0 * t, 0 * t, bump(t)], axis=1)
    k_c, b_c = 400.0, 40.0
    oc = OnlineCorrection(mask=[False, False, True, False, False, False], stiffness=k_c, damping=b_c)
    residual = []
    for _ in range(6):
        dmp = Dmp(skill)
        last_r = intended[0] - dmp.pose[:3]
        peak = 0.0
        for k in range(steps):
            s, tau = dmp.canonical_time, dmp.tau
            dmp.step(coupling=oc.coupling(s))
            r = intended[k] - dmp.pose[:3]
            u = np.zeros(6)
            u[2] = k_c * r[2] + b_c * (r[2] - last_r[2]) / DT
            last_r = r
            dy = oc.step(u, s, tau, alpha_z, DT)
            peak = max(peak, abs(dy[2]))
        oc.end_pass()
        residual.append(peak)
    dmp = Dmp(skill)
    h_only = 0.0
    for k in range(steps):
        dmp.step(coupling=oc.coupling(dmp.canonical_time))
        h_only = max(h_only, np.linalg.norm(dmp.pose[:3] - intended[k]))
    info = oc.info
    print(f"multi-pass (Python): operator correction per pass [mm] {[round(v * 1e3, 2) for v in residual]}, "
          f"H alone {h_only * 1e3:.3f} mm, {info['applied_fields']} fields")
    assert residual[0] > 0.02
    assert residual[1] < 0.2 * residual[0] and residual[2] < 0.5 * residual[1]  # shrinks pass by pass
    assert all(r < 0.02 * residual[0] for r in residual[3:])  # and stays small
    assert h_only < 1.5e-3
    assert info["passes"] == 6 and info["refused"] == 0 and 0 < info["applied_fields"] <= 64
    corrected = oc.fold(skill, "reach_corrected")
    replay = Dmp(corrected).rollout(steps)[:, :3]
    folded = np.max(np.linalg.norm(replay - intended, axis=1))
    print(f"folded skill vs intended: {folded * 1e3:.3f} mm")
    assert folded < 2e-3
    # Autonomous mode: H = 0.
    oc.active = False
    assert not oc.active and np.all(oc.coupling(0.5) == 0)
    with pytest.raises(teleskill.TeleskillError):
        oc.coupling(float("nan"))
    with pytest.raises(teleskill.TeleskillError):
        OnlineCorrection(max_fields=0)

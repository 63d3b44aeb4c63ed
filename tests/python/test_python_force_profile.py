"""A learned force profile executed by the hybrid controller on MuJoCo's Panda, all through the
Python bindings: a demonstrated contact-force profile (the kind an ultrasound or dough-rolling
demonstration records) is learned as a force DMP (`ForceSkill`), rolled out at 1 kHz
(`ForceDmp`) and fed to the hybrid force/position controller as its desired normal force while
robosuite's Panda presses on a table in MuJoCo. The measured contact force follows the
profile; the in-plane position holds."""
import math

import mujoco
import numpy as np

import teleskill

from test_control_mujoco import Q_READY, build_model, quat_wxyz

DT = 1e-3


def smooth(s):
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def demo_profile(t):
    """Normal force [N]: 2 → 8 N by 1 s, hold, up to 12 N by 2.5 s, hold, back to 8 N by 3.7 s."""
    f = 2.0 + 6.0 * smooth(t / 1.0)
    f += 4.0 * smooth((t - 2.0) / 0.5)
    f -= 4.0 * smooth((t - 3.2) / 0.5)
    return f


def contact_force_z(m, d, tool):
    """Vertical force the table applies to the tool [N] (sum over the tool's contacts)."""
    total = 0.0
    buf = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        if tool not in (c.geom1, c.geom2):
            continue
        mujoco.mj_contactForce(m, d, i, buf)
        fw = c.frame.reshape(3, 3).T @ buf[:3]
        total += (fw if c.geom2 == tool else -fw)[2]
    return total


def test_learned_force_profile_tracked_by_the_hybrid_controller_in_mujoco():
    # learn the profile (100 Hz demonstration over 4 s) and check the rollout reproduces it
    t_demo = np.arange(0.0, 4.0 + 1e-9, 0.01)
    samples = np.array([demo_profile(t) for t in t_demo])
    skill = teleskill.ForceSkill.fit(samples, 0.01, n_basis=60)
    dmp = teleskill.ForceDmp(skill, dt=DT)
    dmp.reset([samples[0]], [samples[-1]])
    ref = dmp.rollout(4000)[:, 0]
    fit_err = np.max(np.abs(ref - [demo_profile((k + 1) * DT) for k in range(4000)]))
    assert fit_err < 0.3, fit_err

    # MuJoCo Panda, tool sphere 1 cm above a table; impedance approach to light contact
    m0 = build_model()
    d0 = mujoco.MjData(m0)
    d0.qpos[:7] = Q_READY
    mujoco.mj_forward(m0, d0)
    tool0 = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_GEOM, "tool")
    z_plane = d0.geom_xpos[tool0][2] - 0.02
    m = build_model(z_plane)
    d = mujoco.MjData(m)
    d.qpos[:7] = Q_READY
    mujoco.mj_forward(m, d)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tsk_tip")
    tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "tool")

    panda = teleskill.Model.panda()
    cfg = teleskill.ControllerConfig.default(panda)
    cfg.impedance.stiffness = [3000, 3000, 3000, 200, 200, 200]
    cfg.impedance.nominal_inertia = [3, 3, 3, 0.1, 0.1, 0.1]
    cfg.hybrid.position_axes = [True, True, False, True, True, True]
    ctrl = teleskill.Controller(panda, cfg)
    p0 = d.site_xpos[site].copy()
    q0 = quat_wxyz(d.site_xmat[site].copy())
    bridge = teleskill.Bridge(p0, q0)
    goal = p0 + [0.0, 0.0, -0.0105]
    bridge.set_target(goal, q0)

    def step(**extra):
        rp, rq, rv, ra = bridge.step(DT)
        t = d.time
        out = ctrl.step(time=t, q=d.qpos[:7], dq=d.qvel[:7], wrench_ext=[0, 0, contact_force_z(m, d, tool), 0, 0, 0],
                        target_position=rp, target_orientation=rq, target_velocity=rv, target_acceleration=ra,
                        target_time=t, **extra)
        assert out["status"] == 0 and np.all(np.isfinite(out["tau"]))
        d.ctrl[:7] = out["tau"]
        mujoco.mj_step(m, d)
        return out

    for _ in range(1500):
        step()
    f_before = contact_force_z(m, d, tool)
    assert f_before > 0.5, f_before

    # hybrid: the rolled-out profile is the desired normal force (the robot pushes down)
    dmp.reset([samples[0]], [samples[-1]])
    desired, measured = [], []
    for k in range(4000):
        f_d = float(dmp.step()[0])
        out = step(mode=1, desired_wrench=[0, 0, -f_d, 0, 0, 0])
        desired.append(f_d)
        measured.append(contact_force_z(m, d, tool))
    desired, measured = np.array(desired), np.array(measured)
    tail = slice(800, None)  # after the 0.5 s mode blend and the first ramp's start
    err = measured[tail] - desired[tail]
    rms, worst = float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))
    in_plane = float(np.hypot(out["pose_error"][0], out["pose_error"][1]))
    print(f"force profile in MuJoCo: DMP fit {fit_err:.3f} N, tracking RMS {rms:.3f} N, max {worst:.3f} N, "
          f"in-plane error {in_plane * 1e3:.2f} mm")
    assert rms < 0.1
    assert worst < 0.5
    assert in_plane < 2e-3
    # it really followed the profile's steps, not a constant
    assert measured[2300:2400].mean() - measured[1500:1600].mean() > 3.0

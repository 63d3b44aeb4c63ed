"""Closed loop: the Rust controller (`teleskill control serve`, lock-step JSON lines) drives
MuJoCo's simulation of robosuite's Panda model (torque `motor` actuators).

The MuJoCo model's inertias differ from teleskill's built-in Panda (robosuite uses rough
diagonal inertias and other masses): the controller runs on a mismatched model, which is the
point. MuJoCo gets gravity compensation from its own model (`body_gravcomp`), as a Franka's
firmware adds gravity itself, so the controller sends torques without gravity.

Targets (issue 3): 0.3 m min-jerk reach and a back-and-forth stroke with position error
< 2 mm and orientation error < 0.01 rad; 10 N on a plane with steady error < 0.5 N and
overshoot < 2 N; null-space centring with end-effector motion < 0.5 mm.
"""
import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import mujoco

from conftest import REPO, WORK, teleskill_bin

ROBOSUITE = "robosuite==1.5.2"
PANDA_DIR = "robosuite/models/assets/robots/panda/"
Q_READY = [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]
DT = 1e-3


def robosuite_panda_dir() -> Path:
    """Unzips robot.xml and the collision meshes of robosuite's Panda from its wheel (cached
    under tests/.work; downloaded with pip when missing)."""
    out = WORK / "robosuite_panda"
    xml = out / PANDA_DIR / "robot.xml"
    if xml.exists():
        return xml.parent
    wheels = WORK / "wheels"
    found = sorted(wheels.glob("robosuite-*.whl")) if wheels.exists() else []
    if not found:
        subprocess.run([sys.executable, "-m", "pip", "download", "-q", ROBOSUITE, "--no-deps", "-d", str(wheels)], check=True)
        found = sorted(wheels.glob("robosuite-*.whl"))
    with zipfile.ZipFile(found[-1]) as z:
        for name in z.namelist():
            if name == PANDA_DIR + "robot.xml" or (name.startswith(PANDA_DIR + "meshes/") and name.endswith(".stl")):
                z.extract(name, out)
    return xml.parent


def build_model(plane_z=None, gravcomp=True):
    """robosuite Panda without visual meshes, 1 ms step, gravity compensated by MuJoCo itself
    (`gravcomp`; False: the controller's own g(q) must hold it, see
    test_control_mujoco_realistic.py), a site at teleskill's tip (panda_link8 = 0.107 m along
    link7 z), and optionally a box whose top is at `plane_z` touched by a 1 cm sphere 2 cm below
    the flange."""
    d = robosuite_panda_dir()
    lines = [l for l in (d / "robot.xml").read_text().splitlines() if "_vis" not in l]
    xml = "\n".join(lines)
    xml = xml.replace('<compiler angle="radian"/>', f'<compiler angle="radian" meshdir="{d}"/>\n  <option timestep="{DT}"/>')
    tool = ('<site name="tsk_tip" pos="0 0 0.107" size="0.005"/>\n'
            '<geom name="tool" type="sphere" size="0.01" pos="0 0 0.127" contype="2" conaffinity="2" '
            'friction="0.3 0.005 0.0001" solref="0.004 1" mass="0.001"/>')
    anchor = '<geom type="mesh" group="0" mesh="link7" name="link7_collision"/>'
    assert anchor in xml, "robosuite robot.xml changed: link7 collision geom not found"
    xml = xml.replace(anchor, anchor + "\n" + tool)
    # gravity compensation by MuJoCo's own model (set before compiling: MuJoCo counts
    # gravcomp bodies at compile time)
    if gravcomp:
        xml = xml.replace("<body ", '<body gravcomp="1" ')
    if plane_z is not None:
        box = (f'<geom name="table" type="box" pos="0.3 0 {plane_z - 0.05}" size="0.4 0.4 0.05" '
               'contype="2" conaffinity="2" friction="0.3 0.005 0.0001" solref="0.004 1"/>')
        xml = xml.replace("</worldbody>", box + "\n</worldbody>")
    m = mujoco.MjModel.from_xml_string(xml)
    for g in range(m.ngeom):  # only tool ↔ table collide
        if m.geom_contype[g] != 2:
            m.geom_contype[g] = 0
            m.geom_conaffinity[g] = 0
    return m


class Server:
    """`teleskill control serve` in lock step."""

    def __init__(self, tmp_path, config):
        cfg = tmp_path / "control.json"
        cfg.write_text(json.dumps(config))
        self.p = subprocess.Popen([teleskill_bin(), "control", "serve", "--config", str(cfg)],
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, bufsize=1)

    def step(self, msg):
        self.p.stdin.write(json.dumps(msg) + "\n")
        self.p.stdin.flush()
        line = self.p.stdout.readline()
        if not line:
            raise AssertionError("server died: " + self.p.stderr.read())
        return json.loads(line)

    def close(self):
        self.p.stdin.close()
        assert self.p.wait(timeout=10) == 0, self.p.stderr.read()


class Rig:
    def __init__(self, tmp_path, config, plane_z=None, q0=Q_READY):
        self.m = build_model(plane_z)
        self.d = mujoco.MjData(self.m)
        self.d.qpos[:7] = q0
        mujoco.mj_forward(self.m, self.d)
        self.site = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_SITE, "tsk_tip")
        self.tool = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_GEOM, "tool")
        self.srv = Server(tmp_path, config)
        self.last = None
        self.max_rate = 0.0
        self.tau = np.zeros(7)

    def tip(self):
        p = self.d.site_xpos[self.site].copy()
        r = self.d.site_xmat[self.site].reshape(3, 3).copy()
        return p, r

    def contact_wrench(self):
        """Wrench the table applies to the tool, base axes, about the tip site [N, N·m]."""
        f = np.zeros(3)
        m = np.zeros(3)
        p_tip = self.d.site_xpos[self.site]
        buf = np.zeros(6)
        for i in range(self.d.ncon):
            c = self.d.contact[i]
            if self.tool not in (c.geom1, c.geom2):
                continue
            mujoco.mj_contactForce(self.m, self.d, i, buf)
            frame = c.frame.reshape(3, 3)
            fw = frame.T @ buf[:3]  # force on geom2 by geom1, in world axes (MuJoCo convention: on geom1 is −)
            on_tool = fw if c.geom2 == self.tool else -fw
            f += on_tool
            m += np.cross(c.pos - p_tip, on_tool)
        return np.concatenate([f, m])

    def step(self, **fields):
        msg = {"time": self.d.time, "q": self.d.qpos[:7].tolist(), "dq": self.d.qvel[:7].tolist(),
               "wrench_ext": self.contact_wrench().tolist()}
        msg.update(fields)
        out = self.srv.step(msg)
        tau = np.array(out["tau"])
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= np.array([87, 87, 87, 87, 12, 12, 12]) + 1e-9)
        self.max_rate = max(self.max_rate, float(np.max(np.abs(tau - self.tau))))
        assert self.max_rate <= 0.9 + 1e-9
        self.tau = tau
        self.d.ctrl[:7] = tau
        mujoco.mj_step(self.m, self.d)
        self.last = out
        return out


def quat_wxyz(r):
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, r.reshape(-1))
    return q


def rot_angle(r_a, r_b):
    c = (np.trace(r_a.T @ r_b) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))


def min_jerk(t, t_end):
    if t >= t_end:
        return 1.0, 0.0, 0.0
    x = max(t / t_end, 0.0)
    return (x**3 * (10 - 15 * x + 6 * x * x), 30 * x * x * (1 - x) ** 2 / t_end, 60 * x * (1 - x) * (1 - 2 * x) / t_end**2)


# the tsk_controller_config schema (ControllerConfig.to_dict()), as `control serve --config` reads it
IMPEDANCE = {"stiffness": [3000, 3000, 3000, 200, 200, 200], "damping_ratio": [1, 1, 1, 1, 1, 1],
             "nominal_inertia": [3, 3, 3, 0.1, 0.1, 0.1],
             "integral_gain": [20000, 20000, 20000, 500, 500, 500], "integral_limit": [15, 15, 15, 2, 2, 2]}
CONFIG = {"impedance": IMPEDANCE}


def target_msg(p, q, v=None, a=None):
    """The target fields of a serve line (tsk_control_input names); velocity and acceleration
    feed-forward 0 unless given."""
    return {"target_position": list(p), "target_orientation": list(q),
            "target_velocity": (list(v) if v is not None else [0.0] * 3) + [0.0, 0.0, 0.0],
            "target_acceleration": (list(a) if a is not None else [0.0] * 3) + [0.0, 0.0, 0.0]}


def test_kinematics_agree_with_mujoco_at_start(tmp_path):
    rig = Rig(tmp_path, CONFIG)
    out = rig.step()
    p, r = rig.tip()
    err = np.linalg.norm(np.array(out["position"]) - p)
    print(f"teleskill FK vs MuJoCo site: {err * 1e3:.4f} mm")
    assert err < 0.5e-3
    rig.srv.close()


def track(rig, ref, duration):
    """Runs `ref(t) -> (p, v, a)` with fixed orientation; returns max errors (m, rad)."""
    p0, r0 = rig.tip()
    q0 = quat_wxyz(r0)
    max_e = max_o = 0.0
    n = int(round(duration / DT))
    for _ in range(n):
        p, v, a = ref(rig.d.time)
        rig.step(**target_msg(p0 + p, q0, v, a))
        pn, _, _ = ref(rig.d.time)
        pm, rm = rig.tip()
        max_e = max(max_e, float(np.linalg.norm(pm - (p0 + pn))))
        max_o = max(max_o, rot_angle(r0, rm))
    return max_e, max_o


def test_mujoco_min_jerk_reach_03m(tmp_path):
    rig = Rig(tmp_path, CONFIG)
    delta = np.array([0.0, 0.3, -0.05])
    delta *= 0.3 / np.linalg.norm(delta)

    def ref(t):
        s, ds, dds = min_jerk(t, 2.0)
        return delta * s, delta * ds, delta * dds

    max_e, max_o = track(rig, ref, 2.5)
    c = rig.last["counters"]
    print(f"MuJoCo reach 0.3 m: max position error {max_e * 1e3:.3f} mm, orientation {max_o:.5f} rad, "
          f"rate-limited {c['rate_limited']}, max Δτ {rig.max_rate:.3f}")
    assert max_e < 2e-3
    assert max_o < 0.01
    assert rig.last["status_name"] == "working"
    rig.srv.close()


def test_mujoco_rolling_stroke(tmp_path):
    rig = Rig(tmp_path, CONFIG)
    stroke = np.array([0.2, 0.0, 0.0])
    half = 1.0

    def ref(t):
        k = int(t // half)
        s, ds, dds = min_jerk(t - k * half, half)
        if k % 2 == 1:
            s, ds, dds = 1 - s, -ds, -dds
        return stroke * s, stroke * ds, stroke * dds

    max_e, max_o = track(rig, ref, 4.0)
    print(f"MuJoCo stroke ±0.2 m ×2: max position error {max_e * 1e3:.3f} mm, orientation {max_o:.5f} rad")
    assert max_e < 2e-3
    assert max_o < 0.01
    rig.srv.close()


def press(tmp_path, force):
    """Impedance approach to light contact with a plane 1 cm below the tool, then a switch
    (blend) to hybrid force control pressing `force` N; returns (rig, contact-force trace after
    the switch, contact force before it, hold target)."""
    m0 = build_model()
    d0 = mujoco.MjData(m0)
    d0.qpos[:7] = Q_READY
    mujoco.mj_forward(m0, d0)
    tool = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_GEOM, "tool")
    z_plane = d0.geom_xpos[tool][2] - 0.01 - 0.01  # 1 cm gap below the sphere
    # no integral action during the approach (it would keep pushing into the plane)
    cfg = dict(CONFIG, impedance=dict(IMPEDANCE, integral_gain=[0.0] * 6), hybrid={"position_axes": [True, True, False, True, True, True],
                                                       "force_p": [0.3] * 6, "force_i": [8.0] * 6,
                                                       "force_damping": [60, 60, 60, 3, 3, 3]})
    rig = Rig(tmp_path, cfg, plane_z=z_plane)
    p0, r0 = rig.tip()
    q0 = quat_wxyz(r0)
    delta = np.array([0.0, 0.0, -0.0105])
    for _ in range(1500):
        s, ds, dds = min_jerk(rig.d.time, 1.0)
        rig.step(**target_msg(p0 + delta * s, q0, delta * ds, delta * dds))
    f_before = rig.contact_wrench()[2]
    assert f_before > 0.5, f"no contact before the switch: {f_before}"
    hold = target_msg(p0 + delta, q0)
    forces = []
    for k in range(3000):
        fields = dict(hold)
        if k == 0:
            fields.update(mode=1, desired_wrench=[0, 0, -float(force), 0, 0, 0])
        rig.step(**fields)
        forces.append(rig.contact_wrench()[2])
    return rig, np.array(forces), f_before, hold


def test_mujoco_force_10n_on_plane(tmp_path):
    rig, forces, f_before, _ = press(tmp_path, 10.0)
    overshoot = forces.max() - 10.0
    steady = float(np.mean(np.abs(forces[-1000:] - 10.0)))
    print(f"MuJoCo 10 N: contact before switch {f_before:.2f} N, overshoot {overshoot:.3f} N, "
          f"steady |error| {steady:.2e} N, max Δτ {rig.max_rate:.3f}")
    assert overshoot < 2.0
    assert steady < 0.5
    assert abs(rig.last["pose_error"][0]) < 2e-3 and abs(rig.last["pose_error"][1]) < 2e-3
    assert rig.last["counters"]["rate_limited"] == 0
    rig.srv.close()


def test_mujoco_stop_and_switch_while_pressing_35n(tmp_path):
    for action in ("stop", "switch"):
        rig, forces, _, hold = press(tmp_path, 35.0)
        assert abs(forces[-1] - 35.0) < 0.5, forces[-1]
        limited = rig.last["counters"]["rate_limited"]
        prev = forces[-1]
        max_df = 0.0
        for k in range(1200):
            fields = dict(hold)
            if k == 0:
                fields.update({"stop": True} if action == "stop" else {"mode": 0})
            out = rig.step(**fields)
            f = rig.contact_wrench()[2]
            max_df = max(max_df, abs(f - prev))
            prev = f
        print(f"MuJoCo 35 N {action}: final force {prev:.2f} N, max force change {max_df:.3f} N/tick, "
              f"status {out['status_name']}, max Δτ {rig.max_rate:.3f}")
        assert out["counters"]["rate_limited"] == limited, "the ramp/blend itself must not need the rate limiter"
        assert max_df < 0.5
        if action == "stop":
            assert out["status_name"] == "stopped" and prev < 3.0
        else:
            assert out["status_name"] == "working" and out["blend"] == 1.0 and prev < 10.0
        rig.srv.close()


def test_mujoco_nullspace_centring(tmp_path):
    q0 = [0.0, -0.785, 1.5, -2.356, 0.0, 1.571, 0.785]
    lo = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    hi = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])

    def cost(q):  # thesis eq 7.13
        return -0.5 * float(np.sum(((np.asarray(q) - (lo + hi) / 2) / (hi - lo)) ** 2))

    cfg = dict(CONFIG, nullspace={"centring_gain": 30.0, "damping": 3.0})
    rig = Rig(tmp_path, cfg, q0=q0)
    p0, r0 = rig.tip()
    qt = quat_wxyz(r0)
    max_dp = 0.0
    for _ in range(4000):
        rig.step(**target_msg(p0, qt))
        max_dp = max(max_dp, float(np.linalg.norm(rig.tip()[0] - p0)))
    q1 = rig.d.qpos[:7].copy()
    print(f"MuJoCo centring: Q {cost(q0):.4f} → {cost(q1):.4f}, |Δq| {np.linalg.norm(q1 - q0):.3f} rad, "
          f"max EE motion {max_dp * 1e3:.4f} mm, orientation {rot_angle(r0, rig.tip()[1]):.5f} rad")
    assert cost(q1) > cost(q0) + 0.005
    assert max_dp < 0.5e-3
    rig.srv.close()


def test_mujoco_faults_over_the_pipe(tmp_path):
    """NaN (JSON null) in the state, a 1000 N wrench sample, then a stale target: torques stay
    finite and bounded, the status says why."""
    rig = Rig(tmp_path, CONFIG)
    p0, r0 = rig.tip()
    qt = quat_wxyz(r0)
    for _ in range(200):
        rig.step(**target_msg(p0, qt))
    q = rig.d.qpos[:7].tolist()
    q[2] = None
    out = rig.srv.step({"time": rig.d.time, "q": q, "dq": rig.d.qvel[:7].tolist(), **target_msg(p0, qt)})
    assert out["status_name"] == "non_finite" and all(math.isfinite(x) for x in out["tau"])
    assert out["counters"]["non_finite"] == 1
    # stale: stop re-sending the target
    statuses = [rig.step()["status_name"] for _ in range(300)]
    assert statuses[0] == "working" and statuses[-1] == "holding"
    assert 95 <= statuses.index("holding") <= 105
    out = rig.step(**target_msg(p0, qt), wrench_ext=[0, 0, -1000.0, 0, 0, 0])
    assert out["status_name"] == "compliant_stop"
    for _ in range(600):
        out = rig.step(**target_msg(p0, qt))
    assert out["status_name"] == "stopped"
    drift = float(np.linalg.norm(rig.tip()[0] - p0))
    print(f"MuJoCo faults: counters {out['counters']}, drift {drift * 1e3:.3f} mm")
    assert drift < 3e-3
    rig.srv.close()

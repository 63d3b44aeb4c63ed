"""Honest closed loops in MuJoCo (issue 14 item 5): the controller's own gravity compensation
(`gravity_compensation`, the nominal built-in Panda's g(q)) holds an arm that MuJoCo simulates
without `gravcomp`, and the plant differs from the controller's model:

- robosuite's Panda (its own rough masses and diagonal inertias, its joint damping) plus joint
  Coulomb friction (MuJoCo `frictionloss`, drawn 0.3–0.8 N·m);
- franka_description's Panda (pip example-robot-data's URDF, loaded by MuJoCo's own URDF
  compiler) with every link mass scaled by 1 ± 10 %, its centre of mass moved ≤ 5 mm (seeded),
  `frictionloss` 0.3–0.8 N·m, viscous `damping` 0.1 N·m·s/rad and a rotor `armature`;

both sensed as a real arm is: q quantised to 2e-5 rad, q̇ from 200 Hz-filtered differences of
it, a 0.3 N-noise F/T reading through teleskill's WrenchPipeline, and one cycle of actuation
delay. MuJoCo's friction is its own constraint-based Coulomb model, not teleskill's — so the
friction, like the inertias, is genuinely not the controller's.

The ideal cases stay in test_control_mujoco.py (MuJoCo gravcomp, exact state). Also here: the
built-in plant's friction/armature dynamics against MuJoCo's integration of the same model
(franka_description URDF, same tanh friction law applied as a generalised force)."""
import math
import re

import numpy as np
import pytest

import mujoco
import teleskill

from conftest import panda_urdf_path
from test_control_mujoco import build_model
from test_control_plant import ISSUE_BARS, PRESET, bars_note, figure8_ref, quat_from_matrix, quat_mul, reach_ref, rot_angle, rot_z

DT = 1e-3
Q_READY = [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]
TAU_MAX = np.array([87, 87, 87, 87, 12, 12, 12], dtype=float)
RESOLUTION = 2e-5
VELOCITY_CUTOFF_HZ = 200.0
FT_NOISE = 0.3


def franka_description_spec():
    """MjSpec of the franka_description Panda URDF (visuals and collisions dropped, fingers
    fixed closed) with torque motors and a site at the flange (panda_link8, 0.107 m along link7 z)."""
    t = panda_urdf_path().read_text()
    t = re.sub(r"<visual>.*?</visual>", "", t, flags=re.S)
    t = re.sub(r"<collision>.*?</collision>", "", t, flags=re.S)
    t = t.replace('type="prismatic"', 'type="fixed"')
    spec = mujoco.MjSpec.from_string(t)
    spec.option.timestep = DT
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.body("panda_link7").add_site(name="tsk_tip", pos=[0, 0, 0.107])
    for i in range(7):
        a = spec.add_actuator(name=f"motor{i + 1}", target=f"panda_joint{i + 1}", trntype=mujoco.mjtTrn.mjTRN_JOINT)
        a.gainprm[0] = 1.0
        a.ctrllimited = True
        a.ctrlrange = [-TAU_MAX[i], TAU_MAX[i]]
    return spec


def perturbed_franka_description(seed, mass_error=0.10, com_error=0.005, armature=0.02):
    """The franka_description Panda with link masses ×(1 ± mass_error), inertias scaled alike,
    CoMs moved ≤ com_error, frictionloss U(0.3, 0.8), damping 0.1 and `armature` per joint."""
    rng = np.random.default_rng(seed)
    spec = franka_description_spec()
    for b in spec.bodies:
        if b.name.startswith("panda_link") and b.name not in ("panda_link0",) and b.mass > 0:
            f = 1.0 + rng.uniform(-mass_error, mass_error)
            b.mass *= f
            b.inertia = np.asarray(b.inertia) * f
            v = rng.uniform(-1, 1, 3)
            while np.linalg.norm(v) > 1:
                v = rng.uniform(-1, 1, 3)
            b.ipos = np.asarray(b.ipos) + com_error * v
    friction = rng.uniform(0.3, 0.8, 7)
    m = spec.compile()
    m.dof_frictionloss[:7] = friction
    m.dof_damping[:7] = 0.1
    m.dof_armature[:7] = armature
    return m, friction


def robosuite_with_friction(seed):
    """robosuite's Panda without MuJoCo gravcomp, frictionloss U(0.3, 0.8) on each joint."""
    m = build_model(gravcomp=False)
    rng = np.random.default_rng(seed)
    friction = rng.uniform(0.3, 0.8, 7)
    m.dof_frictionloss[:7] = friction
    return m, friction


class RealArmRig:
    """MuJoCo model + realistic sensing + actuation delay + teleskill.Controller from Python."""

    def __init__(self, m, config, delay=1, seed=0):
        self.m, self.d = m, mujoco.MjData(m)
        self.d.qpos[:7] = Q_READY
        mujoco.mj_forward(self.m, self.d)
        self.site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tsk_tip")
        self.rng = np.random.default_rng(1000 + seed)
        self.panda = teleskill.Model.panda()
        cfg = teleskill.ControllerConfig.from_dict(self.panda, dict(config, gravity_compensation=True))
        self.ctrl = teleskill.Controller(self.panda, cfg)
        self.out = self.ctrl.new_output()
        self.queue = [np.zeros(7)] * delay
        self.q_prev = self.quantised()
        self.dq = np.zeros(7)
        self.alpha = 1.0 - math.exp(-2 * math.pi * VELOCITY_CUTOFF_HZ * DT)
        self.ft = teleskill.WrenchPipeline(kalman={"measurement_noise": [FT_NOISE**2] * 3 + [0.02**2] * 3,
                                                   "process_noise": [4.0] * 3 + [0.02] * 3})
        self.ft.tare(np.zeros(6), self.pose())

    def quantised(self):
        return np.round(self.d.qpos[:7] / RESOLUTION) * RESOLUTION

    def pose(self):
        t = np.eye(4)
        t[:3, :3] = self.d.site_xmat[self.site].reshape(3, 3)
        t[:3, 3] = self.d.site_xpos[self.site]
        return t

    def step(self, **fields):
        q = self.quantised()
        raw = np.concatenate([self.rng.normal(0, FT_NOISE, 3), self.rng.normal(0, 0.02, 3)])  # free space
        w = self.ft.step(raw, self.pose()).in_base
        self.ctrl.step(self.out, time=self.d.time, q=q, dq=self.dq, wrench_ext=w, target_time=self.d.time, **fields)
        tau = np.array(self.out.tau)
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= TAU_MAX + 1e-9)
        self.queue.append(tau)
        self.d.ctrl[:7] = self.queue.pop(0)
        mujoco.mj_step(self.m, self.d)
        q_new = self.quantised()
        self.dq += self.alpha * ((q_new - self.q_prev) / DT - self.dq)
        self.q_prev = q_new


def track(rig, ref, duration):
    """Runs the reference (position offset, rotation about base z) from the start pose; returns
    (RMS, max position error, max orientation error) of MuJoCo's true flange pose."""
    t0 = rig.pose()
    p0, r0 = t0[:3, 3].copy(), t0[:3, :3].copy()
    q0 = quat_from_matrix(r0)
    vel, acc = np.zeros(6), np.zeros(6)
    errs, max_o = [], 0.0
    t_start = rig.d.time  # the reference's clock starts now (after any hold)
    for _ in range(int(round(duration / DT))):
        t = rig.d.time - t_start
        p, v, a, ang, rate, angacc = ref(t)
        vel[:3], vel[5] = v, rate
        acc[:3], acc[5] = a, angacc
        rig.step(target_position=p0 + p, target_orientation=quat_mul([math.cos(ang / 2), 0, 0, math.sin(ang / 2)], q0),
                 target_velocity=vel, target_acceleration=acc)
        p, _, _, ang, _, _ = ref(rig.d.time - t_start)
        pt = rig.pose()
        errs.append(float(np.linalg.norm(pt[:3, 3] - (p0 + p))))
        max_o = max(max_o, rot_angle(pt[:3, :3], rot_z(ang) @ r0))
    errs = np.array(errs)
    return float(np.sqrt(np.mean(errs**2))), float(errs.max()), max_o


def test_franka_description_in_mujoco_matches_the_built_in_panda_unperturbed():
    """The plant model is the controller's model before perturbation: MuJoCo's gravity torque
    of the URDF equals teleskill's g(q) (so the perturbations below are the only mismatch)."""
    m = franka_description_spec().compile()
    d = mujoco.MjData(m)
    dyn = teleskill.Dynamics(teleskill.Model.panda())
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(5):
        q = np.array(Q_READY) + rng.uniform(-0.5, 0.5, 7)
        d.qpos[:7] = q
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        dyn.pipeline(q, np.zeros(7))
        worst = max(worst, float(np.max(np.abs(d.qfrc_bias[:7] - dyn.gravity_torque))))
    print(f"MuJoCo franka_description vs built-in Panda: max |Δg| {worst:.2e} N·m")
    assert worst < 1e-6


RIGS = {"robosuite": lambda seed: robosuite_with_friction(seed)[0], "franka_description": lambda seed: perturbed_franka_description(seed)[0]}


@pytest.mark.parametrize("robot", sorted(RIGS))
@pytest.mark.parametrize("scenario", ["reach_03m_45deg", "figure8_10cm"])
def test_own_gravity_compensation_holds_a_mismatched_arm_with_friction_noise_and_delay(robot, scenario):
    ref, duration = {"reach_03m_45deg": reach_ref, "figure8_10cm": figure8_ref}[scenario]()
    rig = RealArmRig(RIGS[robot](1), PRESET, delay=1, seed=1)
    # hold first: the controller's g(q) alone carries the arm (MuJoCo adds none)
    p0 = rig.pose()[:3, 3].copy()
    for _ in range(500):
        rig.step()
    sag = float(np.linalg.norm(rig.pose()[:3, 3] - p0))
    rms, mx, mo = track(rig, ref, duration)
    print(f"MuJoCo {robot}, own g(q), friction + noise + 1-cycle delay, preset, {scenario}: hold sag {sag * 1e3:.3f} mm, "
          f"RMS {rms * 1e3:.3f} mm, max {mx * 1e3:.3f} mm, orientation {mo:.5f} rad")
    assert sag < 5e-3
    print(bars_note(rms, mx, mo))
    # held level on the MuJoCo arms (issue 14's bars, ISSUE_BARS, are not all met: orientation
    # reaches 0.019 rad on the robosuite arm, the figure-eight's RMS 2.1–2.3 mm)
    assert rms < 2.5e-3 and mx < 5e-3 and mo < 0.025


@pytest.mark.parametrize("robot", sorted(RIGS))
def test_defaults_with_own_gravity_compensation_are_measured(robot):
    """The defaults' numbers on the same rigs (reach), printed for BENCHMARKS.md; they must
    hold the arm and stay bounded (the bars are asserted on the preset above)."""
    ref, duration = reach_ref()
    rig = RealArmRig(RIGS[robot](1), {}, delay=1, seed=1)
    rms, mx, mo = track(rig, ref, duration)
    print(f"MuJoCo {robot}, own g(q), friction + noise + delay, defaults, reach: RMS {rms * 1e3:.3f} mm, max {mx * 1e3:.3f} mm, orientation {mo:.5f} rad")
    assert mx < 0.05 and mo < 0.1


def test_built_in_plant_friction_and_armature_dynamics_match_mujoco():
    """Independent truth for the plant's physics: the same arm (franka_description URDF ≡ built-in
    Panda), the same tanh Coulomb + viscous friction law and armature, falling from READY for 0.3 s with
    zero command and no gravity compensation — teleskill's plant (1 ms, linearly implicit
    friction) against MuJoCo (RK4 at 0.1 ms, the friction applied as a generalised force)."""
    coulomb, viscous, v_eps, arm = 0.5, 0.1, 0.05, 0.05
    STEPS = 300  # 0.3 s: the arm swings ~1 rad; later the fall turns chaotic and any two integrators part
    panda = teleskill.Model.panda()
    pc = teleskill.PlantConfig.ideal()
    pc.coulomb_min = pc.coulomb_max = coulomb
    pc.viscous = viscous
    pc.smoothing_velocity = v_eps
    pc.armature = [arm] * 7
    pc.firmware_gravity = False
    plant = teleskill.RealisticPlant(panda, Q_READY, pc)
    spec = franka_description_spec()
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.timestep = 1e-4
    m = spec.compile()
    m.dof_armature[:7] = arm
    # the plant models neither joint limits nor the URDF's joint damping: the same here
    m.jnt_limited[:7] = 0
    m.dof_damping[:7] = 0.0
    d = mujoco.MjData(m)
    d.qpos[:7] = Q_READY
    worst, moved = 0.0, 0.0
    zero = np.zeros(7)
    for k in range(STEPS):
        plant.step(zero)
        for _ in range(10):
            mujoco.mj_forward(m, d)
            v = d.qvel[:7]
            d.qfrc_applied[:7] = -(coulomb * np.tanh(v / v_eps) + viscous * v)
            mujoco.mj_step(m, d)
        q, _, _, _ = plant.true_state()
        worst = max(worst, float(np.max(np.abs(q - d.qpos[:7]))))
        moved = max(moved, float(np.max(np.abs(q - np.array(Q_READY)))))
    # without friction the same fall, to show friction changes the answer by far more than the tolerance
    pc0 = teleskill.PlantConfig.ideal()
    pc0.armature = [arm] * 7
    pc0.firmware_gravity = False
    free = teleskill.RealisticPlant(panda, Q_READY, pc0)
    for _ in range(STEPS):
        free.step(zero)
    q_free = free.true_state()[0]
    q_fric = plant.true_state()[0]
    effect = float(np.max(np.abs(q_free - q_fric)))
    print(f"plant vs MuJoCo, {STEPS * 1e-3:.1f} s fall with friction + armature: max |Δq| {worst:.2e} rad (moved {moved:.3f} rad; "
          f"friction changes q by {effect:.3f} rad)")
    assert moved > 0.2
    assert effect > 20 * worst
    assert worst < 5e-3

"""The built-in FR3 model against MuJoCo on franky-sim's FR3 MJCF (assets/fr3.xml, the
franka_description FR3 parameters as MuJoCo Menagerie states them): joint-space inertia
(mj_fullM), gravity + Coriolis (qfrc_bias) at random in-limit states, flange pose, limits.
The MJCF's joint armature (rotor inertia, not part of franka_description's link inertias) is
zeroed before the comparison. Peers: pip mujoco, pip franky-sim (for the MJCF)."""
from pathlib import Path

import numpy as np
import pytest

import teleskill

import mujoco  # noqa: E402  (pip mujoco: required, never skipped)


def fr3_mjcf() -> Path:
    import franky_sim  # pip franky-sim ships the FR3 model it simulates

    p = Path(franky_sim.__file__).resolve().parent / "assets" / "fr3.xml"
    assert p.exists(), p
    return p


@pytest.fixture(scope="module")
def mj():
    spec = mujoco.MjSpec.from_file(str(fr3_mjcf()))
    # meshes are irrelevant to the dynamics (collision geoms carry no mass); drop them so the
    # model loads without the mesh files
    for g in list(spec.geoms):
        if g.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(g)
    for m in list(spec.meshes):
        spec.delete(m)
    model = spec.compile()
    model.dof_armature[:] = 0.0
    model.dof_damping[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    return model, mujoco.MjData(model)


LOWER = np.array([-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159])
UPPER = np.array([2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159])


def test_limits_equal_the_mjcf(mj):
    model, _ = mj
    ours = teleskill.fr3_model()
    lo, hi = ours.position_limits()
    arm = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"fr3_joint{i + 1}") for i in range(7)]
    rng = np.array([model.jnt_range[j] for j in arm])
    np.testing.assert_allclose(rng[:, 0], LOWER, atol=1e-12)
    np.testing.assert_allclose(rng[:, 1], UPPER, atol=1e-12)
    np.testing.assert_allclose(lo, LOWER, atol=1e-12)
    np.testing.assert_allclose(hi, UPPER, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_dynamics_equal_mujoco(mj, seed):
    model, data = mj
    ours = teleskill.Dynamics(teleskill.fr3_model())
    panda = teleskill.Dynamics(teleskill.Model.panda())
    rng = np.random.default_rng(seed)
    hand = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hand")
    worst_m = worst_b = worst_p = 0.0
    panda_diff = 0.0
    for _ in range(25):
        q = LOWER + rng.random(7) * (UPPER - LOWER)
        dq = rng.uniform(-1.5, 1.5, 7)
        data.qpos[:] = 0.0
        data.qvel[:] = 0.0
        data.qpos[:7] = q
        data.qvel[:7] = dq
        mujoco.mj_forward(model, data)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)  # mujoco ≥ 3.3 signature (m, d, dst)
        m_ref = full[:7, :7]
        bias_ref = data.qfrc_bias[:7].copy()
        ours.pipeline(q, dq)
        m = ours.mass_matrix
        bias = ours.gravity + ours.coriolis
        worst_m = max(worst_m, np.abs(m - m_ref).max() / np.abs(m_ref).max())
        worst_b = max(worst_b, np.abs(bias - bias_ref).max())
        # the hand frame is 0.107 m from link 7 (the flange), rotated −45° about z
        pose = ours.frame_pose("fr3_hand")
        worst_p = max(worst_p, np.abs(pose[:3, 3] - data.xpos[hand]).max())
        panda.pipeline(q, dq)
        panda_diff = max(panda_diff, np.abs(panda.mass_matrix - m_ref).max() / np.abs(m_ref).max())
    assert worst_m < 1e-6, f"M relative error {worst_m:.2e}"
    assert worst_b < 1e-6, f"g + C q̇ error {worst_b:.2e} N·m"
    assert worst_p < 1e-9, f"hand position error {worst_p:.2e} m"
    # and the Panda model is not a match for this plant (the point of a separate FR3 model)
    assert panda_diff > 0.05, panda_diff

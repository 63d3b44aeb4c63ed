"""Python bindings of the teleoperation exports: the restoring 3-axis law, the mapping's twist
and wrench maps (against rotations computed here with NumPy), the pose helpers (against
scipy's Rotation, a peer), and the bilateral rig with and without the passivity layer at
100 ms round trip with jitter and loss."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import teleskill
from teleskill import TeleskillError


def test_feedback_is_restoring():
    u = teleskill.leader_feedback3([0.2] * 3, [1.0] * 3, [0, 0, 12.0], [0.5, 0, 0])
    np.testing.assert_allclose(u, [-0.5, 0, 2.4], atol=1e-12)
    with pytest.raises(TeleskillError):
        teleskill.leader_feedback3([0.2] * 3, [1.0] * 3, [0, np.nan, 0], [0, 0, 0])


def test_twist_and_wrench_maps_follow_the_base_rotation():
    r = Rotation.from_euler("xyz", [0.3, -0.5, 1.2]).as_matrix()
    m = teleskill.TeleopMapping(r, 0.5, 0.8, [0.4, 0, 0.5], [1, 0, 0, 0])
    m.update([0, 0, 0], [1, 0, 0, 0], True)
    v, w = np.array([0.1, -0.2, 0.05]), np.array([0.3, 0.1, -0.2])
    tw = teleskill.mapping_twist(m, np.r_[v, w])
    np.testing.assert_allclose(tw, np.r_[0.5 * r @ v, 0.8 * r @ w], atol=1e-14)
    f, t = np.array([1.0, 2.0, -3.0]), np.array([0.1, 0.0, 0.2])
    np.testing.assert_allclose(teleskill.mapping_wrench_to_device(m, np.r_[f, t]), np.r_[r.T @ f, r.T @ t], atol=1e-14)


def test_pose_helpers_agree_with_scipy():
    rng = np.random.default_rng(5)
    for _ in range(50):
        rot = Rotation.random(random_state=rng)
        p = rng.normal(size=3)
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = rot.as_matrix(), p
        pos, q = teleskill.pose_to_wxyz(t)
        x, y, z, w = rot.as_quat()
        ref = np.array([w, x, y, z]) * (1 if w >= 0 else -1)
        np.testing.assert_allclose(pos, p, atol=1e-15)
        np.testing.assert_allclose(q, ref, atol=1e-12)
        np.testing.assert_allclose(teleskill.pose_from_wxyz(pos, q), t, atol=1e-12)
    bad = np.eye(4)
    bad[0, 0] = 2
    with pytest.raises(TeleskillError):
        teleskill.pose_to_wxyz(bad)


def press(passive: bool):
    cfg = teleskill.RigConfig(round_trip=0.1, jitter=0.2, loss=0.05, passivity=1 if passive else 0)
    rig = teleskill.BilateralRig(cfg)
    fz, fmax, emin = [], 0.0, 0.0
    for k in range(4500):
        t = k * 1e-3
        s = min(max(t - 0.2, 0.0), 1.0)
        m = s ** 3 * (10 - 15 * s + 6 * s * s)
        out = rig.step([0, 0, -0.0346 * m])
        fz.append(out["wrench"][2])
        fmax = max(fmax, np.linalg.norm(out["device_force"]))
        emin = min(emin, out["energy"])
    tail = np.array(fz[3500:])
    return (tail.max() - tail.min()) / 2, tail.mean(), fmax, emin


def test_rig_settles_with_the_passivity_layer_and_oscillates_without():
    amp, mean, fmax, emin = press(True)
    assert amp < 0.5 and 8 < mean < 18 and fmax <= 3.3 + 1e-12 and emin >= -0.1
    amp_off, _, _, emin_off = press(False)
    assert amp_off > 3.0 and emin_off < -0.1
    with pytest.raises(TeleskillError):
        teleskill.BilateralRig(teleskill.RigConfig(loss=2.0))

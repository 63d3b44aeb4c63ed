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


def test_recorder_by_button_to_csv_and_lcm_log(tmp_path):
    """The recorder through Python: a rig run recorded between two debounced button presses
    (a bounce 20 ms after the first is ignored); the CSV holds exactly those ticks; the LCM log
    read back by the `lcm` package's own EventLog (a peer) holds one demonstration_sample_t and
    one teleop_state_t per row, the sample's position equal to the CSV's."""
    import lcm  # pip lcm: liblcm's Python binding
    from conftest import lcmgen_python_types

    rig = teleskill.BilateralRig(teleskill.RigConfig(wall_depth=0.5))
    rec = teleskill.Recorder(5000)
    pushed = []
    for k in range(1500):
        t = k * 1e-3
        s = min(max((t - 0.1) / 1.0, 0.0), 1.0)
        out = rig.step([0.03 * s ** 3 * (10 - 15 * s + 6 * s * s), 0, 0])
        rec.button(100 <= k < 110 or 120 <= k < 130 or 1300 <= k < 1350, t)
        if rec.push_rig(rig):
            pushed.append(out["follower_position"].copy())
    st = rec.status()
    assert not st["recording"] and st["rows"] == 1200 == len(pushed) and st["dropped"] == 0
    csv = tmp_path / "demo.csv"
    rec.write_csv(csv)
    data = np.genfromtxt(csv, delimiter=",", names=True)
    np.testing.assert_allclose(np.c_[data["x"], data["y"], data["z"]], np.array(pushed), atol=1e-9)
    assert data["t"][0] == 0.0 and data["t"][-1] == pytest.approx(1.199, abs=1e-9)
    log = tmp_path / "demo.lcmlog"
    assert rec.write_lcm_log(log, "TELEOP_DEMO", "TELEOP_LEADER", demo_id=7, start_utime=1_700_000_000_000_000) == 2400
    types = lcmgen_python_types(tmp_path / "lcmgen")
    samples, states = [], 0
    for ev in lcm.EventLog(str(log), "r"):
        if ev.channel == "TELEOP_DEMO":
            samples.append(types["demonstration_sample_t"].decode(ev.data))
        elif ev.channel == "TELEOP_LEADER":
            types["teleop_state_t"].decode(ev.data)
            states += 1
    assert len(samples) == 1200 and states == 1200
    assert samples[0].demo_id == 7 and samples[0].utime == 1_700_000_000_000_000 and samples[-1].utime - samples[0].utime == 1_199_000
    np.testing.assert_allclose([m.position for m in samples], np.array(pushed), atol=1e-15)
    with pytest.raises(TeleskillError):
        teleskill.Recorder(0)
    with pytest.raises(TeleskillError):
        rec.write_lcm_log(log, "")
    with pytest.raises(TeleskillError):
        rec.button(True, float("nan"))

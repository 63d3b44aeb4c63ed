"""The dataset recorder fed from an LCM log (`teleskill policy record`): a stream written here
with lcm-gen's Python classes and `lcm.EventLog` (a writer nobody here wrote) — robot_state_t at
1 kHz along a known trajectory, wrench_t, cartesian_target_t at 100 Hz, two recordings with a pause
between — becomes a `teleskill-dataset/1` directory that the NumPy-only loader reads, with every
column equal to the generating truth."""
import importlib.util
import json

import lcm
import numpy as np
import pytest

from conftest import REPO, lcmgen_python_types, run_teleskill

_spec = importlib.util.spec_from_file_location("tsk_policy", REPO / "python" / "teleskill" / "policy.py")
tp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tp)

T0_US = 1_700_000_000_000_000


def truth(t):
    """Tip position [m], yaw angle [rad], joint positions along the generated motion at time t."""
    p = np.array([0.4 + 0.1 * np.sin(0.8 * t), 0.05 * t, 0.3 + 0.02 * np.cos(1.3 * t)])
    yaw = 0.3 * np.sin(0.5 * t)
    q = 0.1 * np.sin(np.arange(1, 8) * 0.2 * t)
    return p, yaw, q


def pose_matrix(p, yaw):
    """Column-major 4×4: a tool pointing down (rotation π about x), then yawed about base z."""
    c, s = np.cos(yaw), np.sin(yaw)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    rx = np.diag([1.0, -1.0, -1.0])
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rz @ rx, p
    return t.ravel(order="F")


def quat_of_yaw(yaw):
    """(w, x, y, z) of Rz(yaw)·Rx(π) = (0, cos(yaw/2), sin(yaw/2), 0)."""
    return np.array([0.0, np.cos(yaw / 2), np.sin(yaw / 2), 0.0])


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    types = lcmgen_python_types(d / "lcmgen")
    log = lcm.EventLog(str(d / "stream.lcmlog"), "w", overwrite=True)
    for seg, (start, dur) in enumerate(((0.0, 2.0), (3.5, 1.5))):  # a 1.5 s pause between recordings
        for k in range(int(dur * 1000)):
            t = start + k * 1e-3
            us = T0_US + int(round(t * 1e6))
            p, yaw, q = truth(t)
            s = types["robot_state_t"]()
            s.utime, s.q, s.dq = us, list(q), list(np.zeros(7))
            s.o_t_ee = list(pose_matrix(p, yaw))
            s.o_f_ext_hat_k = [99.0] * 6  # must be replaced by the wrench channel
            for name in ("q_d", "tau_j", "tau_j_d", "tau_ext_hat"):
                setattr(s, name, [0.0] * 7)
            log.write_event(us, "ARM_STATE", s.encode())
            w = types["wrench_t"]()
            w.utime, w.frame_id = us, "base"
            w.raw, w.filtered, w.covariance_diagonal = [0.0] * 6, [1.0 + t, -2.0, 3.0, 0.1, 0.2, 0.3], [0.01] * 6
            log.write_event(us, "ARM_WRENCH", w.encode())
            if k % 10 == 0:
                c = types["cartesian_target_t"]()
                pt, yt, _ = truth(t + 0.02)  # the command leads the measured pose by 20 ms
                c.utime, c.position, c.orientation = us, list(pt), list(quat_of_yaw(yt))
                c.twist, c.acceleration, c.override_stiffness, c.stiffness = [0.0] * 6, [0.0] * 6, False, [0.0] * 6
                log.write_event(us, "ARM_TARGET", c.encode())
            if k % 100 == 0:
                log.write_event(us, "OTHER", b"not a teleskill message")
    log.close()
    out = d / "dataset"
    res = run_teleskill("policy", "record", "--log", d / "stream.lcmlog", "--out", out, "--state-channel", "ARM_STATE",
                        "--wrench-channel", "ARM_WRENCH", "--target-channel", "ARM_TARGET", "--rate", "20", "--horizon", "5")
    return d, out, json.loads(res.stdout)


def test_log_becomes_a_synchronised_dataset(recorded):
    _, out, summary = recorded
    assert summary["episodes"] == 2 and summary["states"] == 3500 and summary["non_monotonic"] == 0
    ds = tp.load_dataset(str(out))
    assert ds["rate_hz"] == 20 and ds["horizon"] == 5 and len(ds["episodes"]) == 2
    for ep, start, n in zip(ds["episodes"], (0.0, 3.5), (40, 30)):
        t = ep["t"]
        assert len(t) == n and t[0] == 0.0 and np.allclose(np.diff(t), 0.05, atol=1e-6)
        p, yaw = np.array([truth(start + x)[0] for x in t]), np.array([truth(start + x)[1] for x in t])
        assert np.abs(ep["pose"][:, :3] - p).max() < 1e-9
        qw = np.array([quat_of_yaw(y) for y in yaw])
        assert np.abs(np.abs(np.sum(ep["pose"][:, 3:] * qw, axis=1)) - 1).max() < 1e-9
        assert np.abs(ep["q"] - np.array([truth(start + x)[2] for x in t])).max() < 1e-9
        assert np.allclose(ep["wrench"][:, 0], 1.0 + start + t, atol=1e-9) and np.allclose(ep["wrench"][:, 1], -2.0)
        # twist: backward difference of 1 ms states, against the analytic derivative
        v = np.c_[0.08 * np.cos(0.8 * (start + t)), np.full(n, 0.05), -0.026 * np.sin(1.3 * (start + t))]
        assert np.abs(ep["twist"][1:, :3] - v[1:]).max() < 2e-4
        wz = 0.15 * np.cos(0.5 * (start + t))
        assert np.abs(ep["twist"][1:, 5] - wz[1:]).max() < 2e-4 and np.abs(ep["twist"][1:, 3:5]).max() < 1e-6
        # command = the newest target (10 ms period, 20 ms lead); labels = next commands
        lead = np.array([truth(start + 0.01 * np.floor((x + 1e-9) / 0.01) + 0.02)[0] for x in t])
        assert np.abs(ep["command"][:, :3] - lead).max() < 1e-9
        for i in range(1, 6):
            idx = np.minimum(np.arange(n) + i, n - 1)
            assert np.allclose(ep["actions"][:, i - 1], ep["command"][idx], atol=1e-9)
        assert all(f == "" for f in ep["image_files"]) and np.isnan(ep["image_t"]).all()


def test_bad_logs_are_refused_clearly(recorded, tmp_path):
    d, _, _ = recorded
    p = run_teleskill("policy", "record", "--log", d / "stream.lcmlog", "--out", tmp_path / "x", check=False)
    assert p.returncode != 0 and "TELESKILL_ROBOT_STATE" in p.stderr and "ARM_STATE" in p.stderr  # wrong channel: names those seen
    p = run_teleskill("policy", "record", "--log", d / "stream.lcmlog", "--out", tmp_path / "y", "--state-channel", "ARM_WRENCH", check=False)
    assert p.returncode != 0 and "wrench_t" in p.stderr  # a wrench on the state channel: the fingerprint names both types
    p = run_teleskill("policy", "record", "--log", tmp_path / "missing.lcmlog", "--out", tmp_path / "z", check=False)
    assert p.returncode != 0 and "no such log file" in p.stderr
    p = run_teleskill("policy", "record", "--log", d / "stream.lcmlog", "--out", tmp_path / "w", "--from", "3", "--to", "1", check=False)
    assert p.returncode != 0
    # a truncated log: the complete events before the cut are recorded, nothing panics
    data = (d / "stream.lcmlog").read_bytes()
    (tmp_path / "cut.lcmlog").write_bytes(data[: len(data) // 3 + 7])
    p = run_teleskill("policy", "record", "--log", tmp_path / "cut.lcmlog", "--out", tmp_path / "cut", "--state-channel", "ARM_STATE", check=False)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["episodes"] == 1

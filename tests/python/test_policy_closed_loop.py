"""Chapter 8 end to end in the built-in simulator: scripted teleoperator-like demonstrations are
recorded by the recorder (`teleskill policy demo`), loaded with NumPy only
(teleskill.policy.load_dataset), a toy multimodal policy is trained in NumPy and exported with pip
onnx (tests/python/policy_models.py), and `teleskill policy run` drives the arm with it at 20 Hz,
N = 10. Faulty policies (a 20 cm jump, NaN) are held by the bounds and the watchdog."""
import importlib.util
import json
import os
import sys

import numpy as np
import pytest

from conftest import REPO, run_teleskill

sys.path.insert(0, os.path.dirname(__file__))
import policy_models  # noqa: E402

# the loader is NumPy-only: import the module file alone, without the compiled library
_spec = importlib.util.spec_from_file_location("tsk_policy", REPO / "python" / "teleskill" / "policy.py")
tp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tp)


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    d = tmp_path_factory.mktemp("demos")
    out = json.loads(run_teleskill("policy", "demo", "--out", d, "--episodes", "6").stdout)
    assert out["episodes"] == 6
    return d


@pytest.fixture(scope="module")
def trained(demos, tmp_path_factory):
    d = tmp_path_factory.mktemp("model")
    policy_models.train(str(demos), str(d))
    return d


def trace(path):
    a = np.loadtxt(path, delimiter=",", skiprows=1)
    return {"t": a[:, 0], "p": a[:, 1:4], "goal": a[:, 4:7], "status": a[:, 7].astype(int)}


def test_dataset_layout_is_synchronised_and_loadable_with_numpy(demos):
    ds = tp.load_dataset(str(demos), load_images=True)
    assert ds["rate_hz"] == 20 and ds["horizon"] == 10 and len(ds["episodes"]) == 6
    for ep in ds["episodes"]:
        t = ep["t"]
        assert np.allclose(np.diff(t), 0.05, atol=1.01e-3), np.diff(t)
        assert np.allclose(ep["image_t"], t, atol=1e-6)
        n = len(t)
        # action label k = commanded pose of rows k+1..k+N (last row repeated past the end)
        for i in range(1, 11):
            idx = np.minimum(np.arange(n) + i, n - 1)
            assert np.allclose(ep["actions"][:, i - 1], ep["command"][idx], atol=1e-8)
        # the commanded pose leads the measured one (a demonstrator's command), by < 2 cm
        lead = np.linalg.norm(ep["command"][:, :3] - ep["pose"][:, :3], axis=1)
        assert lead.max() < 0.02 and lead[5:40].mean() > 1e-4
        # the frame shows the tip where it is: brightest pixel = tip (x, y) in the 0.4 m field
        imgs = ep["images"]
        assert imgs.shape == (n, 64, 64) and imgs.dtype == np.float32
        centre = ds["episodes"][0]["pose"][0, :3]
        for k in (0, n // 2, n - 1):
            r, c = np.unravel_index(np.argmax(imgs[k]), imgs[k].shape)
            x = (c + 0.5 - 32) / 64 * 0.4 + centre[0]
            y = (r + 0.5 - 32) / 64 * 0.4 + centre[1]
            assert abs(x - ep["pose"][k, 0]) < 0.007 and abs(y - ep["pose"][k, 1]) < 0.007
        # unit quaternions, finite everything
        assert np.allclose(np.linalg.norm(ep["pose"][:, 3:], axis=1), 1, atol=1e-6)
        assert all(np.isfinite(ep[k]).all() for k in ("pose", "twist", "wrench", "q", "dq", "actions"))
    # different starts (episode splitting by start/stop: each episode its own directory and time base)
    starts = np.array([ep["pose"][0, :3] for ep in ds["episodes"]])
    assert np.ptp(starts, axis=0).max() > 0.01
    assert all(ep["t"][0] == 0.0 for ep in ds["episodes"])


def test_trained_policy_drives_the_demonstrated_task_within_5_mm(demos, trained, tmp_path):
    ds = tp.load_dataset(str(demos))
    demo = ds["episodes"][0]["pose"][:, :3]  # the nominal demonstration (same start as the run)
    # dense demonstrated path (the 20 Hz rows, linearly interpolated ×20)
    u = np.linspace(0, 1, 21)[:-1][None, :, None]
    dense = np.vstack([(demo[:-1, None] * (1 - u) + demo[1:, None] * u).reshape(-1, 3), demo[-1:]])
    tr_path = tmp_path / "trace.csv"
    s = json.loads(run_teleskill("policy", "run", "--model", trained / "model.onnx", "--spec", trained / "spec.json",
                                 "--duration", "7", "--trace", tr_path).stdout)
    tr = trace(tr_path)
    d = np.min(np.linalg.norm(tr["p"][:, None, :] - dense[None, :, :], axis=2), axis=1)
    end = np.linalg.norm(tr["p"][-1] - demo[-1])
    print(f"path error max {d.max() * 1e3:.2f} mm, final {end * 1e3:.2f} mm, summary {s}")
    assert d.max() < 5e-3, d.max()
    assert end < 5e-3, end
    assert np.linalg.norm(tr["p"][-1] - tr["p"][0]) > 0.1  # it really did the task
    assert s["rate_limited"] == 0 and s["holds"] == 0 and s["policy_errors"] == 0
    assert s["accepted"] >= 130 and s["rejected_step"] == 0 and s["timeouts"] == 0


@pytest.mark.parametrize("kind,counter", [("jump", "rejected_step"), ("nan", "rejected_non_finite")])
def test_faulty_policies_are_held(kind, counter, tmp_path):
    policy_models.faulty(kind, str(tmp_path))
    tr_path = tmp_path / "trace.csv"
    s = json.loads(run_teleskill("policy", "run", "--model", tmp_path / "model.onnx", "--spec", tmp_path / "spec.json",
                                 "--duration", "2", "--trace", tr_path).stdout)
    tr = trace(tr_path)
    assert s[counter] >= 35, s
    assert s["accepted"] == 0 and s["rate_limited"] == 0 and s["non_finite"] == 0
    assert np.isfinite(tr["p"]).all() and np.isfinite(tr["goal"]).all()
    assert np.linalg.norm(tr["p"] - tr["p"][0], axis=1).max() < 1e-3  # never moved towards the fault

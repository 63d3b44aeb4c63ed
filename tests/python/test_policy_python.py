"""teleskill.policy from Python over the C ABI: Policy.infer equals onnxruntime's output on the
same model after the spec's normalisation, with delta actions composed with the observed pose
(checked with scipy's rotations), and the executor's bounds and watchdog."""
import json
import os
import sys

import numpy as np
import onnxruntime as ort
import pytest
from scipy.spatial.transform import Rotation

import teleskill
from teleskill.policy import Policy, PolicyExecutor

sys.path.insert(0, os.path.dirname(__file__))
import policy_models  # noqa: E402


def test_policy_infer_equals_onnxruntime_after_normalisation(tmp_path):
    policy_models.reference(str(tmp_path), cases=1)
    spec = json.loads((tmp_path / "spec.json").read_text())
    spec["inputs"][1]["mean"], spec["inputs"][1]["std"] = [0.5] * 6, [3.0] * 6
    spec["inputs"][2]["mean"] = [0.3, 0.0, 0.5, 0.0, 1.0, 0.0, 0.0]
    spec["inputs"][2]["std"] = [0.05, 0.05, 0.05, 0.2, 0.2, 0.2, 0.2]
    spec["action"]["mean"] = [0.0, 0.001, 0.0, 0.0, 0.0, 0.0]
    spec["action"]["std"] = [0.01, 0.01, 0.01, 0.02, 0.02, 0.02]
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    p = Policy(tmp_path / "model.onnx", tmp_path / "spec.json")
    assert (p.steps, p.rate_hz, p.image_len) == (10, 20.0, 4096)
    rng = np.random.default_rng(4)
    img = rng.random((1, 1, 64, 64), dtype=np.float32)
    obs = {"time": 3.0, "position": [0.31, 0.02, 0.48], "orientation": [0.0, 1.0, 0.0, 0.0],
           "wrench": [0.0, 0.0, -5.0, 0.0, 0.1, 0.0]}
    t0, period, wp = p.infer(obs, img)
    assert t0 == 3.0 and period == 0.05 and wp.shape == (10, 7)
    sess = ort.InferenceSession(str(tmp_path / "model.onnx"), providers=["CPUExecutionProvider"])
    pose = np.array([*obs["position"], *obs["orientation"]])
    feeds = {"image": img,
             "force": ((np.array(obs["wrench"]) - 0.5) / 3.0).astype(np.float32)[None],
             "pose": ((pose - spec["inputs"][2]["mean"]) / spec["inputs"][2]["std"]).astype(np.float32)[None]}
    raw = sess.run(["n_step"], feeds)[0][0].astype(np.float64)
    a = raw * spec["action"]["std"] + spec["action"]["mean"]
    assert np.abs(wp[:, :3] - (pose[:3] + a[:, :3])).max() < 2e-6
    r_obs = Rotation.from_quat([*obs["orientation"][1:], obs["orientation"][0]])
    want = Rotation.from_rotvec(a[:, 3:]) * r_obs
    got = Rotation.from_quat(np.column_stack([wp[:, 4:], wp[:, 3]]))
    assert (got * want.inv()).magnitude().max() < 2e-6
    with pytest.raises(teleskill.TeleskillError) as e:
        p.infer(obs, img[..., :10])
    assert e.value.status == teleskill.lib.TSK_ERR_SIZE_MISMATCH
    with pytest.raises(teleskill.TeleskillError) as e:
        Policy(tmp_path / "model.onnx", tmp_path / "missing.json")
    assert e.value.status == teleskill.lib.TSK_ERR_POLICY_SPEC


def test_executor_bounds_and_watchdog_from_python():
    p0, q0 = np.array([0.3, 0.0, 0.5]), np.array([0.0, 1.0, 0.0, 0.0])
    ex = PolicyExecutor(p0, q0, period=0.05, steps=10, stale_periods=4)
    t = 0.0
    for k in range(1500):
        if k % 50 == 0 and k < 1000:
            s = np.minimum(0.002 * (k // 50 + np.arange(1, 11)), 0.03)
            wp = np.column_stack([p0[0] + s, np.zeros(10), np.full(10, p0[2]), np.tile(q0, (10, 1))])
            if k == 500:
                wp[:, 0] += 0.2  # a 20 cm jump
            if k == 550:
                wp[3, 1] = np.nan
            ex.push(t, 0.05, wp)
        r = ex.step(t)
        t += 1e-3
    c = ex.counters()
    assert c["accepted"] == 18 and c["rejected_step"] == 1 and c["rejected_non_finite"] == 1, c
    assert c["holds"] == 1 and r["status"] == 2
    assert abs(r["position"][0] - (p0[0] + 0.03)) < 5e-3
    with pytest.raises(TypeError):
        PolicyExecutor(p0, q0, no_such_option=1)
    with pytest.raises(teleskill.TeleskillError):
        PolicyExecutor(p0, q0, max_step=-1.0)

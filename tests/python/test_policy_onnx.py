"""`teleskill policy infer` (tract) against pip onnxruntime on the Chapter 8 reference model
(built here with pip onnx), and the spec's refusals from the outside."""
import json
import os
import sys

import numpy as np

from conftest import run_teleskill

sys.path.insert(0, os.path.dirname(__file__))
import policy_models  # noqa: E402


def test_teleskill_inference_equals_onnxruntime(tmp_path):
    policy_models.reference(str(tmp_path), cases=4, seed=11)
    cases = json.loads((tmp_path / "cases.json").read_text())
    worst = 0.0
    for k, case in enumerate(cases):
        inp = tmp_path / f"in{k}.json"
        out = tmp_path / f"out{k}.json"
        inp.write_text(json.dumps(case["inputs"]))
        run_teleskill("policy", "infer", "--model", tmp_path / "model.onnx", "--spec", tmp_path / "spec.json",
                      "--inputs", inp, "--out", out)
        got = json.loads(out.read_text())
        assert set(got) == set(case["outputs"]) == {"n_step", "next_step"}
        for name, want in case["outputs"].items():
            assert got[name]["shape"] == want["shape"]
            worst = max(worst, float(np.max(np.abs(np.array(got[name]["data"]) - np.array(want["data"])))))
        assert np.max(np.abs(case["outputs"]["n_step"]["data"])) > 0.1
    assert worst <= 1e-5, worst


def test_bad_specs_and_inputs_are_refused_clearly(tmp_path):
    policy_models.reference(str(tmp_path), cases=1)
    spec = json.loads((tmp_path / "spec.json").read_text())
    model = tmp_path / "model.onnx"
    bad = dict(spec, horizon=3)
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    p = run_teleskill("policy", "check", "--model", model, "--spec", tmp_path / "bad.json", check=False)
    assert p.returncode != 0 and "unknown field" in p.stderr
    wrong = json.loads(json.dumps(spec))
    wrong["inputs"][2]["shape"] = [1, 3]
    wrong["inputs"][2]["modality"] = "position"
    (tmp_path / "wrong.json").write_text(json.dumps(wrong))
    p = run_teleskill("policy", "check", "--model", model, "--spec", tmp_path / "wrong.json", check=False)
    assert p.returncode != 0 and "input pose" in p.stderr, p.stderr
    ok = run_teleskill("policy", "check", "--model", model, "--spec", tmp_path / "spec.json")
    assert json.loads(ok.stdout)["action"]["steps"] == 10
    inp = tmp_path / "short.json"
    inp.write_text(json.dumps({"image": [0.0] * 10, "force": [0.0] * 6, "pose": [0.0] * 7}))
    p = run_teleskill("policy", "infer", "--model", model, "--spec", tmp_path / "spec.json", "--inputs", inp, check=False)
    assert p.returncode != 0 and "input image" in p.stderr
    (tmp_path / "trunc.onnx").write_bytes(model.read_bytes()[:1000])
    p = run_teleskill("policy", "check", "--model", tmp_path / "trunc.onnx", "--spec", tmp_path / "spec.json", check=False)
    assert p.returncode != 0 and "policy model" in p.stderr

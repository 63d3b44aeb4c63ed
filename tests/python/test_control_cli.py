"""`teleskill control …` and `teleskill bench control` from the outside: JSON shapes, config
validation, the pipe protocol's contract (one reply per line, limits on every reply)."""
import json
import math
import subprocess

import numpy as np

from conftest import run_teleskill, teleskill_bin

Q_READY = [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]


def test_bench_control_prints_one_json_object():
    out = run_teleskill("bench", "control").stdout.strip().splitlines()
    assert len(out) == 1
    b = json.loads(out[0])
    for key in ("impedance_step", "pipeline", "impedance_step_lambda_aware", "sim_step"):
        assert isinstance(b[key], float) and 100.0 < b[key] < 1e6, (key, b[key])
    # a controller step includes a pipeline, so it cannot be cheaper than one
    assert b["impedance_step"] > 0.8 * b["pipeline"]


def test_control_sim_reach_summary():
    s = json.loads(run_teleskill("control", "sim", "--distance", "0.3", "--duration", "2").stdout)
    assert s["scenario"] == "reach"
    assert s["max_position_error_m"] < 2e-3
    assert s["max_orientation_error_rad"] < 0.01
    assert s["rate_limited"] == 0
    assert s["limits_acted"] == []


import pytest  # noqa: E402


@pytest.mark.parametrize("args, needle", [
    (["--duration", "-2"], "--duration"),
    (["--duration", "0"], "--duration"),
    (["--duration", "inf"], "--duration"),
    (["--duration", "1e9"], "600"),
    (["--duration", "abc"], "--duration"),
    (["--distance", "nan"], "--distance"),
    (["--distance", "-1"], "--distance"),
    (["--distance", "0"], "--distance"),
    (["--distance", "5"], "workspace"),
])
def test_control_sim_rejects_bad_arguments(args, needle):
    p = run_teleskill("control", "sim", *args, check=False)
    assert p.returncode != 0, p.stdout
    assert p.stdout == ""
    assert needle in p.stderr, p.stderr


def test_control_sim_names_the_limits_that_acted(tmp_path):
    # a 0.5 m reach in 0.3 s asks for 3.1 m/s and 65 m/s²: the feed-forward is clamped (and the
    # pose error with it), and the run stays finite
    s = json.loads(run_teleskill("control", "sim", "--distance", "0.5", "--duration", "0.3").stdout)
    assert "feedforward" in s["limits_acted"] and "pose_error" in s["limits_acted"], s
    assert math.isfinite(s["max_position_error_m"]) and s["max_position_error_m"] < 0.5
    cfg = tmp_path / "slow.json"
    cfg.write_text(json.dumps({"safety": {"max_cartesian_speed": [0.1, 1.0], "joint_velocity_max": [2.175] * 4 + [2.61] * 3}}))
    s = json.loads(run_teleskill("control", "sim", "--config", cfg, "--distance", "0.2", "--duration", "1").stdout)
    assert "feedforward" in s["limits_acted"], s


def test_bad_config_is_rejected_once_with_the_field_name(tmp_path):
    cfg = tmp_path / "bad.json"
    cfg.write_text(json.dumps({"stiffness": [100, 100, -1, 10, 10, 10]}))
    p = run_teleskill("control", "serve", "--config", cfg, check=False, input="")
    assert p.returncode != 0
    assert "impedance.stiffness[2]" in p.stderr
    cfg.write_text(json.dumps({"safety": {"tau_rate_max": 0}}))
    p = run_teleskill("control", "serve", "--config", cfg, check=False, input="")
    assert p.returncode != 0 and "safety.tau_rate_max" in p.stderr
    cfg.write_text(json.dumps({"no_such_gain": 1}))
    p = run_teleskill("control", "serve", "--config", cfg, check=False, input="")
    assert p.returncode != 0 and "no_such_gain" in p.stderr


def test_serve_replies_once_per_line_and_rate_limits_a_far_target():
    lines = []
    for k in range(50):
        msg = {"t": k * 1e-3, "q": Q_READY, "dq": [0.0] * 7}
        if k >= 1:  # a target ~0.6 m away from the tip, re-sent every tick
            msg["target"] = {"p": [0.8, 0.4, 0.2], "q": [0.0, 1.0, 0.0, 0.0]}
        lines.append(json.dumps(msg))
    p = subprocess.run([teleskill_bin(), "control", "serve"], input="\n".join(lines) + "\n",
                       capture_output=True, text=True, check=True)
    replies = [json.loads(l) for l in p.stdout.splitlines()]
    assert len(replies) == 50
    tau = np.array([r["tau"] for r in replies])
    assert np.all(np.abs(np.diff(tau, axis=0)) <= 0.9 + 1e-9)
    assert np.all(np.abs(tau[0]) <= 0.9 + 1e-9)
    assert replies[-1]["counters"]["rate_limited"] > 0
    assert replies[0]["status_name"] == "working"
    # the first line's pose is the initial target: zero error
    assert np.linalg.norm(replies[0]["pose_error"][:3]) < 1e-12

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
    cfg.write_text(json.dumps({"impedance": {"stiffness": [100, 100, -1, 10, 10, 10]}}))
    p = run_teleskill("control", "serve", "--config", cfg, check=False, input="")
    assert p.returncode != 0
    assert "impedance.stiffness[2]" in p.stderr
    cfg.write_text(json.dumps({"safety": {"tau_rate_max": 0}}))
    p = run_teleskill("control", "serve", "--config", cfg, check=False, input="")
    assert p.returncode != 0 and "safety.tau_rate_max" in p.stderr
    cfg.write_text(json.dumps({"no_such_gain": 1}))
    p = run_teleskill("control", "serve", "--config", cfg, check=False, input="")
    assert p.returncode != 0 and 'unknown key "no_such_gain"' in p.stderr and "hybrid, impedance" in p.stderr, p.stderr
    cfg.write_text(json.dumps({"impedance": {"stifness": [1] * 6}}))
    p = run_teleskill("control", "serve", "--config", cfg, check=False, input="")
    assert p.returncode != 0 and 'impedance: unknown key "stifness"' in p.stderr and "stiffness" in p.stderr, p.stderr


def test_serve_replies_once_per_line_and_rate_limits_a_far_target():
    lines = []
    for k in range(50):
        msg = {"time": k * 1e-3, "q": Q_READY, "dq": [0.0] * 7}
        if k >= 1:  # a target ~0.6 m away from the tip, re-sent every tick
            msg.update(target_position=[0.8, 0.4, 0.2], target_orientation=[0.0, 1.0, 0.0, 0.0])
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


def serve(lines, *args):
    p = subprocess.run([teleskill_bin(), "control", "serve", *map(str, args)],
                       input="\n".join(json.dumps(l) if not isinstance(l, str) else l for l in lines) + "\n",
                       capture_output=True, text=True, check=True)
    return [json.loads(l) for l in p.stdout.splitlines()]


def test_serve_speaks_the_c_names_and_answers_bad_lines_with_an_error_object():
    """Input keys are tsk_control_input's fields, reply keys tsk_control_output's (+ counters =
    tsk_controller_counters); a malformed line gets {"error", "line"} and changes nothing."""
    import teleskill
    from teleskill import ffi
    first = {"time": 0.0, "q": Q_READY, "dq": [0.0] * 7}
    replies = serve([
        first,
        "not json",
        {"time": 0.001, "qd": [0.0] * 7},                  # a typo of dq
        {"time": 0.001, "q": [0.0] * 6},                   # wrong length
        {"time": 0.001, "mode": 7},                        # no such mode
        [1, 2],                                            # not an object
        {"time": 0.001, "target_position": "up"},          # wrong kind
        {"time": 0.001},
        {"time": 0.001},                                   # time did not advance
        {"time": 0.0005},                                  # time went back
    ])
    assert len(replies) == 10
    errors = {i + 1: r["error"] for i, r in enumerate(replies) if "error" in r}
    assert set(errors) == {2, 3, 4, 5, 6, 7}, replies
    for i in errors:
        assert replies[i - 1]["line"] == i
    assert "not valid JSON" in errors[2]
    assert 'unknown key "qd"' in errors[3] and "wrench_ext" in errors[3] and "target_position" in errors[3]
    assert "q: expected 7 values, got 6" in errors[4]
    assert "mode: expected 0 (TSK_MODE_IMPEDANCE) or 1 (TSK_MODE_HYBRID), got 7" in errors[5]
    assert "expected a JSON object" in errors[6]
    assert "target_position" in errors[7]
    out_fields = {name for name, _ in ffi.typeof("tsk_control_output").fields}
    counter_fields = {name for name, _ in ffi.typeof("tsk_controller_counters").fields}
    for r in (replies[0], replies[7]):
        assert out_fields <= set(r) and counter_fields == set(r["counters"]), set(r) ^ out_fields
    # the bad lines changed nothing: the controller stepped 4 times, holding still
    assert replies[-1]["counters"]["steps"] == 4
    assert replies[-1]["counters"]["non_monotonic"] == 2
    assert replies[7]["counters"]["non_monotonic"] == 0
    assert np.linalg.norm(replies[7]["pose_error"]) < 1e-12
    assert teleskill.constants["TSK_MODE_HYBRID"] == 1


def test_config_schema_round_trips_through_python_cli_and_c(tmp_path):
    """One schema: a Python ControllerConfig (C struct) → to_dict() → JSON → `teleskill control
    config --config` (CLI, through the C struct's serde form and the core's validation) → JSON →
    ControllerConfig.from_dict (Python → C) gives back the same configuration, field for field;
    every field of tsk_controller_config is in the CLI's output, so new fields flow through."""
    import teleskill
    from teleskill import ffi
    model = teleskill.Model.panda()
    cfg = teleskill.ControllerConfig.default(model)
    cfg.impedance.stiffness = [900, 800, 700, 60, 50, 40]
    cfg.impedance.damping_mode = teleskill.constants["TSK_DAMPING_LAMBDA_AWARE"]
    cfg.impedance.inertia_feedforward = False
    cfg.hybrid.position_axes = [True, False, True, True, False, True]
    cfg.nullspace.centring_gain = 12.5
    cfg.safety.tau_rate_max = 0.7
    cfg.blend_time = 0.25
    cfg.gravity_compensation = True
    written = cfg.to_dict()
    path = tmp_path / "cfg.json"
    path.write_text(json.dumps(written))
    cli = json.loads(run_teleskill("control", "config", "--config", path).stdout)

    def keys(struct, d, prefix=""):
        for name, f in ffi.typeof(struct).fields:
            assert name in d, prefix + name
            if f.type.kind == "struct":
                keys(f.type.cname, d[name], prefix + name + ".")
    keys("tsk_controller_config", cli)
    back = teleskill.ControllerConfig.from_dict(model, cli).to_dict()
    assert back == written
    # the controller accepts it (C validation) and runs with the same values
    ctrl = teleskill.Controller(model, teleskill.ControllerConfig.from_dict(model, cli))
    assert ctrl.config.to_dict() == written
    # the CLI reads its own output again unchanged
    path.write_text(json.dumps(cli))
    assert json.loads(run_teleskill("control", "config", "--config", path).stdout) == cli
    # a partial file overlays the defaults
    path.write_text(json.dumps({"impedance": {"stiffness": [1000] * 3 + [80] * 3}}))
    part = json.loads(run_teleskill("control", "config", "--config", path).stdout)
    default = teleskill.ControllerConfig.default(model).to_dict()
    assert part["impedance"]["stiffness"] == [1000] * 3 + [80] * 3
    assert part["safety"] == json.loads(json.dumps(teleskill.ControllerConfig.from_dict(model, part).to_dict()["safety"]))
    assert teleskill.ControllerConfig.from_dict(model, part).to_dict()["nullspace"] == default["nullspace"]


def test_python_config_from_dict_rejects_unknown_keys():
    import pytest
    import teleskill
    model = teleskill.Model.panda()
    with pytest.raises(teleskill.TeleskillError, match=r"impedance: unknown key 'stifness' \(accepted: stiffness"):
        teleskill.ControllerConfig.from_dict(model, {"impedance": {"stifness": [1] * 6}})
    with pytest.raises(teleskill.TeleskillError, match=r"unknown key 'bogus'.*impedance, hybrid"):
        teleskill.ControllerConfig.from_dict(model, {"bogus": 1})
    cfg = teleskill.ControllerConfig.default(model)
    before = cfg.to_dict()
    with pytest.raises(teleskill.TeleskillError):  # the second key is bad: nothing is written
        cfg.update({"blend_time": 0.3, "safety": {"nope": 1}})
    assert cfg.to_dict() == before

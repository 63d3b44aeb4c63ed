"""The `teleskill dynamics` / main-job CLI contract: shape of the output and clear errors."""
import json

import numpy as np
import pytest

from conftest import PANDA_FINGER_LOCKS, run_teleskill, teleskill_dynamics


def test_output_shape(workdir):
    out = teleskill_dynamics(["--builtin", "panda"], [(np.zeros(7) + 0.1, np.zeros(7))], workdir, "shape")[0]
    assert out["M"].shape == (7, 7) and out["J"].shape == (6, 7) and out["Lambda"].shape == (6, 6)
    assert out["Jbar"].shape == (7, 6) and out["Nt"].shape == (7, 7) and out["T_tip"].shape == (4, 4)
    assert out["g"].shape == (7,) and out["c"].shape == (7,)
    assert np.allclose(out["T_tip"][3], [0, 0, 0, 1])


def write(workdir, name, text):
    p = workdir / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("cases_text, message", [
    ("not json", "not valid JSON"),
    ('{"q": [0]}', "expected a JSON array"),
    ('[{"dq": [0,0,0,0,0,0,0]}]', 'has no "q"'),
    ('[{"q": [0,0,0]}]', "has 3 entries"),
    ('[{"q": [0,0,0,0,0,0,"x"]}]', "non-numeric"),
    ('[{"q": [0,0,0,0,0,0,1e999]}]', "not valid JSON"),
])
def test_bad_cases_file(workdir, cases_text, message):
    cases = write(workdir, "bad_cases.json", cases_text)
    out = workdir / "never_written.json"
    out.unlink(missing_ok=True)
    proc = run_teleskill("dynamics", "--builtin", "panda", "--cases", cases, "--out", out, check=False)
    assert proc.returncode != 0
    assert message in proc.stderr, proc.stderr
    assert not out.exists()


@pytest.mark.parametrize("mutate, message", [
    (lambda t: t.replace('<link name="panda_link3">', '<link name="panda_linkX">', 1), "does not exist"),
    (lambda t: t.replace('<mass value="3.228604"/>', '<mass value="abc"/>'), "not numeric"),
    (lambda t: t.replace('<mass value="3.228604"/>', '<mass value="inf"/>'), "not finite"),
    (lambda t: t.replace('ixx="0.037242"', 'ixx="-0.037242"'), "positive semi-definite"),
    (lambda t: t[: len(t) // 2], "not well-formed XML"),
])
def test_malformed_urdf(workdir, panda_urdf, mutate, message):
    bad = write(workdir, "bad.urdf", mutate(panda_urdf.read_text()))
    cases = write(workdir, "ok_cases.json", json.dumps([{"q": [0.0] * 7}]))
    proc = run_teleskill("dynamics", "--urdf", bad, "--tip", "panda_link8", *PANDA_FINGER_LOCKS,
                         "--cases", cases, "--out", workdir / "x.json", check=False)
    assert proc.returncode != 0
    assert message in proc.stderr, proc.stderr


def test_unknown_tip_and_missing_flags(workdir, panda_urdf):
    cases = write(workdir, "ok_cases.json", json.dumps([{"q": [0.0] * 7}]))
    proc = run_teleskill("dynamics", "--urdf", panda_urdf, "--tip", "nope", "--cases", cases, "--out", workdir / "x.json", check=False)
    assert proc.returncode != 0 and "tip 'nope'" in proc.stderr
    proc = run_teleskill("dynamics", "--cases", cases, "--out", workdir / "x.json", check=False)
    assert proc.returncode != 0 and "--builtin" in proc.stderr
    proc = run_teleskill("dynamics", "--builtin", "panda", "--cases", workdir / "missing.json", "--out", workdir / "x.json", check=False)
    assert proc.returncode != 0 and "cannot read" in proc.stderr
    proc = run_teleskill("dynamics", "--builtin", "panda", "--bogus", "1", check=False)
    assert proc.returncode != 0 and "unknown option --bogus" in proc.stderr


def test_bench_dynamics_prints_json():
    proc = run_teleskill("bench", "dynamics")
    report = json.loads(proc.stdout)
    for key in ("mass_matrix", "nonlinear_effects", "jacobian", "pipeline"):
        assert report[key] > 0

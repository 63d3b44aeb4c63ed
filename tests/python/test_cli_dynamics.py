"""The `teleskill dynamics` / main-job CLI contract: shape of the output and clear errors."""
import json

import numpy as np
import pytest

from conftest import PANDA_FINGER_LOCKS, run_teleskill, teleskill_dynamics


def test_output_shape(workdir):
    out = teleskill_dynamics(["--builtin", "panda"], [(np.zeros(7) + 0.1, np.zeros(7))], workdir, "shape")[0]
    assert out["mass_matrix"].shape == (7, 7) and out["jacobian_base"].shape == (6, 7) and out["task_inertia"].shape == (6, 6)
    assert out["jbar"].shape == (7, 6) and out["nullspace_t"].shape == (7, 7) and out["o_t_tip"].shape == (4, 4)
    assert out["gravity_torque"].shape == (7,) and out["coriolis_torque"].shape == (7,)
    assert np.allclose(out["o_t_tip"][3], [0, 0, 0, 1])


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


@pytest.mark.parametrize("cases_text, key", [
    ('[{"q": [0,0,0,0,0,0,0], "qd": [1,0,0,0,0,0,0]}]', "qd"),
    ('[{"q": [0,0,0,0,0,0,0], "ddq": [0,0,0,0,0,0,0]}]', "ddq"),
    ('[{"Q": [0,0,0,0,0,0,0]}]', "Q"),
])
def test_unknown_case_key_is_an_error(workdir, cases_text, key):
    """A typo in a case ("qd" for "dq") must not silently mean zero velocity."""
    cases = write(workdir, "typo_cases.json", cases_text)
    out = workdir / "never_written.json"
    out.unlink(missing_ok=True)
    proc = run_teleskill("dynamics", "--builtin", "panda", "--cases", cases, "--out", out, check=False)
    assert proc.returncode != 0
    assert f'unknown key "{key}"' in proc.stderr and "accepted: q, dq" in proc.stderr, proc.stderr
    assert not out.exists()


def test_output_names_are_the_c_quantity_names(workdir):
    """The report's matrix keys are the C ABI's tsk_quantity names in lower case — the names
    Python's Dynamics reads by — so one vocabulary serves CLI, C and Python."""
    import re
    import teleskill
    header = (teleskill.__file__.rsplit("/", 1)[0] + "/teleskill.h")
    text = open(header).read()
    end = text.index("} tsk_quantity;")
    enum = text[text.rindex("typedef enum {", 0, end):end]
    c_names = {n.lower() for n in re.findall(r"TSK_([A-Z_]+) = \d+", enum)} - {"tau"}
    assert len(c_names) == 12, c_names
    out = teleskill_dynamics(["--builtin", "panda"], [(np.zeros(7) + 0.1, np.zeros(7))], workdir, "names")[0]
    assert c_names <= set(out), c_names - set(out)
    dyn = teleskill.Dynamics(teleskill.Model.panda())
    dyn.pipeline(np.zeros(7) + 0.1, np.zeros(7))
    for name in c_names:
        assert np.allclose(getattr(dyn, name), out[name], rtol=0, atol=1e-12), name

"""`teleskill dmp fit|rollout` on bad input: clear message, non-zero exit, nothing overwritten."""
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN") or str(ROOT / "target" / "release" / "teleskill")


def run(*args):
    return subprocess.run([BIN, *map(str, args)], capture_output=True, text=True, timeout=60)


def reach_rows(n=400, with_q=True):
    t = np.linspace(0, 1, n)
    s = t ** 3 * (10 - 15 * t + 6 * t * t)
    rows = []
    for ti, si in zip(t, s):
        row = [ti, 0.4 + 0.2 * si, -0.1 + 0.1 * si, 0.3]
        if with_q:
            a = 0.5 * si
            row += [np.cos(a / 2), 0.0, 0.0, np.sin(a / 2)]
        rows.append(row)
    return rows


def write(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(v)) if not isinstance(v, str) else v for v in r) for r in rows) + "\n")


@pytest.fixture
def good_skill(tmp_path):
    demo = tmp_path / "good.csv"
    write(demo, "t,x,y,z,qw,qx,qy,qz", reach_rows())
    skill = tmp_path / "good.json"
    p = run("dmp", "fit", "--demo", demo, "--out", skill, "--basis", 30)
    assert p.returncode == 0, p.stderr
    return skill


def bad_demos():
    rows = reach_rows()
    nonmono = [r[:] for r in rows]
    nonmono[100][0] = nonmono[98][0]
    nan = [r[:] for r in rows]
    nan[50][2] = "nan"
    nonunit = [r[:] for r in rows]
    nonunit[10][4] = 0.8
    return {
        "missing column": ("t,x,y,qw,qx,qy,qz", [r[:3] + r[4:] for r in rows], "missing column `z`"),
        "missing quaternion column": ("t,x,y,z,qw,qx,qy", [r[:7] for r in rows], "missing column `qz`"),
        "non-monotonic time": ("t,x,y,z,qw,qx,qy,qz", nonmono, "not strictly increasing"),
        "NaN": ("t,x,y,z,qw,qx,qy,qz", nan, "non-finite"),
        "non-unit quaternion": ("t,x,y,z,qw,qx,qy,qz", nonunit, "not unit"),
        "not a number": ("t,x,y,z", [r[:3] + ["abc"] for r in rows], "not a number"),
        "too short": ("t,x,y,z", [r[:4] for r in rows[:3]], "at least"),
    }


@pytest.mark.parametrize("case", list(bad_demos()))
def test_bad_csv_is_rejected_and_nothing_is_overwritten(tmp_path, good_skill, case):
    header, rows, message = bad_demos()[case]
    demo = tmp_path / "bad.csv"
    write(demo, header, rows)
    before = good_skill.read_bytes()
    p = run("dmp", "fit", "--demo", demo, "--out", good_skill)
    assert p.returncode != 0
    assert message in p.stderr, p.stderr
    assert good_skill.read_bytes() == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["bad.csv", "good.csv", "good.json"], "no stray temp files"


def test_bad_skill_files(tmp_path, good_skill):
    text = good_skill.read_text()
    doc = json.loads(text)
    out = tmp_path / "traj.csv"
    out.write_text("keep me\n")
    future = dict(doc, version=99)
    wrong_format = dict(doc, format="something-else")
    short_weights = json.loads(text)
    short_weights["weights"]["position"][0] = short_weights["weights"]["position"][0][:-1]
    cases = {
        "truncated": (text[: len(text) // 3], "truncated"),
        "corrupt": (text.replace(":", ";", 3), "corrupt JSON"),
        "future version": (json.dumps(future), "newer than this build supports"),
        "other format": (json.dumps(wrong_format), "not a teleskill-skill file"),
        "inconsistent": (json.dumps(short_weights), "weights have"),
        "empty": ("", "truncated"),
    }
    for name, (content, message) in cases.items():
        bad = tmp_path / f"{name}.json"
        bad.write_text(content)
        p = run("dmp", "rollout", "--skill", bad, "--out", out)
        assert p.returncode != 0, name
        assert message in p.stderr, (name, p.stderr)
        assert out.read_text() == "keep me\n", name


def test_bad_rollout_arguments(tmp_path, good_skill):
    out = tmp_path / "traj.csv"
    for args, message in [
        (["--goal", "1,2"], "expected 3"),
        (["--goal", "0.5,0,0.3,0.9,0,0,0"], "not unit"),
        (["--start", "0.5,nan,0.3"], "non-finite"),
        (["--dt", "0"], "must be > 0"),
        (["--duration", "-1"], "must be > 0"),
        (["--bogus", "1"], "unknown option"),
    ]:
        p = run("dmp", "rollout", "--skill", good_skill, "--out", out, *args)
        assert p.returncode != 0 and message in p.stderr, (args, p.stderr)
        assert not out.exists()


def test_rollout_columns_and_temporal_scaling(tmp_path, good_skill):
    out = tmp_path / "traj.csv"
    p = run("dmp", "rollout", "--skill", good_skill, "--out", out, "--duration", 2.0, "--dt", 0.002)
    assert p.returncode == 0, p.stderr
    lines = out.read_text().splitlines()
    assert lines[0] == "t,x,y,z,qw,qx,qy,qz"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert len(data) == 1001 and abs(data[-1, 0] - 2.0) < 1e-9
    assert np.allclose(np.linalg.norm(data[:, 4:8], axis=1), 1, atol=1e-9)
    # Twice the duration: the same path at half the speed (midpoint of time ↔ midpoint of path).
    demo = np.array(reach_rows())
    assert np.linalg.norm(data[500, 1:4] - demo[len(demo) // 2, 1:4]) < 2e-3
    # Position-only demos give position-only trajectories.
    demo_p = tmp_path / "pos.csv"
    write(demo_p, "t,x,y,z", [r[:4] for r in reach_rows()])
    skill = tmp_path / "pos.json"
    assert run("dmp", "fit", "--demo", demo_p, "--out", skill).returncode == 0
    assert run("dmp", "rollout", "--skill", skill, "--goal", "0.7,0.1,0.35", "--out", out).returncode == 0
    assert out.read_text().splitlines()[0] == "t,x,y,z"
    end = np.loadtxt(out, delimiter=",", skiprows=1)[-1, 1:4]
    assert np.linalg.norm(end - [0.7, 0.1, 0.35]) < 1e-4


# ---------------------------------------------------------------- sizes and durations from input (issue 15)
def test_absurd_periods_and_durations_are_errors(tmp_path, good_skill):
    out = tmp_path / "traj.csv"
    cases = {("--dt", "1e-9"): "limit of 2000000", ("--dt", "10"): "exceeds the rollout duration",
             ("--duration", "1e-300"): "duration", ("--duration", "-2"): "must be > 0",
             ("--hold", "1e300"): "--hold"}
    for (flag, value), needle in cases.items():
        p = run("dmp", "rollout", "--skill", good_skill, "--out", out, flag, value)
        assert p.returncode != 0 and needle in p.stderr, (flag, value, p.returncode, p.stderr)
        assert not out.exists()
    p = run("dmp", "sequence", "--skill", good_skill, "--out", out, "--dt", "1e-9")
    assert p.returncode != 0 and "limit of 2000000" in p.stderr, p.stderr
    assert not out.exists()


def test_loaded_skills_are_bounded(tmp_path, good_skill):
    out = tmp_path / "traj.csv"
    data = json.loads(good_skill.read_text())
    edits = {"weight": lambda d: d["weights"]["position"][0].__setitem__(3, 1e308),
             "duration": lambda d: d["demo"].__setitem__("duration_s", 1e-300),
             "start": lambda d: d["demo"]["start"].__setitem__(0, 1e300)}
    for name, edit in edits.items():
        d = json.loads(json.dumps(data))
        edit(d)
        bad = tmp_path / f"bad_{name}.json"
        bad.write_text(json.dumps(d))
        p = run("dmp", "rollout", "--skill", bad, "--out", out)
        assert p.returncode != 0 and ("exceeds the limit" in p.stderr or "demo_duration" in p.stderr), (name, p.stderr)
        assert not out.exists()
    # A weight within the limit whose rollout leaves the finite range (|x| > 1e6 m) is an error too.
    d = json.loads(json.dumps(data))
    d["weights"]["position"][0] = [1e11] * len(d["weights"]["position"][0])
    bad = tmp_path / "bad_range.json"
    bad.write_text(json.dumps(d))
    p = run("dmp", "rollout", "--skill", bad, "--out", out)
    assert p.returncode != 0 and "non-finite" in p.stderr, p.stderr
    assert not out.exists()

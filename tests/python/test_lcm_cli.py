"""`teleskill lcm …` against the real LCM tools (pip `lcm`): logs written by Python's lcm.EventLog become
demonstration CSVs that `dmp fit --demo` accepts (quaternions checked against pytransform3d), generic CSVs,
fingerprint mismatches naming both types; `lcm doctor` inside network namespaces with and without a
multicast route; `lcm spy` building its jar with lcm-gen -j + javac, and a clear message without a JDK.
Needs root + iproute2 for the namespaces, a JDK for the jar: missing ones FAIL (never skip)."""
import csv
import io
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import lcm
import numpy as np
import pytest
from pytransform3d import rotations as pr

from conftest import REPO, lcmgen_python_types, run_teleskill, teleskill_bin


@pytest.fixture(scope="module")
def lcmtypes(tmp_path_factory):
    """lcm-gen's Python classes of teleskill's types (an independent encoder)."""
    t = lcmgen_python_types(tmp_path_factory.mktemp("lcmgen"))
    return t["demonstration_sample_t"], t["robot_state_t"], t["wrench_t"]


def reach(n=300):
    t = np.linspace(0.0, 2.0, n)
    s = 10 * (t / 2) ** 3 - 15 * (t / 2) ** 4 + 6 * (t / 2) ** 5
    p = np.stack([0.3 + 0.2 * s, -0.1 + 0.1 * s, 0.5 - 0.15 * s], axis=1)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    q = np.array([pr.quaternion_from_axis_angle(np.r_[axis, 0.2 + 1.2 * si]) for si in s])
    return t, p, q


def write_log(path, events):
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for channel, utime, data in events:
        log.write_event(utime, channel, data)
    log.close()


def parse_csv(text):
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], np.array(rows[1:], dtype=float)


def test_demonstration_samples_become_a_demo_csv_dmp_fit_accepts(tmp_path, lcmtypes):
    demo_t, _, wrench_t = lcmtypes
    t, p, q = reach()
    events = []
    for k in range(len(t)):
        m = demo_t()
        m.utime, m.t, m.demo_id = 1_765_000_000_000_000 + int(t[k] * 1e6), float(t[k]), 3
        m.position, m.orientation = list(p[k]), list(q[k])
        m.num_joints, m.q = 7, [0.0] * 7
        events.append(("DEMO", m.utime, m.encode()))
        w = wrench_t()
        w.frame_id = "ee"
        events.append(("FT", m.utime, w.encode()))
    log = tmp_path / "demo.lcmlog"
    write_log(log, events)
    out = tmp_path / "demo.csv"
    run_teleskill("lcm", "log-to-csv", log, "--channel", "DEMO", "--out", out)
    header, rows = parse_csv(out.read_text())
    assert header == ["t", "x", "y", "z", "qw", "qx", "qy", "qz"]
    np.testing.assert_allclose(rows[:, 0], t - t[0], atol=0)
    np.testing.assert_allclose(rows[:, 1:4], p, atol=0)
    np.testing.assert_allclose(rows[:, 4:], q, atol=0)
    run_teleskill("dmp", "fit", "--demo", out, "--out", tmp_path / "skill.json")
    # a window on the demonstration clock, restarted at 0
    run_teleskill("lcm", "log-to-csv", log, "--channel", "DEMO", "--from", "0.5", "--to", "1.5", "--out", out)
    _, win = parse_csv(out.read_text())
    inside = (t >= 0.5) & (t <= 1.5)
    assert len(win) == inside.sum()
    np.testing.assert_allclose(win[:, 0], t[inside] - t[inside][0], atol=1e-12)
    # the wrong channel type says which types: a demo needs demonstration_sample_t or robot_state_t
    bad = run_teleskill("lcm", "log-to-csv", log, "--channel", "FT", "--format", "demo", check=False)
    assert bad.returncode != 0 and "teleskill.wrench_t" in bad.stderr and "demonstration_sample_t" in bad.stderr
    # the generic format works for any type
    fields = run_teleskill("lcm", "log-to-csv", log, "--channel", "FT").stdout
    header, _ = next(csv.reader(io.StringIO(fields))), None
    assert header[:3] == ["log_time", "utime", "frame_id"] and "covariance_diagonal[5]" in header
    assert len(fields.strip().splitlines()) == len(t) + 1
    empty = run_teleskill("lcm", "log-to-csv", log, "--channel", "NOPE", check=False)
    assert empty.returncode != 0 and "no events on channel NOPE" in empty.stderr


def test_robot_state_pose_matches_pytransform3d(tmp_path, lcmtypes):
    _, state_t, _ = lcmtypes
    t, p, q = reach(200)
    rng = np.random.default_rng(5)
    events = []
    for k in range(len(t)):
        m = state_t()
        m.utime = 1_000_000 + int(round(t[k] * 1e6))
        T = np.eye(4)
        T[:3, :3] = pr.matrix_from_quaternion(q[k] * (1 if rng.random() < 0.5 else -1))
        T[:3, 3] = p[k]
        m.o_t_ee = list(T.flatten(order="F"))  # column-major like libfranka's O_T_EE
        events.append(("STATE", m.utime, m.encode()))
    log = tmp_path / "state.lcmlog"
    write_log(log, events)
    out = tmp_path / "state.csv"
    run_teleskill("lcm", "log-to-csv", log, "--channel", "STATE", "--out", out)
    header, rows = parse_csv(out.read_text())
    assert header == ["t", "x", "y", "z", "qw", "qx", "qy", "qz"]
    np.testing.assert_allclose(rows[:, 0], t - t[0], atol=1e-6)
    np.testing.assert_allclose(rows[:, 1:4], p, atol=1e-15)
    for k in range(len(t)):
        ref = pr.quaternion_from_matrix(pr.matrix_from_quaternion(q[k]))
        assert min(np.abs(rows[k, 4:] - ref).max(), np.abs(rows[k, 4:] + ref).max()) < 1e-12
    # signs are continuous although the log's matrices came from randomly signed quaternions
    assert (np.sum(rows[1:, 4:] * rows[:-1, 4:], axis=1) > 0).all()
    run_teleskill("dmp", "fit", "--demo", out, "--out", tmp_path / "skill.json")


def test_log_to_csv_bad_arguments(tmp_path):
    for args, msg in [
        (["lcm", "log-to-csv", tmp_path / "missing.lcmlog", "--channel", "X"], "no such log file"),
        (["lcm", "log-to-csv", "--channel", "X"], "exactly one LOG"),
        (["lcm", "log-to-csv", tmp_path / "x", "--channel", "X", "--from", "nan"], "not a finite number"),
        (["lcm", "log-to-csv", tmp_path / "x", "--channel", "X", "--from", "2", "--to", "1"], "after --to"),
        (["lcm", "log-to-csv", tmp_path / "x"], "--channel is required"),
    ]:
        r = run_teleskill(*args, check=False)
        assert r.returncode != 0 and msg in r.stderr, (args, r.stderr)
    corrupt = tmp_path / "corrupt.lcmlog"
    corrupt.write_bytes(b"\xed\xa1\xda\x01" + b"\xff" * 40)
    r = run_teleskill("lcm", "log-to-csv", corrupt, "--channel", "X", check=False)
    assert r.returncode != 0 and "no events on channel X" in r.stderr


class Netns:
    def __init__(self, route):
        self.name = f"tsk-doc-{os.getpid()}-{int(route)}"
        subprocess.run(["ip", "netns", "del", self.name], capture_output=True)
        subprocess.run(["ip", "netns", "add", self.name], check=True)
        subprocess.run(["ip", "netns", "exec", self.name, "ip", "link", "set", "lo", "up"], check=True)
        if route:
            subprocess.run(["ip", "netns", "exec", self.name, "ip", "route", "add", "224.0.0.0/4", "dev", "lo"], check=True)

    def run(self, *args):
        return subprocess.run(["ip", "netns", "exec", self.name, *map(str, args)], capture_output=True, text=True)

    def close(self):
        subprocess.run(["ip", "netns", "del", self.name], capture_output=True)


def test_doctor_prints_the_exact_fix_and_passes_once_applied():
    ns = Netns(route=False)
    try:
        r = ns.run(teleskill_bin(), "lcm", "doctor")
        assert r.returncode == 1, r.stdout
        assert "FAIL no route for the multicast group 239.255.76.67" in r.stdout
        assert "sudo ip route add 224.0.0.0/4 dev lo" in r.stdout
        # apply exactly the printed fix (without sudo: we are root) inside the namespace
        fix = next(l for l in r.stdout.splitlines() if "fix: sudo ip route add" in l).split("fix: sudo ")[1].split("#")[0].split()
        assert ns.run(*fix).returncode == 0
        ok = ns.run(teleskill_bin(), "lcm", "doctor")
        assert ok.returncode == 0, ok.stdout + ok.stderr
        assert "ok   loopback publish/receive of teleskill.robot_state_t" in ok.stdout and "all checks passed" in ok.stdout
        wide = ns.run(teleskill_bin(), "lcm", "doctor", "--url", "udpm://239.255.76.67:7667?ttl=1")
        assert wide.returncode == 1 and "ttl=1 asks for other hosts, but the route is on lo" in wide.stdout
    finally:
        ns.close()


def test_spy_builds_a_jar_of_teleskills_types(tmp_path):
    assert shutil.which("javac"), "a JDK (javac) is required for lcm spy (apt install default-jdk-headless)"
    r = run_teleskill("lcm", "spy", "--jar-dir", tmp_path, "--build-jar-only")
    jar = Path(r.stdout.strip())
    names = zipfile.ZipFile(jar).namelist()
    for t in ["robot_state_t", "joint_torque_command_t", "wrench_t", "demonstration_sample_t"]:
        assert f"teleskill/{t}.class" in names, names


def test_spy_without_a_jdk_says_what_to_install(tmp_path):
    bindir = tmp_path / "bin"
    bindir.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "JAVA_HOME"}
    env["PATH"] = str(bindir)
    r = subprocess.run([teleskill_bin(), "lcm", "spy", "--jar-dir", str(tmp_path)], capture_output=True, text=True, env=env)
    assert r.returncode != 0
    assert "no JDK found" in r.stderr and "default-jdk-headless" in r.stderr


def test_lcm_spy_under_xvfb_loads_teleskills_types(tmp_path, lcmtypes):
    """Smoke test: `teleskill lcm spy` starts the real lcm-spy headless (Debian xvfb) with the jar on its
    classpath; lcm-spy reports all of teleskill's types found and keeps running while messages arrive."""
    import signal
    import time

    assert shutil.which("xvfb-run"), "xvfb-run is required (apt install xvfb xauth; scripts/install-deps.sh)"
    assert shutil.which("javac"), "a JDK (javac) is required for lcm spy"
    ns = Netns(route=True)
    log = tmp_path / "spy.out"
    try:
        with open(log, "w") as out:
            spy = subprocess.Popen(["ip", "netns", "exec", ns.name, "xvfb-run", "-a", teleskill_bin(), "lcm", "spy",
                                    "--jar-dir", str(tmp_path)], stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
        _, state_t, _ = lcmtypes
        pub = (f"import lcm, sys, time\nlc = lcm.LCM()\n"
               f"for i in range(40):\n    lc.publish('TSK_STATE', bytes.fromhex(sys.argv[1])); time.sleep(0.1)\n")
        # lcm-spy finds one class per message type in lcm_types/
        found = f"Found {len(list((Path(__file__).resolve().parents[2] / 'lcm_types').glob('*.lcm')))} LCM types"
        deadline = time.time() + 60
        while time.time() < deadline and found not in log.read_text():
            assert spy.poll() is None, log.read_text()
            time.sleep(0.5)
        text = log.read_text()
        assert found in text, text
        assert ns.run(sys.executable, "-c", pub, state_t().encode().hex()).returncode == 0
        assert spy.poll() is None, "lcm-spy exited while receiving teleskill messages:\n" + log.read_text()
    finally:
        try:
            os.killpg(spy.pid, signal.SIGTERM)
            spy.wait(timeout=10)
        except Exception:
            pass
        ns.close()

"""`teleskill teleop` end to end with the real CLI: a teleoperated reach (scripted hand with an
8 Hz tremor on the simulated Touch, 50 ms round trip with jitter and loss) recorded to CSV →
`teleskill dmp fit` (which must accept the recorder's extra columns) → `teleskill dmp rollout`;
the learned path stays within 1 mm of the recorded follower path smoothed by a centred
125 ms mean. And the pressing script: with the passivity layer the contact settles, the
status line runs, bad options are refused."""
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import run_teleskill

REPO = Path(__file__).resolve().parents[2]


def build_hd_sim(tmp: Path) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.fail("no C compiler found (needed to build the HD simulator)")
    lib = tmp / "libHD_teleskill_sim.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-Wall", "-Werror", "-o", str(lib), str(REPO / "cpp" / "haptics" / "hd_teleskill_sim.c"), "-lpthread", "-lm"], check=True)
    return lib


def minjerk(s):
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def test_recorded_teleoperation_feeds_dmp_fit(workdir):
    demo = workdir / "teleop_reach.csv"
    out = run_teleskill("teleop", "--script", "reach", "--duration", "4.5", "--round-trip", "0.05", "--jitter", "0.2", "--loss", "0.05", "--record", demo, "--status", "off")
    assert "recorded 4500 rows" in out.stdout
    header = demo.read_text().splitlines()[0].split(",")
    assert header[:8] == ["t", "x", "y", "z", "qw", "qx", "qy", "qz"] and "fz" in header and "leader_fz" in header
    skill, traj = workdir / "teleop_reach.json", workdir / "teleop_reach_rollout.csv"
    run_teleskill("dmp", "fit", "--demo", demo, "--out", skill)
    run_teleskill("dmp", "rollout", "--skill", skill, "--out", traj)
    rec = np.genfromtxt(demo, delimiter=",", names=True)
    rol = np.genfromtxt(traj, delimiter=",", names=True)
    p_rec = np.c_[rec["x"], rec["y"], rec["z"]]
    p_rol = np.c_[rol["x"], rol["y"], rol["z"]]
    n = min(len(p_rec), len(p_rol))
    assert n > 4400
    kernel = np.ones(125) / 125
    smooth = np.c_[[np.convolve(np.pad(p_rec[:, i], 62, mode="edge"), kernel, mode="valid") for i in range(3)]].T
    err = np.linalg.norm(p_rol[:n] - smooth[:n], axis=1).max()
    travel = np.linalg.norm(p_rec[-1] - p_rec[0])
    assert travel > 0.05
    assert err < 1e-3, f"learned path {err * 1e3:.3f} mm from the smoothed record"


def test_press_script_settles_and_bad_options_are_refused():
    out = run_teleskill("teleop", "--script", "press", "--duration", "4", "--round-trip", "0.2", "--jitter", "0.2", "--loss", "0.05")
    assert "final contact" in out.stdout and "contact" in out.stderr  # live status line on stderr
    final = float(out.stdout.split("final contact ")[1].split(" N")[0])
    assert 8.0 < final < 18.0
    for bad in (["--round-trip", "nan"], ["--loss", "2"], ["--leader", "phantom"], ["--follower", "robot"], ["--script", "dance"], ["--duration", "-1"],
                ["--record-button", "on"], ["--clutch", "sometimes"]):
        p = run_teleskill("teleop", *bad, check=False)
        assert p.returncode != 0 and p.stderr.strip(), bad
    # a missing device library is a clear error, not a crash
    p = run_teleskill("teleop", "--leader", "touch", "--hd-lib", "/nonexistent/libHD.so", "--duration", "0.1", check=False)
    assert p.returncode != 0 and "cannot load the HD library" in p.stderr and "libHD_teleskill_sim.so" in p.stderr
    p = run_teleskill("teleop", "--leader", "spacemouse", "--spnav-lib", "/nonexistent/libspnav.so.0", "--duration", "0.1", check=False)
    assert p.returncode != 0 and "cannot load libspnav" in p.stderr


def test_touch_leader_through_the_hd_library_presses_the_simulated_wall(tmp_path, workdir):
    """`--leader touch` loads the HD library at run time (here the project's device simulator,
    whose scripted hand then follows --script press) and closes the bilateral loop in real time:
    the hand's 1.46 cm push beyond the wall through the 300 N/m grip holds the follower on it
    with the feedback the stylus renders (restoring, force scale 0.2, below the 3.3 N limit);
    the recording goes to an LCM log that `teleskill lcm log-to-csv` turns into the demo CSV
    `teleskill dmp fit` reads."""
    lib = build_hd_sim(tmp_path)
    log = workdir / "teleop_touch.lcmlog"
    out = run_teleskill("teleop", "--leader", "touch", "--hd-lib", lib, "--script", "press", "--duration", "3", "--record-lcm", log, timeout=60)
    assert "HD simulator" in out.stdout and "servo ticks" in out.stderr  # live status line
    final = float(out.stdout.split("final contact ")[1].split(" N")[0])
    device = float(out.stdout.split("device ")[1].split(" N")[0])
    ticks = int(out.stdout.split("servo ticks ")[1].split(",")[0])
    # the stylus is held by a 300 N/m hand 14.6 mm beyond where the follower meets the wall:
    # at rest the device force equals the hand spring's, k_f·f_ext, so f_ext = 300·Δ/(1 + 300/(0.2·k_eff)) — bounded by the
    # hand alone: the contact force is at most 300·0.0146/0.2 = 21.9 N and the device force at most 4.38 N → clamped at 3.3
    assert 8.0 < final < 18.0, out.stdout
    assert device == pytest.approx(0.2 * final, rel=0.1) and device <= 3.3 + 1e-9
    assert ticks > 2000, "the HD servo loop ran at ≈ 1 kHz"
    assert "LCM events" in out.stdout
    csv = workdir / "teleop_touch_demo.csv"
    run_teleskill("lcm", "log-to-csv", log, "--channel", "TELEOP_DEMO", "--out", csv)
    rec = np.genfromtxt(csv, delimiter=",", names=True)
    assert len(rec) == 3000 and rec["t"][0] == 0.0
    assert rec["z"][0] - rec["z"].min() == pytest.approx(0.02, abs=2e-3), "the follower went down onto the wall 2 cm below"
    run_teleskill("dmp", "fit", "--demo", csv, "--out", workdir / "teleop_touch.json")


def test_franka_follower_publishes_cartesian_targets_over_lcm(workdir):
    """`--follower franka` publishes the mapped leader pose as teleskill.cartesian_target_t; here
    into an LCM log through liblcm's file:// provider. The target's motion is the scripted hand's
    (position scale 1): x(t) − x(0) = 0.06·s(t) with s the min-jerk profile of the reach."""
    log = workdir / "teleop_franka_targets.lcmlog"
    log.unlink(missing_ok=True)
    out = run_teleskill("teleop", "--leader", "touch-sim", "--follower", "franka", "--script", "reach", "--duration", "2", "--status", "off",
                        "--lcm-url", f"file://{log}?mode=w", "--channel", "TELEOP_TARGET", timeout=60)
    assert "2000 cartesian_target_t on TELEOP_TARGET" in out.stdout
    csv = workdir / "teleop_franka_targets.csv"
    run_teleskill("lcm", "log-to-csv", log, "--channel", "TELEOP_TARGET", "--format", "fields", "--out", csv)
    rec = np.genfromtxt(csv, delimiter=",", names=True, deletechars="")
    x = rec["position[0]"] - rec["position[0]"][0]
    t = np.arange(len(x)) * 1e-3
    tremor = 3e-4 * np.sin(2 * np.pi * 8 * t) * ((t >= 0.5) & (t < 3.5))
    np.testing.assert_allclose(x, 0.06 * minjerk((t - 0.5) / 3.0) + tremor, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(np.c_[rec["orientation[0]"], rec["orientation[1]"], rec["orientation[2]"], rec["orientation[3]"]], axis=1), 1.0, atol=1e-12)

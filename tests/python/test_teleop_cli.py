"""`teleskill teleop` end to end with the real CLI: a teleoperated reach (scripted hand with an
8 Hz tremor on the simulated Touch, 50 ms round trip with jitter and loss) recorded to CSV →
`teleskill dmp fit` (which must accept the recorder's extra columns) → `teleskill dmp rollout`;
the learned path stays within 1 mm of the recorded follower path smoothed by a centred
125 ms mean. And the pressing script: with the passivity layer the contact settles, the
status line runs, bad options are refused."""
import numpy as np

from conftest import run_teleskill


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
    for bad in (["--round-trip", "nan"], ["--loss", "2"], ["--leader", "phantom"], ["--follower", "franka"], ["--script", "dance"], ["--duration", "-1"]):
        p = run_teleskill("teleop", *bad, check=False)
        assert p.returncode != 0 and p.stderr.strip(), bad

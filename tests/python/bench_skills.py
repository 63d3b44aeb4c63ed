"""Side-by-side DMP benchmark: `teleskill bench dmp` vs movement_primitives' CartesianDMP.

Not collected by pytest (name does not start with test_). Run:
    OPENBLAS_NUM_THREADS=1 python3 tests/python/bench_skills.py
Prints one JSON object with both sides and the ratios (peer time / teleskill time).
"""
import json
import os
import pathlib
import subprocess
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
import numpy as np  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN") or str(ROOT / "target" / "release" / "teleskill")
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from test_skills_dmp import qaxis, qmul, min_jerk  # noqa: E402


def demo(n):
    """The same curved reach with a 150° rotation as `teleskill bench dmp` uses."""
    t = np.linspace(0, 2.0, n)
    s = min_jerk(t / 2.0)
    bump = np.sin(np.pi * s)
    P = np.stack([0.4 + 0.2 * s, -0.2 + 0.35 * s, 0.3 - 0.05 * s + 0.08 * bump], axis=1)
    Q = qaxis([0.2, 0.3, 1.0], np.deg2rad(150) * s)
    return t, np.hstack([P, Q])


def peer_bench(repeats=3):
    from movement_primitives.dmp import CartesianDMP
    t, Y = demo(10_000)
    learn = []
    for _ in range(repeats):
        dmp = CartesianDMP(execution_time=2.0, dt=2.0 / 9999, n_weights_per_dim=50)
        t0 = time.perf_counter()
        dmp.imitate(t, Y)
        learn.append(time.perf_counter() - t0)
    t2, Y2 = demo(2001)
    dmp = CartesianDMP(execution_time=2.0, dt=1e-3, n_weights_per_dim=50)
    dmp.imitate(t2, Y2)
    goal = Y2[-1].copy()
    goal[:3] += [0.05, -0.02, 0.03]
    dmp.configure(start_y=Y2[0], goal_y=goal)
    steps = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        T, _ = dmp.open_loop()
        steps.append((time.perf_counter() - t0) / (len(T) - 1))
    return {"cartesian_step_ns": float(np.median(steps) * 1e9), "learn_10000_ms": float(np.median(learn) * 1e3)}


def main():
    ours = json.loads(subprocess.run([BIN, "bench", "dmp"], capture_output=True, text=True, check=True).stdout)
    peer = peer_bench()
    out = {
        "teleskill": ours,
        "movement_primitives": peer,
        "ratio_step": peer["cartesian_step_ns"] / ours["cartesian_step_ns"],
        "ratio_learn": peer["learn_10000_ms"] / ours["learn_10000_ms"],
        "load_average_1min": os.getloadavg()[0],
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

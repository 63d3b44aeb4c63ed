"""Classes of ordinary teleoperated demonstrations (issue 16), generated here with several seeds and
checked against the generating truth, through the CLI (`teleskill dmp fit|rollout`) and through
Python (`teleskill.skills`):

1. goal == start (out-and-back / wiping strokes, position and orientation): reproduction, and a new
   start/goal whose peak acceleration stays within 1.5 × (demo peak + 5.77·Δ/T²);
2. a constant orientation generalised to a rotated goal, and a position demo whose start–goal
   distance is tiny compared with the new one: the goal is reached, peak (angular) acceleration
   within the same minimum-jerk-based bound;
3. operator noise (σ = 1 mm, 2 mrad at 1 kHz): the default fit reproduces the noise-free motion;
4. start-up: a rollout from rest has no acceleration step; its initial jerk is within 2× the demo's.

movement_primitives (pip `movement-primitives`) runs on the same demos; its numbers are printed
(`pytest -s`) and collected by `python3 tests/python/test_skills_classes.py` into the
BENCHMARKS.md table, never asserted.
"""
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from test_skills_dmp import (DT, add_noise, errors, qangle, qaxis, qmul, read_csv,  # noqa: E402
                             write_csv)

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN") or str(ROOT / "target" / "release" / "teleskill")
SEEDS = [int(s) for s in os.environ.get("TELESKILL_CLASS_SEEDS", "1,2,3").split(",")]
MJ_PEAK = 10 / np.sqrt(3)  # peak of the minimum-jerk profile's second derivative, 5.77


# ---------------------------------------------------------------- generators (the truth)
def min_jerk(s):
    s = np.clip(s, 0, 1)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def grid(T):
    return np.linspace(0, T, int(round(T / DT)) + 1)


def random_axis(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def base_orientation(rng):
    return qmul(qaxis(random_axis(rng), rng.uniform(0, np.pi)), qaxis([1, 0, 0], np.pi))


def demo_out_and_back(seed):
    """Goal == start: an out-and-back stroke (or a closed wiping loop) with a tilt that returns."""
    rng = np.random.default_rng(seed)
    T = rng.uniform(1.5, 3.0)
    t = grid(T)
    s = min_jerk(t / T)
    c = rng.uniform([0.35, -0.25, 0.2], [0.6, 0.25, 0.45])
    u, v = random_axis(rng), random_axis(rng)
    v = v - u * (u @ v)
    v /= np.linalg.norm(v)
    a, b = rng.uniform(0.05, 0.15), rng.uniform(0.0, 0.06)
    bump = np.sin(np.pi * s)
    P = c + np.outer(a * bump ** 2, u) + np.outer(b * np.sin(2 * np.pi * s), v)
    tilt = rng.uniform(0.2, 0.5)  # [rad], out and back
    q0 = base_orientation(rng)
    Q = qmul(qaxis(random_axis(rng), tilt * bump ** 2), q0)
    return t, P, Q


def demo_translation(seed, tiny=False):
    """Constant orientation; a curved translation (or, with `tiny`, a 2 mm creep with a 2 mm arc)."""
    rng = np.random.default_rng(100 + seed)
    T = rng.uniform(1.5, 3.0)
    t = grid(T)
    s = min_jerk(t / T)
    a = rng.uniform([0.35, -0.25, 0.2], [0.6, 0.25, 0.45])
    d = random_axis(rng) * (0.002 if tiny else rng.uniform(0.15, 0.3))
    n = np.cross(d, random_axis(rng))
    n /= np.linalg.norm(n)
    P = a + np.outer(s, d) + np.outer(np.sin(np.pi * s), n * (0.002 if tiny else rng.uniform(0.02, 0.06)))
    Q = np.tile(base_orientation(rng), (len(t), 1))
    return t, P, Q


def demo_reach(seed):
    """A curved reach with a rotation (the ordinary demo, for the noise and start-up classes)."""
    rng = np.random.default_rng(200 + seed)
    T = rng.uniform(1.5, 3.0)
    t = grid(T)
    s = min_jerk(t / T)
    a = rng.uniform([0.35, -0.25, 0.2], [0.6, 0.25, 0.45])
    d = random_axis(rng) * rng.uniform(0.15, 0.3)
    n = np.cross(d, random_axis(rng))
    n /= np.linalg.norm(n)
    P = a + np.outer(s, d) + np.outer(np.sin(np.pi * s), n * rng.uniform(0.02, 0.08))
    Q = qmul(qaxis(random_axis(rng), rng.uniform(0.3, 1.5) * s), base_orientation(rng))
    return t, P, Q


# ---------------------------------------------------------------- measures
def peak_accel(P):
    return np.linalg.norm(np.diff(P, 2, axis=0), axis=1).max() / DT ** 2


def angular_velocity(Q):
    """Base-frame angular velocity between samples, 2·log(q_{k+1} q̄_k)/dt."""
    conj = Q * np.array([1, -1, -1, -1])
    d = qmul(Q[1:], conj[:-1])
    d[d[:, 0] < 0] *= -1
    n = np.linalg.norm(d[:, 1:], axis=1)
    k = np.where(n > 1e-12, 2 * np.arctan2(n, d[:, 0]) / np.maximum(n, 1e-300), 2.0)
    return d[:, 1:] * k[:, None] / DT


def peak_angular_accel(Q):
    return np.linalg.norm(np.diff(angular_velocity(Q), axis=0), axis=1).max() / DT


def start_jerk(P, window=0.01):
    """Mean jerk over the first `window` seconds: (a(window) − a(0))/window [m/s³]; a from second
    differences (averaging keeps the CSV's 1 nm rounding out of the number)."""
    k = int(round(window / DT))
    a = np.diff(P[: k + 3], 2, axis=0) / DT ** 2
    return np.linalg.norm(a[k] - a[0]) / window


def start_accel(P):
    """Acceleration of the first step [m/s²] (second difference at the start, from rest)."""
    return np.linalg.norm(P[2] - 2 * P[1] + P[0]) / DT ** 2


def rotation_angle(qa, qb):
    return float(qangle(qa, qb))


# ---------------------------------------------------------------- the two front ends and the peer
def cli(*args):
    p = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, f"teleskill {' '.join(map(str, args))}: {p.stderr}"
    return p


class CliSkill:
    def __init__(self, tmp_path, name, t, P, Q, noisy=False):
        self.dir, self.name = tmp_path, name
        demo = tmp_path / f"{name}.csv"
        write_csv(demo, t, P, Q)
        self.path = tmp_path / f"{name}.json"
        cli("dmp", "fit", "--demo", demo, "--out", self.path)

    def rollout(self, start=None, goal=None, hold=None):
        out = self.dir / f"{self.name}_{abs(hash((str(start), str(goal))))}.csv"
        args = ["dmp", "rollout", "--skill", self.path, "--out", out]
        if start is not None:
            args += ["--start", ",".join(repr(float(v)) for v in start)]
        if goal is not None:
            args += ["--goal", ",".join(repr(float(v)) for v in goal)]
        if hold is not None:
            args += ["--hold", hold]
        cli(*args)
        _, P, Q = read_csv(out)
        return P, Q


class PySkill:
    def __init__(self, tmp_path, name, t, P, Q):
        from teleskill.skills import Skill
        self.skill = Skill.fit(np.hstack([t[:, None], P, Q]))
        info = self.skill.info
        self.start, self.goal = info["demo_start"], info["demo_goal"]

    def rollout(self, start=None, goal=None, hold=None):
        s = self.start if start is None else np.asarray(start)
        g = self.goal if goal is None else np.asarray(goal)
        Y = self.skill.rollout(s, g)
        Y = np.vstack([s, Y])
        return Y[:, :3], Y[:, 3:]


FRONT_ENDS = {"cli": CliSkill, "python": PySkill}


_PEER_CACHE = {}


def peer_rollout(t, P, Q, start=None, goal=None):
    """movement_primitives on the same demo (cached: both front ends compare with one peer run)."""
    key = (len(t), float(t[-1]), P.tobytes(), Q.tobytes(), None if start is None else np.asarray(start).tobytes(),
           None if goal is None else np.asarray(goal).tobytes())
    if key not in _PEER_CACHE:
        _PEER_CACHE[key] = _peer_rollout(t, P, Q, start, goal)
    return _PEER_CACHE[key]


def _peer_rollout(t, P, Q, start=None, goal=None):
    from movement_primitives.dmp import CartesianDMP
    Y = np.hstack([P, Q])
    dmp = CartesianDMP(execution_time=t[-1], dt=DT, n_weights_per_dim=50)
    dmp.imitate(t, Y)
    dmp.configure(start_y=Y[0] if start is None else np.asarray(start), goal_y=Y[-1] if goal is None else np.asarray(goal))
    _, Yr = dmp.open_loop()
    n = min(len(Yr), len(t))
    return Yr[:n, :3], Yr[:n, 3:]


def truth_new_goal(t, P, Q, dp0, dpg, rot_goal=None):
    """What a new start/goal asks for: the demo shifted by the start change plus a minimum-jerk
    transport of the displacement change (positions), the goal rotation (orientation)."""
    T = t[-1]
    m = min_jerk(t / T)
    Pt = P + dp0 + np.outer(m, dpg - dp0)
    return Pt


REPORT = {}


def record(cls, metric, ours, peer, front):
    REPORT.setdefault(cls, {}).setdefault(metric, {}).setdefault(front, []).append(ours)
    if peer is not None:
        REPORT[cls][metric].setdefault("movement_primitives", []).append(peer)


# ---------------------------------------------------------------- class 1: goal == start
@pytest.mark.parametrize("front", list(FRONT_ENDS))
@pytest.mark.parametrize("seed", SEEDS)
def test_goal_equals_start(tmp_path, front, seed):
    t, P, Q = demo_out_and_back(seed)
    T = t[-1]
    sk = FRONT_ENDS[front](tmp_path, f"loop{seed}", t, P, Q)
    Pr, Qr = sk.rollout()
    ep, eo = errors(P, Q, Pr, Qr)
    Pp, Qp = peer_rollout(t, P, Q)
    pp, po = errors(P, Q, Pp, Qp)
    print(f"\n[goal==start seed {seed} {front}] reproduction {ep.max()*1e3:.3f} mm / {eo.max()*1e3:.3f} mrad;"
          f" movement_primitives {pp.max()*1e3:.3f} mm / {po.max()*1e3:.3f} mrad")
    record("goal == start", "reproduction [mm]", ep.max() * 1e3, pp.max() * 1e3, front)
    record("goal == start", "reproduction [mrad]", eo.max() * 1e3, po.max() * 1e3, front)
    assert len(Pr) == len(t)
    assert ep.max() <= 0.3e-3 and eo.max() <= 1.5e-3

    # A new start and goal (no longer equal) and a rotated goal orientation.
    rng = np.random.default_rng(seed + 50)
    dp0, dpg = rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3)
    theta = np.deg2rad(rng.uniform(10, 30))
    q_goal = qmul(qaxis(random_axis(rng), theta), Q[-1])
    start, goal = np.r_[P[0] + dp0, Q[0]], np.r_[P[-1] + dpg, q_goal]
    Pn, Qn = sk.rollout(start, goal)
    delta = np.linalg.norm(dpg - dp0)
    acc, bound = peak_accel(Pn), 1.5 * (peak_accel(P) + MJ_PEAK * delta / T ** 2)
    wacc, wbound = peak_angular_accel(Qn), 1.5 * (peak_angular_accel(Q) + MJ_PEAK * theta / T ** 2)
    end_p, end_o = np.linalg.norm(Pn[-1] - goal[:3]), rotation_angle(Qn[-1], q_goal)
    Pp, Qp = peer_rollout(t, P, Q, start, goal)
    print(f"[goal==start seed {seed} {front}] new start/goal: peak accel {acc:.3f} m/s² (bound {bound:.3f}),"
          f" angular {wacc:.3f} rad/s² (bound {wbound:.3f}), end {end_p*1e3:.4f} mm / {end_o*1e3:.4f} mrad;"
          f" movement_primitives {peak_accel(Pp):.3f} m/s², {peak_angular_accel(Qp):.3f} rad/s²")
    record("goal == start", "new start/goal: peak accel / bound", acc / bound, peak_accel(Pp) / bound, front)
    record("goal == start", "new start/goal: peak angular accel / bound", wacc / wbound, peak_angular_accel(Qp) / wbound, front)
    assert acc <= bound and wacc <= wbound
    assert end_p <= 0.01e-3 and end_o <= 0.1e-3
    # The shape is the demo's (identity scaling of a degenerate demo) on top of the transport.
    dev = np.linalg.norm(Pn - truth_new_goal(t, P, Q, dp0, dpg), axis=1).max()
    assert dev <= 0.3e-3 + 0.02 * delta, dev


# ---------------------------------------------------------------- class 2: constant orientation → rotated goal
@pytest.mark.parametrize("front", list(FRONT_ENDS))
@pytest.mark.parametrize("seed", SEEDS)
def test_constant_orientation_to_rotated_goal(tmp_path, front, seed):
    t, P, Q = demo_translation(seed)
    T = t[-1]
    sk = FRONT_ENDS[front](tmp_path, f"trans{seed}", t, P, Q)
    rng = np.random.default_rng(seed + 70)
    for axis, deg in [([0, 0, 1], 20.0), (random_axis(rng), rng.uniform(10, 60))]:
        theta = np.deg2rad(deg)
        q_goal = qmul(qaxis(axis, theta), Q[-1])
        start, goal = np.r_[P[0], Q[0]], np.r_[P[-1], q_goal]
        Pn, Qn = sk.rollout(start, goal)
        k = len(t) - 1
        end_o = rotation_angle(Qn[k], q_goal)
        wacc, wbound = peak_angular_accel(Qn), 1.5 * (peak_angular_accel(Q) + MJ_PEAK * theta / T ** 2)
        Pp, Qp = peer_rollout(t, P, Q, start, goal)
        print(f"\n[const orientation seed {seed} {front}] {deg:.1f}°: end {end_o*1e3:.4f} mrad, peak angular accel"
              f" {wacc:.3f} rad/s² (bound {wbound:.3f}); movement_primitives end"
              f" {rotation_angle(Qp[-1], q_goal)*1e3:.3f} mrad, {peak_angular_accel(Qp):.3f} rad/s²")
        record("constant orientation → rotated goal", "end error [mrad]", end_o * 1e3, rotation_angle(Qp[-1], q_goal) * 1e3, front)
        record("constant orientation → rotated goal", "peak angular accel / bound", wacc / wbound, peak_angular_accel(Qp) / wbound, front)
        assert end_o <= 0.1e-3
        assert wacc <= wbound
        # The position is untouched by the orientation change.
        assert np.linalg.norm(Pn - P, axis=1).max() <= 0.3e-3


@pytest.mark.parametrize("front", list(FRONT_ENDS))
@pytest.mark.parametrize("seed", SEEDS)
def test_tiny_demo_displacement_to_far_goal(tmp_path, front, seed):
    t, P, Q = demo_translation(seed, tiny=True)
    T = t[-1]
    sk = FRONT_ENDS[front](tmp_path, f"tiny{seed}", t, P, Q)
    rng = np.random.default_rng(seed + 90)
    goal_p = P[0] + random_axis(rng) * rng.uniform(0.15, 0.3)
    start, goal = np.r_[P[0], Q[0]], np.r_[goal_p, Q[-1]]
    Pn, Qn = sk.rollout(start, goal)
    delta = np.linalg.norm((goal_p - P[0]) - (P[-1] - P[0]))
    acc, bound = peak_accel(Pn), 1.5 * (peak_accel(P) + MJ_PEAK * delta / T ** 2)
    end_p = np.linalg.norm(Pn[-1] - goal_p)
    Pp, _ = peer_rollout(t, P, Q, start, goal)
    print(f"\n[tiny demo displacement seed {seed} {front}] end {end_p*1e3:.4f} mm, peak accel {acc:.3f} m/s²"
          f" (bound {bound:.3f}); movement_primitives end {np.linalg.norm(Pp[-1]-goal_p)*1e3:.2f} mm, {peak_accel(Pp):.3f} m/s²")
    record("tiny demo displacement → far goal", "end error [mm]", end_p * 1e3, np.linalg.norm(Pp[-1] - goal_p) * 1e3, front)
    record("tiny demo displacement → far goal", "peak accel / bound", acc / bound, peak_accel(Pp) / bound, front)
    assert end_p <= 0.01e-3
    assert acc <= bound


# ---------------------------------------------------------------- class 3: operator noise
NOISY = {"reach": demo_reach, "goal==start": demo_out_and_back, "translation": demo_translation}


@pytest.mark.parametrize("front", list(FRONT_ENDS))
@pytest.mark.parametrize("kind", list(NOISY))
@pytest.mark.parametrize("seed", SEEDS)
def test_operator_noise(tmp_path, front, kind, seed):
    t, P, Q = NOISY[kind](seed)
    # Clean demo: the default fit keeps its accuracy.
    sk = FRONT_ENDS[front](tmp_path, f"clean_{kind}{seed}", t, P, Q)
    Pr, Qr = sk.rollout()
    ep, eo = errors(P, Q, Pr, Qr)
    assert ep.max() <= 0.3e-3 and eo.max() <= 1.5e-3, (ep.max(), eo.max())
    # Noisy demo, default fit, against the noise-free truth.
    Pn, Qn = add_noise(P, Q, seed=1000 + seed)
    sk = FRONT_ENDS[front](tmp_path, f"noisy_{kind}{seed}", t, Pn, Qn)
    Pr, Qr = sk.rollout()
    ep, eo = errors(P, Q, Pr, Qr)
    Pp, Qp = peer_rollout(t, Pn, Qn)
    pp, po = errors(P, Q, Pp, Qp)
    print(f"\n[noise {kind} seed {seed} {front}] vs clean truth {ep.max()*1e3:.3f} mm / {eo.max()*1e3:.3f} mrad;"
          f" movement_primitives {pp.max()*1e3:.3f} mm / {po.max()*1e3:.3f} mrad")
    record("operator noise (1 mm, 2 mrad)", "max error vs clean [mm]", ep.max() * 1e3, pp.max() * 1e3, front)
    record("operator noise (1 mm, 2 mrad)", "max error vs clean [mrad]", eo.max() * 1e3, po.max() * 1e3, front)
    assert ep.max() <= 1e-3 and eo.max() <= 2e-3


# ---------------------------------------------------------------- class 4: start-up jerk
@pytest.mark.parametrize("front", list(FRONT_ENDS))
@pytest.mark.parametrize("kind", ["reach", "goal==start"])
@pytest.mark.parametrize("seed", SEEDS)
def test_start_without_acceleration_step(tmp_path, front, kind, seed):
    t, P, Q = NOISY[kind](seed)
    sk = FRONT_ENDS[front](tmp_path, f"start_{kind}{seed}", t, P, Q)
    for new in (False, True):
        rng = np.random.default_rng(seed + 300)
        if new:
            dp0, dpg = rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3)
            start, goal = np.r_[P[0] + dp0, Q[0]], np.r_[P[-1] + dpg, Q[-1]]
            truth = truth_new_goal(t, P, Q, dp0, dpg)
        else:
            start = goal = None
            truth = P
        Pr, _ = sk.rollout(start, goal)
        jerk, demo_jerk = start_jerk(Pr), start_jerk(truth)
        a0, demo_a0 = start_accel(Pr), start_accel(truth)
        Pp, _ = peer_rollout(t, P, Q, start, goal)
        label = "new start/goal" if new else "reproduction"
        print(f"\n[start-up {kind} seed {seed} {front} {label}] first-step accel {a0:.4f} m/s² (truth {demo_a0:.4f}),"
              f" initial jerk {jerk:.3f} m/s³ (truth {demo_jerk:.3f}); movement_primitives {start_accel(Pp):.4f} m/s²,"
              f" {start_jerk(Pp):.3f} m/s³")
        record("start-up", f"initial jerk / truth ({label})", jerk / demo_jerk, start_jerk(Pp) / demo_jerk, front)
        record("start-up", f"first-step accel [m/s²] ({label})", a0, start_accel(Pp), front)
        assert jerk <= 2 * demo_jerk
        # No step: the first period's acceleration is what the truth's jerk builds in one period
        # (plus the 1 nm CSV rounding), not a jump.
        assert a0 <= 2 * demo_jerk * DT + 2e-9 / DT ** 2 + 2e-3


# ---------------------------------------------------------------- the BENCHMARKS.md table
def main():  # pragma: no cover - run by hand: python3 tests/python/test_skills_classes.py
    import tempfile
    import inspect
    tests = [test_goal_equals_start, test_constant_orientation_to_rotated_goal, test_tiny_demo_displacement_to_far_goal,
             test_operator_noise, test_start_without_acceleration_step]
    with tempfile.TemporaryDirectory() as d:
        for fn in tests:
            params = inspect.signature(fn).parameters
            for seed in SEEDS:
                for front in FRONT_ENDS:
                    kinds = [None]
                    if "kind" in params:
                        kinds = list(NOISY) if fn is test_operator_noise else ["reach", "goal==start"]
                    for kind in kinds:
                        sub = pathlib.Path(d) / f"{fn.__name__}_{seed}_{front}_{kind}"
                        sub.mkdir()
                        kw = {"tmp_path": sub, "front": front, "seed": seed}
                        if kind is not None:
                            kw["kind"] = kind
                        try:
                            fn(**kw)
                        except AssertionError as e:
                            print(f"FAILED {fn.__name__} {kw}: {e}")
    print("\n| class | metric | teleskill CLI (max over seeds) | teleskill Python | movement_primitives |")
    print("|---|---|---|---|---|")
    for cls, metrics in REPORT.items():
        for metric, cols in metrics.items():
            cell = lambda k: f"{max(cols[k]):.4g}" if k in cols else "—"
            print(f"| {cls} | {metric} | {cell('cli')} | {cell('python')} | {cell('movement_primitives')} |")


if __name__ == "__main__":
    main()

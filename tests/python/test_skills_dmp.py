"""teleskill DMPs against the peer movement_primitives (pip `movement-primitives`) on demos
generated here: min-jerk reach, curved path through via-points, pick-and-place A→B then goal C,
150° rotations (one crossing the quaternion sign flip), 1 mm / 2 mrad noise, goal == start,
and a sequence of two primitives meeting at a non-zero junction velocity.

teleskill is driven through its CLI (`teleskill dmp fit|rollout|sequence`), the peer in-process.
Every number asserted is measured here; the peer's numbers are printed next to ours (`pytest -s`).
"""
import csv
import os
import pathlib
import subprocess

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN") or str(ROOT / "target" / "release" / "teleskill")
DT = 1e-3
DURATION = 2.0
N_BASIS = 50

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


# ---------------------------------------------------------------- quaternion helpers (w, x, y, z)
def qmul(a, b):
    aw, ax, ay, az = np.moveaxis(np.asarray(a), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def qaxis(axis, angle):
    axis = np.asarray(axis, float)
    axis = axis / np.linalg.norm(axis)
    angle = np.asarray(angle, float)[..., None]
    return np.concatenate([np.cos(angle / 2), np.sin(angle / 2) * axis], axis=-1)


def qangle(a, b):
    """Rotation angle between orientations, sign-invariant [rad]."""
    d = np.abs(np.sum(np.asarray(a) * np.asarray(b), axis=-1)).clip(0, 1)
    return 2 * np.arccos(d)


def small_rotations(rng, n, sigma):
    v = rng.normal(0, sigma, (n, 3))
    ang = np.linalg.norm(v, axis=1)
    axis = v / np.maximum(ang, 1e-300)[:, None]
    return np.concatenate([np.cos(ang / 2)[:, None], np.sin(ang / 2)[:, None] * axis], axis=1)


# ---------------------------------------------------------------- demos
def min_jerk(s):
    s = np.clip(s, 0, 1)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def time_grid(duration=DURATION, dt=DT):
    return np.linspace(0, duration, int(round(duration / dt)) + 1)


def demo_reach():
    t = time_grid()
    s = min_jerk(t / DURATION)
    a, b = np.array([0.40, -0.20, 0.30]), np.array([0.65, 0.10, 0.20])
    P = a + np.outer(s, b - a)
    Q = qaxis([0, 0, 1], 0.6 * s) @ np.eye(4)
    Q = qmul(Q, qaxis([1, 0, 0], np.pi))  # tool pointing down
    return t, P, Q


def demo_curved():
    t = time_grid()
    s = min_jerk(t / DURATION)
    via = np.array([[0.40, -0.20, 0.30], [0.50, -0.05, 0.42], [0.62, 0.05, 0.38], [0.70, 0.20, 0.25]])
    chord = np.r_[0, np.cumsum(np.linalg.norm(np.diff(via, axis=0), axis=1))]
    spline = CubicSpline(chord / chord[-1], via, bc_type="natural")
    P = spline(s)
    Q = qmul(qaxis([0.3, -0.2, 1.0], np.deg2rad(60) * s), qaxis([1, 0, 0], np.pi))
    return t, P, Q


def demo_pick_place(a=(0.40, -0.20, 0.20), b=(0.60, 0.10, 0.20)):
    t = time_grid()
    s = min_jerk(t / DURATION)
    a, b = np.array(a), np.array(b)
    P = a + np.outer(s, b - a) + np.outer(np.sin(np.pi * s), [0, 0, 0.12])
    Q = qmul(qaxis([0, 0, 1], np.deg2rad(40) * s), qaxis([1, 0, 0], np.pi))
    return t, P, Q


def demo_rot150():
    t = time_grid()
    s = min_jerk(t / DURATION)
    P = np.array([0.5, 0.0, 0.4]) + np.outer(s, [0.05, 0.02, -0.03])
    Q = qmul(qaxis([0.2, 0.3, 1.0], np.deg2rad(150) * s), qaxis([1, 0, 0], 0.5))
    return t, P, Q


def demo_signflip():
    """150° about z from 105° to 255°: w = cos(θ/2) crosses 0; stored with w ≥ 0, so the data flip sign."""
    t = time_grid()
    s = min_jerk(t / DURATION)
    P = np.array([0.5, 0.1, 0.35]) + np.outer(s, [-0.04, 0.06, 0.0])
    Q = qaxis([0, 0, 1], np.deg2rad(105 + 150 * s))
    Q[Q[:, 0] < 0] *= -1
    assert np.any(Q[:-1, 0] * Q[1:, 0] < 0) or np.any(np.sum(Q[:-1] * Q[1:], axis=1) < 0)
    return t, P, Q


def demo_loop():
    """Goal == start: a closed loop in the horizontal plane."""
    t = time_grid()
    s = min_jerk(t / DURATION)
    c = np.array([0.5, 0.0, 0.3])
    P = c + np.stack([0.08 * np.sin(2 * np.pi * s), 0.05 * (1 - np.cos(2 * np.pi * s)), 0.02 * np.sin(np.pi * s)], axis=1)
    Q = np.tile(qaxis([1, 0, 0], np.pi), (len(t), 1))
    return t, P, Q


def add_noise(P, Q, seed, sigma_p=1e-3, sigma_o=2e-3):
    rng = np.random.default_rng(seed)
    Pn = P + rng.normal(0, sigma_p, P.shape)
    Qn = qmul(small_rotations(rng, len(Q), sigma_o), Q)
    return Pn, Qn


DEMOS = {"reach": demo_reach, "curved": demo_curved, "pick_place": demo_pick_place,
         "rot150": demo_rot150, "signflip": demo_signflip}


# ---------------------------------------------------------------- CLI and peer wrappers
def run(*args, check=True):
    p = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True, timeout=60)
    if check and p.returncode != 0:
        raise AssertionError(f"teleskill {' '.join(map(str, args))} failed: {p.stderr}")
    return p


def write_csv(path, t, P, Q=None):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t", "x", "y", "z"] + (["qw", "qx", "qy", "qz"] if Q is not None else []))
        for i in range(len(t)):
            w.writerow([repr(float(t[i]))] + [repr(float(v)) for v in P[i]] + ([repr(float(v)) for v in Q[i]] if Q is not None else []))


def read_csv(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 0], data[:, 1:4], (data[:, 4:8] if data.shape[1] >= 8 else None)


def fit(tmp_path, name, t, P, Q, *extra):
    demo, skill = tmp_path / f"{name}.csv", tmp_path / f"{name}.json"
    write_csv(demo, t, P, Q)
    run("dmp", "fit", "--demo", demo, "--out", skill, "--basis", N_BASIS, *extra)
    return skill


def rollout(tmp_path, skill, start=None, goal=None, **kw):
    out = tmp_path / f"traj_{skill.stem}_{abs(hash((str(start), str(goal), str(kw))))}.csv"
    args = ["dmp", "rollout", "--skill", skill, "--out", out]
    if start is not None:
        args += ["--start", ",".join(repr(float(v)) for v in start)]
    if goal is not None:
        args += ["--goal", ",".join(repr(float(v)) for v in goal)]
    for k, v in kw.items():
        args += [f"--{k}", v]
    run(*args)
    return read_csv(out)


def peer(t, P, Q, start=None, goal=None, smooth_scaling=False):
    from movement_primitives.dmp import CartesianDMP
    Y = np.hstack([P, Q])
    dmp = CartesianDMP(execution_time=t[-1], dt=DT, n_weights_per_dim=N_BASIS, smooth_scaling=smooth_scaling)
    dmp.imitate(t, Y)
    dmp.configure(start_y=Y[0] if start is None else np.asarray(start), goal_y=Y[-1] if goal is None else np.asarray(goal))
    T, Yr = dmp.open_loop()
    n = min(len(T), len(t))
    return T[:n], Yr[:n, :3], Yr[:n, 3:]


def errors(P, Q, Pr, Qr):
    n = min(len(P), len(Pr))
    ep = np.linalg.norm(P[:n] - Pr[:n], axis=1)
    eo = qangle(Q[:n], Qr[:n])
    return ep, eo


def peak_accel(P, dt=DT):
    a = np.diff(P, 2, axis=0) / dt ** 2
    return np.linalg.norm(a, axis=1).max()


# ---------------------------------------------------------------- tests
@pytest.mark.parametrize("name", list(DEMOS))
def test_clean_reproduction(tmp_path, name):
    t, P, Q = DEMOS[name]()
    skill = fit(tmp_path, name, t, P, Q)
    _, Pr, Qr = rollout(tmp_path, skill)
    ep, eo = errors(P, Q, Pr, Qr)
    _, Pp, Qp = peer(t, P, Q)
    pp, po = errors(P, Q, Pp, Qp)
    print(f"\n[{name}] clean max error: teleskill {ep.max()*1e3:.3f} mm / {eo.max()*1e3:.3f} mrad;"
          f" movement_primitives {pp.max()*1e3:.3f} mm / {po.max()*1e3:.3f} mrad")
    assert len(Pr) == len(t)
    assert ep.max() <= 0.3e-3 and eo.max() <= 1.5e-3
    # The peer reproduces the same demo (the metric and the demo are sound) ...
    assert pp.max() < 5e-3 and po.max() < 20e-3
    # ... and the timing is the demo's: peak speed and the time it is reached match the generator.
    v_demo, v_ours = np.linalg.norm(np.diff(P, axis=0), axis=1) / DT, np.linalg.norm(np.diff(Pr, axis=0), axis=1) / DT
    assert abs(v_ours.max() - v_demo.max()) <= 0.01 * v_demo.max()
    assert abs(int(v_ours.argmax()) - int(v_demo.argmax())) <= 0.01 * len(t)


@pytest.mark.parametrize("name", ["reach", "curved", "pick_place", "signflip"])
def test_noisy_demo_against_clean_truth(tmp_path, name):
    t, P, Q = DEMOS[name]()
    Pn, Qn = add_noise(P, Q, seed=len(name))
    skill = fit(tmp_path, name + "_noisy", t, Pn, Qn)
    _, Pr, Qr = rollout(tmp_path, skill)
    ep, eo = errors(P, Q, Pr, Qr)
    _, Pp, Qp = peer(t, Pn, Qn)
    pp, po = errors(P, Q, Pp, Qp)
    print(f"\n[{name}] noisy vs clean truth: teleskill max {ep.max()*1e3:.3f} mm / {eo.max()*1e3:.3f} mrad"
          f" (median {np.median(ep)*1e3:.3f} mm); movement_primitives median {np.median(pp)*1e3:.1f} mm,"
          f" max {pp.max()*1e3:.1f} mm / {po.max()*1e3:.1f} mrad")
    assert ep.max() <= 1e-3 and eo.max() <= 2e-3
    assert np.median(ep) < np.median(pp)


def test_pick_place_new_goal(tmp_path):
    t, P, Q = demo_pick_place()
    skill = fit(tmp_path, "pp", t, P, Q)
    goal_q = qmul(qaxis([0, 0, 1], np.deg2rad(70)), qaxis([1, 0, 0], np.pi))
    C = np.array([0.55, 0.30, 0.25])
    goal = np.r_[C, goal_q]
    start = np.r_[P[0], Q[0]]
    _, Pr, Qr = rollout(tmp_path, skill, start=start, goal=goal, hold=1.0)
    k = len(t) - 1  # the demonstrated end; the rollout holds 1 s longer
    end_p = np.linalg.norm(Pr[k] - C)
    end_o = qangle(Qr[k], goal_q)
    settle_p = np.linalg.norm(Pr[k:] - C, axis=1)
    ours_acc = peak_accel(Pr[: k + 1])
    scale = np.linalg.norm(C - P[0]) / np.linalg.norm(P[-1] - P[0])
    demo_acc = peak_accel(P)
    _, Pp, Qp = peer(t, P, Q, start=start, goal=goal)
    _, Ps, Qs = peer(t, P, Q, start=start, goal=goal, smooth_scaling=True)
    print(f"\n[pick-place A→B, new goal C] teleskill end error {end_p*1e3:.4f} mm / {end_o*1e3:.4f} mrad"
          f" (after the end: max {settle_p.max()*1e3:.4f} mm, final {settle_p[-1]*1e3:.4f} mm),"
          f" peak accel {ours_acc:.2f} m/s² vs demo×scale {demo_acc*scale:.2f};"
          f" movement_primitives: plain peak accel {peak_accel(Pp):.2f} m/s² end error {np.linalg.norm(Pp[-1]-C)*1e3:.2f} mm;"
          f" smooth_scaling end error {np.linalg.norm(Ps[-1]-C)*1e3:.2f} mm")
    assert end_p <= 0.01e-3 and end_o <= 0.1e-3
    # It stays at the goal afterwards (no drift from a forcing term still acting).
    assert settle_p.max() <= 0.1e-3 and settle_p[-1] <= 0.01e-3
    assert ours_acc <= 1.5 * demo_acc * scale
    # The shape is kept: the rollout is the demo rotated and scaled about the start (Koutras &
    # Doulgeri 2020: S = k·R(a→b), k = |b|/|a|; here k < 1.5, below the shape-gain cap).
    a_vec, b_vec = P[-1] - P[0], C - P[0]
    ua, ub = a_vec / np.linalg.norm(a_vec), b_vec / np.linalg.norm(b_vec)
    kx = np.cross(ua, ub)
    K = np.array([[0, -kx[2], kx[1]], [kx[2], 0, -kx[0]], [-kx[1], kx[0], 0]])
    R = np.eye(3) + K + K @ K / (1 + ua @ ub)
    assert scale < 1.5
    truth = P[0] + (scale * (R @ (P - P[0]).T)).T
    shape_err = np.linalg.norm(Pr[: k + 1] - truth, axis=1).max()
    print(f"  shape vs the demo rotated and scaled: {shape_err*1e3:.3f} mm")
    assert shape_err <= 0.5e-3


def test_goal_equals_start(tmp_path):
    # A demo whose goal equals its start (a loop) is reproduced, not collapsed or blown up.
    t, P, Q = demo_loop()
    skill = fit(tmp_path, "loop", t, P, Q)
    _, Pr, Qr = rollout(tmp_path, skill)
    ep, eo = errors(P, Q, Pr, Qr)
    _, Pp, Qp = peer(t, P, Q)
    pp, _ = errors(P, Q, Pp, Qp)
    print(f"\n[goal == start demo] teleskill {ep.max()*1e3:.3f} mm, movement_primitives {pp.max()*1e3:.3f} mm")
    assert ep.max() <= 0.3e-3 and eo.max() <= 1.5e-3
    # A reach asked to go nowhere (goal == start) stays finite and near the start.
    t, P, Q = demo_reach()
    skill = fit(tmp_path, "reach", t, P, Q)
    start = np.r_[P[0], Q[0]]
    _, Pr, Qr = rollout(tmp_path, skill, start=start, goal=start)
    assert np.all(np.isfinite(Pr)) and np.all(np.isfinite(Qr))
    assert np.linalg.norm(Pr - P[0], axis=1).max() < 1e-3
    assert qangle(Qr, Q[0]).max() < 1e-3


def test_diagonal_scaling_is_ill_posed_but_default_is_not(tmp_path):
    # A demo that barely moves along y: the classical per-axis factor (g−p0)_y/(g_d−p0_d)_y explodes.
    t = time_grid()
    s = min_jerk(t / DURATION)
    P = np.array([0.4, 0.0, 0.3]) + np.outer(s, [0.25, 2e-4, 0.0]) + np.outer(np.sin(np.pi * s), [0, 0.03, 0.05])
    Q = np.tile([1.0, 0, 0, 0], (len(t), 1))
    goal = np.r_[P[-1] + [0, 0.1, 0], Q[-1]]
    default = fit(tmp_path, "thin", t, P, Q)
    diagonal = fit(tmp_path, "thin_diag", t, P, Q, "--scaling", "diagonal")
    _, Pd, _ = rollout(tmp_path, default, goal=goal)
    _, Pg, _ = rollout(tmp_path, diagonal, goal=goal)
    extent = np.linalg.norm(goal[:3] - P[0])
    dev_default = np.linalg.norm(Pd - P[0], axis=1).max()
    dev_diag = np.linalg.norm(Pg - P[0], axis=1).max()
    print(f"\n[near-zero demo axis] max excursion: rotation_scale {dev_default:.3f} m, diagonal {dev_diag:.3f} m")
    assert dev_default < 1.5 * extent
    assert dev_diag > 5 * extent


def test_sequence_junction_velocity(tmp_path):
    # One demo through a via-point at speed, split there into two primitives.
    t = time_grid(3.0)
    s = min_jerk(t / 3.0)
    via = np.array([[0.40, -0.20, 0.30], [0.50, 0.00, 0.40], [0.65, 0.10, 0.30], [0.70, 0.25, 0.25]])
    chord = np.r_[0, np.cumsum(np.linalg.norm(np.diff(via, axis=0), axis=1))]
    P = CubicSpline(chord / chord[-1], via, bc_type="natural")(s)
    Q = qmul(qaxis([0, 0, 1], 0.5 * s), qaxis([1, 0, 0], np.pi))
    k = len(t) // 2
    v_demo = np.linalg.norm(P[k + 1] - P[k - 1]) / (2 * DT)
    a = fit(tmp_path, "seg_a", t[: k + 1], P[: k + 1], Q[: k + 1])
    b = fit(tmp_path, "seg_b", t[k:] - t[k], P[k:], Q[k:])
    out = tmp_path / "seq.csv"
    run("dmp", "sequence", "--skill", a, "--skill", b, "--out", out)
    ts, Ps, Qs = read_csv(out)
    ep, eo = errors(P, Q, Ps, Qs)
    v = np.linalg.norm(np.diff(Ps, axis=0), axis=1) / DT
    v_junction = v[k - 1: k + 1].mean()
    dv = np.abs(np.diff(v))
    # Peer: two CartesianDMPs chained, the second started at the first's end state.
    from movement_primitives.dmp import CartesianDMP
    d1 = CartesianDMP(execution_time=t[k], dt=DT, n_weights_per_dim=N_BASIS)
    d1.imitate(t[: k + 1], np.hstack([P[: k + 1], Q[: k + 1]]))
    T1, Y1 = d1.open_loop()
    d2 = CartesianDMP(execution_time=t[-1] - t[k], dt=DT, n_weights_per_dim=N_BASIS)
    d2.imitate(t[k:] - t[k], np.hstack([P[k:], Q[k:]]))
    d2.configure(start_y=Y1[-1])
    T2, Y2 = d2.open_loop()
    peer_v = np.linalg.norm(Y1[-1, :3] - Y1[-3, :3]) / (2 * DT)
    print(f"\n[sequence] demo junction speed {v_demo:.4f} m/s, teleskill {v_junction:.4f} m/s"
          f" (max error {ep.max()*1e3:.3f} mm), movement_primitives chained {peer_v:.4f} m/s")
    assert abs(v_junction - v_demo) <= 0.05 * v_demo
    # Continuity: no velocity jump at the junction larger than elsewhere on the path.
    assert dv[k - 3: k + 3].max() <= 2 * np.percentile(dv, 99) + 1e-9
    assert ep.max() < 2e-3

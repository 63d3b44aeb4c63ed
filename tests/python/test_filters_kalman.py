"""teleskill's F/T Kalman filter against filterpy on identical data (≤1e-9).

Both run predict→update each sample with the same F, H, Q, R built independently here; a NaN
row is a missing measurement (filterpy: update(None)). filterpy's update is the Joseph form.
"""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

filterpy_kalman = pytest.importorskip("filterpy.kalman")

REPO = Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN", str(REPO / "target" / "release" / "teleskill"))
TOL = 1e-9


def run_filter(tmp_path, spec, data):
    spec_path, in_path, out_path = tmp_path / "spec.json", tmp_path / "in.csv", tmp_path / "out.csv"
    spec_path.write_text(json.dumps(spec))
    np.savetxt(in_path, data, delimiter=",", fmt="%.17g")
    proc = subprocess.run([BIN, "metrics", "filter", "--spec", spec_path, "--in", in_path, "--out", out_path], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return np.loadtxt(out_path, delimiter=",", ndmin=2)


def wrench_series(rng, n, dt):
    t = np.arange(n) * dt
    truth = np.stack([5 * np.sin(2 * np.pi * (0.5 + i) * t) + i for i in range(6)], axis=1)
    return truth + rng.normal(0, 0.3, truth.shape)


def peer(dim_x, F, Q, R, x0, P0, z):
    kf = filterpy_kalman.KalmanFilter(dim_x=dim_x, dim_z=6)
    kf.F, kf.Q, kf.R = F, Q, R
    kf.H = np.hstack([np.eye(6), np.zeros((6, dim_x - 6))])
    kf.x = x0.reshape(-1, 1).copy()
    kf.P = P0.copy()
    xs, ps = [], []
    for row in z:
        kf.predict()
        kf.update(None if np.isnan(row).any() else row.reshape(-1, 1))
        xs.append(kf.x.ravel().copy())
        ps.append(kf.P.copy())
    return np.array(xs), np.array(ps)


def test_constant_model_matches_filterpy(tmp_path):
    rng = np.random.default_rng(1)
    dt, n = 0.001, 1500
    z = wrench_series(rng, n, dt)
    z[[100, 101, 777], 2] = np.nan
    q = [0.5, 0.4, 0.3, 0.02, 0.03, 0.01]
    r = [0.09, 0.1, 0.08, 0.004, 0.005, 0.003]
    x0 = rng.normal(0, 1, 6)
    a = rng.normal(0, 0.3, (6, 6))
    p0 = a @ a.T + np.eye(6)
    out = run_filter(tmp_path, {"kind": "kalman", "model": "constant", "dt": dt, "q": q, "r": r, "x0": x0.tolist(), "p0": p0.tolist()}, z)
    xs, ps = peer(6, np.eye(6), np.diag(q) * dt, np.diag(r), x0, p0, z)
    assert out.shape == (n, 6 + 36 + 1)
    err_x = np.max(np.abs(out[:, :6] - xs))
    err_p = np.max(np.abs(out[:, 6:42].reshape(n, 6, 6) - ps))
    print(f"kalman constant: max |Δx| = {err_x:.3e}, max |ΔP| = {err_p:.3e}")
    assert err_x <= TOL and err_p <= TOL
    status = out[:, -1]
    assert status[100] == 1 and status[777] == 1 and np.count_nonzero(status) == 3
    # The filter actually filters: closer to the truth than the raw samples.
    assert np.std(np.diff(out[200:, 0])) < 0.5 * np.std(np.diff(z[200:, 0]))


def test_constant_rate_model_matches_filterpy(tmp_path):
    rng = np.random.default_rng(2)
    dt, n = 0.002, 1000
    z = wrench_series(rng, n, dt)
    z[500] = np.nan
    q = [20.0, 15.0, 30.0, 1.0, 0.5, 0.8]
    r = [0.09] * 3 + [0.004] * 3
    F = np.eye(12)
    F[:6, 6:] = dt * np.eye(6)
    Q = np.zeros((12, 12))
    for i, qi in enumerate(q):
        Q[i, i] = qi * dt**3 / 3
        Q[i, i + 6] = Q[i + 6, i] = qi * dt**2 / 2
        Q[i + 6, i + 6] = qi * dt
    x0 = np.zeros(12)
    p0 = np.eye(12) * 2.0
    out = run_filter(tmp_path, {"kind": "kalman", "model": "constant_rate", "dt": dt, "q": q, "r": r, "p0": p0.tolist()}, z)
    xs, ps = peer(12, F, Q, np.diag(r), x0, p0, z)
    err_x = np.max(np.abs(out[:, :12] - xs))
    err_p = np.max(np.abs(out[:, 12:156].reshape(n, 12, 12) - ps))
    print(f"kalman constant-rate: max |Δx| = {err_x:.3e}, max |ΔP| = {err_p:.3e}")
    assert err_x <= TOL and err_p <= TOL
    assert out[500, -1] == 1


def test_gate_rejects_spikes_and_counts(tmp_path):
    rng = np.random.default_rng(3)
    dt, n = 0.001, 600
    z = 2.0 + rng.normal(0, 0.1, (n, 6))
    spikes = [150, 300, 451]
    z[spikes, 1] += 25.0
    out = run_filter(tmp_path, {"kind": "kalman", "dt": dt, "q": [1e-3] * 6, "r": [0.01] * 6, "x0": [2.0] * 6, "p0_scale": 0.01, "gate": 22.457744}, z)
    status = out[:, -1]
    assert list(np.flatnonzero(status == 2)) == spikes
    # The state right after a rejected spike equals the state before it (constant model).
    for s in spikes:
        assert np.array_equal(out[s, :6], out[s - 1, :6])
    assert np.max(np.abs(out[-1, :6] - 2.0)) < 0.05


def test_invalid_spec_is_a_clear_error(tmp_path):
    spec = {"kind": "kalman", "dt": 0.001, "q": [1] * 6, "r": [1, 1, 1, 0, 1, 1]}
    (tmp_path / "s.json").write_text(json.dumps(spec))
    np.savetxt(tmp_path / "i.csv", np.zeros((3, 6)), delimiter=",")
    proc = subprocess.run([BIN, "metrics", "filter", "--spec", tmp_path / "s.json", "--in", tmp_path / "i.csv", "--out", tmp_path / "o.csv"], capture_output=True, text=True)
    assert proc.returncode != 0
    assert "R is not symmetric positive definite" in proc.stderr

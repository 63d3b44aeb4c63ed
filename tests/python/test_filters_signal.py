"""Signal filters against scipy.signal on identical data: 2nd-order Butterworth (butter +
lfilter, zero and steady-state initial conditions) and Savitzky–Golay (savgol_filter,
mode='interp') to ≤1e-9; libfranka's low-pass against its published formula and test values;
moving average against numpy; the critically-damped reference filter against its closed form."""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

signal = pytest.importorskip("scipy.signal")

REPO = Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN", str(REPO / "target" / "release" / "teleskill"))
TOL = 1e-9


def run_filter(tmp_path, spec, data, check=True):
    spec_path, in_path, out_path = tmp_path / "spec.json", tmp_path / "in.csv", tmp_path / "out.csv"
    spec_path.write_text(json.dumps(spec))
    np.savetxt(in_path, np.atleast_2d(np.asarray(data).T).T if np.ndim(data) == 1 else data, delimiter=",", fmt="%.17g")
    proc = subprocess.run([BIN, "metrics", "filter", "--spec", spec_path, "--in", in_path, "--out", out_path], capture_output=True, text=True)
    if not check:
        return proc
    assert proc.returncode == 0, proc.stderr
    return np.loadtxt(out_path, delimiter=",", ndmin=2)


def noisy(rng, n, channels):
    t = np.arange(n)
    return np.stack([np.sin(0.01 * (c + 1) * t) + 0.3 * rng.normal(size=n) for c in range(channels)], axis=1)


@pytest.mark.parametrize("fs,fc", [(1000.0, 30.0), (1000.0, 200.0), (200.0, 4.0), (500.0, 1.0)])
def test_butterworth_matches_scipy(tmp_path, fs, fc):
    rng = np.random.default_rng(int(fc))
    x = noisy(rng, 3000, 3)
    b, a = signal.butter(2, fc / (fs / 2))
    out = run_filter(tmp_path, {"kind": "butterworth", "dt": 1 / fs, "cutoff_hz": fc, "init": "zero"}, x)
    ref = signal.lfilter(b, a, x, axis=0)
    err = np.max(np.abs(out - ref)) / max(1.0, np.max(np.abs(ref)))
    print(f"butterworth fs={fs} fc={fc}: max rel err {err:.3e}")
    assert err <= TOL
    out_ss = run_filter(tmp_path, {"kind": "butterworth", "dt": 1 / fs, "cutoff_hz": fc, "init": "first_sample"}, x)
    zi = signal.lfilter_zi(b, a)
    ref_ss = np.stack([signal.lfilter(b, a, x[:, c], zi=zi * x[0, c])[0] for c in range(3)], axis=1)
    assert np.max(np.abs(out_ss - ref_ss)) <= TOL


def test_butterworth_rejects_nan_and_bad_cutoff(tmp_path):
    x = np.sin(np.arange(200) * 0.05)
    x_nan = x.copy()
    x_nan[50] = np.nan
    b, a = signal.butter(2, 20 / 500)
    out = run_filter(tmp_path, {"kind": "butterworth", "dt": 1e-3, "cutoff_hz": 20}, x_nan)[:, 0]
    ref = signal.lfilter(b, a, np.delete(x, 50))
    # The NaN sample is skipped: output holds its last value there, then continues as if absent.
    assert out[50] == out[49]
    assert np.max(np.abs(np.delete(out, 50) - ref)) <= TOL
    proc = run_filter(tmp_path, {"kind": "butterworth", "dt": 1e-3, "cutoff_hz": 600}, x, check=False)
    assert proc.returncode != 0 and "Nyquist" in proc.stderr


@pytest.mark.parametrize("window,order,deriv", [(11, 3, 0), (21, 2, 0), (7, 4, 0), (15, 3, 1), (9, 2, 2), (31, 5, 0)])
def test_savgol_matches_scipy(tmp_path, window, order, deriv):
    rng = np.random.default_rng(window * 10 + order)
    x = noisy(rng, 400, 2) * 3.0
    delta = 0.01
    out = run_filter(tmp_path, {"kind": "savgol", "window": window, "polyorder": order, "deriv": deriv, "delta": delta}, x)
    ref = signal.savgol_filter(x, window, order, deriv=deriv, delta=delta, axis=0, mode="interp")
    err = np.max(np.abs(out - ref)) / max(1.0, np.max(np.abs(ref)))
    print(f"savgol w={window} p={order} d={deriv}: max rel err {err:.3e}")
    assert err <= TOL


def test_savgol_errors(tmp_path):
    x = np.arange(5.0)
    proc = run_filter(tmp_path, {"kind": "savgol", "window": 7, "polyorder": 2}, x, check=False)
    assert proc.returncode != 0 and "need at least 7" in proc.stderr
    proc = run_filter(tmp_path, {"kind": "savgol", "window": 4, "polyorder": 2}, np.arange(20.0), check=False)
    assert proc.returncode != 0 and "odd" in proc.stderr
    x = np.arange(20.0)
    x[3] = np.nan
    proc = run_filter(tmp_path, {"kind": "savgol", "window": 5, "polyorder": 2}, x, check=False)
    assert proc.returncode != 0 and "NaN" in proc.stderr


def test_franka_lowpass_matches_libfranka_formula(tmp_path):
    rng = np.random.default_rng(5)
    x = rng.normal(size=(500, 2))
    dt, fc = 0.001, 100.0
    out = run_filter(tmp_path, {"kind": "franka_lowpass", "dt": dt, "cutoff_hz": fc}, x)
    gain = dt / (dt + 1.0 / (2 * np.pi * fc))
    ref = np.empty_like(x)
    ref[0] = x[0]
    for k in range(1, len(x)):
        ref[k] = gain * x[k] + (1 - gain) * ref[k - 1]
    assert np.max(np.abs(out - ref)) <= 1e-12
    # libfranka test/lowpass_filter_tests.cpp pinned values, one step from 0 towards 1.
    for fc, expect in [(100.0, 0.3859), (500.0, 0.7585), (900.0, 0.8497)]:
        y = run_filter(tmp_path, {"kind": "franka_lowpass", "dt": 0.001, "cutoff_hz": fc}, np.array([0.0, 1.0]))[1, 0]
        assert abs(y - expect) < 1e-4


def test_moving_average_matches_numpy(tmp_path):
    rng = np.random.default_rng(6)
    x = rng.normal(size=1000) + 100.0
    w = 25
    out = run_filter(tmp_path, {"kind": "moving_average", "window": w}, x)[:, 0]
    full = np.convolve(x, np.ones(w) / w, mode="valid")
    assert np.max(np.abs(out[w - 1:] - full)) <= 1e-10
    assert np.allclose(out[: w - 1], np.cumsum(x[: w - 1]) / np.arange(1, w), rtol=0, atol=1e-10)


def test_critically_damped_step_response(tmp_path):
    dt, w = 0.001, 15.0
    x = np.zeros(800)
    x[1:] = 0.2
    out = run_filter(tmp_path, {"kind": "critically_damped", "dt": dt, "natural_frequency": w}, x)[:, 0]
    t = np.arange(800) * dt
    ref = 0.2 * (1 - (1 + w * t) * np.exp(-w * t))
    assert np.max(np.abs(out - ref)) <= 1e-12
    assert np.all(np.diff(out) >= 0) and out.max() <= 0.2

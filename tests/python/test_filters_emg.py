"""EMG chain (8 channels at 200 Hz, Myo) against scipy/numpy on identical data: the envelope is
scipy `lfilter(butter(2, fc/(fs/2)), |x|)` to ≤1e-9; normalisation, co-contraction and the
stiffness map follow their formulas exactly; a NaN sample is rejected with the state kept."""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

signal = pytest.importorskip("scipy.signal")

REPO = Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN", str(REPO / "target" / "release" / "teleskill"))
FS = 200.0


def run(tmp_path, spec, data):
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    np.savetxt(tmp_path / "in.csv", data, delimiter=",", fmt="%.17g")
    proc = subprocess.run([BIN, "metrics", "filter", "--spec", tmp_path / "spec.json", "--in", tmp_path / "in.csv", "--out", tmp_path / "out.csv"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return np.loadtxt(tmp_path / "out.csv", delimiter=",", ndmin=2)


def myo_like(rng, n):
    """8-bit signed bursts: flexors (ch 0–3) active in the first half, both groups co-contract later."""
    t = np.arange(n) / FS
    gain = np.zeros((n, 8))
    gain[: n // 2, :4] = 60
    gain[n // 2:, :] = 45
    raw = gain * rng.normal(size=(n, 8)) + 2 * rng.normal(size=(n, 8))
    return np.clip(np.round(raw), -128, 127), t


def test_emg_chain_matches_scipy(tmp_path):
    rng = np.random.default_rng(8)
    raw, _ = myo_like(rng, 2000)
    raw[700, 3] = np.nan
    rest = np.full(8, 1.6)
    mvc = np.array([50.0, 48, 52, 47, 40, 42, 39, 41])
    ag = [True] * 4 + [False] * 4
    ant = [False] * 4 + [True] * 4
    spec = {"kind": "emg", "dt": 1 / FS, "cutoff_hz": 4.0, "rest": rest.tolist(), "mvc": mvc.tolist(), "agonist": ag, "antagonist": ant,
            "cocontraction_low": 0.1, "cocontraction_high": 0.6, "min_scale": 0.25, "max_scale": 1.0}
    out = run(tmp_path, spec, raw)
    keep = ~np.isnan(raw).any(axis=1)
    b, a = signal.butter(2, 4.0 / (FS / 2))
    env_ref = signal.lfilter(b, a, np.abs(raw[keep]), axis=0)
    env = out[keep, :8]
    err = np.max(np.abs(env - env_ref)) / np.max(np.abs(env_ref))
    print(f"emg envelope: max rel err vs scipy {err:.3e}")
    assert err <= 1e-9
    norm = np.clip((env_ref - rest) / (mvc - rest), 0, 1)
    assert np.max(np.abs(out[keep, 8:16] - norm)) <= 1e-9
    agon, antag = norm[:, :4].mean(axis=1), norm[:, 4:].mean(axis=1)
    cc = np.minimum(agon, antag)
    scale = 0.25 + 0.75 * np.clip((cc - 0.1) / 0.5, 0, 1)
    assert np.max(np.abs(out[keep, 18] - cc)) <= 1e-9
    assert np.max(np.abs(out[keep, 19] - scale)) <= 1e-9
    # The NaN row is rejected and repeats the previous output.
    assert out[700, -1] == 1 and np.array_equal(out[700, :20], out[699, :20])
    # Phases: flexors alone → low stiffness; co-contraction → higher.
    assert out[900, 19] < 0.3 and out[1900, 19] > 0.6

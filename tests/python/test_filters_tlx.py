"""`teleskill metrics tlx FILE.csv`: NASA-TLX raw/weighted scores, learning/execution time and
contact-force statistics per participant and interface, checked against numpy on a generated
study (7 participants × 2 interfaces, as in thesis §3.4)."""
import json
import os
import subprocess
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN", str(REPO / "target" / "release" / "teleskill"))
SUBSCALES = ["MD", "PD", "TD", "PE", "EF", "FR"]


def random_weights(rng):
    """Tallies of the 15 pairwise comparisons between the six subscales."""
    w = np.zeros(6, int)
    for i in range(6):
        for j in range(i + 1, 6):
            w[i if rng.random() < 0.5 else j] += 1
    return w


def make_study(tmp_path, rng):
    rows, truth = [], []
    for p in range(7):
        for iface in ["touchx", "mouse3d"]:
            ratings = rng.integers(0, 22, 6)
            weights = random_weights(rng)
            learn, execute = rng.uniform(60, 300), rng.uniform(30, 120)
            force = 10.0 + rng.normal(0, 1.0 if iface == "touchx" else 0.5, 500)
            ff = tmp_path / f"force_{p}_{iface}.csv"
            np.savetxt(ff, np.column_stack([np.arange(500) * 1e-3, force]), delimiter=",", header="t,fz", comments="", fmt="%.17g")
            rows.append([f"p{p}", iface, *ratings, *weights, f"{learn:.17g}", f"{execute:.17g}", ff.name])
            truth.append(dict(p=f"p{p}", iface=iface, ratings=ratings, weights=weights, learn=learn, execute=execute, force=force))
    header = ["participant", "interface", *SUBSCALES, *[f"w_{s}" for s in SUBSCALES], "learning_time_s", "execution_time_s", "force_file"]
    path = tmp_path / "study.csv"
    path.write_text("\n".join(",".join(map(str, r)) for r in [header, *rows]) + "\n")
    return path, truth


def test_tlx_summary_matches_numpy(tmp_path):
    rng = np.random.default_rng(2024)
    path, truth = make_study(tmp_path, rng)
    out_json = tmp_path / "summary.json"
    proc = subprocess.run([BIN, "metrics", "tlx", path, "--desired-force", "10", "--json", out_json], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "per interface" in proc.stdout and "touchx" in proc.stdout and "mouse3d" in proc.stdout
    doc = json.loads(out_json.read_text())
    assert len(doc["rows"]) == 14
    for row, t in zip(doc["rows"], truth):
        assert (row["participant"], row["interface"]) == (t["p"], t["iface"])
        assert abs(row["raw_tlx"] - t["ratings"].mean()) < 1e-12
        assert abs(row["weighted_tlx"] - (t["ratings"] * t["weights"]).sum() / 15.0) < 1e-12
        assert abs(row["force_mean"] - t["force"].mean()) < 1e-12
        assert abs(row["force_var"] - t["force"].var(ddof=1)) < 1e-10
        assert abs(row["force_mean_abs_error"] - np.abs(t["force"] - 10.0).mean()) < 1e-12
    for s in doc["interfaces"]:
        group = [t for t in truth if t["iface"] == s["interface"]]
        raw = np.array([t["ratings"].mean() for t in group])
        assert s["raw_tlx"]["n"] == 7
        assert abs(s["raw_tlx"]["mean"] - raw.mean()) < 1e-12 and abs(s["raw_tlx"]["std"] - raw.std(ddof=1)) < 1e-12
        md = np.array([t["ratings"][0] for t in group], float)
        assert abs(s["subscales"]["MD"]["mean"] - md.mean()) < 1e-12
        learn = np.array([t["learn"] for t in group])
        assert abs(s["learning_time_s"]["mean"] - learn.mean()) < 1e-9
        fvar = np.array([t["force"].var(ddof=1) for t in group])
        assert abs(s["force_var"]["mean"] - fvar.mean()) < 1e-10
    # The Touch X group was generated with the larger force variance (thesis Fig. 3.16).
    by = {s["interface"]: s for s in doc["interfaces"]}
    assert by["touchx"]["force_var"]["mean"] > by["mouse3d"]["force_var"]["mean"]


def test_tlx_bad_inputs_are_clear_errors(tmp_path):
    cases = {
        "missing.csv": ("participant,interface,MD,PD,TD,PE,EF\np1,a,1,2,3,4,5\n", "missing column 'FR'"),
        "range.csv": ("participant,interface,MD,PD,TD,PE,EF,FR\np1,a,1,2,3,4,5,25\n", "outside [0, scale_max]"),
        "weights.csv": ("participant,interface,MD,PD,TD,PE,EF,FR,w_MD,w_PD,w_TD,w_PE,w_EF,w_FR\np1,a,1,2,3,4,5,6,5,5,5,1,0,0\n", "sum to 15"),
        "nan.csv": ("participant,interface,MD,PD,TD,PE,EF,FR\np1,a,1,2,nan,4,5,6\n", "not finite"),
        "empty.csv": ("", "empty file"),
    }
    for name, (text, message) in cases.items():
        path = tmp_path / name
        path.write_text(text)
        proc = subprocess.run([BIN, "metrics", "tlx", path], capture_output=True, text=True)
        assert proc.returncode != 0, name
        assert message in proc.stderr, (name, proc.stderr)


def test_tlx_out_of_range_names_line_value_and_scale(tmp_path):
    """A rating outside the scale names the file line, the subscale, its value and the scale."""
    from conftest import run_teleskill
    p = tmp_path / "study.csv"
    p.write_text("participant,interface,MD,PD,TD,PE,EF,FR\n1,a,5,5,5,5,5,5\n2,a,5,5,5,5,5,99\n")
    proc = run_teleskill("metrics", "tlx", p, "--scale", "21", check=False)
    assert proc.returncode != 0
    assert "line 3: participant 2 / a: FR = 99 is outside the rating scale [0, 21]" in proc.stderr, proc.stderr
    assert "line 0" not in proc.stderr

"""Side-by-side policy benchmark: teleskill's tract inference (tsk_policy_infer over the C ABI,
normalisation and delta composition included) vs pip onnxruntime's session.run on the same
Chapter 8 reference model (tests/python/policy_models.py), single-threaded; plus the time the
executor adds to a 1 kHz tick, from `teleskill policy run`.

Not collected by pytest. Run (with the library copied into python/teleskill as in the README):
    PYTHONPATH=python OMP_NUM_THREADS=1 python3 tests/python/bench_policy.py
Prints one JSON object with both sides and the ratio (onnxruntime time / teleskill time).
"""
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
import numpy as np  # noqa: E402
import onnxruntime as ort  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = os.environ.get("TELESKILL_BIN") or str(ROOT / "target" / "release" / "teleskill")
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import policy_models  # noqa: E402
from teleskill.policy import Policy  # noqa: E402


def median_time(f, rounds=15, batch=20):
    for _ in range(batch):
        f()
    samples = []
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(batch):
            f()
        samples.append((time.perf_counter() - t) / batch)
    return float(np.median(samples))


def main():
    d = pathlib.Path(tempfile.mkdtemp())
    policy_models.reference(str(d), cases=1)
    p = Policy(d / "model.onnx", d / "spec.json")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(str(d / "model.onnx"), opts, providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(0)
    img = rng.random((1, 1, 64, 64), dtype=np.float32)
    obs = {"time": 0.0, "position": [0.3, 0.0, 0.5], "orientation": [0, 1, 0, 0]}
    feeds = {"image": img, "force": np.zeros((1, 6), np.float32), "pose": np.zeros((1, 7), np.float32)}
    # interleave the two sides so machine load hits both alike
    tsk, orts = [], []
    for _ in range(5):
        tsk.append(median_time(lambda: p.infer(obs, img)))
        orts.append(median_time(lambda: sess.run(None, feeds)))
    t_tsk, t_ort = float(np.median(tsk)), float(np.median(orts))
    run = json.loads(subprocess.run([BIN, "policy", "run", "--model", str(d / "model.onnx"), "--spec", str(d / "spec.json"),
                                     "--duration", "3"], capture_output=True, text=True, check=True).stdout)
    print(json.dumps({
        "teleskill_infer_us": t_tsk * 1e6, "onnxruntime_run_us": t_ort * 1e6, "ratio_ort_over_teleskill": t_ort / t_tsk,
        "policy_thread_inference_mean_us": run["inference_mean_s"] * 1e6,
        "executor_step_mean_us": run["executor_mean_s"] * 1e6, "executor_step_max_us": run["executor_max_s"] * 1e6,
    }))


if __name__ == "__main__":
    main()

"""Inference time of the Chapter 8 toy policy (64×64 conv encoder, force and pose MLPs,
product-of-experts fusion, next-step and N-step decoders): teleskill's runtime (tract, through
the C ABI from Python: normalisation, inference, de-normalisation to absolute waypoints) side by
side with onnxruntime (pip, CPU provider, one thread, raw tensors in and out) on the same model
and inputs, in one run. Prints the median of each and the ratio teleskill / onnxruntime.

    PYTHONPATH=python python3 bench/policy_vs_onnxruntime.py [ROUNDS]
"""
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "python"))
import policy_models  # noqa: E402
import teleskill  # noqa: E402


def median_time(fn, rounds):
    for _ in range(20):
        fn()
    ts = []
    for _ in range(rounds):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), float(np.percentile(ts, 99))


def main():
    import onnxruntime as ort
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    with tempfile.TemporaryDirectory() as d:
        policy_models.abi_cases(d, cases=1)
        pol = teleskill.Policy(os.path.join(d, "model.onnx"), os.path.join(d, "spec.json"))
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        sess = ort.InferenceSession(os.path.join(d, "model.onnx"), opts, providers=["CPUExecutionProvider"])
        rng = np.random.default_rng(1)
        image = rng.random(64 * 64).astype(np.float32)
        obs = {"time": 0.0, "position": [0.4, 0.0, 0.4], "orientation": [0.0, 1.0, 0.0, 0.0], "wrench": rng.standard_normal(6)}
        feeds = {"image": image.reshape(1, 1, 64, 64), "force": rng.standard_normal((1, 6)).astype(np.float32),
                 "pose": rng.standard_normal((1, 7)).astype(np.float32)}
        t_tsk, p99_tsk = median_time(lambda: pol.infer(obs, image=image), rounds)
        t_ort, p99_ort = median_time(lambda: sess.run(None, feeds), rounds)
    print(f"policy inference, {rounds} calls each (median / p99):")
    print(f"  teleskill (tract, C ABI, from Python): {t_tsk * 1e6:8.1f} us / {p99_tsk * 1e6:8.1f} us")
    print(f"  onnxruntime (CPU, 1 thread):           {t_ort * 1e6:8.1f} us / {p99_ort * 1e6:8.1f} us")
    print(f"  ratio teleskill / onnxruntime: {t_tsk / t_ort:.2f}")


if __name__ == "__main__":
    main()

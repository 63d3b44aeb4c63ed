"""Python at 1 kHz: per-step cost of a Controller.step loop in Python, side by side —
today's dict path (`out = ctrl.step(**fields)`: 13 fresh arrays per tick) and the reusable
output (`ctrl.step(out=o, **fields)`: arrays filled in place) — against the C step's own cost
(`teleskill bench control`'s impedance_step is the Rust step; here `bare` calls the C function
directly through cffi with prebuilt structs, the floor for any Python loop).
Prints one JSON line: median/p99 µs per step of each path and the ratio dict/out."""
import json
import sys
import time

import numpy as np

import teleskill
from teleskill import ffi, lib


def run(step, n):
    samples = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter_ns()
        step(k)
        samples[k] = time.perf_counter_ns() - t0
    return samples / 1e3


def main(n=20000):
    model = teleskill.Model.panda()
    q = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
    dq = np.zeros(7)
    w = np.zeros(6)
    results = {}
    for path in ("dict", "out", "bare"):
        ctrl = teleskill.Controller(model)
        first = ctrl.step(q=q, dq=dq, time=0.0)
        target = np.array(first["position"]) + np.array([0.01, 0.0, 0.0])
        o = ctrl.new_output()
        if path == "dict":
            def step(k):
                out = ctrl.step(q=q, dq=dq, time=k * 1e-3, wrench_ext=w, target_position=target, target_time=k * 1e-3)
                return out["tau"]
        elif path == "out":
            def step(k):
                ctrl.step(out=o, q=q, dq=dq, time=k * 1e-3, wrench_ext=w, target_position=target, target_time=k * 1e-3)
                return o.tau
        else:
            h, inp, oc = ctrl._h, ctrl._in, o._c

            def step(k):
                inp.time = k * 1e-3
                inp.target_time = k * 1e-3
                return lib.tsk_controller_step(h, inp, oc)
        run(step, 2000)  # warm-up
        s = run(step, n)
        results[path] = {"median_us": float(np.median(s)), "p99_us": float(np.percentile(s, 99))}
    results["ratio_dict_over_out"] = results["dict"]["median_us"] / results["out"]["median_us"]
    results["python_overhead_out_us"] = results["out"]["median_us"] - results["bare"]["median_us"]
    print(json.dumps(results))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20000)

"""Timing of the robot loop core, measured, not assumed (issue 11).

1. Compute time: tsk_robot_step (the loop core: supervision + reference + controller + safety)
   side by side with tsk_controller_step (the plain controller) on the same states, in a tight
   C-call loop from Python, with the core's own compute_ns; prints the ratio.
2. End to end at 1 kHz through libfranka 0.21 (pip pylibfranka) against franky-sim (default)
   or franka-sim with its reflexes on (`--sim franka-sim`: a run of 20 lost cycles aborts with
   communication_constraints_violation, as on the robot): for `--seconds` (≥ 60), with a
   CPU-burning process the benchmark starts, records per cycle the loop core's compute time,
   the Python-side step time, the wall period between two readOnce returns, libfranka's
   reported period and the robot-clock step (> 1 ms = cycles the client missed); prints
   median, p99, p99.9 and max.

    PYTHONPATH=python python3 bench/robot_loop_franky_sim.py [--seconds 60] [--no-burner] [--sim franka-sim]

Needs pip pylibfranka, franky-sim (and for franka-sim its venv, made by
tests/python/franka_sim_env.py); the teleskill library copied into python/teleskill (see
README). Starts and always stops its own simulator and burner. The C++ harness with
SCHED_FIFO is cpp/franka/bench/robot_loop_rt.cpp (CMake target bench_robot_loop_rt).
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np

import teleskill
from teleskill import ffi, lib


def stats(name, values_us):
    v = np.asarray(values_us, dtype=float)
    print(f"| {name} | {np.median(v):.1f} | {np.percentile(v, 99):.1f} | {np.percentile(v, 99.9):.1f} | {v.max():.1f} | {len(v)} |")


def compute_bench(n=20000):
    model = teleskill.fr3_model()
    core = teleskill.RobotLoop(model)
    cfg = ffi.new("tsk_controller_config *")
    lib.tsk_controller_config_default(model._h, cfg)
    ctrl = ffi.new("tsk_controller **")
    assert lib.tsk_controller_new(model._h, cfg, ctrl) == 0
    ctrl = ffi.gc(ctrl[0], lib.tsk_controller_free)
    q0 = [0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.785]
    s = core.c_state
    s.q = q0
    core.start()
    pose = core.controlled_pose(q0)
    inp = ffi.new("tsk_control_input *")
    out = ffi.new("tsk_control_output *")
    inp.q = q0
    inp.target_position = pose[12:15]
    inp.target_orientation = list(core.output.reference_orientation) if core.output.reference_orientation[0] else [1, 0, 0, 0]
    step_core, step_ctrl = lib.tsk_robot_step, lib.tsk_controller_step
    h, st, o = core._h, core.c_state, core.output
    t_core, t_ctrl, ns_core = [], [], []
    for k in range(n):
        t = 1e-3 * (k + 1)
        st.time = t
        st.dq[0] = 0.01 * np.sin(t)
        inp.time = t
        inp.target_time = t
        inp.dq[0] = st.dq[0]
        a = time.perf_counter_ns()
        step_core(h, st, o)
        b = time.perf_counter_ns()
        step_ctrl(ctrl, inp, out)
        c = time.perf_counter_ns()
        t_core.append((b - a) / 1e3)
        t_ctrl.append((c - b) / 1e3)
        ns_core.append(o.compute_ns / 1e3)
    print("\n### compute time per cycle [µs], from Python through cffi")
    print("| quantity | median | p99 | p99.9 | max | n |\n|---|---|---|---|---|---|")
    stats("tsk_robot_step (loop core, call from Python)", t_core)
    stats("tsk_controller_step (plain controller, call from Python)", t_ctrl)
    stats("loop core compute_ns (inside the library)", ns_core)
    print(f"ratio loop core / plain controller (medians, Python call): {np.median(t_core) / np.median(t_ctrl):.2f}")


def start_sim(which):
    """(process, stop function) of the simulator on 127.0.0.1."""
    if which == "franky-sim":
        proc = subprocess.Popen([shutil.which("franky-sim"), "-s", "mujoco", "--hostname", "127.0.0.1"], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True)

        def stop():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
        return stop
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "python"))
    from franka_sim_env import FrankaSim, ensure_venv
    import pathlib
    import tempfile

    python, _ = ensure_venv()
    sim = FrankaSim(python, pathlib.Path(tempfile.mkdtemp(prefix="teleskill-bench-")))
    return sim.stop


def loop_bench(seconds, burner, which):
    import pylibfranka

    stop_sim = start_sim(which)
    burn = None
    try:
        robot = None
        deadline = time.monotonic() + 120
        while robot is None:
            try:
                robot = pylibfranka.Robot("127.0.0.1", pylibfranka.RealtimeConfig.kIgnore)
            except Exception:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        if burner:
            burn = subprocess.Popen([sys.executable, "-c", "while True: pass"], start_new_session=True)
        state = robot.read_once()
        core = teleskill.RobotLoop(teleskill.fr3_model(), f_t_ee=list(state.F_T_EE))
        n = int(seconds * 1000)
        compute = np.zeros(n)
        step_wall = np.zeros(n)
        period_wall = np.zeros(n)
        period_lib = np.zeros(n)
        clock_step = np.zeros(n)
        success = np.ones(n)
        error = None
        ctrl = robot.start_torque_control()
        state, _ = ctrl.readOnce()
        core.start(state)
        out = core.output
        last = time.perf_counter_ns()
        t0 = prev_t = state.time.to_sec()
        wall0 = time.monotonic()
        k = 0
        try:
            for k in range(n):
                state, dur = ctrl.readOnce()
                now = time.perf_counter_ns()
                tau = core.step(state)
                after = time.perf_counter_ns()
                cmd = pylibfranka.Torques(tau)
                if k == n - 1:
                    cmd.motion_finished = True
                ctrl.writeOnce(cmd)
                compute[k] = out.compute_ns / 1e3
                step_wall[k] = (after - now) / 1e3
                period_wall[k] = (now - last) / 1e3
                period_lib[k] = dur.to_sec() * 1e6
                t = state.time.to_sec()
                clock_step[k] = (t - prev_t) * 1e3
                prev_t = t
                success[k] = state.control_command_success_rate
                last = now
        except pylibfranka.ControlException as e:
            error = str(e)
        del ctrl
        n = k + 1 if error is None else k
        compute, step_wall, period_wall, period_lib, clock_step, success = (
            a[:n] for a in (compute, step_wall, period_wall, period_lib, clock_step, success))
        robot_time = prev_t - t0
        print(f"\n### 1 kHz loop through pylibfranka against {which}, {robot_time:.1f} s robot time in "
              f"{time.monotonic() - wall0:.1f} s wall, {'with' if burner else 'without'} a CPU burner, "
              f"load average {os.getloadavg()[0]:.1f}")
        if error is not None:
            print(f"ABORTED after {n} cycles: {error}")
        print("| quantity [µs] | median | p99 | p99.9 | max | n |\n|---|---|---|---|---|---|")
        stats("loop core compute (compute_ns)", compute)
        stats("Python step (state copy + tsk_robot_step)", step_wall)
        stats("wall period between readOnce returns", period_wall[1:])
        stats("libfranka-reported period", period_lib[1:])
        print(f"cycles with wall period > 2 ms: {(period_wall[1:] > 2000).sum()}; robot-clock steps > 1 ms (missed cycles): "
              f"{(clock_step[1:] > 1.5).sum()}, largest {clock_step[1:].max():.0f} ms; lowest control_command_success_rate "
              f"{success.min():.2f}; final phase {core.phase}")
    finally:
        if burn is not None and burn.poll() is None:
            os.killpg(burn.pid, signal.SIGKILL)
            burn.wait(10)
        stop_sim()


if __name__ == "__main__":
    # a SIGTERM (timeout, Ctrl-C from a wrapper) still runs the `finally` that stops the children
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--no-burner", action="store_true")
    ap.add_argument("--compute-only", action="store_true")
    ap.add_argument("--sim", choices=["franky-sim", "franka-sim"], default="franky-sim")
    a = ap.parse_args()
    compute_bench()
    if not a.compute_only:
        loop_bench(a.seconds, not a.no_burner, a.sim)

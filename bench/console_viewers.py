"""The operator console under 50 viewers (issue 19): update rate per viewer, and the control
loop's timing with and without them, measured side by side in one run.

`teleskill robot sim` (the robot loop core on the simulated Panda, 1 kHz, LCM) and `teleskill
console --lcm` run in a network namespace this script creates (multicast on lo). Two windows
of `--seconds` each (default 60): first no viewer, then `--viewers` (default 50) WebSocket
viewers (`teleskill console load`: one thread per viewer, tungstenite clients). Each run's sim reports its own timing at the end: how late each
cycle started against its 1 kHz slot, and the loop core's compute time (10 us histogram bins).
Prints per-viewer snapshot rates (min, median) and the ratio with/without viewers of the
percentiles (the sim's first second, its start-up, is not counted). The sim runs at normal
priority, sharing the 2 cores with the console and the viewers' process, or with `--rt` at
SCHED_FIFO 80.

    sudo python3 bench/console_viewers.py [--seconds 60] [--viewers 50] [--rt]

Needs root, iproute2, a release build
(target/release/teleskill, or TELESKILL_BIN)."""
import argparse
import json
import os
import re
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
URL = "udpm://239.255.76.70:7670?ttl=0"
BIN = os.environ.get("TELESKILL_BIN", str(REPO / "target" / "release" / "teleskill"))


def window(seconds, viewers, rt):
    """One run of `teleskill robot sim` for `seconds` with the console and `viewers` viewers
    (started after 2 s, measured over the sim's last seconds - 4 s); returns the sim's own
    timing (wake-up lateness against its 1 kHz slots, loop-core compute time) and the rates."""
    sim = subprocess.Popen((["chrt", "-f", "80"] if rt else []) + [BIN, "robot", "sim", "--duration", str(seconds), "--lcm-url", URL], stdout=subprocess.PIPE, text=True)
    con = subprocess.Popen([BIN, "console", "--lcm", URL, "--listen", "127.0.0.1:0"], stdout=subprocess.PIPE, text=True)
    rates = []
    try:
        url = re.search(r"serving (http://\S+)", con.stdout.readline()).group(1)
        if viewers:
            load = subprocess.run([BIN, "console", "load", "--url", url, "--viewers", str(viewers), "--seconds", str(seconds - 6)], capture_output=True, text=True, timeout=seconds + 60, check=True)
            rates = json.loads(load.stdout.strip().splitlines()[-1])["rates"]
        out, _ = sim.communicate(timeout=seconds + 60)
    finally:
        con.terminate()
        con.wait()
        if sim.poll() is None:
            sim.kill()
            sim.wait()
    timing = json.loads(re.search(r"robot sim: timing (\{.*\})", out).group(1))
    late = int(re.search(r"(\d+) cycles started > 2 ms late", out).group(1))
    return timing, late, rates


def pct(v, p):
    v = sorted(v)
    return v[min(len(v) - 1, int(p / 100 * len(v)))]


def inner(args):
    quiet, late0, _ = window(args.seconds, 0, args.rt)
    loaded, late1, rates = window(args.seconds, args.viewers, args.rt)
    print(f"viewers: {args.viewers}, {args.seconds} s per run, sim at {'SCHED_FIFO 80' if args.rt else 'normal priority'}")
    print(f"snapshot rate per viewer: min {min(rates):.1f} Hz, median {pct(rates, 50):.1f} Hz (target >= 30 Hz)")
    print(f"| control loop (the sim's own clock) | no viewer | {args.viewers} viewers | ratio |")
    print("|---|---|---|---|")
    rows = {}
    for key, name in [("wake_late_us", "cycle start lateness"), ("compute_us", "loop-core compute")]:
        for p in ["p50", "p99", "p99.9", "max"]:
            a, b = quiet[key][p], loaded[key][p]
            rows[f"{key} {p}"] = (a, b)
            print(f"| {name} {p} [us] | {a:.0f} | {b:.0f} | {b / a:.2f} |")
    print(f"| cycles started > 2 ms late | {late0} | {late1} | |")
    print(json.dumps({"viewers": args.viewers, "seconds": args.seconds, "rate_min": min(rates), "rate_median": pct(rates, 50), "loop": {k: {"no_viewer": a, "viewers": b, "ratio": b / a} for k, (a, b) in rows.items()}, "late": [late0, late1]}))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--viewers", type=int, default=50)
    ap.add_argument("--inner", action="store_true")
    ap.add_argument("--rt", action="store_true", help="run the sim at SCHED_FIFO priority 80 (chrt), as a lab's control loop would")
    args = ap.parse_args()
    if not (10 <= args.seconds <= 3600 and 1 <= args.viewers <= 500):
        sys.exit("--seconds in [10, 3600], --viewers in [1, 500]")
    if args.inner:
        return inner(args)
    ns = f"tsk_bench_{uuid.uuid4().hex[:8]}"
    subprocess.run(["ip", "netns", "add", ns], check=True)
    try:
        subprocess.run(["ip", "netns", "exec", ns, "ip", "link", "set", "lo", "up"], check=True)
        subprocess.run(["ip", "netns", "exec", ns, "ip", "route", "add", "224.0.0.0/4", "dev", "lo"], check=True)
        sys.exit(subprocess.run(["ip", "netns", "exec", ns, sys.executable, __file__, "--inner", "--seconds", str(args.seconds), "--viewers", str(args.viewers)] + (["--rt"] if args.rt else [])).returncode)
    finally:
        subprocess.run(["ip", "netns", "del", ns], check=False)


if __name__ == "__main__":
    main()

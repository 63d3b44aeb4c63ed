"""SpaceMouse end to end with the real spacenavd (Debian), fed through a pseudo-terminal that
emulates a serial Magellan SpaceMouse (answers the `vQ` probe, then sends `d` motion and `k`
key packets), read by the teleskill driver (cpp/spacemouse) through libspnav.

Checks: the axes arrive as sent except z and rz, which the daemon flips (Spaceball
convention); the dead band holds a small deflection at zero; the drift filter learns a
constant at-rest offset and removes it from the next deflection; button 0 switches to the
autonomous mode (twist zero) with a contact bounce ignored; button 1 switches to
collaboration (the free axis z gives no twist, the others do).
"""
import json
import os
import select
import shutil
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SM = REPO / "cpp" / "spacemouse"
FULL = 350.0


def need(tool_ok: bool, what: str):
    if not tool_ok:
        if os.environ.get("CI"):
            pytest.fail(f"{what} is required in CI (scripts/install-deps.sh installs it)")
        pytest.skip(f"{what} not available")


def nibbles(values):
    out = []
    for v in values:
        u = int(v) + 0x8000
        out += [chr(0x30 + ((u >> s) & 0xF)) for s in (12, 8, 4, 0)]
    return "".join(out)


def motion(master, axes):
    os.write(master, ("d" + nibbles(axes) + "\r").encode())


def keys(master, state):
    os.write(master, ("k" + "".join(chr(0x30 + ((state >> s) & 0xF)) for s in (0, 4, 8)) + "\r").encode())


def test_spacemouse_through_spacenavd_on_an_emulated_magellan(tmp_path):
    need(shutil.which("spacenavd") is not None, "spacenavd")
    need(Path("/usr/include/spnav.h").exists(), "libspnav-dev")
    need(os.geteuid() == 0, "root (spacenavd binds /var/run/spnav.sock)")
    cc = shutil.which("cc") or shutil.which("gcc")
    need(cc is not None, "a C compiler")
    if Path("/var/run/spnav.sock").exists():
        pytest.fail("another spacenavd is running (/var/run/spnav.sock exists)")
    probe = tmp_path / "spacemouse_probe"
    subprocess.run([cc, "-O2", "-Wall", "-Werror", "-o", str(probe), str(SM / "spacemouse_probe.c"), str(SM / "teleskill_spacemouse.c"), "-lspnav", "-lm"], check=True)

    master, slave = os.openpty()
    cfg = tmp_path / "spnavrc"
    cfg.write_text(f"serial = {os.ttyname(slave)}\n")
    log = tmp_path / "spnavd.log"
    daemon = subprocess.Popen(["spacenavd", "-d", "-c", str(cfg), "-l", str(log)], cwd="/var", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stop = threading.Event()
    probed = threading.Event()

    def emulate():
        buf = b""
        while not stop.is_set():
            r, _, _ = select.select([master], [], [], 0.05)
            if r:
                try:
                    buf += os.read(master, 256)
                except OSError:
                    return
                if b"vQ\r" in buf:
                    os.write(master, b"vMAGELLAN  Version 6.60  3Dconnexion GmbH 05/11/00\r")
                    probed.set()
                    buf = b""

    emu = threading.Thread(target=emulate, daemon=True)
    emu.start()
    client = None
    try:
        assert probed.wait(15), "spacenavd never probed the serial line: " + (log.read_text() if log.exists() else "")
        deadline = time.time() + 5
        while not Path("/var/run/spnav.sock").exists() and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
        client = subprocess.Popen([str(probe), "9.0"], stdout=subprocess.PIPE, text=True)
        assert json.loads(client.stdout.readline()).get("ready"), "driver could not connect"
        lines = []
        reader = threading.Thread(target=lambda: lines.extend(client.stdout), daemon=True)
        reader.start()
        t0 = time.monotonic()
        script = [
            (0.4, lambda: motion(master, [200, 0, 0, 0, 0, 0])),
            (0.9, lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (1.1, lambda: motion(master, [0, 0, 200, 0, 0, 150])),
            (1.6, lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (1.8, lambda: motion(master, [20, 0, 0, 0, 0, 0])),     # at-rest offset (drift)
            (5.0, lambda: motion(master, [170, 0, 0, 0, 0, 0])),    # a deflection on top of it
            (5.4, lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (5.8, lambda: keys(master, 1)),                          # button 0 down
            (5.81, lambda: keys(master, 0)),
            (5.82, lambda: keys(master, 1)),                         # bounce
            (6.0, lambda: keys(master, 0)),
            (6.3, lambda: motion(master, [200, 0, 0, 0, 0, 0])),    # autonomous: no twist
            (6.6, lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (6.8, lambda: keys(master, 1)),                          # back to teleoperation
            (6.9, lambda: keys(master, 0)),
            (7.1, lambda: keys(master, 2)),                          # button 1: collaboration
            (7.2, lambda: keys(master, 0)),
            (7.5, lambda: motion(master, [200, 0, 200, 0, 0, 0])),
            (8.0, lambda: motion(master, [0, 0, 0, 0, 0, 0])),
        ]
        for at, act in script:
            time.sleep(max(0.0, at - (time.monotonic() - t0)))
            act()
        client.wait(15)
        reader.join(5)
    finally:
        stop.set()
        if client and client.poll() is None:
            client.kill()
        daemon.terminate()
        daemon.wait(10)
        # the emulator must be gone before its fd number can be reused by a later open()
        emu.join(5)
        assert not emu.is_alive(), "serial emulator did not stop"
        os.close(master)
        os.close(slave)
    rows = [json.loads(l) for l in lines if l.startswith("{\"t\"")]
    assert rows, "no events"

    def at(t):  # the last row at or before client time t (client and script clocks start within ~0.1 s)
        cand = [r for r in rows if r["t"] <= t]
        return cand[-1]

    def window(a, b):
        return [r for r in rows if a <= r["t"] <= b]

    # axes: x as sent; z and rz flipped by the daemon
    x = max(window(0.4, 1.0), key=lambda r: r["raw"][0])
    assert x["raw"][0] == pytest.approx(200 / FULL, abs=1e-9)
    assert x["twist"][0] == pytest.approx((200 / FULL - 0.1) / 0.9 * 0.1, rel=0.05), "dead band and scale"
    z = min(window(1.1, 1.7), key=lambda r: r["raw"][2])
    assert z["raw"][2] == pytest.approx(-200 / FULL, abs=1e-9) and z["raw"][5] == pytest.approx(-150 / FULL, abs=1e-9)
    assert z["twist"][2] < 0 and z["twist"][5] < 0
    # dead band: the 20-count offset gives no twist; the drift filter learns it (τ = 1 s, 3 s)
    drift = window(2.5, 4.9)
    assert all(r["twist"][0] == 0.0 for r in drift)
    assert at(4.9)["bias"][0] == pytest.approx(20 / FULL, rel=0.1)
    # the next deflection is measured from the learned zero
    dfl = max(window(5.0, 5.45), key=lambda r: r["twist"][0])
    corrected = (170 / FULL - at(4.9)["bias"][0] - 0.1) / 0.9 * 0.1
    assert dfl["twist"][0] == pytest.approx(corrected, rel=0.02)
    assert dfl["twist"][0] < (170 / FULL - 0.1) / 0.9 * 0.1 * 0.9, "offset removed"
    # buttons: one press through the bounce → autonomous, twist zero under deflection
    aut = window(6.35, 6.55)
    assert aut and all(r["mode"] == 1 and r["twist"][0] == 0.0 and r["raw"][0] > 0.5 for r in aut)
    assert rows[-1]["bounces"] >= 1
    col = window(7.55, 7.95)
    assert col and all(r["mode"] == 2 for r in col)
    assert all(r["twist"][2] == 0.0 and r["raw"][2] < -0.5 and r["twist"][0] > 0.0 for r in col), "free axis z in collaboration"


# ---------------------------------------------------------------------------------------------
# End to end through the app: spacenavd → libspnav (loaded at run time by `teleskill teleop`)
# → filter → twist → integrated impedance target → the built-in Panda simulator.

V = (200 / FULL - 0.1) / 0.9 * 0.1          # m/s for 200 counts (dead band 0.1, 0.1 m/s full scale)
W = (150 / FULL - 0.1) / 0.9 * 0.5          # rad/s for 150 counts (0.5 rad/s full scale)


def start_daemon(tmp_path):
    """spacenavd on an emulated serial Magellan; returns (daemon, master, slave, stop, emulator thread).

    Join the emulator thread before closing `master`: otherwise a later open() may get the same
    fd number and the still-running emulator reads from that file instead of the pty."""
    need(shutil.which("spacenavd") is not None, "spacenavd")
    need(os.geteuid() == 0, "root (spacenavd binds /var/run/spnav.sock)")
    if Path("/var/run/spnav.sock").exists():
        pytest.fail("another spacenavd is running (/var/run/spnav.sock exists)")
    master, slave = os.openpty()
    cfg = tmp_path / "spnavrc"
    cfg.write_text(f"serial = {os.ttyname(slave)}\n")
    log = tmp_path / "spnavd.log"
    daemon = subprocess.Popen(["spacenavd", "-d", "-c", str(cfg), "-l", str(log)], cwd="/var", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stop, probed = threading.Event(), threading.Event()

    def emulate():
        buf = b""
        while not stop.is_set():
            r, _, _ = select.select([master], [], [], 0.05)
            if r:
                try:
                    buf += os.read(master, 256)
                except OSError:
                    return
                if b"vQ\r" in buf:
                    os.write(master, b"vMAGELLAN  Version 6.60  3Dconnexion GmbH 05/11/00\r")
                    probed.set()
                    buf = b""

    emu = threading.Thread(target=emulate, daemon=True)
    emu.start()
    assert probed.wait(15), "spacenavd never probed the serial line: " + (log.read_text() if log.exists() else "")
    deadline = time.time() + 5
    while not Path("/var/run/spnav.sock").exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    return daemon, master, slave, stop, emu


def test_the_simulated_robot_moves_the_commanded_way(tmp_path):
    from conftest import teleskill_bin
    need(Path("/usr/lib/libspnav.so.0").exists() or shutil.which("ldconfig") is not None, "libspnav0")
    daemon, master, slave, stop, emu = start_daemon(tmp_path)
    trace, demo = tmp_path / "trace.jsonl", tmp_path / "sm_demo.csv"
    app = None
    sent = {}
    try:
        app = subprocess.Popen([teleskill_bin(), "teleop", "--leader", "spacemouse", "--follower", "sim", "--duration", "9.6", "--trace", str(trace),
                                "--record", str(demo), "--record-button", "on"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = app.stdout.readline()
        assert "spacemouse connected" in line, line + app.stderr.read()
        t0 = time.monotonic()
        script = [
            (0.20, "rec_down", lambda: keys(master, 4)), (0.25, None, lambda: keys(master, 0)),   # button 2: start recording
            (0.30, "x_on", lambda: motion(master, [200, 0, 0, 0, 0, 0])),
            (0.80, "x_off", lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (1.40, "y_on", lambda: motion(master, [0, -200, 0, 0, 0, 0])),
            (1.90, "y_off", lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (2.50, "z_on", lambda: motion(master, [0, 0, 200, 0, 0, 0])),       # daemon flips z
            (3.00, "z_off", lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (3.60, "rz_on", lambda: motion(master, [0, 0, 0, 0, 0, 150])),      # daemon flips rz
            (4.10, "rz_off", lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (4.60, "drift_on", lambda: motion(master, [20, 0, 0, 0, 0, 0])),    # at-rest offset
            (6.60, "drift_off", lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (6.80, None, lambda: keys(master, 1)), (6.81, None, lambda: keys(master, 0)),
            (6.82, None, lambda: keys(master, 1)), (6.90, None, lambda: keys(master, 0)),   # button 0 + bounce: autonomous
            (7.00, "auto_on", lambda: motion(master, [200, 0, 0, 0, 0, 0])),
            (7.30, "auto_off", lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (7.50, None, lambda: keys(master, 1)), (7.60, None, lambda: keys(master, 0)),   # back to teleoperation
            (7.80, None, lambda: keys(master, 2)), (7.90, None, lambda: keys(master, 0)),   # button 1: collaboration
            (8.00, "col_on", lambda: motion(master, [200, 0, 200, 0, 0, 0])),
            (8.30, "col_off", lambda: motion(master, [0, 0, 0, 0, 0, 0])),
            (8.50, None, lambda: keys(master, 2)), (8.60, None, lambda: keys(master, 0)),   # teleoperation again
            (8.80, "rec_stop", lambda: keys(master, 4)), (8.85, None, lambda: keys(master, 0)),
        ]
        for at, name, act in script:
            time.sleep(max(0.0, at - (time.monotonic() - t0)))
            act()
            if name:
                sent[name] = time.monotonic() - t0
        out, err = app.communicate(timeout=20)
    finally:
        stop.set()
        if app and app.poll() is None:
            app.kill()
        daemon.terminate()
        daemon.wait(10)
        emu.join(5)
        assert not emu.is_alive(), "serial emulator did not stop"
        os.close(master)
        os.close(slave)
    assert app.returncode == 0, err
    rows = [json.loads(l) for l in trace.read_text().splitlines()]
    # the app's clock starts before "connected" is read; align by the first x event it saw
    x_seen = next(r["t"] for r in rows if r["events"] and r["raw"][0] > 0.5)
    off = x_seen - sent["x_on"]

    def at(t):
        return [r for r in rows if r["t"] <= t + off][-1]

    def dur(a, b):
        return sent[b] - sent[a]

    p = lambda t: np.array(at(t)["position"])
    tgt = lambda t: np.array(at(t)["target"])
    # +x (as sent): the target moves V·Δt along +x, the robot follows within 4 %, nothing else moves
    dx = p(1.35) - p(0.25)
    assert tgt(1.35)[0] - tgt(0.25)[0] == pytest.approx(V * dur("x_on", "x_off"), rel=0.03)
    assert dx[0] == pytest.approx(V * dur("x_on", "x_off"), rel=0.04) and abs(dx[1]) < 5e-4 and abs(dx[2]) < 5e-4, dx
    dy = p(2.45) - p(1.35)
    assert dy[1] == pytest.approx(-V * dur("y_on", "y_off"), rel=0.04) and abs(dy[0]) < 5e-4, dy
    # z sent +200 on the serial line: spacenavd flips it, the robot goes DOWN
    dz = p(3.55) - p(2.45)
    assert dz[2] == pytest.approx(-V * dur("z_on", "z_off"), rel=0.04) and abs(dz[0]) < 5e-4, dz
    # rz sent +150: flipped, the tool turns clockwise about the base z axis
    rz = np.array(at(4.55)["rotation"]) - np.array(at(3.55)["rotation"])
    assert rz[2] == pytest.approx(-W * dur("rz_on", "rz_off"), rel=0.05) and abs(rz[0]) < 5e-3, rz
    # dead band: a 20-count at-rest offset moves nothing; the drift filter learns it (τ = 1 s)
    dd = p(6.55) - p(4.58)
    assert np.abs(dd).max() < 1e-4, dd
    learned = at(6.55)["bias"][0]
    assert learned == pytest.approx(20 / FULL * (1 - np.exp(-dur("drift_on", "drift_off"))), rel=0.1)
    assert np.abs(np.array(at(6.55)["twist"])).max() == 0.0
    # autonomous (button 0 through a bounce): a full deflection moves nothing
    assert at(7.15)["mode"] == 1 and at(7.15)["raw"][0] > 0.5 and at(7.15)["bounces"] >= 1
    da = p(7.45) - p(6.95)
    assert np.abs(da).max() < 2e-4, da
    # collaboration (button 1): x moves, the free axis z gets no target motion
    assert at(8.15)["mode"] == 2
    dc = tgt(8.45) - tgt(7.95)
    assert dc[0] == pytest.approx(V * dur("col_on", "col_off"), rel=0.05) and abs(dc[2]) < 1e-9, dc
    assert at(9.0)["mode"] == 0
    # button 2 started and stopped the recording: ≈ 8.6 s of rows, the x push in it
    assert "recorded" in out
    n = int(out.split("recorded ")[1].split(" rows")[0])
    assert abs(n - (sent["rec_stop"] - 0.2) * 1000) < 150, n
    rec = np.genfromtxt(demo, delimiter=",", names=True)
    assert rec["x"].max() - rec["x"][0] == pytest.approx(V * dur("x_on", "x_off") + V * dur("col_on", "col_off"), rel=0.06)
    assert "mode" in err  # the live status line

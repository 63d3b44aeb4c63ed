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

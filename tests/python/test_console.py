"""The operator console (`teleskill console`, issue 19) in a real browser and on the wire.

- Replay: a log written by the real LCM (pip `lcm`'s EventLog, lcm-gen's classes as encoder) is
  served with `--log`; headless Chromium (Debian's chromium + chromium-driver, driven by
  Selenium) seeks it, and the force bar's DOM value equals the log's wrench at that time.
- Live: `teleskill robot sim` (the robot loop core on the simulated Panda, 1 kHz, LCM) and the
  console on one LCM bus. Through the page: take the controls, move the stiffness slider → the
  controller's stiffness (its operator_status_t, decoded by lcm-gen's classes) ramps to it, and
  the measured contact force scales with it (the physics, not the status, says it acted); an
  out-of-bound value is refused and the page shows why; a second viewer is read-only; the
  stream stopping greys the page out and commands are refused. Screenshots go to
  tests/.work/console-*.png.
- Security: a non-loopback listener refuses HTTP and WebSocket without its token; malformed,
  binary and oversized messages are refused and the server keeps serving; oversized request
  heads, wrong methods and bad CLI input are clear errors.
- 50 concurrent viewers on loopback keep >= 30 Hz each (the 60 s measurement with the control
  loop's timing is benchmarks/console_viewers.py, BENCHMARKS.md).

Everything runs inside a network namespace this test creates (loopback + a multicast route), so
LCM's UDP multicast needs nothing of the host; the test's own thread enters it (setns), so the
browser, its driver and every process start there. Needs root, iproute2, chromium,
chromium-driver, selenium, websocket-client: missing ones FAIL, never skip."""
import ctypes
import json
import math
import os
import re
import subprocess
import threading
import time
import uuid
from pathlib import Path

import lcm
import pytest
import websocket
from selenium import webdriver
from selenium.webdriver.chrome.service import Service

from conftest import WORK, lcmgen_python_types, teleskill_bin

URL = "udpm://239.255.76.69:7669?ttl=0"
CLONE_NEWNET = 0x40000000


class Netns:
    """A network namespace with loopback up and a multicast route on lo; `enter` moves this
    thread into it (children started afterwards are born there), `leave` moves it back."""

    def __init__(self):
        self.name = f"tsk_console_{uuid.uuid4().hex[:8]}"
        subprocess.run(["ip", "netns", "add", self.name], check=True)
        subprocess.run(["ip", "netns", "exec", self.name, "ip", "link", "set", "lo", "up"], check=True)
        subprocess.run(["ip", "netns", "exec", self.name, "ip", "route", "add", "224.0.0.0/4", "dev", "lo"], check=True)
        self.libc = ctypes.CDLL(None, use_errno=True)
        self.host = os.open("/proc/thread-self/ns/net", os.O_RDONLY)

    def _setns(self, fd):
        if self.libc.setns(fd, CLONE_NEWNET) != 0:
            raise OSError(ctypes.get_errno(), "setns")

    def enter(self):
        fd = os.open(f"/var/run/netns/{self.name}", os.O_RDONLY)
        try:
            self._setns(fd)
        finally:
            os.close(fd)

    def leave(self):
        self._setns(self.host)
        os.close(self.host)
        subprocess.run(["ip", "netns", "del", self.name], check=False)


@pytest.fixture(scope="module")
def ns():
    n = Netns()
    n.enter()
    yield n
    n.leave()


@pytest.fixture(scope="module")
def gen(tmp_path_factory):
    return lcmgen_python_types(tmp_path_factory.mktemp("lcmgen"))


class Proc:
    """A teleskill process whose stdout is read on a thread (its first URL line is awaited)."""

    def __init__(self, *args):
        self.p = subprocess.Popen([teleskill_bin(), *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines = []
        self.t = threading.Thread(target=self._read, daemon=True)
        self.t.start()

    def _read(self):
        for line in self.p.stdout:
            self.lines.append(line)

    def wait_for(self, pattern, timeout=20.0):
        end = time.time() + timeout
        while time.time() < end:
            for line in list(self.lines):
                m = re.search(pattern, line)
                if m:
                    return m
            if self.p.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"no '{pattern}' from teleskill: {''.join(self.lines)}")

    def stop(self):
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(5)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait()
        self.t.join(2)


def console(*args):
    c = Proc("console", "--listen", "127.0.0.1:0", *args)
    c.url = c.wait_for(r"serving (http://\S+)").group(1)
    return c


@pytest.fixture(scope="module")
def browser(ns, tmp_path_factory):
    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync", "--window-size=1400,1000", f"--user-data-dir={tmp_path_factory.mktemp('chromium')}"]:
        opts.add_argument(a)
    d = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
    yield d
    d.quit()


def wait_until(f, timeout=10.0, what="condition"):
    end = time.time() + timeout
    last = None
    while time.time() < end:
        try:
            last = f()
            if last:
                return last
        except Exception as e:  # the page may not have the element yet
            last = e
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what} (last: {last!r})")


def text(d, id_):
    return d.find_element("id", id_).text


def data_value(d, id_):
    return float(d.find_element("id", id_).get_attribute("data-value"))


def snapshot(d):
    return d.execute_script("return window.tskLast || null;")


def shot(d, name):
    WORK.mkdir(parents=True, exist_ok=True)
    d.save_screenshot(str(WORK / f"console-{name}.png"))
    assert (WORK / f"console-{name}.png").stat().st_size > 10_000


# ---------------------------------------------------------------- replay


def write_log(gen, path):
    """5 s of wrench_t (100 Hz, a known force profile), robot_state_t and skill_status_t, with the
    real lcm's EventLog; returns [(event time us, filtered force)]."""
    W, R, S = gen["wrench_t"], gen["robot_state_t"], gen["skill_status_t"]
    log = lcm.EventLog(str(path), "w", overwrite=True)
    t0 = 1_700_000_000_000_000
    truth = []
    for k in range(500):
        t = t0 + k * 10_000
        w = W()
        w.utime = t
        w.frame_id = "base"
        w.raw = [0.1 * k, -0.05 * k, 10 + 5 * math.sin(k / 40), 0, 0, 0]
        w.filtered = [0.1 * k + 0.25, -0.05 * k, 10 + 5 * math.sin(k / 40) + 0.125, 0.0, 0.0, 0.0]
        w.covariance_diagonal = [0.01] * 6
        log.write_event(t, "TELESKILL_WRENCH", w.encode())
        truth.append((t, list(w.filtered)))
        if k % 2 == 0:
            r = R()
            r.utime = t
            r.o_t_ee = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0.3, 0.0, 0.5 - 1e-4 * k, 1]
            r.controller_mode = R.MODE_HYBRID_FORCE_POSITION
            r.safety_flags = R.SAFETY_FORCE_LIMITED if k >= 300 else 0
            log.write_event(t + 1, "TELESKILL_ROBOT_STATE", r.encode())
        if k % 20 == 0:
            s = S()
            s.utime = t
            s.skill_name = "layup stroke"
            s.phase = 1 - k / 500
            s.tau = 5.0
            s.sequence_length = 1
            log.write_event(t + 2, "TELESKILL_SKILL_STATUS", s.encode())
    log.write_event(t0 + 1, "OTHER_CHANNEL", b"not ours")
    log.close()
    return truth


def at(truth, t_us):
    return [f for (t, f) in truth if t <= t_us][-1]


def test_replay_force_bar_equals_the_log(ns, gen, browser, tmp_path):
    path = tmp_path / "session.lcmlog"
    truth = write_log(gen, path)
    c = console("--log", path)
    try:
        d = browser
        d.get(c.url)
        wait_until(lambda: text(d, "conn") == "replay", what="replay mode")
        s = wait_until(lambda: snapshot(d) and snapshot(d)["replay"], what="a replay snapshot")
        t0 = truth[0][0]
        assert abs(s["start"] - t0 * 1e-6) < 1e-6 and abs(s["end"] - truth[-1][0] * 1e-6) < 1e-6
        d.execute_script("window.tskSend({type: 'pause'});")
        # between events, on an event, near the end
        for t_us in [t0 + 1_234_567, t0 + 2_500_000, t0 + 4_987_000]:
            time.sleep(0.1)  # one replay request per 50 ms and session
            d.execute_script("window.tskSend({type: 'seek', t: arguments[0]});", t_us * 1e-6)
            wait_until(lambda: abs(snapshot(d)["replay"]["t"] - t_us * 1e-6) < 1e-6, what=f"seek to {t_us}")
            f = at(truth, t_us)
            # one more frame so the DOM shows that snapshot
            time.sleep(0.1)
            for i, axis in enumerate("xyz"):
                assert data_value(d, f"force-measured-{axis}") == pytest.approx(f[i], abs=1e-9), (t_us, axis)
            assert text(d, "force-measured-z") == f"{f[2]:.2f} N"
        assert "force limited" in text(d, "safety")
        assert text(d, "skill-name") == "layup stroke"
        shot(d, "replay")
        # plays at the log's rate
        time.sleep(0.1)
        d.execute_script("window.tskSend({type: 'seek', t: arguments[0]});", (t0 + 1_000_000) * 1e-6)
        time.sleep(0.1)
        d.execute_script("window.tskSend({type: 'play'});")
        time.sleep(1.0)
        s = snapshot(d)["replay"]
        assert s["playing"] and 1.6 < s["t"] - t0 * 1e-6 < 2.6, s
        # a replay has no controller to command
        ws = ws_connect(c.url)
        ws_send(ws, {"type": "claim"})
        r = ws_reply(ws, {"type": "command", "kind": "stiffness", "value": 1000})
        assert not r["ok"] and "replayed log" in r["message"]
        ws.close()
    finally:
        c.stop()


def test_replay_refuses_bad_logs(ns, tmp_path):
    junk = tmp_path / "junk.lcmlog"
    junk.write_bytes(os.urandom(4096))
    for path, why in [(tmp_path / "missing.lcmlog", "No such file"), (junk, "")]:
        r = subprocess.run([teleskill_bin(), "console", "--log", str(path), "--listen", "127.0.0.1:0"], capture_output=True, text=True, timeout=20)
        assert r.returncode != 0 and "teleskill:" in r.stderr and why in r.stderr, r.stderr
    other = tmp_path / "other.lcmlog"
    log = lcm.EventLog(str(other), "w", overwrite=True)
    log.write_event(1, "SOMETHING_ELSE", b"x")
    log.close()
    r = subprocess.run([teleskill_bin(), "console", "--log", str(other), "--listen", "127.0.0.1:0"], capture_output=True, text=True, timeout=20)
    assert r.returncode != 0 and "no events on the channels" in r.stderr


# ---------------------------------------------------------------- live


class StatusSpy:
    """lcm-gen's decoder of what the robot side says: operator_status_t and robot_state_t."""

    def __init__(self, gen):
        self.gen = gen
        self.lc = lcm.LCM(URL)
        self.status, self.force_z, self.modes = [], [], []
        self.lc.subscribe("TELESKILL_OPERATOR_STATUS", lambda c, d: self.status.append(gen["operator_status_t"].decode(d)))
        self.lc.subscribe("TELESKILL_ROBOT_STATE", self._state)
        self.stop = False
        self.t = threading.Thread(target=self._loop, daemon=True)
        self.t.start()

    def _state(self, c, d):
        m = self.gen["robot_state_t"].decode(d)
        self.force_z.append(m.o_f_ext_hat_k[2])
        self.modes.append(m.controller_mode)

    def _loop(self):
        while not self.stop:
            self.lc.handle_timeout(50)

    def close(self):
        self.stop = True
        self.t.join(2)


def ws_connect(url):
    u = url.replace("http://", "ws://").replace("/?", "/ws?")
    if "/ws" not in u:
        u = u.rstrip("/") + "/ws"
    ws = websocket.create_connection(u, timeout=5)
    hello = json.loads(ws.recv())
    assert hello["type"] == "hello"
    return ws


def ws_reply(ws, msg):
    ws.send(json.dumps(msg))
    return ws_send(ws, None)


def ws_send(ws, msg):
    """Sends `msg` (if any) and returns the next reply (snapshots in between are skipped)."""
    if msg is not None:
        ws.send(json.dumps(msg))
    end = time.time() + 5
    while time.time() < end:
        m = json.loads(ws.recv())
        if m["type"] == "reply":
            return m
    raise AssertionError("no reply")


def settled_force(spy, seconds=0.6):
    time.sleep(seconds)
    tail = spy.force_z[-200:]
    return sum(tail) / len(tail)


def test_live_controls_reach_the_controller(ns, gen, browser, tmp_path):
    sim = Proc("robot", "sim", "--duration", "120", "--lcm-url", URL, "--record-dir", tmp_path)
    sim.wait_for("robot sim: running")
    c = console("--lcm", URL)
    spy = StatusSpy(gen)
    try:
        d = browser
        d.get(c.url)
        wait_until(lambda: text(d, "conn") == "live", what="live")
        wait_until(lambda: snapshot(d) and snapshot(d)["operator"] and not snapshot(d)["stale"], what="operator status")
        assert "stale" not in d.find_element("tag name", "body").get_attribute("class")
        wait_until(lambda: len(spy.status) > 5, what="operator_status_t on the bus")
        bounds = spy.status[-1].stiffness_bounds
        assert list(bounds) == [100.0, 3000.0]
        # the sweep presses 5 mm into the surface: the force is set by the stiffness
        f_before = settled_force(spy, 1.5)
        assert 4.0 < f_before < 15.0, f_before
        d.find_element("id", "claim").click()
        wait_until(lambda: text(d, "owner") == "you", what="ownership")
        # the slider, as an operator moves it
        d.execute_script("const s = document.getElementById('stiffness-slider'); s.value = 1200; s.dispatchEvent(new Event('input')); s.dispatchEvent(new Event('change'));")
        n0 = len(spy.status)
        wait_until(lambda: spy.status[-1].stiffness_target[0] == 1200.0, what="the controller's target")
        wait_until(lambda: abs(spy.status[-1].stiffness[0] - 1200.0) < 1.0, timeout=5, what="the controller's stiffness")
        ramp = [m.stiffness[0] for m in spy.status[n0:]]
        steps = [abs(b - a) for a, b in zip(ramp, ramp[1:])]
        # ramped, never stepped: 3000 N/m/s at most, status every 20 ms (a late one: 2 periods)
        assert max(steps) < 3000 * 0.02 * 2.5 and len([s for s in steps if s > 1]) >= 5, steps
        assert all(b <= a + 1e-9 for a, b in zip(ramp, ramp[1:])), "not monotonic"
        assert spy.status[-1].last_accepted
        wait_until(lambda: abs(data_value(d, "stiffness-current") - 1200.0) < 1.0, what="the page's stiffness")
        f_after = settled_force(spy, 1.5)
        # the physics: the contact force scales with the stiffness (plane much stiffer)
        assert f_after / f_before == pytest.approx(1200 / 2000, rel=0.08), (f_before, f_after)
        # out of bounds: refused by the controller, the page says why, nothing changes
        time.sleep(0.2)
        d.execute_script("const s = document.getElementById('stiffness-slider'); s.value = 4000; s.dispatchEvent(new Event('change'));")
        wait_until(lambda: "refused" in text(d, "last-command") and "outside" in text(d, "last-command"), what="the refusal on the page")
        assert "refused" in d.find_element("id", "last-command").get_attribute("class")
        assert spy.status[-1].stiffness_target[0] == 1200.0 and not spy.status[-1].last_accepted
        assert "3000" in spy.status[-1].last_reason
        # a recording started and stopped from the page lands as a demonstration CSV
        time.sleep(0.2)
        d.find_element("id", "record").click()
        wait_until(lambda: spy.status[-1].recording, what="recording")
        time.sleep(0.6)
        d.find_element("id", "record").click()
        m = sim.wait_for(r"recorded (\d+) rows to (\S+)")
        assert int(m.group(1)) > 300 and Path(m.group(2)).read_text().count("\n") == int(m.group(1)) + 1
        # the mode switch: teleoperation makes the loop core follow the (scripted) operator hand
        time.sleep(0.2)
        d.execute_script("const m = document.getElementById('mode-select'); m.value = 'teleoperation'; m.dispatchEvent(new Event('change'));")
        wait_until(lambda: spy.status[-1].mode == gen["operator_command_t"].MODE_TELEOPERATION, what="teleoperation mode")
        wait_until(lambda: spy.modes and spy.modes[-1] == gen["robot_state_t"].MODE_TELEOPERATION, what="the loop core in follower mode")
        wait_until(lambda: text(d, "teleop-clutch") == "engaged" and text(d, "robot-mode") == "teleoperation", what="the page's teleoperation state")
        # a second viewer is read-only
        ws = ws_connect(c.url)
        r = ws_reply(ws, {"type": "claim"})
        assert not r["ok"] and "holds the controls" in r["message"]
        r = ws_reply(ws, {"type": "command", "kind": "stiffness", "value": 1500})
        assert not r["ok"] and "not the owner" in r["message"]
        ws.close()
        shot(d, "live")
        # the stream stops: the page greys out and the server forwards nothing
        sim.stop()
        wait_until(lambda: "stale" in d.find_element("tag name", "body").get_attribute("class"), timeout=3, what="stale page")
        assert d.find_element("id", "stale-banner").is_displayed()
        assert not d.find_element("id", "stiffness-slider").is_enabled()
        r = d.execute_async_script(
            "const done = arguments[0]; const n = window.tskReplies ? window.tskReplies.length : 0;"
            "window.tskSend({type: 'command', kind: 'stiffness', value: 1500});"
            "setTimeout(() => done(document.getElementById('message').textContent), 500);"
        )
        assert "stale" in r, r
        shot(d, "stale")
    finally:
        spy.close()
        c.stop()
        sim.stop()


def test_compliant_stop_from_the_console(ns, gen, tmp_path):
    sim = Proc("robot", "sim", "--duration", "60", "--lcm-url", URL)
    sim.wait_for("robot sim: running")
    c = console("--lcm", URL)
    spy = StatusSpy(gen)
    try:
        wait_until(lambda: len(spy.status) > 3, what="status")
        time.sleep(0.3)
        ws = ws_connect(c.url)
        assert ws_reply(ws, {"type": "claim"})["ok"]
        r = ws_reply(ws, {"type": "command", "kind": "stop"})
        assert r["ok"], r
        wait_until(lambda: spy.status[-1].stopped, what="stopped")
        time.sleep(0.1)
        r = ws_reply(ws, {"type": "command", "kind": "force_scale", "value": 0.5})
        assert r["ok"]
        wait_until(lambda: "compliant stop" in spy.status[-1].last_reason, what="refusal after the stop")
        # server-side rate limit
        r1 = ws_reply(ws, {"type": "command", "kind": "mode", "value": "teleoperation"})
        r2 = ws_reply(ws, {"type": "command", "kind": "mode", "value": "teleoperation"})
        assert r1["ok"] is True or "rate limited" in r1["message"]
        assert not r2["ok"] and "rate limited" in r2["message"]
        for bad in [{"type": "command", "kind": "mode", "value": "dance"}, {"type": "command", "kind": "warp"}, {"type": "command", "kind": "stiffness", "value": "a lot"}]:
            time.sleep(0.06)
            r = ws_reply(ws, bad)
            assert not r["ok"], bad
        ws.close()
    finally:
        spy.close()
        c.stop()
        sim.stop()


def test_camera_panel_shows_the_frames_an_opencv_loop_writes(ns, browser, tmp_path):
    import cv2
    import numpy as np
    frame = tmp_path / "camera.png"

    def write(bgr):
        # as a capture loop would: encode to a temporary name, then rename over the frame
        img = np.zeros((120, 160, 3), np.uint8)
        img[:, :] = bgr
        cv2.imwrite(str(tmp_path / "camera.tmp.png"), img)
        os.replace(tmp_path / "camera.tmp.png", frame)

    write((0, 0, 255))  # red in OpenCV's BGR
    c = console("--lcm", URL, "--camera", frame)
    try:
        d = browser
        d.get(c.url)
        pixel = "const i = document.getElementById('camera-img'); if (!i || !i.complete || !i.naturalWidth) return null;" \
                "const k = document.createElement('canvas'); k.width = i.naturalWidth; k.height = i.naturalHeight;" \
                "const g = k.getContext('2d'); g.drawImage(i, 0, 0); return [k.width, k.height, ...g.getImageData(80, 60, 1, 1).data.slice(0, 3)];"
        assert wait_until(lambda: d.execute_script(pixel) == [160, 120, 255, 0, 0], what="the red frame") 
        write((255, 0, 0))  # blue
        assert wait_until(lambda: d.execute_script(pixel) == [160, 120, 0, 0, 255], what="the next frame")
        shot(d, "camera")
        (tmp_path / "camera.png").write_bytes(b"not an image")
        code, body = http(c.url, "/camera")
        assert code == 503 and b"not a JPEG or PNG" in body
    finally:
        c.stop()
    c = console("--lcm", URL)
    try:
        code, body = http(c.url, "/camera")
        assert code == 404 and b"no image source" in body
    finally:
        c.stop()


def test_a_teleoperation_session_on_the_page(ns, gen, browser):
    """`teleskill teleop --publish on`: the simulated bilateral session (40 ms round trip, the
    passivity layer on) in real time; the page shows it as teleoperation with the link's delay
    and the passivity energy the session reports (decoded independently by lcm-gen)."""
    tele = Proc("teleop", "--leader", "touch-sim", "--script", "press", "--duration", "8", "--round-trip", "0.04", "--publish", "on", "--lcm-url", URL, "--status", "off")
    tele.wait_for("publishing the session")
    c = console("--lcm", URL)
    spy = StatusSpy(gen)
    try:
        d = browser
        d.get(c.url)
        wait_until(lambda: text(d, "conn") == "live" and snapshot(d) and snapshot(d)["operator"], what="live operator status")
        wait_until(lambda: text(d, "robot-mode") == "teleoperation" and text(d, "teleop-clutch") == "engaged", what="teleoperation on the page")
        assert text(d, "teleop-delay") == "20.0 ms"
        # pressing onto the wall: contact force builds up, the feedback reaches the device
        wait_until(lambda: snapshot(d)["wrench"]["filtered"][2] > 2.0, timeout=8, what="contact")
        s = snapshot(d)
        energies = [m.passivity_energy for m in spy.status]
        assert s["operator"]["energy"] in energies, (s["operator"]["energy"], energies[-5:])
        assert math.isfinite(s["operator"]["energy"])
        # the scaled contact force reaches the device (force scale 0.2, through the delay)
        wait_until(lambda: math.sqrt(sum(v * v for v in snapshot(d)["teleop"]["force_feedback"])) > 1.0, timeout=6, what="force feedback")
        assert "view" in spy.status[-1].last_reason
        shot(d, "teleop")
    finally:
        spy.close()
        c.stop()
        tele.stop()
    bad = subprocess.run([teleskill_bin(), "teleop", "--follower", "franka", "--publish", "on", "--duration", "0.1"], capture_output=True, text=True, timeout=20)
    assert bad.returncode != 0 and "--publish on" in bad.stderr


# ---------------------------------------------------------------- security


def http(url, path="/", headers=None, method="GET"):
    import urllib.error
    import urllib.request
    base = re.match(r"(http://[^/]+)", url).group(1)
    req = urllib.request.Request(base + path, headers=headers or {}, method=method)
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def test_token_malformed_and_oversized(ns):
    c = Proc("console", "--lcm", URL, "--listen", "0.0.0.0:0")
    try:
        m = c.wait_for(r"serving http://([0-9.]+):(\d+)/\?token=([0-9a-f]{32})")
        port, token = m.group(2), m.group(3)
        base = f"http://127.0.0.1:{port}"
        assert http(base, "/")[0] == 401
        assert http(base, "/?token=" + "0" * 32)[0] == 401
        assert http(base, "/snapshot.json")[0] == 401
        code, body = http(base, "/?token=" + token)
        assert code == 200 and b"teleskill" in body and b"<canvas" in body
        assert http(base, "/", {"Authorization": "Bearer " + token})[0] == 200
        assert http(base, "/", {"Cookie": "a=b; tsk_token=" + token})[0] == 200
        with pytest.raises(websocket.WebSocketBadStatusException) as e:
            websocket.create_connection(f"ws://127.0.0.1:{port}/ws", timeout=5)
        assert e.value.status_code == 401
        with pytest.raises(websocket.WebSocketBadStatusException):
            websocket.create_connection(f"ws://127.0.0.1:{port}/ws?token=" + "f" * 32, timeout=5)
        good = f"http://127.0.0.1:{port}/?token={token}"
        ws = ws_connect(good)
        assert not ws_reply(ws, {"type": "command", "kind": "stop"})["ok"]
        ws.send("{not json")
        r = ws_send(ws, None)
        assert not r["ok"] and "malformed" in r["message"]
        ws.send_binary(b"\x00\x01")
        r = ws_send(ws, None)
        assert not r["ok"] and "binary" in r["message"]
        # oversized: that connection ends with 1009, the server keeps serving
        ws.send("x" * 100_000)
        closed = False
        for _ in range(200):
            try:
                if not ws.recv():
                    closed = True
                    break
            except (websocket.WebSocketException, ConnectionError):
                closed = True
                break
        assert closed
        ws2 = ws_connect(good)
        snap = json.loads(ws2.recv())
        while snap["type"] != "snapshot":
            snap = json.loads(ws2.recv())
        assert snap["stale"] is True  # no robot on this bus
        ws2.close()
        assert http(good, "/?token=" + token, method="POST")[0] == 405
        assert http(good, "/nothing?token=" + token)[0] == 404
        assert http(good, "/?token=" + token, {"X-Big": "y" * 20_000})[0] in (400, 431)
        assert http(good, "/?token=" + token)[0] == 200
    finally:
        c.stop()
    # loopback needs no token, but only this machine's names and pages may use it
    c = console("--lcm", URL)
    try:
        assert "token" not in c.url and http(c.url)[0] == 200
        port = re.search(r":(\d+)/", c.url).group(1)
        assert http(c.url, "/", {"Host": f"localhost:{port}"})[0] == 200
        assert http(c.url, "/", {"Host": "attacker.example"})[0] == 403  # DNS rebinding
        assert http(c.url, "/snapshot.json", {"Host": f"attacker.example:{port}"})[0] == 403
        with pytest.raises(websocket.WebSocketBadStatusException) as e:
            websocket.create_connection(f"ws://127.0.0.1:{port}/ws", origin="http://attacker.example", timeout=5)
        assert e.value.status_code == 403  # another site's page
        ws_connect(c.url).close()
    finally:
        c.stop()
    for bad in [["--listen", "nowhere"], ["--token", "short"], ["--lcm", URL, "--log", "x.lcmlog"], ["--prefix", "bad prefix!"]]:
        r = subprocess.run([teleskill_bin(), "console", *bad], capture_output=True, text=True, timeout=20)
        assert r.returncode != 0 and "teleskill:" in r.stderr, (bad, r.stderr)


def test_fifty_viewers_keep_the_rate(ns, gen):
    """49 viewers of `teleskill console load` and one websocket-client viewer (a client nobody
    here wrote) for 5 s on a live stream: every one gets >= 30 snapshots a second."""
    sim = Proc("robot", "sim", "--duration", "30", "--lcm-url", URL)
    sim.wait_for("robot sim: running")
    c = console("--lcm", URL)
    try:
        load = subprocess.Popen([teleskill_bin(), "console", "load", "--url", c.url, "--viewers", "49", "--seconds", "5"], stdout=subprocess.PIPE, text=True)
        ws = ws_connect(c.url)
        ws.settimeout(2)
        n, t_end = 0, time.time() + 6.0
        t_start = time.time() + 1.0
        while time.time() < t_end:
            m = ws.recv()
            if time.time() >= t_start and m.startswith('{"you_own"'):
                n += 1
        ws.close()
        out, _ = load.communicate(timeout=30)
        assert load.returncode == 0
        rates = json.loads(out)["rates"]
        assert len(rates) == 49 and min(rates) >= 30.0, sorted(rates)[:5]
        assert n / 5.0 >= 30.0, n
    finally:
        c.stop()
        sim.stop()

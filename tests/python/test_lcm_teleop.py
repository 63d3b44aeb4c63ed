"""LCM for teleoperation and the robot loop, against the real LCM (pip `lcm`):
- teleskill.LcmTeleopSubscriber (tsk_lcm_teleop_subscriber) decodes teleop_state_t that Python
  `lcm` publishes live over UDP multicast inside a network namespace this test creates, with lcm-gen's
  Python classes as the encoder; refuses NaN, unknown modes and other types; reports the age;
- it replays lcm.EventLog-written logs;
- teleskill.LcmRobotPublisher (tsk_lcm_robot_publisher) turns RobotLoop cycles into robot_state_t,
  controller_status_t (with the step's measured compute time) and wrench_t, decoded by lcm-gen's classes;
- `teleskill dmp fit --log` on a log recorded by the real lcm-logger.
Needs root + iproute2 (namespaces), lcm-gen, lcm-logger: missing ones FAIL, never skip."""
import inspect
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
import uuid

import lcm
import numpy as np
import pytest

import teleskill
from conftest import lcmgen_python_types, run_teleskill

URL = "udpm://239.255.76.67:7667?ttl=0"


@pytest.fixture(scope="module")
def gen(tmp_path_factory):
    out = tmp_path_factory.mktemp("lcmgen")
    return {**lcmgen_python_types(out), "dir": out}


class Netns:
    """A network namespace with loopback up and a multicast route on lo (the host's routes untouched)."""

    def __init__(self):
        self.name = f"tsk_lcmtel_{uuid.uuid4().hex[:8]}"
        subprocess.run(["ip", "netns", "add", self.name], check=True)
        subprocess.run(["ip", "netns", "exec", self.name, "ip", "link", "set", "lo", "up"], check=True)
        subprocess.run(["ip", "netns", "exec", self.name, "ip", "route", "add", "224.0.0.0/4", "dev", "lo"], check=True)

    def popen(self, *args, **kw):
        return subprocess.Popen(["ip", "netns", "exec", self.name, *map(str, args)], **kw)

    def close(self):
        subprocess.run(["ip", "netns", "del", self.name], check=False)


def teleop_msg(T, k, utime):
    m = T()
    m.utime = utime
    m.leader_position = [0.1 + 0.001 * k, -0.05, 0.2 - 0.002 * k]
    a = 0.01 * k
    m.leader_orientation = [math.cos(a / 2), 0.0, math.sin(a / 2), 0.0]
    m.leader_twist = [0.01 * k, 0.0, -0.02, 0.0, 0.1, 0.003 * k]
    m.buttons = T.BUTTON_PRIMARY if k % 2 else T.BUTTON_PRIMARY | T.BUTTON_SECONDARY
    m.clutch_engaged = k % 3 != 0
    m.force_feedback = [0.5, -0.25 * k, 1.0]
    m.mode = T.MODE_POSITION if k % 2 else T.MODE_RATE
    return m


def expected(m):
    return {"utime": m.utime, "leader_position": list(m.leader_position), "leader_orientation": list(m.leader_orientation),
            "leader_twist": list(m.leader_twist), "buttons": m.buttons, "clutch_engaged": bool(m.clutch_engaged),
            "force_feedback": list(m.force_feedback), "mode": m.mode}


SUBSCRIBER = textwrap.dedent("""
    import json, sys, time
    import teleskill
    sub = teleskill.LcmTeleopSubscriber(sys.argv[1], "TSK_TELEOP")
    last_utime = int(sys.argv[2])
    print("READY", flush=True)
    seen, got, end = [], None, time.time() + 30
    while time.time() < end:
        got = sub.poll(100)
        if got is not None:
            if not seen or seen[-1] != got[0]["utime"]:
                seen.append(got[0]["utime"])
            if got[0]["utime"] == last_utime and got[2] >= 3:
                break
    time.sleep(0.3)
    later = sub.poll(0)
    print(json.dumps({"state": got[0], "age": got[1], "rejected": got[2], "later_age": later[1], "seen": seen}), flush=True)
""")

PUBLISHER = textwrap.dedent("""
    import math, sys, time
    sys.path.insert(0, sys.argv[1])
    import lcm
    from teleskill.teleop_state_t import teleop_state_t as T
    from teleskill.wrench_t import wrench_t
    TELEOP_MSG
    lc = lcm.LCM(sys.argv[2])
    t0 = int(sys.argv[3])
    for k in range(20):
        lc.publish("TSK_TELEOP", teleop_msg(T, k, t0 + k).encode())
        time.sleep(0.005)
    bad = teleop_msg(T, 50, t0 + 50); bad.leader_twist = [float("nan")] + [0.0] * 5
    lc.publish("TSK_TELEOP", bad.encode())          # NaN: refused
    bad = teleop_msg(T, 51, t0 + 51); bad.mode = 7
    lc.publish("TSK_TELEOP", bad.encode())          # unknown mode: refused
    lc.publish("TSK_TELEOP", wrench_t().encode())   # another type: refused
    lc.publish("TSK_OTHER", teleop_msg(T, 99, t0 + 99).encode())  # another channel: not seen
    time.sleep(0.05)
    lc.publish("TSK_TELEOP", teleop_msg(T, 20, t0 + 20).encode())
""")


def test_live_teleop_states_from_python_lcm_in_a_namespace(gen, tmp_path):
    T = gen["teleop_state_t"]
    (tmp_path / "sub.py").write_text(SUBSCRIBER)
    (tmp_path / "pub.py").write_text(PUBLISHER.replace("TELEOP_MSG", textwrap.indent(inspect.getsource(teleop_msg), "")))
    t0 = int(time.time() * 1e6)
    ns = Netns()
    try:
        sub = ns.popen(sys.executable, tmp_path / "sub.py", URL, t0 + 20, stdout=subprocess.PIPE, text=True)
        try:
            assert sub.stdout.readline().strip() == "READY"
            pub = ns.popen(sys.executable, tmp_path / "pub.py", gen["dir"], URL, t0, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            _, err = pub.communicate(timeout=60)
            assert pub.returncode == 0, err
            line = sub.stdout.readline()
            sub.wait(timeout=30)
        finally:
            if sub.poll() is None:
                sub.kill()
    finally:
        ns.close()
    r = json.loads(line)
    assert r["state"] == expected(teleop_msg(T, 20, t0 + 20))
    assert r["rejected"] == 3
    # newest-only: what was seen rises, never includes the refused or other-channel ones
    assert r["seen"] == sorted(r["seen"]) and r["seen"][-1] == t0 + 20
    assert all(t0 <= u <= t0 + 20 for u in r["seen"])
    # age: by the sender's clock ≥ the time the publisher took after it; by the receive clock small
    assert 0.0 <= r["age"]["since_received"] < 5.0
    assert r["age"]["since_sent"] > 0.0
    assert r["later_age"]["since_received"] >= r["age"]["since_received"] + 0.3
    assert r["later_age"]["since_sent"] >= r["age"]["since_sent"] + 0.3


def test_teleop_subscriber_replays_an_eventlog(gen, tmp_path):
    T = gen["teleop_state_t"]
    path = tmp_path / "teleop.lcmlog"
    now = int(time.time() * 1e6)
    el = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(5):
        el.write_event(k, "TSK_TELEOP", teleop_msg(T, k, now - 1_000_000 + k).encode())
    bad = teleop_msg(T, 9, now)
    bad.force_feedback = [float("inf"), 0.0, 0.0]
    el.write_event(9, "TSK_TELEOP", bad.encode())
    el.write_event(10, "TSK_TELEOP", b"\x00" * 12)  # truncated garbage
    el.close()
    sub = teleskill.LcmTeleopSubscriber(f"file://{path}?speed=0", "TSK_TELEOP")
    got = None
    for _ in range(50):
        got = sub.poll(100)
        if got is not None and got[2] == 2:
            break
    assert got is not None
    state, age, rejected = got
    assert rejected == 2
    assert state == expected(teleop_msg(T, 4, now - 1_000_000 + 4))
    assert 1.0 <= age["since_sent"] < 60.0
    time.sleep(0.2)
    state2, age2, _ = sub.poll(500)  # the replay ended: at once, older
    assert state2 == state and age2["since_received"] >= age["since_received"] + 0.2
    sub.close()
    # nothing valid before the end of a replay: an error, not a hang
    empty = tmp_path / "empty.lcmlog"
    el = lcm.EventLog(str(empty), "w", overwrite=True)
    el.write_event(0, "TSK_TELEOP", gen["wrench_t"]().encode())
    el.close()
    sub = teleskill.LcmTeleopSubscriber(f"file://{empty}?speed=0", "TSK_TELEOP")
    with pytest.raises(teleskill.TeleskillError) as e:
        for _ in range(50):
            assert sub.poll(100) is None
    assert e.value.status == teleskill.lib.TSK_ERR_LCM
    with pytest.raises(teleskill.TeleskillError) as e:
        teleskill.LcmTeleopSubscriber(None, "C" * 64)
    assert e.value.status == teleskill.lib.TSK_ERR_SIZE_MISMATCH


class State:
    """pylibfranka RobotState's field names (time in seconds)."""

    def __init__(self, sim, k):
        q, dq, t, _ = sim.state()
        self.time, self.q, self.dq = t, list(q), list(dq)
        self.tau_J = [0.1 * k + j for j in range(7)]
        self.tau_J_d = [0.0] * 7
        self.O_T_EE = list(sim.tip_pose().flatten(order="F"))
        self.O_F_ext_hat_K = [0.0, 0.0, -0.01 * k, 0.0, 0.0, 0.0]


def test_robot_publisher_cycles_decoded_by_lcmgen(gen, tmp_path):
    model = teleskill.Model.panda()
    q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    core = teleskill.RobotLoop(model)
    sim = teleskill.Simulator(model, q0)
    path = tmp_path / "robot.lcmlog"
    pub = teleskill.LcmRobotPublisher(f"file://{path}?mode=w", prefix="RB_", queue_capacity=1024, period=1e-3)
    core.start(State(sim, 0))
    fed, sent, compute, phases = [], [], [], []
    n = 200
    for k in range(n):
        if k == 5:  # a 2 cm step from the pose the core reports
            pos = list(core.output.position)
            core.set_impedance_target([pos[0], pos[1] + 0.02, pos[2]], list(core.output.orientation))
        s = State(sim, k)
        if k >= 100:
            s.time += 0.003  # three robot periods without a state (from cycle 100 on)
        tau = core.step(s)
        assert pub.push(core, utime=1_700_000_000_000_000 + k)
        fed.append(s)
        sent.append(tau)
        compute.append(core.output.compute_ns)
        phases.append(core.output.phase)
        sim.step(tau)
    pub.flush(5000)
    assert pub.stats() == {"queued": 3 * n, "published": 3 * n, "dropped": 0, "failed": 0}
    pub.close()
    by = {}
    for e in lcm.EventLog(str(path), "r"):
        by.setdefault(e.channel, []).append(e.data)
    RS, CS, W = gen["robot_state_t"], gen["controller_status_t"], gen["wrench_t"]
    states = [RS.decode(d) for d in by["RB_ROBOT_STATE"]]
    statuses = [CS.decode(d) for d in by["RB_CONTROLLER_STATUS"]]
    wrenches = [W.decode(d) for d in by["RB_WRENCH"]]
    assert len(states) == len(statuses) == len(wrenches) == n
    running = 0
    for k in range(n):
        s, c, w = states[k], statuses[k], wrenches[k]
        assert s.utime == c.utime == w.utime == 1_700_000_000_000_000 + k
        assert list(s.q) == fed[k].q and list(s.dq) == fed[k].dq and list(s.tau_j) == fed[k].tau_J
        assert list(s.o_t_ee) == fed[k].O_T_EE
        assert list(s.tau_j_d) == sent[k]
        assert list(w.raw) == fed[k].O_F_ext_hat_K and w.frame_id == "base"
        assert all(math.isnan(v) for v in s.q_d)
        assert s.controller_mode == RS.MODE_CARTESIAN_IMPEDANCE and phases[k] == teleskill.constants["TSK_ROBOT_RUNNING"]
        assert c.cycles == k + 1
        secs = compute[k] * 1e-9
        running = max(running, secs)
        assert c.compute_time_last == secs and c.compute_time_max == running
        assert 0.0 < secs < 0.5
        # cycle 100 came 4 periods after cycle 99: 3 missed
        assert c.missed_cycles == (0 if k < 100 else 3)
        assert c.late_cycles == sum(1 for x in compute[: k + 1] if x * 1e-9 > 1e-3)
    for bad in [dict(queue_capacity=0), dict(period=0.0), dict(period=float("nan")), dict(prefix="P" * 60)]:
        with pytest.raises(teleskill.TeleskillError):
            teleskill.LcmRobotPublisher(f"file://{tmp_path / 'x.lcmlog'}?mode=w", **bad)


DEMO_PUB = textwrap.dedent("""
    import sys, time
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    import lcm
    from teleskill.demonstration_sample_t import demonstration_sample_t as D
    from teleskill.wrench_t import wrench_t
    demo = np.loadtxt(sys.argv[2], delimiter=",", skiprows=1)
    lc = lcm.LCM(sys.argv[3])
    for row in demo:
        m = D()
        m.utime, m.t, m.demo_id = int(1_765_000_000_000_000 + row[0] * 1e6), float(row[0]), 1
        m.position, m.orientation = list(row[1:4]), list(row[4:8])
        m.num_joints, m.q = 0, []
        lc.publish("DEMO", m.encode())
        lc.publish("FT", wrench_t().encode())
        time.sleep(0.001)
""")


def test_dmp_fit_from_a_log_recorded_by_lcm_logger(tmp_path, gen):
    # the generating truth: a minimum-jerk reach with a rotation about one axis
    t = np.linspace(0.0, 1.0, 201)
    s = 10 * t ** 3 - 15 * t ** 4 + 6 * t ** 5
    p = np.stack([0.3 + 0.2 * s, -0.1 + 0.1 * s, 0.5 - 0.15 * s], axis=1)
    ang = 0.2 + 0.8 * s
    q = np.stack([np.cos(ang / 2), np.zeros_like(s), np.sin(ang / 2), np.zeros_like(s)], axis=1)
    truth = tmp_path / "truth.csv"
    truth.write_text("t,x,y,z,qw,qx,qy,qz\n" + "".join(",".join(repr(float(v)) for v in (t[k], *p[k], *q[k])) + "\n" for k in range(len(t))))
    (tmp_path / "pub.py").write_text(DEMO_PUB)
    log = tmp_path / "recorded.lcmlog"
    ns = Netns()
    try:
        logger = ns.popen("lcm-logger", "-f", "--flush-interval=10", "-l", URL, log, stdout=subprocess.DEVNULL, start_new_session=True)
        try:
            end = time.time() + 10
            while not log.exists() and time.time() < end:
                time.sleep(0.02)
            assert log.exists(), "lcm-logger did not create its log"
            time.sleep(0.3)
            pub = ns.popen(sys.executable, tmp_path / "pub.py", gen["dir"], truth, URL, stderr=subprocess.PIPE, text=True)
            _, err = pub.communicate(timeout=60)
            assert pub.returncode == 0, err
            time.sleep(0.5)
        finally:
            # pip's lcm-logger wrapper does not forward SIGINT to its native child: signal the group
            os.killpg(logger.pid, signal.SIGINT)
            logger.wait(timeout=10)
    finally:
        ns.close()
    recorded = [e for e in lcm.EventLog(str(log), "r") if e.channel == "DEMO"]
    assert len(recorded) == len(t), f"lcm-logger recorded {len(recorded)} of {len(t)} samples"

    out = tmp_path / "from_log.json"
    run_teleskill("dmp", "fit", "--log", log, "--channel", "DEMO", "--out", out)
    skill = json.loads(out.read_text())
    # the default fit denoises the demonstration (issue 16), so its start and goal are the
    # smoothed path's ends: within 0.1 mm / 0.1 mrad of the first and last samples
    np.testing.assert_allclose(skill["demo"]["start"], [*p[0], *q[0]], atol=1e-4)
    np.testing.assert_allclose(skill["demo"]["goal"], [*p[-1], *q[-1]], atol=1e-4)
    assert skill["demo"]["duration_s"] == pytest.approx(1.0, abs=1e-12)
    # the same samples given as a CSV fit the same skill
    ref = tmp_path / "from_csv.json"
    run_teleskill("dmp", "fit", "--demo", truth, "--out", ref)
    from_csv = json.loads(ref.read_text())
    assert from_csv["weights"] == skill["weights"] and from_csv["demo"] == skill["demo"]

    # a window on the demonstration clock
    win = tmp_path / "window.json"
    run_teleskill("dmp", "fit", "--log", log, "--channel", "DEMO", "--from", "0.25", "--to", "0.75", "--out", win)
    w = json.loads(win.read_text())
    inside = np.flatnonzero((t >= 0.25) & (t <= 0.75))
    np.testing.assert_allclose(w["demo"]["start"][:3], p[inside[0]], atol=1e-4)
    np.testing.assert_allclose(w["demo"]["goal"][:3], p[inside[-1]], atol=1e-4)
    assert w["demo"]["duration_s"] == pytest.approx(t[inside[-1]] - t[inside[0]], abs=1e-9)

    # bad input: a clear error, exit ≠ 0, no skill written
    for args, words in [
        (["--channel", "NOPE"], "no events on channel NOPE"),
        (["--channel", "DEMO", "--from", "5", "--to", "6"], "none inside the --from/--to window"),
        (["--channel", "FT"], "teleskill.wrench_t"),
        ([], "--log needs --channel"),
        (["--channel", "DEMO", "--from", "0.8", "--to", "0.2"], "--from 0.8 is after --to 0.2"),
        (["--channel", "DEMO", "--from", "soon"], "not a number"),
    ]:
        bad_out = tmp_path / "bad.json"
        r = run_teleskill("dmp", "fit", "--log", log, *args, "--out", bad_out, check=False)
        assert r.returncode != 0 and words in r.stderr, (args, r.stderr)
        assert not bad_out.exists()
    r = run_teleskill("dmp", "fit", "--log", tmp_path / "missing.lcmlog", "--channel", "DEMO", "--out", tmp_path / "m.json", check=False)
    assert r.returncode != 0 and "no such log file" in r.stderr
    r = run_teleskill("dmp", "fit", "--log", log, "--demo", truth, "--out", tmp_path / "m.json", check=False)
    assert r.returncode != 0 and "not both" in r.stderr

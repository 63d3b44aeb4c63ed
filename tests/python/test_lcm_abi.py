"""LCM through the C ABI from Python (teleskill.LcmPublisher / LcmTargetSubscriber / LcmLog),
checked against the real LCM (pip `lcm`): what the publisher writes into a log through liblcm's
file:// provider is read by `lcm.EventLog` and decoded by lcm-gen's Python classes (an
independent decoder); the pose against pytransform3d; logs cross between LcmLog and
lcm.EventLog both ways; the subscriber replays lcm-gen-encoded targets; and a live round trip
over UDP multicast inside a network namespace this test creates (root + iproute2: missing ones
FAIL, never skip). Needs lcm-gen, Python `lcm`, pytransform3d."""
import math
import os
import subprocess
import sys
import textwrap
import time
import uuid
from pathlib import Path

import lcm
import numpy as np
import pytest
from pytransform3d import rotations as pr

import teleskill
from conftest import REPO, lcmgen_python_types


@pytest.fixture(scope="module")
def gen(tmp_path_factory):
    """lcm-gen's Python classes of lcm_types/ (package `teleskill`, imported aside the bindings)."""
    out = tmp_path_factory.mktemp("lcmgen")
    return {**lcmgen_python_types(out), "dir": out}


READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def run_controller(pub, steps=40):
    """Steps a Panda controller (impedance, a target 2 cm off) and pushes every step; returns
    what was pushed: (utime, q, wrench_ext, output snapshot)."""
    model = teleskill.Model.panda()
    ctrl = teleskill.Controller(model)
    out = ctrl.new_output()
    pushed = []
    t0 = 1_700_000_000_000_000
    for i in range(steps):
        q = READY + 0.01 * np.sin(0.1 * i)
        w = np.array([0.0, 0.0, -3.0 - 0.1 * i, 0.0, 0.01, 0.0])
        ctrl.step(out=out, time=i * 1e-3, q=q, dq=np.zeros(7), wrench_ext=w, target_position=[0.31, 0.0, 0.49],
                  target_orientation=[0.0, 1.0, 0.0, 0.0], target_time=i * 1e-3, mode=0)
        utime = t0 + i * 1000
        assert pub.push_control(utime, ctrl, out)
        pushed.append((utime, q.copy(), w.copy(), out.to_dict(), ctrl.counters()))
    return pushed


def test_publisher_log_decoded_by_lcmgen(gen, tmp_path):
    path = tmp_path / "pub.lcmlog"
    pub = teleskill.LcmPublisher(f"file://{path}?mode=w", prefix="ABI_", queue_capacity=256)
    pushed = run_controller(pub)
    pub.flush(5000)
    stats = pub.stats()
    assert stats == {"queued": 3 * len(pushed), "published": 3 * len(pushed), "dropped": 0, "failed": 0}
    pub.close()
    events = list(lcm.EventLog(str(path), "r"))
    by = {}
    for e in events:
        by.setdefault(e.channel, []).append(e)
    assert sorted(by) == ["ABI_CONTROLLER_STATUS", "ABI_ROBOT_STATE", "ABI_WRENCH"]
    RS, CS, W = gen["robot_state_t"], gen["controller_status_t"], gen["wrench_t"]
    states = [RS.decode(e.data) for e in by["ABI_ROBOT_STATE"]]
    assert len(states) == len(pushed)
    for s, (utime, q, w, o, _) in zip(states, pushed):
        assert s.utime == utime
        np.testing.assert_array_equal(s.q, q)
        np.testing.assert_array_equal(s.q_d, q)  # no posture given: q_d = q
        np.testing.assert_array_equal(s.tau_j_d, o["tau"])
        np.testing.assert_array_equal(s.o_f_ext_hat_k, w)
        assert all(math.isnan(v) for v in s.tau_j) and all(math.isnan(v) for v in s.tau_ext_hat)
        T = np.array(s.o_t_ee).reshape(4, 4).T  # column-major
        np.testing.assert_allclose(T[:3, 3], o["position"], atol=0)
        np.testing.assert_allclose(T[:3, :3], pr.matrix_from_quaternion(o["orientation"]), atol=1e-12)
        np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
        assert s.controller_mode == RS.MODE_CARTESIAN_IMPEDANCE
        assert s.status_code == o["status"]
        sat = bool(o["safety_flags"] & teleskill.constants["TSK_SAFETY_SATURATED"])
        assert bool(s.safety_flags & RS.SAFETY_TORQUE_SATURATED) == sat
    statuses = [CS.decode(e.data) for e in by["ABI_CONTROLLER_STATUS"]]
    assert [c.cycles for c in statuses] == list(range(1, len(pushed) + 1))
    # a Controller handed in: its own step timing goes out, not NaN (the counters after each step)
    for c, (_, _, _, _, k) in zip(statuses, pushed):
        assert c.compute_time_last == k["last_compute_ns"] * 1e-9 and c.compute_time_max == k["max_compute_ns"] * 1e-9
        assert 0 < c.compute_time_last <= c.compute_time_max < 0.01
        assert (c.late_cycles, c.missed_cycles, c.saturated_cycles) == (k["late_cycles"], k["missed_cycles"], k["saturated"])
    assert [c.compute_time_max for c in statuses] == list(np.maximum.accumulate([c.compute_time_last for c in statuses]))
    assert all(c.dropped_messages == 0 for c in statuses)
    wrenches = [W.decode(e.data) for e in by["ABI_WRENCH"]]
    assert all(x.frame_id == "base" for x in wrenches)
    np.testing.assert_array_equal(wrenches[-1].raw, pushed[-1][2])
    # the controller actually moved something: torques are not all zero
    assert max(abs(v) for v in states[-1].tau_j_d) > 0.1


def test_logs_cross_between_teleskill_and_eventlog(gen, tmp_path):
    CT = gen["cartesian_target_t"]
    m = CT()
    m.utime = 123
    m.position = [0.1, 0.2, 0.3]
    m.orientation = [1.0, 0.0, 0.0, 0.0]
    m.override_stiffness = True
    m.stiffness = [100.0, 200.0, 300.0, 10.0, 20.0, 30.0]
    data = m.encode()
    mine = tmp_path / "mine.lcmlog"
    with teleskill.LcmLog(mine, "w") as log:
        log.write("TARGET", 5_000_000, data)
        log.write("BLOB", 5_000_001, b"\x00" * 300_000, any_type=True)
        with pytest.raises(teleskill.TeleskillError) as e:
            log.write("TARGET", 1, b"12345678junk")
        assert e.value.status == teleskill.lib.TSK_ERR_LCM_DECODE
        with pytest.raises(teleskill.TeleskillError) as e:
            log.write("X" * 64, 1, data)
        assert e.value.status == teleskill.lib.TSK_ERR_SIZE_MISMATCH
    ev = list(lcm.EventLog(str(mine), "r"))
    assert [(e.channel, e.timestamp) for e in ev] == [("TARGET", 5_000_000), ("BLOB", 5_000_001)]
    assert ev[0].data == data and list(CT.decode(ev[0].data).stiffness) == m.stiffness
    assert len(ev[1].data) == 300_000
    theirs = tmp_path / "theirs.lcmlog"
    el = lcm.EventLog(str(theirs), "w", overwrite=True)
    el.write_event(42, "TARGET", data)
    el.write_event(43, "LONG_" + "C" * 90, b"\x01\x02")  # longer than LCM's channel limit: the reader grows
    el.close()
    # a small initial buffer: the reader is told the size, keeps the event and grows
    got = list(teleskill.LcmLog(theirs, "r", max_event_bytes=8))
    assert got == [("TARGET", 42, data), ("LONG_" + "C" * 90, 43, b"\x01\x02")]
    with pytest.raises(teleskill.TeleskillError) as e:
        teleskill.LcmLog(tmp_path / "no" / "such.lcmlog", "r")
    assert e.value.status == teleskill.lib.TSK_ERR_IO


def test_subscriber_replays_lcmgen_targets_with_age(gen, tmp_path):
    CT = gen["cartesian_target_t"]
    now = int(time.time() * 1e6)
    path = tmp_path / "targets.lcmlog"
    el = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(3):
        m = CT()
        m.utime = now - 2_000_000 + k
        m.position = [0.4 + 0.01 * k, 0.0, 0.5]
        m.orientation = [0.0, 1.0, 0.0, 0.0]
        m.twist = [0.0, 0.0, 0.0, 0.0, 0.0, 0.1 * k]
        el.write_event(k, "TSK_TARGET", m.encode())
    bad = CT()
    bad.utime = now
    bad.position = [float("nan"), 0.0, 0.0]
    el.write_event(10, "TSK_TARGET", bad.encode())  # NaN: refused, newest valid kept
    el.write_event(11, "TSK_TARGET", gen["wrench_t"]().encode())  # another type: refused
    el.write_event(12, "TSK_OTHER", CT().encode())  # another channel: not seen
    el.close()
    sub = teleskill.LcmTargetSubscriber(f"file://{path}?speed=0", "TSK_TARGET")
    got = None
    for _ in range(50):
        got = sub.poll(100)
        if got is not None and got[2] == 2:
            break
    assert got is not None
    target, age, rejected = got
    assert rejected == 2
    assert target["utime"] == now - 2_000_000 + 2
    assert target["position"] == [0.4 + 0.01 * 2, 0.0, 0.5]
    assert target["orientation"] == [0.0, 1.0, 0.0, 0.0]
    assert target["twist"][5] == pytest.approx(0.2, abs=0)
    assert 2.0 <= age < 2.0 + 60.0
    # the replay has ended: later polls return at once with the same target, older
    t1 = time.monotonic()
    target2, age2, _ = sub.poll(1000)
    assert time.monotonic() - t1 < 0.5
    assert target2 == target and age2 >= age
    sub.close()


def test_bad_arguments_raise(tmp_path):
    url = f"file://{tmp_path / 'x.lcmlog'}?mode=w"
    for kwargs, status in [({"prefix": "P" * 60}, "TSK_ERR_SIZE_MISMATCH"), ({"queue_capacity": 0}, "TSK_ERR_SIZE_MISMATCH"),
                           ({"queue_capacity": (1 << 16) + 1}, "TSK_ERR_SIZE_MISMATCH")]:
        with pytest.raises(teleskill.TeleskillError) as e:
            teleskill.LcmPublisher(url, **kwargs)
        assert e.value.status == getattr(teleskill.lib, status)
    with pytest.raises(teleskill.TeleskillError) as e:
        teleskill.LcmPublisher("nonsense-provider://x")
    assert e.value.status == teleskill.lib.TSK_ERR_LCM
    with pytest.raises(ValueError):
        teleskill.LcmTargetSubscriber(url, "A\0B")
    with pytest.raises(teleskill.TeleskillError) as e:
        teleskill.LcmTargetSubscriber(url.replace("mode=w", "speed=0"), "")
    assert e.value.status == teleskill.lib.TSK_ERR_SIZE_MISMATCH
    pub = teleskill.LcmPublisher(url, queue_capacity=2)
    with pytest.raises(teleskill.TeleskillError) as e:
        pub.flush(-1)
    assert e.value.status == teleskill.lib.TSK_ERR_INVALID_PARAMETER
    pub.close()


LIVE_PEER = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, sys.argv[1])
    import lcm
    from teleskill.robot_state_t import robot_state_t
    lc = lcm.LCM("udpm://239.255.76.67:7667?ttl=0")
    got = []
    lc.subscribe("LIVE_ROBOT_STATE", lambda ch, data: got.append(robot_state_t.decode(data)))
    print("READY", flush=True)
    end = time.time() + 20
    while time.time() < end and len(got) < int(sys.argv[2]):
        lc.handle_timeout(100)
    print(" ".join(str(s.utime) for s in got), flush=True)
""")

LIVE_PUB = textwrap.dedent("""
    import sys, time
    import numpy as np
    import teleskill
    pub = teleskill.LcmPublisher("udpm://239.255.76.67:7667?ttl=0", prefix="LIVE_", queue_capacity=64)
    ctrl = teleskill.Controller(teleskill.Model.panda())
    out = ctrl.new_output()
    for i in range(int(sys.argv[1])):
        ctrl.step(out=out, time=i * 1e-3, q=[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], dq=np.zeros(7),
                  target_position=[0.3, 0.0, 0.5], target_orientation=[0.0, 1.0, 0.0, 0.0], target_time=i * 1e-3)
        assert pub.push_control(1000 + i, ctrl, out)
        time.sleep(0.002)
    pub.flush(5000)
    print(pub.stats()["published"], flush=True)
""")


def test_live_multicast_in_a_network_namespace(gen, tmp_path):
    """teleskill (C ABI, from Python) publishes over udpm inside a namespace; a Python `lcm`
    subscriber decodes every robot_state_t with lcm-gen's class."""
    ns = f"tsk_lcmabi_{uuid.uuid4().hex[:8]}"
    subprocess.run(["ip", "netns", "add", ns], check=True)
    try:
        subprocess.run(["ip", "netns", "exec", ns, "ip", "link", "set", "lo", "up"], check=True)
        subprocess.run(["ip", "netns", "exec", ns, "ip", "route", "add", "224.0.0.0/4", "dev", "lo"], check=True)
        n = 30
        (tmp_path / "peer.py").write_text(LIVE_PEER)
        (tmp_path / "pub.py").write_text(LIVE_PUB)
        peer = subprocess.Popen(["ip", "netns", "exec", ns, sys.executable, str(tmp_path / "peer.py"), str(gen["dir"]), str(n)],
                                stdout=subprocess.PIPE, text=True)
        try:
            assert peer.stdout.readline().strip() == "READY"
            env = dict(os.environ)
            pub = subprocess.run(["ip", "netns", "exec", ns, sys.executable, str(tmp_path / "pub.py"), str(n)],
                                 capture_output=True, text=True, env=env, timeout=60)
            assert pub.returncode == 0, pub.stderr
            assert int(pub.stdout.strip()) == 3 * n
            line = peer.stdout.readline().strip()
            peer.wait(timeout=30)
        finally:
            if peer.poll() is None:
                peer.kill()
        assert [int(x) for x in line.split()] == [1000 + i for i in range(n)]
    finally:
        subprocess.run(["ip", "netns", "del", ns], check=False)


def _threads_named(name):
    """(tid, Cpus_allowed_list) of this process's threads called `name`, read from /proc."""
    out = []
    for task in Path("/proc/self/task").iterdir():
        if (task / "comm").read_text().strip() == name:
            fields = dict(l.split(":\t", 1) for l in (task / "status").read_text().splitlines() if ":\t" in l)
            out.append((int(task.name), fields["Cpus_allowed_list"].strip()))
    return out


def test_publisher_thread_pins_to_the_callers_cpu(tmp_path):
    """tsk_lcm_publisher_pin_cpu: the kernel's affinity of the publisher thread (from /proc) is
    the CPU asked for, or the caller's own with -1; bad CPUs are refused and change nothing."""
    before = {tid for tid, _ in _threads_named("tsk-lcm-slots")}
    pub = teleskill.LcmPublisher(f"file://{tmp_path / 'pin.lcmlog'}?mode=w", prefix="PIN_", queue_capacity=16)
    try:
        # the new thread names itself once it runs: wait for it
        deadline = time.time() + 5
        while not (mine := [(tid, cpus) for tid, cpus in _threads_named("tsk-lcm-slots") if tid not in before]) and time.time() < deadline:
            time.sleep(0.01)
        assert len(mine) == 1, mine
        tid = mine[0][0]
        allowed = lambda: dict(_threads_named("tsk-lcm-slots"))[tid]
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[-1]})
        try:
            pub.pin_cpu(-1)
            assert allowed() == str(cpus[-1])
            pub.pin_cpu(cpus[0])
            assert allowed() == str(cpus[0])
            for bad in (-2, 1 << 20):
                with pytest.raises(teleskill.TeleskillError) as e:
                    pub.pin_cpu(bad)
                assert e.value.status == teleskill.lib.TSK_ERR_INVALID_PARAMETER
                assert allowed() == str(cpus[0])
        finally:
            os.sched_setaffinity(0, set(cpus))
        assert teleskill.lib.tsk_lcm_publisher_pin_cpu(teleskill.ffi.NULL, 0) == teleskill.lib.TSK_ERR_NULL_POINTER
    finally:
        pub.close()

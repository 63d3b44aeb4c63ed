"""LCM through the library's C ABI (liblcm inside the library: no Python `lcm` needed to use it).

    import teleskill
    pub = teleskill.LcmPublisher("udpm://239.255.76.67:7667?ttl=0", prefix="TSK_")
    out = ctrl.new_output()
    ctrl.step(out=out, q=q, dq=dq, ...)   # a Controller step
    pub.push_control(utime_us, ctrl, out) # never blocks, never allocates in the library
    pub.stats()                           # {"queued", "published", "dropped", "failed"}

    sub = teleskill.LcmTargetSubscriber(None, "TSK_TARGET")   # None: LCM_DEFAULT_URL
    got = sub.poll(timeout_ms=10)         # None, or (target dict, age [s], rejected count)

    with teleskill.LcmLog("run.lcmlog", "w") as log:
        log.write("TSK_ROBOT_STATE", utime_us, encoded_bytes)
    for channel, timestamp_us, data in teleskill.LcmLog("run.lcmlog"):
        ...

Channels of the publisher: <prefix>ROBOT_STATE, <prefix>CONTROLLER_STATUS, <prefix>WRENCH
(robot_state_t, controller_status_t, wrench_t of lcm_types/). Not thread-safe except
LcmPublisher.stats/flush.
"""
from __future__ import annotations

import os

from ._core import _check, ffi, lib

__all__ = ["LcmPublisher", "LcmTargetSubscriber", "LcmLog"]


def _cstr(s, name: str):
    if s is None:
        return ffi.NULL
    if isinstance(s, os.PathLike):
        s = os.fspath(s)
    if not isinstance(s, str):
        raise TypeError(f"{name}: expected str, got {type(s).__name__}")
    b = s.encode()
    if b"\0" in b:
        raise ValueError(f"{name}: contains a NUL byte")
    return ffi.new("char[]", b)


class LcmPublisher:
    """tsk_lcm_publisher: liblcm on `url` (None: LCM_DEFAULT_URL, else LCM's default) and a
    publisher thread with `queue_capacity` preallocated message slots."""

    def __init__(self, url: str | None, prefix: str = "TSK_", queue_capacity: int = 4096):
        out = ffi.new("tsk_lcm_publisher **")
        _check(lib.tsk_lcm_publisher_new(_cstr(url, "url"), _cstr(prefix, "prefix"), int(queue_capacity), out))
        self._h = ffi.gc(out[0], lib.tsk_lcm_publisher_free)
        self._stats = ffi.new("tsk_lcm_stats *")
        self._push = lib.tsk_lcm_publisher_push_control

    def push_control(self, utime: int, control_input, control_output) -> bool:
        """Queues one controller step: `control_input` a Controller (its current input; its
        counters fill controller_status_t: cycles, late/missed cycles, compute times) or a
        `tsk_control_input *` cdata (compute times then NaN), `control_output` a ControlOutput or a `tsk_control_output *`
        cdata. `utime` [µs since the Unix epoch]. False when messages were dropped (the queue was
        full; counted in stats)."""
        ci = control_input._in if hasattr(control_input, "_in") else control_input
        co = control_output._c if hasattr(control_output, "_c") else control_output
        if hasattr(control_input, "_in") and hasattr(control_input, "_h"):
            # a Controller: its loop health (compute times, late/missed cycles) goes out too
            s = lib.tsk_lcm_publisher_push_controller(self._h, int(utime), control_input._h, ci, co)
        else:
            s = self._push(self._h, int(utime), ci, co)
        if s == lib.TSK_ERR_LCM_QUEUE_FULL:
            return False
        _check(s)
        return True

    def pin_cpu(self, cpu: int = -1) -> None:
        """Pins the publisher thread to CPU `cpu` (-1: the CPU the calling thread runs on now).
        Sharing the control thread's core makes a push cheaper (tsk_lcm_publisher_pin_cpu)."""
        _check(lib.tsk_lcm_publisher_pin_cpu(self._h, int(cpu)))

    def stats(self) -> dict:
        _check(lib.tsk_lcm_publisher_stats(self._h, self._stats))
        s = self._stats
        return {"queued": s.queued, "published": s.published, "dropped": s.dropped, "failed": s.failed}

    def flush(self, timeout_ms: int = 5000) -> None:
        """Waits until every queued message was handed to liblcm (TeleskillError on timeout)."""
        _check(lib.tsk_lcm_publisher_flush(self._h, int(timeout_ms)))

    def close(self) -> None:
        """Publishes what is queued and stops the thread (also done when garbage-collected)."""
        if self._h is not None:
            h, self._h = self._h, None
            ffi.release(h)  # runs lib.tsk_lcm_publisher_free now

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class LcmTargetSubscriber:
    """tsk_lcm_target_subscriber: cartesian_target_t on `channel` (an LCM regular expression).
    `url` None: LCM_DEFAULT_URL; `file:///x.lcmlog?speed=0` replays a log."""

    def __init__(self, url: str | None, channel: str):
        out = ffi.new("tsk_lcm_target_subscriber **")
        _check(lib.tsk_lcm_target_subscriber_new(_cstr(url, "url"), _cstr(channel, "channel"), out))
        self._h = ffi.gc(out[0], lib.tsk_lcm_target_subscriber_free)
        self._t = ffi.new("tsk_lcm_target *")
        self._age = ffi.new("double *")
        self._rej = ffi.new("uint64_t *")

    def poll(self, timeout_ms: int = 0):
        """Waits up to `timeout_ms` for targets; returns None while no valid target has arrived,
        else (target dict, age now − utime [s], messages refused so far)."""
        s = lib.tsk_lcm_target_subscriber_poll(self._h, int(timeout_ms), self._t, self._age, self._rej)
        if s == lib.TSK_ERR_LCM_NO_MESSAGE:
            return None
        _check(s)
        t = self._t
        target = {
            "utime": t.utime,
            "position": list(t.position),
            "orientation": list(t.orientation),
            "twist": list(t.twist),
            "acceleration": list(t.acceleration),
            "override_stiffness": bool(t.override_stiffness),
            "stiffness": list(t.stiffness),
        }
        return target, self._age[0], self._rej[0]

    def close(self) -> None:
        if self._h is not None:
            h, self._h = self._h, None
            ffi.release(h)  # runs lib.tsk_lcm_target_subscriber_free now


class LcmLog:
    """tsk_lcm_log: an LCM log file, mode "r" (iterate events) or "w" (write encoded messages)."""

    def __init__(self, path, mode: str = "r", max_event_bytes: int = 1 << 20):
        if mode not in ("r", "w"):
            raise ValueError('mode must be "r" or "w"')
        out = ffi.new("tsk_lcm_log **")
        opener = lib.tsk_lcm_log_open_write if mode == "w" else lib.tsk_lcm_log_open_read
        _check(opener(_cstr(path, "path"), out))
        self._h = ffi.gc(out[0], lib.tsk_lcm_log_free)
        self._chcap = 64
        self._ch = ffi.new("char[]", self._chcap)
        self._data = ffi.new("uint8_t[]", max(1, int(max_event_bytes)))
        self._cap = max(1, int(max_event_bytes))
        self._cl = ffi.new("size_t *")
        self._dl = ffi.new("size_t *")
        self._ts = ffi.new("int64_t *")

    def write(self, channel: str, timestamp_us: int, data: bytes, any_type: bool = False) -> None:
        """Appends one encoded message (a teleskill type unless any_type)."""
        data = bytes(data)
        buf = ffi.from_buffer(data) if data else ffi.NULL
        _check(lib.tsk_lcm_log_write(self._h, _cstr(channel, "channel"), int(timestamp_us), buf, len(data), 1 if any_type else 0))

    def read_next(self):
        """(channel, timestamp [µs], bytes) of the next event, or None at the end. Grows its
        buffer when an event is larger (the library reports the size and keeps the event)."""
        while True:
            s = lib.tsk_lcm_log_read_next(self._h, self._ch, self._chcap, self._cl, self._ts, self._data, self._cap, self._dl)
            if s == lib.TSK_ERR_LCM_END_OF_LOG:
                return None
            if s == lib.TSK_ERR_LCM_BUFFER_TOO_SMALL:
                if self._cl[0] + 1 > self._chcap:
                    self._chcap = int(self._cl[0]) + 1
                    self._ch = ffi.new("char[]", self._chcap)
                if self._dl[0] > self._cap:
                    self._cap = int(self._dl[0])
                    self._data = ffi.new("uint8_t[]", self._cap)
                continue
            _check(s)
            return ffi.string(self._ch).decode(), int(self._ts[0]), bytes(ffi.buffer(self._data, self._dl[0]))

    def __iter__(self):
        while (e := self.read_next()) is not None:
            yield e

    def close(self) -> None:
        if self._h is not None:
            h, self._h = self._h, None
            ffi.release(h)  # runs lib.tsk_lcm_log_free now

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()



# ---------------------------------------------------------------- teleoperation and the robot loop

__all__ += ["LcmTeleopSubscriber", "LcmRobotPublisher"]


class LcmTeleopSubscriber:
    """tsk_lcm_teleop_subscriber: teleop_state_t (a leader device's pose, twist, buttons, clutch,
    force feedback, mode) on `channel` (an LCM regular expression). `url` None: LCM_DEFAULT_URL;
    `file:///x.lcmlog?speed=0` replays a log.

        sub = teleskill.LcmTeleopSubscriber(None, "TSK_TELEOP")
        got = sub.poll(timeout_ms=2)   # None, or (state dict, age dict, rejected count)
        state, age, rejected = got
        if age["since_received"] > 0.05: ...   # stale: hold

    age["since_sent"] is now − utime by the wall clock (the sender's clock); age["since_received"]
    is the time since it arrived by this machine's monotonic clock (no clock offset)."""

    def __init__(self, url: str | None, channel: str):
        out = ffi.new("tsk_lcm_teleop_subscriber **")
        _check(lib.tsk_lcm_teleop_subscriber_new(_cstr(url, "url"), _cstr(channel, "channel"), out))
        self._h = ffi.gc(out[0], lib.tsk_lcm_teleop_subscriber_free)
        self._t = ffi.new("tsk_lcm_teleop_state *")
        self._age = ffi.new("tsk_lcm_message_age *")
        self._rej = ffi.new("uint64_t *")

    def poll(self, timeout_ms: int = 0):
        """Waits up to `timeout_ms` for messages; None while no valid state has arrived, else
        (state dict, {"since_sent", "since_received"} [s], messages refused so far)."""
        s = lib.tsk_lcm_teleop_subscriber_poll(self._h, int(timeout_ms), self._t, self._age, self._rej)
        if s == lib.TSK_ERR_LCM_NO_MESSAGE:
            return None
        _check(s)
        t = self._t
        state = {
            "utime": t.utime,
            "leader_position": list(t.leader_position),
            "leader_orientation": list(t.leader_orientation),
            "leader_twist": list(t.leader_twist),
            "buttons": t.buttons,
            "clutch_engaged": bool(t.clutch_engaged),
            "force_feedback": list(t.force_feedback),
            "mode": t.mode,
        }
        return state, {"since_sent": self._age.since_sent, "since_received": self._age.since_received}, self._rej[0]

    def close(self) -> None:
        if self._h is not None:
            h, self._h = self._h, None
            ffi.release(h)  # runs lib.tsk_lcm_teleop_subscriber_free now


class LcmRobotPublisher:
    """tsk_lcm_robot_publisher: the robot loop core's per-cycle messages (robot_state_t,
    controller_status_t with the step's measured compute time, wrench_t) on
    <prefix>ROBOT_STATE / CONTROLLER_STATUS / WRENCH.

        pub = teleskill.LcmRobotPublisher(None, prefix="TSK_", period=1e-3)
        tau = core.step(state)        # a RobotLoop
        pub.push(core)                # its last state and output; never blocks or allocates
    """

    def __init__(self, url: str | None, prefix: str = "TSK_", queue_capacity: int = 4096, period: float = 1e-3):
        out = ffi.new("tsk_lcm_robot_publisher **")
        _check(lib.tsk_lcm_robot_publisher_new(_cstr(url, "url"), _cstr(prefix, "prefix"), int(queue_capacity), float(period), out))
        self._h = ffi.gc(out[0], lib.tsk_lcm_robot_publisher_free)
        self._stats = ffi.new("tsk_lcm_stats *")
        self._push = lib.tsk_lcm_robot_publisher_push

    def push(self, robot, utime: int = 0) -> bool:
        """Queues the cycle `robot` (a RobotLoop) last stepped: its tsk_robot_state and
        tsk_robot_output. `utime` [µs since the Unix epoch], 0: the wall clock. False when
        messages were dropped (queue full; counted in stats)."""
        s = self._push(self._h, int(utime), robot.c_state, robot.output)
        if s == lib.TSK_ERR_LCM_QUEUE_FULL:
            return False
        _check(s)
        return True

    def stats(self) -> dict:
        _check(lib.tsk_lcm_robot_publisher_stats(self._h, self._stats))
        s = self._stats
        return {"queued": s.queued, "published": s.published, "dropped": s.dropped, "failed": s.failed}

    def flush(self, timeout_ms: int = 5000) -> None:
        _check(lib.tsk_lcm_robot_publisher_flush(self._h, int(timeout_ms)))

    def close(self) -> None:
        if self._h is not None:
            h, self._h = self._h, None
            ffi.release(h)  # runs lib.tsk_lcm_robot_publisher_free now

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

"""Teleoperation helpers and the simulated bilateral rig (the `tsk_teleop_*` / `tsk_pose_*`
exports of the C ABI; see rust/teleskill-teleop).

- `leader_feedback3`: restoring 3-axis feedback u = K·f_ext − D·ẋ (f_ext: environment on the
  follower, device axes);
- `mapping_twist`, `mapping_wrench_to_device`: the TeleopMapping's twist map and its wrench
  map back to the device frame;
- `pose_to_wxyz`, `pose_from_wxyz`: 4×4 column-major pose ↔ position + quaternion (w, x, y, z);
- `BilateralRig`: stylus + scripted hand → leader → delayed, jittered, lossy link → follower
  (default impedance controller on the built-in Panda, wall) → force feedback, with the
  time-domain passivity layer. Not thread-safe.
"""
from __future__ import annotations

import numpy as np

from ._core import TeleskillError, _check, _out_ptr, _ptr, _vector, ffi, lib

__all__ = ["leader_feedback3", "mapping_twist", "mapping_wrench_to_device", "pose_to_wxyz", "pose_from_wxyz", "BilateralRig", "RigConfig"]


def leader_feedback3(k_m, d_m, f_ext, xdot_m) -> np.ndarray:
    """u_m = K_m·f_ext − D_m·ẋ_m for a 3-axis device (eq 3.19, restoring)."""
    a = [_vector(v, 3, n) for v, n in ((k_m, "k_m"), (d_m, "d_m"), (f_ext, "f_ext"), (xdot_m, "xdot_m"))]
    out = np.empty(3)
    _check(lib.tsk_teleop_leader_feedback3(*(_ptr(x) for x in a), _out_ptr(out)))
    return out


def mapping_twist(mapping, leader_twist) -> np.ndarray:
    """Robot target twist of a leader twist through `mapping` (a teleskill.TeleopMapping)."""
    out = np.empty(6)
    _check(lib.tsk_teleop_mapping_twist(mapping._h, _ptr(_vector(leader_twist, 6, "leader_twist")), _out_ptr(out)))
    return out


def mapping_wrench_to_device(mapping, wrench_robot) -> np.ndarray:
    """A robot-base wrench in the leader base axes."""
    out = np.empty(6)
    _check(lib.tsk_teleop_mapping_wrench_to_device(mapping._h, _ptr(_vector(wrench_robot, 6, "wrench_robot")), _out_ptr(out)))
    return out


def pose_to_wxyz(transform):
    """(position, quaternion wxyz) of a 4×4 pose (a 4×4 array, or 16 values column-major)."""
    t = np.asarray(transform, dtype=np.float64)
    flat = np.ascontiguousarray(t.ravel(order="F") if t.shape == (4, 4) else t.ravel())
    flat = _vector(flat, 16, "transform")
    p, q = np.empty(3), np.empty(4)
    _check(lib.tsk_pose_to_wxyz(_ptr(flat), _out_ptr(p), _out_ptr(q)))
    return p, q


def pose_from_wxyz(position, orientation) -> np.ndarray:
    """The 4×4 pose (as a 4×4 array) of a position and a quaternion (w, x, y, z)."""
    out = np.empty(16)
    _check(lib.tsk_pose_from_wxyz(_ptr(_vector(position, 3, "position")), _ptr(_vector(orientation, 4, "orientation")), _out_ptr(out)))
    return out.reshape(4, 4, order="F")


class RigConfig:
    """The rig settings (`tsk_teleop_rig_config`), defaults from the library."""

    def __init__(self, **overrides):
        self._c = ffi.new("tsk_teleop_rig_config *")
        _check(lib.tsk_teleop_rig_config_default(self._c))
        for k, v in overrides.items():
            if not hasattr(self._c, k):
                raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"RigConfig: unknown field {k}")
            setattr(self._c, k, v)

    def __getattr__(self, name):
        return getattr(self._c, name)


class BilateralRig:
    """The simulated bilateral rig; `step` returns a dict of the tick's signals."""

    def __init__(self, config: RigConfig | None = None):
        c = config if config is not None else RigConfig()
        out = ffi.new("tsk_teleop_rig **")
        _check(lib.tsk_teleop_rig_new(c._c, out))
        self._h = ffi.gc(out[0], lib.tsk_teleop_rig_free)
        self._s = ffi.new("tsk_teleop_sample *")

    def step(self, hand, hand_velocity=(0.0, 0.0, 0.0), clutch: bool = True) -> dict:
        _check(lib.tsk_teleop_rig_step(self._h, _ptr(_vector(hand, 3, "hand")), _ptr(_vector(hand_velocity, 3, "hand_velocity")), 1 if clutch else 0, self._s))
        s = self._s
        return {
            "time": s.time,
            "stylus": np.array(list(s.stylus)),
            "device_force": np.array(list(s.device_force)),
            "follower_position": np.array(list(s.follower_position)),
            "follower_orientation": np.array(list(s.follower_orientation)),
            "follower_twist": np.array(list(s.follower_twist)),
            "wrench": np.array(list(s.wrench)),
            "energy": s.energy,
            "follower_status": s.follower_status,
            "controller_status": s.controller_status,
        }


class Recorder:
    """Demonstration recorder (`tsk_teleop_recorder_*`): rows pushed at the loop rate, started
    and stopped by `start`/`stop` or by a debounced device button (`button`), written as CSV
    (`write_csv`, the `teleskill dmp fit --demo` columns first) or as an LCM log
    (`write_lcm_log`: `teleskill.demonstration_sample_t` per row, optionally
    `teleskill.teleop_state_t` for the leader). Not thread-safe."""

    def __init__(self, capacity: int):
        if not isinstance(capacity, int) or capacity < 0:
            raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"Recorder: capacity {capacity!r} must be a non-negative int")
        out = ffi.new("tsk_teleop_recorder **")
        _check(lib.tsk_teleop_recorder_new(capacity, out))
        self._h = ffi.gc(out[0], lib.tsk_teleop_recorder_free)
        self._row = ffi.new("tsk_teleop_record_row *")
        self._stored = ffi.new("bool *")

    def start(self) -> None:
        _check(lib.tsk_teleop_recorder_start(self._h))

    def stop(self) -> None:
        _check(lib.tsk_teleop_recorder_stop(self._h))

    def button(self, pressed: bool, now: float) -> None:
        """The record button's state at loop time `now` [s]; a press toggles (50 ms debounce)."""
        _check(lib.tsk_teleop_recorder_button(self._h, 1 if pressed else 0, float(now)))

    def status(self) -> dict:
        rec, rows, dropped = ffi.new("bool *"), ffi.new("size_t *"), ffi.new("uint64_t *")
        _check(lib.tsk_teleop_recorder_status(self._h, rec, rows, dropped))
        return {"recording": bool(rec[0]), "rows": int(rows[0]), "dropped": int(dropped[0])}

    @property
    def recording(self) -> bool:
        return self.status()["recording"]

    def __len__(self) -> int:
        return self.status()["rows"]

    def push_rig(self, rig: "BilateralRig") -> bool:
        """Stores the last tick of `rig` (after `rig.step`); True if it was kept."""
        _check(lib.tsk_teleop_recorder_push_sample(self._h, rig._s, self._stored))
        return bool(self._stored[0])

    def push(self, time, follower_position, follower_orientation, follower_twist=(0.0,) * 6, follower_wrench=(0.0,) * 6,
             leader_position=(0.0,) * 3, leader_orientation=(1.0, 0.0, 0.0, 0.0), leader_velocity=(0.0,) * 3, leader_force=(0.0,) * 3) -> bool:
        """Stores one row (orientations w x y z); True if it was kept."""
        r = self._row
        r.time = float(time)
        for name, value, n in (("follower_position", follower_position, 3), ("follower_orientation", follower_orientation, 4),
                               ("follower_twist", follower_twist, 6), ("follower_wrench", follower_wrench, 6),
                               ("leader_position", leader_position, 3), ("leader_orientation", leader_orientation, 4),
                               ("leader_velocity", leader_velocity, 3), ("leader_force", leader_force, 3)):
            setattr(r, name, list(_vector(value, n, name)))
        _check(lib.tsk_teleop_recorder_push(self._h, r, self._stored))
        return bool(self._stored[0])

    def write_csv(self, path) -> None:
        _check(lib.tsk_teleop_recorder_write_csv(self._h, str(path).encode()))

    def write_lcm_log(self, path, channel: str = "TELEOP_DEMO", leader_channel: str | None = None, demo_id: int = 0, start_utime: int = 0) -> int:
        """Writes the LCM log; returns the number of events."""
        events = ffi.new("size_t *")
        leader = leader_channel.encode() if leader_channel is not None else ffi.NULL
        _check(lib.tsk_teleop_recorder_write_lcm_log(self._h, str(path).encode(), channel.encode(), leader, int(demo_id), int(start_utime), events))
        return int(events[0])


__all__ += ["Recorder"]

"""Task controller (full configuration), simulator, target bridge and teleoperation."""
from __future__ import annotations

import numpy as np

from ._core import TeleskillError, _check, _out_ptr, _ptr, _vector, constants, ffi, lib
from .dynamics import Model

__all__ = ["Controller", "ControllerConfig", "Simulator", "SimulatorConfig", "Bridge", "BridgeConfig", "TeleopMapping",
           "SpaceMouse", "SpaceMouseConfig", "follower_force", "leader_feedback"]


class _View:
    """Attribute view of a C struct: arrays read as NumPy copies and are assigned from any
    sequence of the right length; nested structs read as views (so `cfg.impedance.stiffness = …`
    writes into the C struct)."""

    __slots__ = ("_c", "_owner")

    def __init__(self, c, owner=None):
        object.__setattr__(self, "_c", c)
        object.__setattr__(self, "_owner", owner)  # keeps the owning allocation alive

    def _fields(self):
        return [name for name, _ in ffi.typeof(self._c).fields]

    def __getattr__(self, name):
        v = getattr(self._c, name)
        if isinstance(v, ffi.CData):
            kind = ffi.typeof(v).kind
            if kind == "array":
                items = list(v)
                return np.array(items, dtype=bool if items and isinstance(items[0], bool) else np.float64)
            if kind == "struct":
                return _View(v, self._owner if self._owner is not None else self)
        return v

    def __setattr__(self, name, value):
        if name not in self._fields():
            raise AttributeError(f"{ffi.typeof(self._c).cname} has no field {name!r}")
        cur = getattr(self._c, name)
        if isinstance(cur, ffi.CData) and ffi.typeof(cur).kind == "array":
            vals = np.asarray(value).ravel().tolist()
            if len(vals) != len(cur):
                raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"{name}: expected {len(cur)} values, got {len(vals)}")
            setattr(self._c, name, vals)
        else:
            setattr(self._c, name, value)

    def to_dict(self) -> dict:
        """Plain Python values (lists for arrays): comparable and JSON-serialisable."""
        out = {}
        for name in self._fields():
            v = getattr(self, name)
            out[name] = v.to_dict() if isinstance(v, _View) else v.tolist() if isinstance(v, np.ndarray) else v
        return out

    def __repr__(self):
        return f"{ffi.typeof(self._c).cname}({self.to_dict()})"


def _struct(ctype: str):
    c = ffi.new(ctype + " *")
    return c, _View(c[0], c)


class ControllerConfig(_View):
    """The whole controller configuration (tsk_controller_config): sections `impedance`,
    `hybrid`, `nullspace`, `safety` and the top-level fields; enums as in `teleskill.constants`
    (TSK_FRAME_*, TSK_DAMPING_*). Start from `ControllerConfig.default(model)`."""

    __slots__ = ()

    @classmethod
    def default(cls, model: Model) -> "ControllerConfig":
        c = ffi.new("tsk_controller_config *")
        _check(lib.tsk_controller_config_default(model._h, c))
        return cls(c[0], c)


class SimulatorConfig(_View):
    """Simulator settings (tsk_simulator_config): step, gravity, joint friction, contact plane."""

    __slots__ = ()

    @classmethod
    def default(cls) -> "SimulatorConfig":
        c = ffi.new("tsk_simulator_config *")
        _check(lib.tsk_simulator_config_default(c))
        return cls(c[0], c)


class BridgeConfig(_View):
    """Target-bridge limits (tsk_bridge_config), index 0 translation, 1 rotation."""

    __slots__ = ()

    @classmethod
    def default(cls) -> "BridgeConfig":
        c = ffi.new("tsk_bridge_config *")
        _check(lib.tsk_bridge_config_default(c))
        return cls(c[0], c)


class SpaceMouseConfig(_View):
    """SpaceMouse integration settings (tsk_spacemouse_config)."""

    __slots__ = ()

    @classmethod
    def default(cls) -> "SpaceMouseConfig":
        c = ffi.new("tsk_spacemouse_config *")
        _check(lib.tsk_spacemouse_config_default(c))
        return cls(c[0], c)



class Controller:
    """7-DoF Cartesian impedance / hybrid controller with null-space posture and the safety
    layer: Panda defaults, or any `ControllerConfig`. `step(**fields)` takes the
    tsk_control_input fields as keyword arguments (arrays or scalars) and returns the
    tsk_control_output as a dict of arrays."""

    def __init__(self, model: Model, config: ControllerConfig | None = None):
        out = ffi.new("tsk_controller **")
        if config is None:
            _check(lib.tsk_controller_new_panda(model._h, out))
        else:
            _check(lib.tsk_controller_new(model._h, ffi.addressof(config._c), out))
        self._h = ffi.gc(out[0], lib.tsk_controller_free)
        self._in = ffi.new("tsk_control_input *")
        self._out = ffi.new("tsk_control_output *")
        self._in.target_orientation[0] = 1.0

    def set_stiffness(self, stiffness) -> None:
        k = _vector(stiffness, 6, "stiffness")
        _check(lib.tsk_controller_set_stiffness(self._h, _ptr(k), 6))

    @property
    def config(self) -> ControllerConfig:
        """A copy of the validated configuration the controller runs with."""
        c = ffi.new("tsk_controller_config *")
        _check(lib.tsk_controller_config_get(self._h, c))
        return ControllerConfig(c[0], c)

    def reset(self) -> None:
        """Clears latched stops, integrators and filters."""
        _check(lib.tsk_controller_reset(self._h))

    def set_damping_ratio(self, ratio) -> None:
        z = _vector(ratio, 6, "ratio")
        _check(lib.tsk_controller_set_damping_ratio(self._h, _ptr(z), 6))

    def set_last_sent(self, tau) -> None:
        """The torque the robot applies now, so the first command is rate-limited from it."""
        t = _vector(tau, 7, "tau")
        _check(lib.tsk_controller_set_last_sent(self._h, _ptr(t), 7))

    def counters(self) -> dict:
        """Cumulative safety triggers and loop health (tsk_controller_counters)."""
        c = ffi.new("tsk_controller_counters *")
        _check(lib.tsk_controller_counters_get(self._h, c))
        return {name: int(getattr(c, name)) for name, _ in ffi.typeof("tsk_controller_counters").fields}

    def step(self, **fields) -> dict:
        for name, value in fields.items():
            if isinstance(value, (bool, int, float, np.floating)):
                setattr(self._in, name, value)
            else:
                arr = np.asarray(value, dtype=np.float64).ravel()
                dst = getattr(self._in, name)
                if len(arr) != len(dst):
                    raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"{name}: expected {len(dst)} values, got {len(arr)}")
                for i, v in enumerate(arr):
                    dst[i] = float(v)
        _check(lib.tsk_controller_step(self._h, self._in, self._out))
        o = self._out

        def arr(field):
            return np.array(list(field), dtype=np.float64)

        return {
            "tau": arr(o.tau), "tau_requested": arr(o.tau_requested), "position": arr(o.position),
            "orientation": arr(o.orientation), "pose_error": arr(o.pose_error),
            "tau_nullspace": arr(o.tau_nullspace), "velocity": arr(o.velocity), "stiffness": arr(o.stiffness),
            "applied_wrench": arr(o.applied_wrench), "blend": o.blend, "ramp": o.ramp,
            "safety_flags": int(o.safety_flags), "status": int(o.status),
        }


class Simulator:
    """The built-in 1 kHz simulator of a 7-DoF model (robot adds gravity; optional horizontal
    plane at `plane_z`, or every setting through a `SimulatorConfig`)."""

    def __init__(self, model: Model, q0, plane_z: float | None = None, config: SimulatorConfig | None = None):
        q0 = _vector(q0, 7, "q0")
        out = ffi.new("tsk_simulator **")
        if config is not None:
            if plane_z is not None:
                raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), "give plane_z or config, not both")
            _check(lib.tsk_simulator_new_with_config(model._h, ffi.addressof(config._c), _ptr(q0), 7, out))
        else:
            _check(lib.tsk_simulator_new(model._h, _ptr(q0), 7, float("nan") if plane_z is None else float(plane_z), out))
        self._h = ffi.gc(out[0], lib.tsk_simulator_free)

    def step(self, tau) -> None:
        t = _vector(tau, 7, "tau")
        _check(lib.tsk_simulator_step(self._h, _ptr(t), 7))

    def set_external_wrench(self, wrench) -> None:
        """Wrench the outside world applies at the tip origin, base axes [N, N·m]; held."""
        w = _vector(wrench, 6, "wrench")
        _check(lib.tsk_simulator_set_external_wrench(self._h, _ptr(w), 6))

    def tip_pose(self) -> np.ndarray:
        """4×4 homogeneous tip pose of the current state."""
        t = np.empty(16)
        _check(lib.tsk_simulator_tip_pose(self._h, _out_ptr(t), 16))
        return t.reshape(4, 4, order="F")

    def state(self):
        """(q, dq, time, measured tip wrench)."""
        q, dq, w = np.empty(7), np.empty(7), np.empty(6)
        t = ffi.new("double *")
        _check(lib.tsk_simulator_state(self._h, ffi.cast("double *", ffi.from_buffer(q)), ffi.cast("double *", ffi.from_buffer(dq)), t,
                                       ffi.cast("double *", ffi.from_buffer(w))))
        return q, dq, float(t[0]), w


def _pose_args(position, orientation):
    return _vector(position, 3, "position"), _vector(orientation, 4, "orientation")


class Bridge:
    """Jerk-limited bridge from low-rate targets to a 1 kHz reference. `step(dt)` returns
    (position, orientation wxyz, twist, acceleration)."""

    def __init__(self, position, orientation, config: BridgeConfig | None = None):
        config = config or BridgeConfig.default()
        p, q = _pose_args(position, orientation)
        out = ffi.new("tsk_bridge **")
        _check(lib.tsk_bridge_new(ffi.addressof(config._c), _ptr(p), _ptr(q), out))
        self._h = ffi.gc(out[0], lib.tsk_bridge_free)
        self._ref = ffi.new("tsk_reference *")

    def set_target(self, position, orientation) -> None:
        p = np.ascontiguousarray(position, dtype=np.float64)
        q = np.ascontiguousarray(orientation, dtype=np.float64)
        if p.shape != (3,) or q.shape != (4,):
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), "target: expected 3 + 4 values")
        _check(lib.tsk_bridge_set_target(self._h, _ptr(p), _ptr(q)))

    def step(self, dt: float = 1e-3):
        _check(lib.tsk_bridge_step(self._h, float(dt), self._ref))
        r = self._ref
        return (np.array(list(r.position)), np.array(list(r.orientation)), np.array(list(r.velocity)),
                np.array(list(r.acceleration)))

    @property
    def rejected(self) -> int:
        n = ffi.new("uint64_t *")
        _check(lib.tsk_bridge_rejected(self._h, n))
        return int(n[0])


def follower_force(k_r, d_r, scale: float, x_m, x_r, xdot_r) -> np.ndarray:
    """Eq 3.18: f_r = K_r·(s·x_m − x_r) − D_r·ẋ_r (diagonal gains, 6-vectors)."""
    args = [_vector(v, 6, n) for v, n in ((k_r, "k_r"), (d_r, "d_r"), (x_m, "x_m"), (x_r, "x_r"), (xdot_r, "xdot_r"))]
    out = np.empty(6)
    _check(lib.tsk_teleop_follower_force(_ptr(args[0]), _ptr(args[1]), float(scale), _ptr(args[2]), _ptr(args[3]), _ptr(args[4]), _out_ptr(out)))
    return out


def leader_feedback(k_m, d_m, f_e, xdot_m) -> np.ndarray:
    """Eq 3.19: u_m = −K_m·f_e − D_m·ẋ_m (diagonal gains, 6-vectors)."""
    args = [_vector(v, 6, n) for v, n in ((k_m, "k_m"), (d_m, "d_m"), (f_e, "f_e"), (xdot_m, "xdot_m"))]
    out = np.empty(6)
    _check(lib.tsk_teleop_leader_feedback(*(_ptr(a) for a in args), _out_ptr(out)))
    return out


class TeleopMapping:
    """Leader-base → robot-base mapping with scaling and a clutch (re-indexes on engagement)."""

    def __init__(self, base_rotation, position_scale: float, orientation_scale: float, robot_position, robot_orientation):
        r = np.ascontiguousarray(np.asarray(base_rotation, dtype=np.float64).reshape(3, 3).ravel(order="F"))
        p, q = _pose_args(robot_position, robot_orientation)
        out = ffi.new("tsk_teleop_mapping **")
        _check(lib.tsk_teleop_mapping_new(_ptr(r), float(position_scale), float(orientation_scale), _ptr(p), _ptr(q), out))
        self._h = ffi.gc(out[0], lib.tsk_teleop_mapping_free)

    def update(self, leader_position, leader_orientation, clutch_engaged: bool):
        """Returns the robot target (position, orientation wxyz)."""
        p, q = _pose_args(leader_position, leader_orientation)
        tp, tq = np.empty(3), np.empty(4)
        _check(lib.tsk_teleop_mapping_update(self._h, _ptr(p), _ptr(q), bool(clutch_engaged), _out_ptr(tp), _out_ptr(tq)))
        return tp, tq

    @property
    def engaged(self) -> bool:
        e = ffi.new("bool *")
        _check(lib.tsk_teleop_mapping_engaged(self._h, e))
        return bool(e[0])


class SpaceMouse:
    """SpaceMouse twist → target pose integration (eq 7.32) with a dead-band."""

    def __init__(self, position, orientation, config: SpaceMouseConfig | None = None):
        config = config or SpaceMouseConfig.default()
        p, q = _pose_args(position, orientation)
        out = ffi.new("tsk_spacemouse **")
        _check(lib.tsk_spacemouse_new(ffi.addressof(config._c), _ptr(p), _ptr(q), out))
        self._h = ffi.gc(out[0], lib.tsk_spacemouse_free)

    def update(self, twist, dt: float):
        t = np.ascontiguousarray(twist, dtype=np.float64)
        if t.shape != (6,):
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"twist: expected 6 values, got shape {t.shape}")
        p, q = np.empty(3), np.empty(4)
        _check(lib.tsk_spacemouse_update(self._h, _ptr(t), float(dt), _out_ptr(p), _out_ptr(q)))
        return p, q

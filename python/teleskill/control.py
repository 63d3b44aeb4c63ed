"""Task controller (full configuration), simulator, target bridge and teleoperation."""
from __future__ import annotations

import functools

import numpy as np

from ._core import TeleskillError, _check, _payload_arrays, _out_ptr, _out_type, _ptr, _vector, constants, ffi, lib
from .dynamics import Model

__all__ = ["Controller", "ControlOutput", "ControllerConfig", "Simulator", "SimulatorConfig", "Bridge", "BridgeConfig", "TeleopMapping",
           "SpaceMouse", "SpaceMouseConfig", "follower_force", "leader_feedback"]


#: C element types read as NumPy/Python bools. cffi reports a typedef by what it resolves to, so
#: the header's `tsk_bool` (a `uint8_t`: 0 false, any other value true) shows as "uint8_t"; the
#: structs have no other uint8_t fields (tests/python/test_python_robustness.py checks that).
_BOOL_CNAMES = ("_Bool", "bool", "tsk_bool", "uint8_t")
_FLOAT_CNAMES = ("double", "float")


def _is_bool(ctype) -> bool:
    return ctype.kind == "primitive" and ctype.cname in _BOOL_CNAMES


def _bad_value(name: str, what: str, value) -> TeleskillError:
    return TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"{name}: expected {what}, got {value!r}")


def _c_scalar(ctype, value, name: str):
    """`value` (a Python or NumPy scalar, or a 0-d array) as the Python value for a C scalar of
    type `ctype`: bool for bool/tsk_bool, float for double, int for integers and enums."""
    a = np.asarray(value)
    if a.ndim != 0:
        raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"{name}: expected a single value, got shape {a.shape}")
    kind = a.dtype.kind
    if _is_bool(ctype):
        if kind not in "biu":
            raise _bad_value(name, "a truth value (bool or integer)", value)
        return bool(a)
    if ctype.kind == "primitive" and ctype.cname in _FLOAT_CNAMES:
        if kind not in "biuf":
            raise _bad_value(name, "a number", value)
        return float(a)
    if kind not in "biu":
        raise _bad_value(name, f"an integer ({ctype.cname})", value)
    bits = 8 * ffi.sizeof(ctype)
    signed = ctype.cname.startswith("int") or ctype.kind == "enum" or ctype.cname in ("int", "long", "short", "char")
    lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
    if not lo <= int(a) <= hi:
        raise _bad_value(name, f"an integer within {ctype.cname}'s range", value)
    return int(a)


def _c_array(ctype, value, name: str) -> list:
    """`value` (any sequence or array, raveled) as the list for a C array field of type `ctype`."""
    if _is_bool(ctype.item):
        a = np.asarray(value).ravel()
        if a.size and a.dtype.kind not in "biu":
            raise _bad_value(name, "truth values (bools or integers)", value)
        vals = [bool(v) for v in a.tolist()]
    else:
        try:
            # matrices in the C structs are column-major (task_rotation, device_rotation, …):
            # a 2-D array is laid out accordingly, so R is stored as R, not Rᵀ
            vals = np.asarray(value, dtype=np.float64).ravel(order="F").tolist()
        except (TypeError, ValueError):
            raise _bad_value(name, "numbers", value) from None
    if len(vals) != ctype.length:
        raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"{name}: expected {ctype.length} values, got {len(vals)}")
    return vals


@functools.lru_cache(maxsize=None)
def _field_types(struct_type) -> dict:
    """{field name: C type} of a struct type, in declaration order."""
    return {name: f.type for name, f in struct_type.fields}


class _View:
    """Attribute view of a C struct: arrays read as NumPy copies (bool arrays for `bool` /
    `tsk_bool` fields, float64 otherwise) and are assigned from any sequence of the right length;
    truth-value fields read as Python bools whatever their C type; nested structs read as views
    (so `cfg.impedance.stiffness = …` writes into the C struct). Not thread-safe: a view is plain
    memory; use one per thread or your own lock."""

    __slots__ = ("_c", "_owner")

    def __init__(self, c, owner=None):
        object.__setattr__(self, "_c", c)
        object.__setattr__(self, "_owner", owner)  # keeps the owning allocation alive

    def _types(self) -> dict:
        return _field_types(ffi.typeof(self._c))

    def _fields(self):
        return list(self._types())

    def __getattr__(self, name):
        v = getattr(self._c, name)
        t = self._types()[name]
        if t.kind == "array":
            return np.array(list(v), dtype=bool if _is_bool(t.item) else np.float64)
        if t.kind == "struct":
            return _View(v, self._owner if self._owner is not None else self)
        if _is_bool(t):
            return bool(v)
        return v

    def __setattr__(self, name, value):
        t = self._types().get(name)
        if t is None:
            raise AttributeError(f"{ffi.typeof(self._c).cname} has no field {name!r}")
        if t.kind == "array":
            setattr(self._c, name, _c_array(t, value, name))
        elif t.kind == "struct":
            if not isinstance(value, _View) or ffi.typeof(value._c) is not t:
                raise AttributeError(f"{name} is a {t.cname} section: assign its fields (cfg.{name}.<field> = …) or another {t.cname} view")
            setattr(self._c, name, value._c)
        else:
            setattr(self._c, name, _c_scalar(t, value, name))

    def to_dict(self) -> dict:
        """Plain Python values (lists for arrays): comparable and JSON-serialisable."""
        out = {}
        for name in self._fields():
            v = getattr(self, name)
            out[name] = v.to_dict() if isinstance(v, _View) else v.tolist() if isinstance(v, np.ndarray) else v
        return out

    def update(self, values: dict, _path: str = "") -> None:
        """Sets fields from a dict shaped like `to_dict()` (nested dicts for sections; any
        subset of keys). An unknown key raises TeleskillError naming it and the accepted keys;
        nothing is written unless every key and value is valid. The same schema is read by
        `teleskill control serve --config` and written by `teleskill control config`."""
        staged = []
        self._stage(values, _path, staged)
        for view, name, value in staged:
            setattr(view._c, name, value)

    def _stage(self, values, path, staged) -> None:
        if not isinstance(values, dict):
            raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"{path or 'config'}: expected a dict, got {type(values).__name__}")
        types = self._types()
        for name, value in values.items():
            where = f"{path}.{name}" if path else name
            t = types.get(name)
            if t is None:
                raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER),
                                     f"{path or ffi.typeof(self._c).cname}: unknown key {name!r} (accepted: {', '.join(types)})")
            if t.kind == "struct":
                getattr(self, name)._stage(value, where, staged)
            elif t.kind == "array":
                if t.item.kind == "primitive" and t.item.cname in _FLOAT_CNAMES:
                    value = [float("nan") if v is None else v for v in np.asarray(value, dtype=object).ravel(order="F").tolist()]
                staged.append((self, name, _c_array(t, value, where)))
            else:
                if value is None and t.kind == "primitive" and t.cname in _FLOAT_CNAMES:
                    value = float("nan")
                staged.append((self, name, _c_scalar(t, value, where)))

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

    @classmethod
    def from_dict(cls, model: Model, values: dict) -> "ControllerConfig":
        """The defaults for `model` with `values` (the `to_dict()` schema, any subset) applied;
        unknown keys raise TeleskillError. A `"bridge"` key (read by `teleskill control serve`
        for its target bridge) is not part of the controller configuration: pass it to
        `BridgeConfig` instead."""
        cfg = cls.default(model)
        cfg.update(values)
        return cfg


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



_CONTROL_INPUT = _field_types(ffi.typeof("tsk_control_input"))
_CONTROL_OUTPUT = _field_types(ffi.typeof("tsk_control_output"))
_F64 = np.dtype(np.float64)
#: per input field: (C type, shape of a float64 array that can be copied raw, or None)
_INPUT_SPEC = {name: (t, (t.length,) if t.kind == "array" and t.item.cname == "double" else None)
               for name, t in _CONTROL_INPUT.items()}
_controller_step = lib.tsk_controller_step


class ControlOutput:
    """A reusable result of `Controller.step(out=...)`: one tsk_control_output whose array fields
    (`tau`, `tau_requested`, `position`, `orientation`, `pose_error`, `applied_wrench`,
    `tau_nullspace`, `velocity`, `stiffness`) are read-only NumPy views onto the C struct, so a
    step fills them in place and nothing is allocated per cycle; scalar fields (`blend`, `ramp`,
    `safety_flags`, `status`) are read on access. Also readable as `out["tau"]`, like the dict
    `step()` returns without `out`. Copy a value (`out.tau.copy()`) to keep it past the next step.

    Not thread-safe: one per controller loop."""

    __slots__ = ("_c", "_arrays")

    def __init__(self):
        c = ffi.new("tsk_control_output *")
        arrays = {}
        for name, t in _CONTROL_OUTPUT.items():
            if t.kind == "array":
                view = np.frombuffer(ffi.buffer(getattr(c, name)), dtype=np.float64)
                view.flags.writeable = False
                arrays[name] = view
        object.__setattr__(self, "_c", c)
        object.__setattr__(self, "_arrays", arrays)

    def __getattr__(self, name):
        arrays = object.__getattribute__(self, "_arrays")
        if name in arrays:
            return arrays[name]
        if name in _CONTROL_OUTPUT:
            return getattr(object.__getattribute__(self, "_c"), name)
        raise AttributeError(f"'ControlOutput' has no field {name!r} (tsk_control_output has {', '.join(_CONTROL_OUTPUT)})")

    def __setattr__(self, name, value):
        raise AttributeError("ControlOutput is written by Controller.step only")

    def __getitem__(self, name):
        if name not in _CONTROL_OUTPUT:
            raise KeyError(f"{name!r}: tsk_control_output has {', '.join(_CONTROL_OUTPUT)}")
        return getattr(self, name)

    def keys(self):
        return list(_CONTROL_OUTPUT)

    def __dir__(self):
        return sorted(set(object.__dir__(self)) | set(_CONTROL_OUTPUT))

    def to_dict(self) -> dict:
        """A snapshot: copies of the arrays, the scalars as Python numbers."""
        return {name: (self._arrays[name].copy() if name in self._arrays else getattr(self._c, name)) for name in _CONTROL_OUTPUT}


class Controller:
    """7-DoF Cartesian impedance / hybrid controller with null-space posture and the safety
    layer: Panda defaults, or any `ControllerConfig`. `step(**fields)` takes the
    tsk_control_input fields as keyword arguments (arrays or scalars) and returns the
    tsk_control_output as a dict of arrays.

    Not thread-safe: use one object per thread or your own lock (the C call runs without the
    GIL, so two threads stepping one controller would race inside the library)."""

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

    @property
    def input(self) -> _View:
        """The persistent tsk_control_input `step` sends (a live view: reads show what the next
        `step` will send unless overridden; writes persist like `step` keywords)."""
        return _View(self._in[0], self._in)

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
        """Clears latched stops, integrators and filters (the persistent input of `step` is kept:
        pass `stop=False` to clear a stop request)."""
        _check(lib.tsk_controller_reset(self._h))

    def set_damping_ratio(self, ratio) -> None:
        z = _vector(ratio, 6, "ratio")
        _check(lib.tsk_controller_set_damping_ratio(self._h, _ptr(z), 6))

    def set_load(self, mass: float, com, inertia) -> None:
        """libfranka-style load (m_load, F_x_Cload, I_load about the centre of mass) on the
        controller's own model copy (the controller copies its model when it is made)."""
        c, i = _payload_arrays(com, inertia)
        _check(lib.tsk_controller_set_load(self._h, float(mass), _ptr(c), _ptr(i)))

    def set_last_sent(self, tau) -> None:
        """The torque the robot applies now, so the first command is rate-limited from it."""
        t = _vector(tau, 7, "tau")
        _check(lib.tsk_controller_set_last_sent(self._h, _ptr(t), 7))

    def counters(self) -> dict:
        """Cumulative safety triggers and loop health (tsk_controller_counters)."""
        c = ffi.new("tsk_controller_counters *")
        _check(lib.tsk_controller_counters_get(self._h, c))
        return {name: int(getattr(c, name)) for name, _ in ffi.typeof("tsk_controller_counters").fields}

    def new_output(self) -> ControlOutput:
        """A reusable output for `step(out=...)` (the 1 kHz idiom: make it once, before the loop)."""
        return ControlOutput()

    def step(self, out: ControlOutput | None = None, **fields):
        """One control cycle with the tsk_control_input fields given as keywords: `time`, `q`,
        `dq`, `wrench_ext`, `target_position`, `target_orientation`, `target_velocity`,
        `target_acceleration`, `target_time`, `desired_wrench`, `posture`, `use_posture`, `mode`,
        `stop`. Arrays take any sequence of the right length; scalars Python or NumPy scalars
        (`np.float64`, `np.int64`, `np.bool_`, …).

        The input is persistent: it lives in this object, and every field keeps the value it was
        last given until a later call passes it again. So `stop=True` stays requested, `mode=1`
        stays hybrid and `use_posture=True` stays on in every following step (pass `stop=False`,
        `mode=0`, `use_posture=False` to change them back), and a target not passed stays where
        it was. Before the first call everything is 0 except `target_orientation` = (1, 0, 0, 0).
        `Controller.input` shows the current values.

        An unknown field name, a wrong size or a wrong kind of value raises TeleskillError before
        anything is written or stepped.

        Without `out`, returns a dict of fresh arrays. With `out` (a `ControlOutput`, from
        `new_output()`), fills it in place and returns it: no per-step arrays, the path for a
        Python loop at 1 kHz (float64 NumPy arrays of the right size are copied straight into
        the C input; BENCHMARKS.md has the cost of both paths)."""
        staged = []
        raw = []
        for name, value in fields.items():
            spec = _INPUT_SPEC.get(name)
            if spec is None:
                raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER),
                                     f"Controller.step: unknown input field {name!r}; tsk_control_input has {', '.join(_CONTROL_INPUT)}")
            t, shape = spec
            if shape is not None:
                # a float64 array of the right size is copied straight into the C struct
                if type(value) is np.ndarray and value.dtype is _F64 and value.shape == shape:
                    raw.append((name, value))
                else:
                    staged.append((name, _c_array(t, value, name)))
            elif type(value) is float and t.cname == "double":
                staged.append((name, value))
            else:
                staged.append((name, _c_scalar(t, value, name)))
        inp = self._in
        for name, value in raw:
            try:
                ffi.memmove(getattr(inp, name), value, value.nbytes)
            except (BufferError, TypeError, ValueError):  # not contiguous: the general conversion
                setattr(inp, name, _c_array(_CONTROL_INPUT[name], value, name))
        for name, value in staged:
            setattr(inp, name, value)
        if out is not None:
            if type(out) is not ControlOutput:
                raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), "Controller.step: out must be a ControlOutput (Controller.new_output())")
            status = _controller_step(self._h, inp, out._c)
            if status:
                _check(status)
            return out
        _check(lib.tsk_controller_step(self._h, inp, self._out))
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
    plane at `plane_z`, or every setting through a `SimulatorConfig`).

    Not thread-safe: use one object per thread or your own lock."""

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

    def set_load(self, mass: float, com, inertia) -> None:
        """The simulated arm's load (same convention as Controller.set_load)."""
        c, i = _payload_arrays(com, inertia)
        _check(lib.tsk_simulator_set_load(self._h, float(mass), _ptr(c), _ptr(i)))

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
        _check(lib.tsk_simulator_state(self._h, _out_ptr(q), _out_ptr(dq), t, _out_ptr(w)))
        return q, dq, float(t[0]), w


def _pose_args(position, orientation):
    return _vector(position, 3, "position"), _vector(orientation, 4, "orientation")


class Bridge:
    """Jerk-limited bridge from low-rate targets to a 1 kHz reference. `step(dt)` returns
    (position, orientation wxyz, twist, acceleration).

    Not thread-safe: use one object per thread or your own lock (a target producer thread and
    the 1 kHz thread must share one lock around `set_target` and `step`)."""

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
    """Eq 3.19, restoring: u_m = K_m·f_ext − D_m·ẋ_m, f_ext the wrench of the environment on the follower in device axes (diagonal gains, 6-vectors)."""
    args = [_vector(v, 6, n) for v, n in ((k_m, "k_m"), (d_m, "d_m"), (f_e, "f_e"), (xdot_m, "xdot_m"))]
    out = np.empty(6)
    _check(lib.tsk_teleop_leader_feedback(*(_ptr(a) for a in args), _out_ptr(out)))
    return out


class TeleopMapping:
    """Leader-base → robot-base mapping with scaling and a clutch (re-indexes on engagement).

    Not thread-safe: use one object per thread or your own lock."""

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
        e = _out_type(lib.tsk_teleop_mapping_engaged, 1)  # bool * or tsk_bool *, as the header says
        _check(lib.tsk_teleop_mapping_engaged(self._h, e))
        return bool(e[0])


class SpaceMouse:
    """SpaceMouse twist → target pose integration (eq 7.32) with a dead-band.

    Not thread-safe: use one object per thread or your own lock."""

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


class PlantConfig(_View):
    """Settings of the realistic plant (tsk_plant_config): model mismatch (mass_error,
    com_error), joint friction (coulomb_min/max, static_ratio, viscous, smoothing_velocity),
    armature, firmware_gravity, delay_cycles, encoder_resolution, velocity_cutoff_hz and the F/T
    sensor (ft_force_noise, ft_torque_noise, ft_force_bias, ft_torque_bias, ft_filter_hz)."""

    __slots__ = ()

    @classmethod
    def realistic(cls, seed: int = 1) -> "PlantConfig":
        """Issue 14's realistic plant drawn from `seed`: masses ±10 %, CoMs ±5 mm, Coulomb
        0.3–0.8 N·m + viscous 0.1 N·m·s/rad, 2e-5 rad encoders, 200 Hz velocity filter,
        0.3 N F/T noise through the wrench pipeline, one cycle of actuation delay."""
        c = ffi.new("tsk_plant_config *")
        _check(lib.tsk_plant_config_realistic(int(seed), c))
        return cls(c[0], c)

    @classmethod
    def ideal(cls) -> "PlantConfig":
        """No mismatch, friction, noise or delay (firmware gravity on)."""
        c = ffi.new("tsk_plant_config *")
        _check(lib.tsk_plant_config_ideal(c))
        return cls(c[0], c)


class RealisticPlant:
    """A realistic simulated 7-DoF arm around `model` (the controller's model; the plant
    perturbs its own copy). `measured()` is what a controller may read; `true_state()`,
    `tip_pose()` and `friction()` are the truth. `sim` (a SimulatorConfig) gives the step, a
    contact plane and extra damping; its robot_adds_gravity is ignored (the plant config's
    firmware_gravity decides). Not thread-safe."""

    def __init__(self, model: Model, q0, config: PlantConfig | None = None, sim: SimulatorConfig | None = None):
        q0 = _vector(q0, 7, "q0")
        out = ffi.new("tsk_plant **")
        cfg = ffi.NULL if config is None else ffi.addressof(config._c)
        s = ffi.NULL if sim is None else ffi.addressof(sim._c)
        _check(lib.tsk_plant_new(model._h, s, cfg, _ptr(q0), 7, out))
        self._h = ffi.gc(out[0], lib.tsk_plant_free)
        self._q, self._dq, self._w = np.empty(7), np.empty(7), np.empty(6)
        self._t = ffi.new("double *")

    def step(self, tau) -> None:
        """One cycle with the controller's command (without gravity when firmware_gravity)."""
        t = _vector(tau, 7, "tau")
        _check(lib.tsk_plant_step(self._h, _ptr(t), 7))

    def measured(self):
        """(q quantised, dq filtered differences, F/T pipeline wrench in base axes, time)."""
        _check(lib.tsk_plant_measured(self._h, _out_ptr(self._q), _out_ptr(self._dq), _out_ptr(self._w), self._t))
        return self._q.copy(), self._dq.copy(), self._w.copy(), float(self._t[0])

    def true_state(self):
        """(q, dq, exact tip wrench, torque that acted in the last step)."""
        q, dq, w, tau = np.empty(7), np.empty(7), np.empty(6), np.empty(7)
        _check(lib.tsk_plant_true_state(self._h, _out_ptr(q), _out_ptr(dq), _out_ptr(w), _out_ptr(tau)))
        return q, dq, w, tau

    def tip_pose(self) -> np.ndarray:
        """True 4×4 tip pose."""
        t = np.empty(16)
        _check(lib.tsk_plant_tip_pose(self._h, _out_ptr(t), 16))
        return t.reshape(4, 4, order="F")

    def friction(self):
        """True (Coulomb levels, viscous coefficients, last friction torque), 7 each."""
        c, v, f = np.empty(7), np.empty(7), np.empty(7)
        _check(lib.tsk_plant_friction(self._h, _out_ptr(c), _out_ptr(v), _out_ptr(f)))
        return c, v, f

    def set_external_wrench(self, wrench) -> None:
        """Wrench the outside world applies at the tip origin, base axes [N, N·m]; held."""
        w = _vector(wrench, 6, "wrench")
        _check(lib.tsk_plant_set_external_wrench(self._h, _ptr(w), 6))

    def config(self) -> PlantConfig:
        c = ffi.new("tsk_plant_config *")
        _check(lib.tsk_plant_config_get(self._h, c))
        return PlantConfig(c[0], c)


__all__ += ["PlantConfig", "RealisticPlant"]


# --- guarded approach and contact transitions (issue 14; tsk_contact_config / tsk_contact_status)

class ContactConfig(_View):
    """Guarded approach and contact settings of a Controller (tsk_contact_config): approach speed
    and acceleration, contact threshold max(detect_force, detect_sigma·σ), force ramp, loss
    detection and `on_loss` (TSK_CONTACT_LOSS_REAPPROACH / TSK_CONTACT_LOSS_HOLD). Start from
    `ContactConfig.default()`."""

    __slots__ = ()

    @classmethod
    def default(cls) -> "ContactConfig":
        c = ffi.new("tsk_contact_config *")
        _check(lib.tsk_contact_config_default(c))
        return cls(c[0], c)


_CONTACT_STATES = {0: "free", 1: "approaching", 2: "in_contact", 3: "holding", 4: "no_surface"}
_STOP_CAUSES = {0: "none", 1: "requested", 2: "contact_force", 3: "contact_torque", 4: "non_finite_wrench"}


def _controller_set_contact_config(self, config: ContactConfig) -> None:
    """Replaces the guarded-approach / contact settings (validated; unchanged on error)."""
    if not isinstance(config, ContactConfig):
        raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), "set_contact_config: expected a ContactConfig")
    _check(lib.tsk_controller_set_contact_config(self._h, ffi.addressof(config._c)))


def _controller_contact_config(self) -> ContactConfig:
    """A copy of the controller's guarded-approach / contact settings."""
    c = ffi.new("tsk_contact_config *")
    _check(lib.tsk_controller_contact_config_get(self._h, c))
    return ContactConfig(c[0], c)


def _controller_set_wrench_covariance(self, cov) -> None:
    """6×6 covariance of the measured wrench, base axes (e.g. the F/T pipeline's `cov_base`):
    its force block sets the contact threshold."""
    a = np.asarray(cov, dtype=np.float64)
    if a.shape != (6, 6):
        raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"wrench covariance: expected 6×6, got shape {a.shape}")
    c = np.ascontiguousarray(a.ravel(order="F"))
    _check(lib.tsk_controller_set_wrench_covariance(self._h, _ptr(c), 36))


def _controller_contact_status(self) -> dict:
    """Contact state as of the last step: `state` (name), `stop_cause` (name), `stop_value`,
    `force`, `threshold`, `peak_force`, `ramp`, `approach_distance`, `contacts`, `losses`."""
    s = ffi.new("tsk_contact_status *")
    _check(lib.tsk_controller_contact_status(self._h, s))
    out = {name: getattr(s, name) for name, _ in ffi.typeof("tsk_contact_status").fields}
    out["state"] = _CONTACT_STATES.get(int(s.state), int(s.state))
    out["stop_cause"] = _STOP_CAUSES.get(int(s.stop_cause), int(s.stop_cause))
    return out


def _controller_effective_model(self) -> dict:
    """Read-back of the controller's own model: `load_mass` [kg], `load_com` [m, tip frame] and
    `gravity` g(q) at the last step [N·m]."""
    m, com, g = ffi.new("double *"), np.empty(3), np.empty(7)
    _check(lib.tsk_controller_effective_model(self._h, m, _out_ptr(com), _out_ptr(g)))
    return {"load_mass": float(m[0]), "load_com": com, "gravity": g}


Controller.set_contact_config = _controller_set_contact_config
Controller.contact_config = property(_controller_contact_config)
Controller.set_wrench_covariance = _controller_set_wrench_covariance
Controller.contact_status = _controller_contact_status
Controller.effective_model = _controller_effective_model
__all__ += ["ContactConfig"]

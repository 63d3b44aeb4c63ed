"""The robot loop core (tsk_robot): a 1 kHz driver copies a libfranka-shaped state in and
sends the torques out; start-up, modes, stops and recovery are decided in the library.

    import pylibfranka, teleskill
    core = teleskill.RobotLoop(teleskill.fr3_model())
    robot = pylibfranka.Robot("127.0.0.1", pylibfranka.RealtimeConfig.kIgnore)
    ctrl = robot.start_torque_control()
    state, _ = ctrl.readOnce()
    core.start(state)                       # seeds the rate limiter from state.tau_J_d
    while running:
        state, _ = ctrl.readOnce()
        ctrl.writeOnce(pylibfranka.Torques(core.step(state)))

Every buffer is made at construction and the C functions are bound then (cffi's first-call
lookups are not paid on the first control cycle). `step` returns the 7 torques as a list.
Not thread-safe.
"""
from __future__ import annotations

from ._core import _check, constants, ffi, lib
from .dynamics import Model

__all__ = ["OperatorGate", "OPERATOR_MODES", "RobotLoop", "fr3_model", "friction_preset_config", "FRICTION_PRESET", "PHASES", "MODES", "STOP_REASONS"]

PHASES = {0: "idle", 1: "running", 2: "compliant_stop", 3: "error", 4: "recovered"}
MODES = {0: "hold", 1: "impedance", 2: "hybrid", 3: "skill", 4: "follow"}
STOP_REASONS = {0: "none", 1: "requested", 2: "non_finite_state", 3: "stale_state", 4: "contact_limit",
                5: "controller_fault", 6: "robot_error"}
_GRAVITY = {"robot": constants["TSK_GRAVITY_ROBOT_ADDS"], "command": constants["TSK_GRAVITY_IN_COMMAND"]}


def fr3_model() -> Model:
    """The built-in Franka Research 3 (franka_description inertials and joint limits)."""
    out = ffi.new("tsk_model **")
    _check(lib.tsk_model_new_fr3(out))
    return Model(out[0])


#: The one documented gain preset the Franka checks run with (tests/python/test_franka_sim.py
#: against franky-sim, tests/python/test_franka_sim_reflexes.py against franka-sim; the same
#: values as cpp/franka/README.md's `preset.conf`): the controller defaults for the model, the
#: stiffness pinned at 2000 N/m / 150 N·m/rad, plus the impedance law's integral term (eqs
#: 7.29–7.30) with its anti-windup bound. Both simulators model joint friction (MJCF
#: `frictionloss` up to 1.14 N·m), which a pure impedance law leaves as a steady-state error
#: (a 5 cm / 20° step ends mm off). The integral gains are aggressive for a real arm in contact:
#: lower them there.
FRICTION_PRESET = {
    "stiffness": (2000.0, 2000.0, 2000.0, 150.0, 150.0, 150.0),  # N/m ×3, N·m/rad ×3
    "integral_gain": (10000.0, 10000.0, 10000.0, 300.0, 300.0, 300.0),  # N/(m·s) ×3, N·m/(rad·s) ×3
    "integral_limit": (15.0, 15.0, 15.0, 3.0, 3.0, 3.0),  # |I·∫e| bound, N ×3, N·m ×3
}


def friction_preset_config(model: Model, preset=None):
    """A tsk_controller_config* (cffi cdata, for RobotLoop(config=…)): the defaults for `model`
    with FRICTION_PRESET (or `preset`, a dict of the same keys) applied."""
    preset = FRICTION_PRESET if preset is None else preset
    unknown = set(preset) - set(FRICTION_PRESET)
    if unknown:
        raise ValueError(f"unknown preset keys {sorted(unknown)}; accepted: {sorted(FRICTION_PRESET)}")
    cfg = ffi.new("tsk_controller_config *")
    _check(lib.tsk_controller_config_default(model._h, cfg))
    for key, values in preset.items():
        setattr(cfg.impedance, key, list(_fixed(values, 6, key)))
    return cfg


def _fixed(values, n: int, name: str):
    v = [float(x) for x in values]
    if len(v) != n:
        raise ValueError(f"{name}: expected {n} values, got {len(v)}")
    return ffi.new(f"double[{n}]", v)


class RobotLoop:
    """The loop core for a 7-DoF `model` (Model.panda() or fr3_model()).

    gravity: "robot" (the robot adds g(q) itself, Franka) or "command" (the torque includes it).
    f_t_ee: libfranka's F_T_EE (16 values, column-major) to control that frame instead of the
    flange. config: a ControllerConfig-compatible cdata (tsk_controller_config*) or None for
    the model's defaults."""

    def __init__(self, model: Model, gravity: str = "robot", f_t_ee=None, config=None,
                 max_state_gap: float = 0.1, max_repeated_states: int = 20, hold_posture: bool = True):
        if gravity not in _GRAVITY:
            raise ValueError(f"gravity must be one of {sorted(_GRAVITY)}")
        opt = ffi.new("tsk_robot_options *")
        _check(lib.tsk_robot_options_default(opt))
        opt.gravity = _GRAVITY[gravity]
        if f_t_ee is not None:
            opt.use_F_T_EE = 1
            opt.F_T_EE = list(_fixed(f_t_ee, 16, "f_t_ee"))
        opt.max_state_gap = float(max_state_gap)
        opt.max_repeated_states = int(max_repeated_states)
        opt.hold_posture = 1 if hold_posture else 0
        cfg = ffi.NULL
        if config is not None:
            cfg = getattr(config, "_c", config)
        out = ffi.new("tsk_robot **")
        _check(lib.tsk_robot_new(model._h, cfg, opt, out))
        self._h = ffi.gc(out[0], lib.tsk_robot_free)
        self.model = model
        self._state = ffi.new("tsk_robot_state *")
        self._out = ffi.new("tsk_robot_output *")
        self._tau = self._out.tau
        self._p3 = ffi.new("double[3]")
        self._q4 = ffi.new("double[4]")
        self._w6 = ffi.new("double[6]")
        self._pose = ffi.new("double[16]")
        self._q7 = ffi.new("double[7]")
        # bind the hot functions now (cffi resolves attributes lazily) and run the idle step once
        self._step = lib.tsk_robot_step
        self._set_follow = lib.tsk_robot_set_follow_target
        self._step(self._h, self._state, self._out)

    # ---- state in
    def load_state(self, state) -> None:
        """Copies a pylibfranka RobotState (or any object with the same fields; `time` a
        Duration with to_sec() or seconds) into the preallocated C state."""
        s = self._state
        t = state.time
        s.time = t.to_sec() if hasattr(t, "to_sec") else float(t)
        s.q = state.q
        s.dq = state.dq
        s.tau_J = state.tau_J
        s.tau_J_d = state.tau_J_d
        s.O_T_EE = state.O_T_EE
        s.O_F_ext_hat_K = state.O_F_ext_hat_K

    @property
    def c_state(self):
        """The preallocated tsk_robot_state* (fill it directly for the fastest path)."""
        return self._state

    # ---- the cycle
    def step(self, state=None):
        """One cycle on `state` (pylibfranka RobotState; None = the C state as already filled).
        Returns the 7 torques to send as a list [N·m]."""
        if state is not None:
            self.load_state(state)
        status = self._step(self._h, self._state, self._out)
        if status != 0:
            _check(status)
        return list(self._tau)

    @property
    def output(self):
        """The tsk_robot_output* of the last step (phase, mode, stop_reason, position, …)."""
        return self._out

    @property
    def phase(self) -> str:
        return PHASES[self._out.phase]

    # ---- phase changes
    def start(self, state=None) -> None:
        if state is not None:
            self.load_state(state)
        _check(lib.tsk_robot_start(self._h, self._state))

    def recover(self, state=None) -> None:
        if state is not None:
            self.load_state(state)
        _check(lib.tsk_robot_recover(self._h, self._state))

    def shutdown(self) -> None:
        _check(lib.tsk_robot_shutdown(self._h))

    def request_stop(self) -> None:
        _check(lib.tsk_robot_request_stop(self._h))

    def report_error(self) -> None:
        _check(lib.tsk_robot_report_error(self._h))

    def set_stiffness(self, stiffness) -> None:
        """The controller's stiffness online (6 values, N/m ×3 then N·m/rad ×3), filtered by the
        controller so the torque never steps (tsk_robot_set_stiffness)."""
        k = ffi.new("double[6]", [float(v) for v in _fixed(stiffness, 6, "stiffness")])
        _check(lib.tsk_robot_set_stiffness(self._h, k))

    # ---- modes
    def set_hold(self) -> None:
        _check(lib.tsk_robot_set_hold(self._h))

    def _pose_args(self, position, orientation):
        p = [float(x) for x in position]
        q = [float(x) for x in orientation]
        if len(p) != 3 or len(q) != 4:
            raise ValueError("position needs 3 values and orientation 4 (w, x, y, z)")
        self._p3[0:3] = p
        self._q4[0:4] = q

    def set_impedance_target(self, position, orientation) -> None:
        self._pose_args(position, orientation)
        _check(lib.tsk_robot_set_impedance_target(self._h, self._p3, self._q4))

    def set_hybrid(self, position, orientation, desired_wrench) -> None:
        self._pose_args(position, orientation)
        w = [float(x) for x in desired_wrench]
        if len(w) != 6:
            raise ValueError("desired_wrench needs 6 values")
        self._w6[0:6] = w
        _check(lib.tsk_robot_set_hybrid(self._h, self._p3, self._q4, self._w6))

    def set_follow_target(self, position, orientation, time: float) -> None:
        self._pose_args(position, orientation)
        _check(self._set_follow(self._h, self._p3, self._q4, float(time)))

    def load_skill(self, skill) -> None:
        """Copies a teleskill.Skill for playback (allocates: before starting)."""
        _check(lib.tsk_robot_load_skill(self._h, skill._h))

    def set_skill(self, goal_position=None, goal_orientation=None) -> None:
        if goal_position is None and goal_orientation is None:
            _check(lib.tsk_robot_set_skill(self._h, ffi.NULL, ffi.NULL))
            return
        self._pose_args(goal_position, goal_orientation)
        _check(lib.tsk_robot_set_skill(self._h, self._p3, self._q4))

    # ---- queries
    def controlled_pose(self, q):
        """4×4 column-major pose (16 values) of the controlled frame at q."""
        self._q7[0:7] = [float(x) for x in q]
        _check(lib.tsk_robot_controlled_pose(self._h, self._q7, self._pose))
        return list(self._pose)

    def start_frame_mismatch(self) -> float:
        out = ffi.new("double *")
        _check(lib.tsk_robot_start_frame_mismatch(self._h, out))
        return float(out[0])




#: operator_command_t.MODE_* / TSK_OPERATOR_MODE_* by name.
OPERATOR_MODES = {"teleoperation": 0, "autonomous": 1, "collaboration": 2}
_OPERATOR_KINDS = {"stiffness": 1, "force_scale": 2, "mode": 3, "record": 4, "stop": 5}
_OPERATOR_ACTIONS = {0: "set_point", 1: "mode", 2: "record_start", 3: "record_stop", 4: "stop"}


class OperatorGate:
    """The controller side of the operator console's commands (tsk_operator_gate): each command
    is checked against `bounds` (a dict with any of stiffness=(lo, hi), force_scale=(lo, hi),
    stiffness_rate, force_scale_rate, min_interval; the rest from tsk_operator_bounds_default);
    an accepted set-point is ramped by `ramp(dt)` every cycle. `apply` returns the action
    ("set_point", "mode", "record_start", "record_stop", "stop") or raises TeleskillError
    (TSK_ERR_OPERATOR_REFUSED, with the reason) and changes nothing."""

    def __init__(self, stiffness=(2000.0, 2000.0, 2000.0), force_scale: float = 0.2, mode: str = "autonomous", bounds=None):
        if mode not in OPERATOR_MODES:
            raise ValueError(f"mode must be one of {sorted(OPERATOR_MODES)}")
        b = ffi.new("tsk_operator_bounds *")
        _check(lib.tsk_operator_bounds_default(b))
        for key, value in (bounds or {}).items():
            if key not in ("stiffness", "force_scale", "stiffness_rate", "force_scale_rate", "min_interval"):
                raise ValueError(f"unknown bound '{key}'")
            setattr(b, key, list(value) if key in ("stiffness", "force_scale") else float(value))
        k = ffi.new("double[3]", [float(v) for v in _fixed(stiffness, 3, "stiffness")])
        out = ffi.new("tsk_operator_gate **")
        _check(lib.tsk_operator_gate_new(b, k, float(force_scale), OPERATOR_MODES[mode], out))
        self._h = ffi.gc(out[0], lib.tsk_operator_gate_free)
        self._state = ffi.new("tsk_operator_state *")
        self._action = ffi.new("int32_t *")

    def apply(self, seq: int, kind: str, value: float = 0.0, now: float = 0.0) -> str:
        if kind not in _OPERATOR_KINDS:
            raise ValueError(f"kind must be one of {sorted(_OPERATOR_KINDS)}")
        if kind == "mode" and isinstance(value, str):
            value = OPERATOR_MODES[value]
        _check(lib.tsk_operator_gate_apply(self._h, int(seq), _OPERATOR_KINDS[kind], float(value), float(now), self._action))
        return _OPERATOR_ACTIONS[self._action[0]]

    def ramp(self, dt: float) -> None:
        _check(lib.tsk_operator_gate_ramp(self._h, float(dt)))

    def state(self) -> dict:
        s = self._state
        _check(lib.tsk_operator_gate_state(self._h, s))
        mode = {v: k for k, v in OPERATOR_MODES.items()}[s.mode]
        return {"stiffness": list(s.stiffness), "stiffness_target": list(s.stiffness_target), "force_scale": s.force_scale,
                "mode": mode, "recording": bool(s.recording), "stopped": bool(s.stopped),
                "last_seq": s.last_seq, "last_accepted": bool(s.last_accepted)}

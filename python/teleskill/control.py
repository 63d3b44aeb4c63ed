"""Task controller and simulator."""
from __future__ import annotations

import numpy as np

from ._core import TeleskillError, _check, _ptr, _vector, ffi, lib
from .dynamics import Model

__all__ = ["Controller", "Simulator"]


class Controller:
    """7-DoF Cartesian impedance / hybrid controller with null-space posture and the safety
    layer (Panda defaults). `step(**fields)` takes the tsk_control_input fields as keyword
    arguments (arrays or scalars) and returns the tsk_control_output as a dict of arrays."""

    def __init__(self, model: Model):
        out = ffi.new("tsk_controller **")
        _check(lib.tsk_controller_new_panda(model._h, out))
        self._h = ffi.gc(out[0], lib.tsk_controller_free)
        self._in = ffi.new("tsk_control_input *")
        self._out = ffi.new("tsk_control_output *")
        self._in.target_orientation[0] = 1.0

    def set_stiffness(self, stiffness) -> None:
        k = _vector(stiffness, 6, "stiffness")
        _check(lib.tsk_controller_set_stiffness(self._h, _ptr(k), 6))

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
            "applied_wrench": arr(o.applied_wrench), "blend": o.blend, "ramp": o.ramp,
            "safety_flags": int(o.safety_flags), "status": int(o.status),
        }


class Simulator:
    """The built-in 1 kHz simulator of a 7-DoF model (robot adds gravity; optional plane at z)."""

    def __init__(self, model: Model, q0, plane_z: float | None = None):
        q0 = _vector(q0, 7, "q0")
        out = ffi.new("tsk_simulator **")
        _check(lib.tsk_simulator_new(model._h, _ptr(q0), 7, float("nan") if plane_z is None else float(plane_z), out))
        self._h = ffi.gc(out[0], lib.tsk_simulator_free)

    def step(self, tau) -> None:
        t = _vector(tau, 7, "tau")
        _check(lib.tsk_simulator_step(self._h, _ptr(t), 7))

    def state(self):
        """(q, dq, time, measured tip wrench)."""
        q, dq, w = np.empty(7), np.empty(7), np.empty(6)
        t = ffi.new("double *")
        _check(lib.tsk_simulator_state(self._h, ffi.cast("double *", ffi.from_buffer(q)), ffi.cast("double *", ffi.from_buffer(dq)), t,
                                       ffi.cast("double *", ffi.from_buffer(w))))
        return q, dq, float(t[0]), w

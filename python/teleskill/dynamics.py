"""Robot models and the dynamics workspace."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from ._core import TeleskillError, _check, _payload_arrays, _out_ptr, _ptr, _vector, ffi, lib

__all__ = ["Model", "Dynamics"]


class Model:
    """A robot model (built-in Panda or URDF chain). Reading it from several threads at once is
    fine (Dynamics workspaces and controllers may share one); `set_end_effector` / `set_load`
    need exclusive access: not while another thread computes with the model (your own lock)."""

    def __init__(self, handle):
        self._h = ffi.gc(handle, lib.tsk_model_free)

    @classmethod
    def panda(cls) -> "Model":
        out = ffi.new("tsk_model **")
        _check(lib.tsk_model_new_panda(out))
        return cls(out[0])

    @staticmethod
    def _locks(locks):
        locks = dict(locks or {})
        names = [ffi.new("char[]", k.encode()) for k in locks]
        name_arr = ffi.new("const char *[]", names) if names else ffi.NULL
        values = ffi.new("double[]", [float(v) for v in locks.values()]) if locks else ffi.NULL
        return names, name_arr, values, len(locks)

    @classmethod
    def from_urdf(cls, path: str | Path, tip: str, locks: Mapping[str, float] | None = None) -> "Model":
        """Loads a URDF file reduced to the chain root→tip; `locks` freezes joints at values."""
        _keep, names, values, n = cls._locks(locks)
        out = ffi.new("tsk_model **")
        _check(lib.tsk_model_new_from_urdf_file(str(path).encode(), tip.encode(), names, values, n, out))
        return cls(out[0])

    @classmethod
    def from_urdf_string(cls, urdf: str, tip: str, locks: Mapping[str, float] | None = None) -> "Model":
        """As `from_urdf`, from a URDF document held in a string."""
        _keep, names, values, n = cls._locks(locks)
        out = ffi.new("tsk_model **")
        _check(lib.tsk_model_new_from_urdf_string(urdf.encode(), tip.encode(), names, values, n, out))
        return cls(out[0])

    def frame_index(self, name: str) -> int:
        """Index of the frame (URDF link) `name`, for `Dynamics.frame_pose`."""
        i = ffi.new("size_t *")
        _check(lib.tsk_model_frame_index(self._h, name.encode(), i))
        return int(i[0])

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) per coordinate [rad or m]; continuous joints give ±inf."""
        n = self.nq
        lo, hi = np.empty(n), np.empty(n)
        _check(lib.tsk_model_position_limits(self._h, _out_ptr(lo), _out_ptr(hi), n))
        return lo, hi

    def set_end_effector(self, mass: float, com, inertia) -> None:
        """libfranka-style end-effector payload (m_ee, F_x_Cee, I_ee): mass [kg], centre of mass
        in the tip frame (3), inertia about the centre of mass (3×3). Mass 0 removes it."""
        c, i = _payload_arrays(com, inertia)
        _check(lib.tsk_model_set_end_effector(self._h, float(mass), _ptr(c), _ptr(i)))

    @property
    def nq(self) -> int:
        n = ffi.new("size_t *")
        _check(lib.tsk_model_nq(self._h, n))
        return int(n[0])

    def set_load(self, mass: float, com, inertia) -> None:
        """libfranka-style load: mass [kg], centre of mass in the tip frame (3), inertia (3×3)."""
        c, i = _payload_arrays(com, inertia)
        _check(lib.tsk_model_set_load(self._h, float(mass), _ptr(c), _ptr(np.ascontiguousarray(i))))


# Quantity names are the C ABI's `tsk_quantity` names in lower case (TSK_MASS_MATRIX →
# "mass_matrix"), the same keys `teleskill dynamics` writes; the short names of earlier versions
# stay readable as aliases.
_QUANTITIES = {
    "mass_matrix": "TSK_MASS_MATRIX",
    "gravity_torque": "TSK_GRAVITY_TORQUE",
    "coriolis_torque": "TSK_CORIOLIS_TORQUE",
    "jacobian_base": "TSK_JACOBIAN_BASE",
    "jacobian_ee": "TSK_JACOBIAN_EE",
    "jdot_qdot": "TSK_JDOT_QDOT",
    "task_inertia": "TSK_TASK_INERTIA",
    "jbar": "TSK_JBAR",
    "nullspace_t": "TSK_NULLSPACE_T",
    "task_coriolis": "TSK_TASK_CORIOLIS",
    "task_gravity": "TSK_TASK_GRAVITY",
    "o_t_tip": "TSK_O_T_TIP",
    "tau": "TSK_TAU",
}
_ALIASES = {"gravity": "gravity_torque", "coriolis": "coriolis_torque", "jacobian": "jacobian_base",
            "tip_pose": "o_t_tip"}


def _quantity_code(name: str):
    canonical = _ALIASES.get(name, name)
    if canonical not in _QUANTITIES:
        raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"unknown dynamics quantity {name!r} (known: {', '.join(_QUANTITIES)}; "
                             f"aliases: {', '.join(f'{a}={c}' for a, c in _ALIASES.items())})")
    return getattr(lib, _QUANTITIES[canonical])


class Dynamics:
    """Dynamics workspace for one model; results are read as NumPy arrays (copies).

    Not thread-safe: use one object per thread or your own lock (workspaces may share a model)."""

    def __init__(self, model: Model):
        out = ffi.new("tsk_dynamics **")
        _check(lib.tsk_dynamics_new(model._h, out))
        self._h = ffi.gc(out[0], lib.tsk_dynamics_free)
        self._model = model
        self._nq = model.nq

    def pipeline(self, q, dq) -> None:
        """FK, J, J̇q̇, M, g, C·q̇, Λ, J̄, Nᵀ, μ from (q, q̇)."""
        q = _vector(q, self._nq, "q")
        dq = _vector(dq, self._nq, "dq")
        _check(lib.tsk_dynamics_pipeline(self._h, self._model._h, _ptr(q), self._nq, _ptr(dq), self._nq))

    def inverse_dynamics(self, q, dq, ddq) -> np.ndarray:
        """τ = M q̈ + C q̇ + g."""
        q, dq, ddq = (_vector(v, self._nq, n) for v, n in ((q, "q"), (dq, "dq"), (ddq, "ddq")))
        _check(lib.tsk_dynamics_inverse_dynamics(self._h, self._model._h, _ptr(q), _ptr(dq), _ptr(ddq), self._nq))
        return self.get("tau")

    def forward_kinematics(self, q) -> np.ndarray:
        """Forward kinematics only; returns the 4×4 tip pose (every frame pose is updated)."""
        q = _vector(q, self._nq, "q")
        _check(lib.tsk_dynamics_forward_kinematics(self._h, self._model._h, _ptr(q), self._nq))
        return self.get("tip_pose")

    def frame_pose(self, frame: int | str) -> np.ndarray:
        """4×4 pose of a frame (index or link name) after the last FK or pipeline."""
        index = self._model.frame_index(frame) if isinstance(frame, str) else int(frame)
        out = np.empty((4, 4))
        _check(lib.tsk_dynamics_frame_pose(self._h, self._model._h, index, lib.TSK_ROW_MAJOR, _out_ptr(out), 16))
        return out

    def singularity_metrics(self) -> dict:
        """σ_min(J), manipulability √det(J·Jᵀ) and cond(J·M⁻¹·Jᵀ) of the last pipeline call."""
        m = ffi.new("tsk_singularity_metrics *")
        _check(lib.tsk_dynamics_singularity_metrics(self._h, m))
        return {"sigma_min_jacobian": m.sigma_min_jacobian, "manipulability": m.manipulability,
                "condition_task_inverse": m.condition_task_inverse}

    def get(self, name: str) -> np.ndarray:
        """The quantity `name` (see `Dynamics.quantities`) from the last computation, as a copy.
        A quantity the last successful call did not compute raises TeleskillError naming it;
        a failed call leaves the earlier results readable (the C ABI writes outputs only on
        success)."""
        code = _quantity_code(name)
        rows, cols = ffi.new("size_t *"), ffi.new("size_t *")
        _check(lib.tsk_dynamics_quantity_shape(self._h, code, rows, cols))
        out = np.empty((rows[0], cols[0]), dtype=np.float64)
        _check(lib.tsk_dynamics_get(self._h, code, lib.TSK_ROW_MAJOR, _out_ptr(out), out.size))
        return out[:, 0].copy() if cols[0] == 1 else out

    @property
    def damped(self) -> bool:
        c = ffi.new("tsk_task_conditioning *")
        _check(lib.tsk_dynamics_conditioning(self._h, c))
        return bool(c.damped)

    #: the quantity names `get` and attribute access accept (C `tsk_quantity` names, lower case)
    quantities = tuple(_QUANTITIES)

    def __getattr__(self, name: str):
        if name in _QUANTITIES or name in _ALIASES:
            return self.get(name)
        raise AttributeError(f"'Dynamics' object has no attribute {name!r} (quantities: {', '.join(_QUANTITIES)})")

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(_QUANTITIES) | set(_ALIASES))

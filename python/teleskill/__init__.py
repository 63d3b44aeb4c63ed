"""teleskill from Python: NumPy arrays in and out, over the library's C ABI (cffi, ABI mode).

    import numpy as np, teleskill
    model = teleskill.Model.panda()
    dyn = teleskill.Dynamics(model)
    dyn.pipeline(q, dq)
    M, lam, nt = dyn.mass_matrix, dyn.task_inertia, dyn.nullspace_t

Errors raise teleskill.TeleskillError (with .status and the library's message); bad sizes and
NaN inputs are refused before anything is computed.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Mapping

import numpy as np
from cffi import FFI

__all__ = ["Model", "Dynamics", "Controller", "Simulator", "FtFilter", "homography", "Skill", "TeleskillError", "version", "ffi", "lib"]

_HERE = Path(__file__).resolve().parent


def _cdef_from_header(text: str) -> str:
    """The declarations of teleskill.h without preprocessor lines, comments or extern "C"."""
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    lines = []
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("#") or s in ('extern "C" {', '}  // extern "C"'):
            continue
        lines.append(line)
    return "\n".join(lines)


ffi = FFI()
ffi.cdef(_cdef_from_header((_HERE / "teleskill.h").read_text()))
lib = ffi.dlopen(str(_HERE / "libteleskill.so"))


class TeleskillError(RuntimeError):
    """A teleskill call failed; `status` is the tsk_status number."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def _check(status: int) -> None:
    if status != lib.TSK_OK:
        text = ffi.string(lib.tsk_status_str(status)).decode()
        buf = ffi.new("char[]", 1024)
        if lib.tsk_last_error_message(buf, 1024, ffi.NULL) == lib.TSK_OK:
            detail = ffi.string(buf).decode(errors="replace")
            if detail:
                text = f"{text}: {detail}"
        raise TeleskillError(int(status), text)


def version() -> str:
    return ffi.string(lib.tsk_version()).decode()


def _vector(x, n: int, name: str) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim != 1 or a.shape[0] != n:
        raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"{name}: expected {n} values, got shape {a.shape}")
    return a


def _ptr(a: np.ndarray):
    return ffi.cast("const double *", ffi.from_buffer(a))


class Model:
    """A robot model (built-in Panda or URDF chain)."""

    def __init__(self, handle):
        self._h = ffi.gc(handle, lib.tsk_model_free)

    @classmethod
    def panda(cls) -> "Model":
        out = ffi.new("tsk_model **")
        _check(lib.tsk_model_new_panda(out))
        return cls(out[0])

    @classmethod
    def from_urdf(cls, path: str | Path, tip: str, locks: Mapping[str, float] | None = None) -> "Model":
        """Loads a URDF file reduced to the chain root→tip; `locks` freezes joints at values."""
        locks = dict(locks or {})
        names = [ffi.new("char[]", k.encode()) for k in locks]
        name_arr = ffi.new("const char *[]", names) if names else ffi.NULL
        values = ffi.new("double[]", [float(v) for v in locks.values()]) if locks else ffi.NULL
        out = ffi.new("tsk_model **")
        _check(lib.tsk_model_new_from_urdf_file(str(path).encode(), tip.encode(), name_arr, values, len(locks), out))
        return cls(out[0])

    @property
    def nq(self) -> int:
        n = ffi.new("size_t *")
        _check(lib.tsk_model_nq(self._h, n))
        return int(n[0])

    def set_load(self, mass: float, com, inertia) -> None:
        """libfranka-style load: mass [kg], centre of mass in the tip frame (3), inertia (3×3)."""
        c = _vector(com, 3, "com")
        i = np.asfortranarray(np.asarray(inertia, dtype=np.float64).reshape(3, 3)).ravel(order="F")
        _check(lib.tsk_model_set_load(self._h, float(mass), _ptr(c), _ptr(np.ascontiguousarray(i))))


_QUANTITIES = {
    "mass_matrix": "TSK_MASS_MATRIX",
    "gravity": "TSK_GRAVITY_TORQUE",
    "coriolis": "TSK_CORIOLIS_TORQUE",
    "jacobian": "TSK_JACOBIAN_BASE",
    "jacobian_ee": "TSK_JACOBIAN_EE",
    "jdot_qdot": "TSK_JDOT_QDOT",
    "task_inertia": "TSK_TASK_INERTIA",
    "jbar": "TSK_JBAR",
    "nullspace_t": "TSK_NULLSPACE_T",
    "task_coriolis": "TSK_TASK_CORIOLIS",
    "task_gravity": "TSK_TASK_GRAVITY",
    "tip_pose": "TSK_O_T_TIP",
    "tau": "TSK_TAU",
}


class Dynamics:
    """Dynamics workspace for one model; results are read as NumPy arrays (copies)."""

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

    def get(self, name: str) -> np.ndarray:
        code = getattr(lib, _QUANTITIES[name])
        rows, cols = ffi.new("size_t *"), ffi.new("size_t *")
        _check(lib.tsk_dynamics_quantity_shape(self._h, code, rows, cols))
        out = np.empty((rows[0], cols[0]), dtype=np.float64)
        _check(lib.tsk_dynamics_get(self._h, code, lib.TSK_ROW_MAJOR, ffi.cast("double *", ffi.from_buffer(out)), out.size))
        return out[:, 0].copy() if cols[0] == 1 else out

    @property
    def damped(self) -> bool:
        c = ffi.new("tsk_task_conditioning *")
        _check(lib.tsk_dynamics_conditioning(self._h, c))
        return bool(c.damped)

    def __getattr__(self, name: str):
        if name in _QUANTITIES:
            return self.get(name)
        raise AttributeError(name)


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


def homography(src, dst) -> np.ndarray:
    """3×3 homography (h33 = 1) mapping 4 points `src` (4×2) to `dst` (4×2), normalised DLT."""
    s = np.ascontiguousarray(np.asarray(src, dtype=np.float64).reshape(4, 2)).ravel()
    d = np.ascontiguousarray(np.asarray(dst, dtype=np.float64).reshape(4, 2)).ravel()
    h = np.empty(9)
    _check(lib.tsk_homography_from_points(_ptr(s), _ptr(d), ffi.cast("double *", ffi.from_buffer(h))))
    return h.reshape(3, 3)


class FtFilter:
    """Kalman filter for a 6-axis F/T signal (constant model, Joseph form, optional χ² gate)."""

    def __init__(self, dt: float, q, r, p0: float = 1.0, gate: float = 0.0):
        qv, rv = _vector(q, 6, "q"), _vector(r, 6, "r")
        out = ffi.new("tsk_ft_filter **")
        _check(lib.tsk_ft_filter_new(float(dt), _ptr(qv), _ptr(rv), float(p0), float(gate), out))
        self._h = ffi.gc(out[0], lib.tsk_ft_filter_free)

    def step(self, z):
        """Returns (estimate, sample_status): 0 fused, 1 non-finite (kept), 2 gated outlier."""
        zv = _vector(z, 6, "z") if np.all(np.isfinite(np.asarray(z, dtype=float))) else np.ascontiguousarray(z, dtype=np.float64)
        est = np.empty(6)
        st = ffi.new("int32_t *")
        _check(lib.tsk_ft_filter_step(self._h, _ptr(zv), ffi.cast("double *", ffi.from_buffer(est)), st))
        return est, int(st[0])


class Skill:
    """A learned skill: loaded from its JSON file (as written by `teleskill dmp fit`) or
    learned from a demonstration array with `Skill.fit`."""

    def __init__(self, path: str | Path | None = None, _handle=None):
        if _handle is None:
            out = ffi.new("tsk_skill **")
            _check(lib.tsk_skill_load(str(path).encode(), out))
            _handle = out[0]
        self._h = ffi.gc(_handle, lib.tsk_skill_free)

    @classmethod
    def fit(cls, demo, n_basis: int = 0, name: str = "skill") -> "Skill":
        """Learns from `demo`, an (n, 4) array of t,x,y,z or an (n, 8) array of t,x,y,z,qw,qx,qy,qz."""
        d = np.ascontiguousarray(demo, dtype=np.float64)
        if d.ndim != 2 or d.shape[1] not in (4, 8):
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"demo: expected n×4 or n×8, got shape {d.shape}")
        out = ffi.new("tsk_skill **")
        _check(lib.tsk_skill_fit(_ptr(d), d.shape[0], d.shape[1], int(n_basis), name.encode(), out))
        return cls(_handle=out[0])

    def save(self, path: str | Path) -> None:
        _check(lib.tsk_skill_save(self._h, str(path).encode()))

    def rollout(self, start, goal, dt: float = 1e-3, duration: float = 0.0, steps: int | None = None) -> np.ndarray:
        """Steps the composite Cartesian DMP from `start` to `goal` (7-vectors x,y,z,qw,qx,qy,qz);
        returns an array of poses (steps × 7)."""
        s, g = _vector(start, 7, "start"), _vector(goal, 7, "goal")
        out = ffi.new("tsk_dmp **")
        _check(lib.tsk_dmp_new(self._h, float(dt), float(duration), _ptr(s), _ptr(g), out))
        dmp = ffi.gc(out[0], lib.tsk_dmp_free)
        n = steps if steps is not None else 1
        poses = np.empty((n, 7))
        pose, twist, st = ffi.new("double[7]"), ffi.new("double[6]"), ffi.new("int32_t *")
        for k in range(n):
            _check(lib.tsk_dmp_step(dmp, self._h, _ptr(g), ffi.NULL, pose, twist, st))
            if st[0] < 0:
                raise TeleskillError(int(lib.TSK_ERR_NON_FINITE), "DMP state became non-finite")
            poses[k] = list(pose)
        return poses

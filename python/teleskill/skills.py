"""Learned skills and DMP rollouts."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ._core import TeleskillError, _check, _ptr, _vector, ffi, lib

__all__ = ["Skill"]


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

"""Signal filters, perception geometry and metrics."""
from __future__ import annotations

import numpy as np

from ._core import TeleskillError, _check, _ptr, _vector, ffi, lib

__all__ = ["homography", "FtFilter"]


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

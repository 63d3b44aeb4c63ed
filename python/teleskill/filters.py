"""Signal filters, force/torque processing, reference smoothing, perception geometry and study
metrics over the C ABI (NumPy in and out).

Poses are 4×4 NumPy arrays indexed as usual (`T[row, col]`); they are converted to the C ABI's
column-major layout (libfranka's `O_T_EE`) here. Wrenches are `[f; τ]` (N, N·m). Bad sizes, NaN
inputs and out-of-range parameters raise `teleskill.TeleskillError` with the library's status.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from ._core import _HEADER, TeleskillError, _check, _out_ptr, _ptr, _vector, constants, ffi, lib

__all__ = ["homography", "FtFilter", "FrankaLowPass", "Emg", "EmgOutput", "Biquad", "MovingAverage", "CriticallyDamped", "JerkLimited", "savgol_weights",
           "savgol_filter", "WrenchEstimate", "WrenchPipeline", "FrankaWrenchFilter", "identify_tool", "tlx_raw", "tlx_weighted",
           "force_statistics", "RegionProperties", "contour_properties", "mask_properties", "shape_metrics", "TableMapping",
           "thickness_statistics", "ultrasound_centre_deviation", "FILTER_MAX_CHANNELS", "FT_GATE_CHI2_999",
           "THESIS_TLX_SCALE_MAX", "THESIS_RECTIFIED_PX", "THESIS_TABLE_SQUARE_M"]

_FLOATS = {k: float(v) for k, v in re.findall(r"^#define (TSK_\w+) ([0-9]+\.[0-9]+)\s*$", _HEADER, flags=re.M)}
FILTER_MAX_CHANNELS = constants["TSK_FILTER_MAX_CHANNELS"]
FT_GATE_CHI2_999 = _FLOATS["TSK_FT_GATE_CHI2_999"]
THESIS_TLX_SCALE_MAX = _FLOATS["TSK_THESIS_TLX_SCALE_MAX"]
THESIS_RECTIFIED_PX = _FLOATS["TSK_THESIS_RECTIFIED_PX"]
THESIS_TABLE_SQUARE_M = _FLOATS["TSK_THESIS_TABLE_SQUARE_M"]
_INIT = {"zero": constants["TSK_BIQUAD_INIT_ZERO"], "first_sample": constants["TSK_BIQUAD_INIT_FIRST_SAMPLE"]}
_MODEL = {"constant": constants["TSK_FT_MODEL_CONSTANT"], "constant_rate": constants["TSK_FT_MODEL_CONSTANT_RATE"]}


def _size_error(message: str) -> TeleskillError:
    return TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), message)


def _array(x, name: str) -> np.ndarray:
    """Any-length contiguous float64 vector."""
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise _size_error(f"{name}: expected a 1-D array, got shape {a.shape}")
    return a


def _points(xy, name: str, n: int | None = None) -> np.ndarray:
    """(n, 2) points as a contiguous x0, y0, x1, y1, … buffer."""
    a = np.ascontiguousarray(xy, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2 or (n is not None and a.shape[0] != n):
        want = f"({n}, 2)" if n is not None else "(n, 2)"
        raise _size_error(f"{name}: expected shape {want}, got {a.shape}")
    return a


def _nonneg(v, name: str) -> int:
    if int(v) < 0:
        raise TeleskillError(int(lib.TSK_ERR_FILTER_CONFIG), f"{name} must be ≥ 0, got {v}")
    return int(v)


def _pose(t, name: str) -> np.ndarray:
    """A 4×4 pose as the ABI's column-major 16 doubles."""
    a = np.asarray(t, dtype=np.float64)
    if a.shape != (4, 4):
        raise _size_error(f"{name}: expected a 4×4 pose, got shape {a.shape}")
    return np.ascontiguousarray(a.T).ravel()


def _mat6(cdata) -> np.ndarray:
    return np.frombuffer(ffi.buffer(cdata), dtype=np.float64).reshape(6, 6).T.copy()


def _vec(cdata) -> np.ndarray:
    return np.frombuffer(ffi.buffer(cdata), dtype=np.float64).copy()


def homography(src, dst) -> np.ndarray:
    """3×3 homography (h33 = 1) mapping 4 points `src` (4×2) to `dst` (4×2), normalised DLT."""
    s = np.ascontiguousarray(np.asarray(src, dtype=np.float64).reshape(4, 2)).ravel()
    d = np.ascontiguousarray(np.asarray(dst, dtype=np.float64).reshape(4, 2)).ravel()
    h = np.empty(9)
    _check(lib.tsk_homography_from_points(_ptr(s), _ptr(d), _out_ptr(h)))
    return h.reshape(3, 3)


def _kalman_config(c, sample_time=None, model=None, process_noise=None, measurement_noise=None, initial_variance=None, gate=None):
    """Fills a tsk_ft_kalman_config (already holding the defaults) from keyword values."""
    if sample_time is not None:
        c.sample_time = float(sample_time)
    if model is not None:
        if model not in _MODEL:
            raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"model: expected one of {sorted(_MODEL)}, got {model!r}")
        c.model = _MODEL[model]
    if process_noise is not None:
        c.process_noise = _vector(np.broadcast_to(np.asarray(process_noise, dtype=np.float64), (6,)), 6, "process_noise").tolist()
    if measurement_noise is not None:
        c.measurement_noise = _vector(np.broadcast_to(np.asarray(measurement_noise, dtype=np.float64), (6,)), 6, "measurement_noise").tolist()
    if initial_variance is not None:
        c.initial_variance = float(initial_variance)
    if gate is not None:
        c.gate = float(gate)


def _diagnostics(d) -> dict:
    return {"updated": int(d.updated), "rejected_non_finite": int(d.rejected_non_finite), "rejected_outlier": int(d.rejected_outlier),
            "last_mahalanobis_sq": float(d.last_mahalanobis_sq), "state_size": int(d.state_size)}


class FtFilter:
    """Kalman filter for a 6-axis F/T signal (Joseph form, optional χ² gate). The constructor
    builds the constant-wrench model; `FtFilter.with_config(...)` also offers the constant-rate
    model (state: wrench and wrench rate) and every setting of tsk_ft_kalman_config.

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, dt: float, q, r, p0: float = 1.0, gate: float = 0.0):
        qv, rv = _vector(q, 6, "q"), _vector(r, 6, "r")
        out = ffi.new("tsk_ft_filter **")
        _check(lib.tsk_ft_filter_new(float(dt), _ptr(qv), _ptr(rv), float(p0), float(gate), out))
        self._h = ffi.gc(out[0], lib.tsk_ft_filter_free)

    @classmethod
    def with_config(cls, sample_time=None, model="constant", process_noise=None, measurement_noise=None, initial_variance=None,
                    gate=None) -> "FtFilter":
        """`model` "constant" or "constant_rate"; unset values keep the library defaults
        (1 ms, measurement noise 0.01 N² / 1e-4 (N·m)², process noise 10× that per second,
        initial variance 1, no gate). Scalars broadcast to the six axes."""
        c = ffi.new("tsk_ft_kalman_config *")
        _check(lib.tsk_ft_kalman_config_default(c))
        _kalman_config(c, sample_time, model, process_noise, measurement_noise, initial_variance, gate)
        out = ffi.new("tsk_ft_filter **")
        _check(lib.tsk_ft_filter_new_with_config(c, out))
        self = cls.__new__(cls)
        self._h = ffi.gc(out[0], lib.tsk_ft_filter_free)
        return self

    def step(self, z):
        """Returns (estimate, sample_status): 0 fused, 1 non-finite (kept), 2 gated outlier.
        `z` must hold 6 values whatever they are (a NaN reading is passed on and reported as
        status 1; a wrong size raises TeleskillError TSK_ERR_SIZE_MISMATCH)."""
        zv = _vector(z, 6, "z")
        est = np.empty(6)
        st = ffi.new("int32_t *")
        _check(lib.tsk_ft_filter_step(self._h, _ptr(zv), _out_ptr(est), st))
        return est, int(st[0])

    def rate(self) -> np.ndarray:
        """Estimated wrench rate [N/s, N·m/s] (constant-rate model only)."""
        out = np.empty(6)
        _check(lib.tsk_ft_filter_rate(self._h, _out_ptr(out)))
        return out

    def covariance(self) -> np.ndarray:
        """6×6 covariance of the wrench estimate."""
        out = np.empty(36)
        _check(lib.tsk_ft_filter_covariance(self._h, _out_ptr(out)))
        return out.reshape(6, 6).T.copy()

    def diagnostics(self) -> dict:
        """Counters (updated, rejected_non_finite, rejected_outlier), last νᵀS⁻¹ν, state size."""
        d = ffi.new("tsk_kalman_diagnostics *")
        _check(lib.tsk_ft_filter_diagnostics(self._h, d))
        return _diagnostics(d)


class FrankaLowPass:
    """libfranka's first-order low-pass (`franka::lowpassFilter`, gain T/(T + 1/(2π f_c))) on a
    6-axis signal; the first sample initialises the output. 0 < cutoff_hz ≤ 1000.

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, sample_time: float, cutoff_hz: float):
        out = ffi.new("tsk_lowpass6 **")
        _check(lib.tsk_lowpass6_new(float(sample_time), float(cutoff_hz), out))
        self._h = ffi.gc(out[0], lib.tsk_lowpass6_free)
        self._y = np.empty(6)

    def step(self, x) -> np.ndarray:
        """Filters one 6-vector; NaN raises (state kept)."""
        _check(lib.tsk_lowpass6_step(self._h, _ptr(_vector(x, 6, "x")), _out_ptr(self._y)))
        return self._y.copy()

    def filter(self, x) -> np.ndarray:
        """Filters an (n, 6) signal row by row."""
        a = np.asarray(x, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != 6:
            raise _size_error(f"x: expected (n, 6), got {a.shape}")
        return np.array([self.step(row) for row in a]).reshape(a.shape)


@dataclass
class EmgOutput:
    """One EMG sample's result: envelope and normalised activation per channel, group
    activations, co-contraction min(agonist, antagonist) and the stiffness scale."""

    envelope: np.ndarray
    normalised: np.ndarray
    agonist: float
    antagonist: float
    cocontraction: float
    stiffness_scale: float


class Emg:
    """8-channel EMG chain (Myo, 200 Hz): rectification → 2nd-order Butterworth envelope →
    normalisation between `rest` and `mvc` → co-contraction of the `agonist` / `antagonist`
    channel groups (8 booleans each) → stiffness scale, linear between `cocontraction_low` and
    `cocontraction_high` onto [`min_scale`, `max_scale`].

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, rest, mvc, agonist, antagonist, sample_time: float = 1 / 200.0, envelope_cutoff_hz: float = 4.0,
                 cocontraction_low: float = 0.1, cocontraction_high: float = 0.6, min_scale: float = 0.2, max_scale: float = 1.0):
        c = ffi.new("tsk_emg_config *")
        c.sample_time, c.envelope_cutoff_hz = float(sample_time), float(envelope_cutoff_hz)
        c.rest, c.mvc = _vector(rest, 8, "rest").tolist(), _vector(mvc, 8, "mvc").tolist()
        for name, flags in [("agonist", agonist), ("antagonist", antagonist)]:
            f = np.asarray(flags, dtype=bool).ravel()
            if f.shape != (8,):
                raise _size_error(f"{name}: expected 8 flags, got shape {f.shape}")
            setattr(c, name, f.tolist())
        c.cocontraction_low, c.cocontraction_high = float(cocontraction_low), float(cocontraction_high)
        c.min_scale, c.max_scale = float(min_scale), float(max_scale)
        out = ffi.new("tsk_emg **")
        _check(lib.tsk_emg_new(c, out))
        self._h = ffi.gc(out[0], lib.tsk_emg_free)
        self._out = ffi.new("tsk_emg_output *")

    def step(self, raw) -> EmgOutput:
        """Processes one raw 8-channel sample; NaN raises (state kept)."""
        _check(lib.tsk_emg_step(self._h, _ptr(_vector(raw, 8, "raw")), self._out))
        o = self._out
        return EmgOutput(_vec(o.envelope), _vec(o.normalised), o.agonist, o.antagonist, o.cocontraction, o.stiffness_scale)


class _Channels:
    """Shared step/filter plumbing of the runtime-channel filters."""

    _step_fn = None

    def _init_buffers(self, channels: int):
        self.channels = int(channels)
        self._y = np.empty(self.channels)

    def step(self, x) -> np.ndarray:
        """Filters one sample (`channels` values); NaN raises (state kept)."""
        xv = _vector(np.atleast_1d(np.asarray(x, dtype=np.float64)), self.channels, "x")
        _check(type(self)._step_fn(self._h, _ptr(xv), _out_ptr(self._y), self.channels))
        return self._y.copy()

    def filter(self, x) -> np.ndarray:
        """Filters a whole signal: shape (n,) for one channel or (n, channels); same shape out."""
        a = np.asarray(x, dtype=np.float64)
        rows = a.reshape(-1, 1) if a.ndim == 1 else a
        if rows.ndim != 2 or rows.shape[1] != self.channels:
            raise _size_error(f"x: expected (n, {self.channels}), got {a.shape}")
        out = np.empty_like(rows)
        for k in range(rows.shape[0]):
            out[k] = self.step(rows[k])
        return out.reshape(a.shape)


class Biquad(_Channels):
    """A biquad in direct form II transposed (scipy `lfilter` structure) on 1…8 channels.
    `Biquad.butterworth(dt, fc)` gives scipy `butter(2, fc/(fs/2))`; `init` "zero" (lfilter
    without zi) or "first_sample" (lfilter_zi·x[0]: no start-up transient).

    Not thread-safe: use one object per thread or your own lock."""

    _step_fn = lib.tsk_biquad_step

    def __init__(self, b, a, channels: int = 1, init: str = "zero"):
        bv, av = _vector(b, 3, "b"), _vector(a, 3, "a")
        out = ffi.new("tsk_biquad **")
        _check(lib.tsk_biquad_new(_ptr(bv), _ptr(av), self._init_code(init), _nonneg(channels, "channels"), out))
        self._adopt(out, channels)

    @staticmethod
    def _init_code(init: str) -> int:
        if init not in _INIT:
            raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"init: expected 'zero' or 'first_sample', got {init!r}")
        return _INIT[init]

    def _adopt(self, out, channels):
        self._h = ffi.gc(out[0], lib.tsk_biquad_free)
        self._init_buffers(channels)

    @classmethod
    def butterworth(cls, sample_time: float, cutoff_hz: float, channels: int = 1, init: str = "zero") -> "Biquad":
        """Second-order Butterworth low-pass (bilinear transform with prewarping)."""
        out = ffi.new("tsk_biquad **")
        _check(lib.tsk_biquad_new_butterworth(float(sample_time), float(cutoff_hz), cls._init_code(init), _nonneg(channels, "channels"), out))
        self = cls.__new__(cls)
        self._adopt(out, channels)
        return self

    @property
    def coefficients(self):
        """(b, a) as scipy orders them, a[0] = 1."""
        b, a = np.empty(3), np.empty(3)
        _check(lib.tsk_biquad_coefficients(self._h, _out_ptr(b), _out_ptr(a)))
        return b, a

    def reset(self) -> None:
        _check(lib.tsk_biquad_reset(self._h))


class MovingAverage(_Channels):
    """Mean of the last `window` samples on 1…8 channels (of the samples so far until full).

    Not thread-safe: use one object per thread or your own lock."""

    _step_fn = lib.tsk_moving_average_step

    def __init__(self, window: int, channels: int = 1):
        out = ffi.new("tsk_moving_average **")
        _check(lib.tsk_moving_average_new(_nonneg(window, "window"), _nonneg(channels, "channels"), out))
        self._h = ffi.gc(out[0], lib.tsk_moving_average_free)
        self._init_buffers(channels)

    def reset(self) -> None:
        _check(lib.tsk_moving_average_reset(self._h))


class CriticallyDamped:
    """Reference filter ẍ = ω²(r − x) − 2ω ẋ with per-axis velocity/acceleration limits (thesis
    Ch. 8 trajectory smoothing), exact under a zero-order hold. Starts at rest at `initial`.

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, sample_time: float, natural_frequency: float, initial, max_velocity: float = np.inf, max_acceleration: float = np.inf):
        x0 = _array(np.atleast_1d(initial), "initial")
        self.channels = x0.shape[0]
        cfg = ffi.new("tsk_critically_damped_config *", [float(sample_time), float(natural_frequency), float(max_velocity), float(max_acceleration)])
        out = ffi.new("tsk_critically_damped **")
        _check(lib.tsk_critically_damped_new(cfg, _ptr(x0), self.channels, out))
        self._h = ffi.gc(out[0], lib.tsk_critically_damped_free)
        self._p, self._v = np.empty(self.channels), np.empty(self.channels)

    def step(self, target):
        """One sample towards `target`; returns (position, velocity)."""
        t = _vector(np.atleast_1d(np.asarray(target, dtype=np.float64)), self.channels, "target")
        _check(lib.tsk_critically_damped_step(self._h, _ptr(t), _out_ptr(self._p), _out_ptr(self._v), self.channels))
        return self._p.copy(), self._v.copy()

    def reset(self, initial) -> None:
        x0 = _vector(np.atleast_1d(np.asarray(initial, dtype=np.float64)), self.channels, "initial")
        _check(lib.tsk_critically_damped_reset(self._h, _ptr(x0), self.channels))


class JerkLimited:
    """Third-order reference filter (triple pole at −ω) with jerk, acceleration and velocity
    limits per axis. Starts at rest at `initial`.

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, sample_time: float, natural_frequency: float, initial, max_jerk: float, max_velocity: float = np.inf,
                 max_acceleration: float = np.inf):
        x0 = _array(np.atleast_1d(initial), "initial")
        self.channels = x0.shape[0]
        cfg = ffi.new("tsk_jerk_limited_config *", [float(sample_time), float(natural_frequency), float(max_velocity), float(max_acceleration),
                                                    float(max_jerk)])
        out = ffi.new("tsk_jerk_limited **")
        _check(lib.tsk_jerk_limited_new(cfg, _ptr(x0), self.channels, out))
        self._h = ffi.gc(out[0], lib.tsk_jerk_limited_free)
        self._p, self._v, self._a = np.empty(self.channels), np.empty(self.channels), np.empty(self.channels)

    def step(self, target):
        """One sample towards `target`; returns (position, velocity, acceleration)."""
        t = _vector(np.atleast_1d(np.asarray(target, dtype=np.float64)), self.channels, "target")
        _check(lib.tsk_jerk_limited_step(self._h, _ptr(t), _out_ptr(self._p), _out_ptr(self._v), _out_ptr(self._a), self.channels))
        return self._p.copy(), self._v.copy(), self._a.copy()

    def reset(self, initial) -> None:
        x0 = _vector(np.atleast_1d(np.asarray(initial, dtype=np.float64)), self.channels, "initial")
        _check(lib.tsk_jerk_limited_reset(self._h, _ptr(x0), self.channels))


def savgol_weights(window_length: int, polyorder: int, deriv: int = 0, delta: float = 1.0, pos=None) -> np.ndarray:
    """Savitzky–Golay weights, scipy `savgol_coeffs(window_length, polyorder, deriv, delta, pos,
    use='dot')`: weight j multiplies window sample j; `pos` defaults to the centre."""
    w = _nonneg(window_length, "window_length")
    at = (w - 1) / 2 if pos is None else float(pos)
    out = np.empty(w)
    _check(lib.tsk_savgol_weights(w, _nonneg(polyorder, "polyorder"), _nonneg(deriv, "deriv"), float(delta), at, _out_ptr(out), w))
    return out


def savgol_filter(x, window_length: int, polyorder: int, deriv: int = 0, delta: float = 1.0, axis: int = -1) -> np.ndarray:
    """Savitzky–Golay smoothing/differentiation along `axis` with scipy's mode='interp' edges."""
    a = np.asarray(x, dtype=np.float64)
    moved = np.moveaxis(a, axis, -1)
    flat = np.ascontiguousarray(moved.reshape(-1, moved.shape[-1]))
    out = np.empty_like(flat)
    n = flat.shape[1]
    args = (_nonneg(window_length, "window_length"), _nonneg(polyorder, "polyorder"), _nonneg(deriv, "deriv"), float(delta))
    for row, res in zip(flat, out):
        _check(lib.tsk_savgol_filter(_ptr(row), n, *args, _out_ptr(res), n))
    return np.moveaxis(out.reshape(moved.shape), -1, axis)


@dataclass
class WrenchEstimate:
    """One filtered wrench in three frames with 6×6 covariances; `sample_status` 0 fused,
    1 non-finite reading or pose (not fused), 2 gated outlier."""

    in_sensor: np.ndarray
    in_ee: np.ndarray
    in_base: np.ndarray
    cov_sensor: np.ndarray
    cov_ee: np.ndarray
    cov_base: np.ndarray
    sample_status: int

    @classmethod
    def _from(cls, o) -> "WrenchEstimate":
        return cls(_vec(o.in_sensor), _vec(o.in_ee), _vec(o.in_base), _mat6(o.cov_sensor), _mat6(o.cov_ee), _mat6(o.cov_base), int(o.sample_status))


def _wrench_config(flange_t_sensor=None, flange_t_ee=None, tool_mass=None, tool_com_in_flange=None, gravity_in_base=None, kalman=None):
    c = ffi.new("tsk_wrench_config *")
    _check(lib.tsk_wrench_config_default(c))
    if flange_t_sensor is not None:
        c.flange_t_sensor = _pose(flange_t_sensor, "flange_t_sensor").tolist()
    if flange_t_ee is not None:
        c.flange_t_ee = _pose(flange_t_ee, "flange_t_ee").tolist()
    if tool_mass is not None:
        c.tool_mass = float(tool_mass)
    if tool_com_in_flange is not None:
        c.tool_com_in_flange = _vector(tool_com_in_flange, 3, "tool_com_in_flange").tolist()
    if gravity_in_base is not None:
        c.gravity_in_base = _vector(gravity_in_base, 3, "gravity_in_base").tolist()
    _kalman_config(c.kalman, **(kalman or {}))
    return c


class WrenchPipeline:
    """F/T pipeline: tare/bias → tool-gravity compensation → Kalman filter → sensor, EE and base
    frames with covariances. `flange_t_sensor` (F_T_S) and `flange_t_ee` (F_T_EE) are 4×4 poses,
    the tool's mass [kg] and centre of mass in the flange frame [m]; `kalman` holds the keywords
    of `FtFilter.with_config` (model, process_noise, measurement_noise, …).

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, flange_t_sensor=None, flange_t_ee=None, tool_mass: float = 0.0, tool_com_in_flange=None, gravity_in_base=None,
                 kalman: dict | None = None):
        c = _wrench_config(flange_t_sensor, flange_t_ee, tool_mass, tool_com_in_flange, gravity_in_base, kalman)
        out = ffi.new("tsk_wrench_pipeline **")
        _check(lib.tsk_wrench_pipeline_new(c, out))
        self._h = ffi.gc(out[0], lib.tsk_wrench_pipeline_free)
        self._in = ffi.new("tsk_wrench_input *")
        self._out = ffi.new("tsk_wrench_output *")

    def _fill(self, raw_in_sensor, o_t_ee):
        self._in.raw_in_sensor = _vector(raw_in_sensor, 6, "raw_in_sensor").tolist()
        self._in.o_t_ee = _pose(o_t_ee, "o_t_ee").tolist()

    def step(self, raw_in_sensor, o_t_ee) -> WrenchEstimate:
        """One cycle: raw reading (sensor frame) at end-effector pose O_T_EE (4×4)."""
        self._fill(raw_in_sensor, o_t_ee)
        _check(lib.tsk_wrench_pipeline_step(self._h, self._in, self._out))
        return WrenchEstimate._from(self._out[0])

    def tare(self, raw_in_sensor, o_t_ee) -> None:
        """bias = raw − tool gravity at the (contact-free) pose; pass an averaged reading."""
        self._fill(raw_in_sensor, o_t_ee)
        _check(lib.tsk_wrench_pipeline_tare(self._h, self._in))

    @property
    def bias(self) -> np.ndarray:
        out = np.empty(6)
        _check(lib.tsk_wrench_pipeline_bias(self._h, _out_ptr(out)))
        return out

    @bias.setter
    def bias(self, value) -> None:
        _check(lib.tsk_wrench_pipeline_set_bias(self._h, _ptr(_vector(value, 6, "bias"))))

    def diagnostics(self) -> dict:
        d = ffi.new("tsk_kalman_diagnostics *")
        _check(lib.tsk_wrench_pipeline_diagnostics(self._h, d))
        return _diagnostics(d)


class FrankaWrenchFilter:
    """Filter for libfranka's O_F_ext_hat_K (base frame, about the stiffness frame): tare removes
    the contact-free offset; outputs in base and EE axes. Keywords as `FtFilter.with_config`.

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, **kalman):
        c = ffi.new("tsk_ft_kalman_config *")
        _check(lib.tsk_ft_kalman_config_default(c))
        _kalman_config(c, **kalman)
        out = ffi.new("tsk_franka_wrench_filter **")
        _check(lib.tsk_franka_wrench_filter_new(c, out))
        self._h = ffi.gc(out[0], lib.tsk_franka_wrench_filter_free)
        self._out = ffi.new("tsk_wrench_output *")

    def tare(self, o_f_ext_hat_k) -> None:
        _check(lib.tsk_franka_wrench_filter_tare(self._h, _ptr(_vector(o_f_ext_hat_k, 6, "o_f_ext_hat_k"))))

    def step(self, o_f_ext_hat_k, o_t_ee) -> WrenchEstimate:
        w, t = _vector(o_f_ext_hat_k, 6, "o_f_ext_hat_k"), _pose(o_t_ee, "o_t_ee")
        _check(lib.tsk_franka_wrench_filter_step(self._h, _ptr(w), _ptr(t), self._out))
        return WrenchEstimate._from(self._out[0])

    def diagnostics(self) -> dict:
        d = ffi.new("tsk_kalman_diagnostics *")
        _check(lib.tsk_franka_wrench_filter_diagnostics(self._h, d))
        return _diagnostics(d)


def identify_tool(raw_in_sensor, o_t_ee, flange_t_sensor=None, flange_t_ee=None, gravity_in_base=None) -> dict:
    """Tool mass, centre of mass (sensor and flange frames) and sensor bias from n ≥ 3 static
    readings `raw_in_sensor` (n×6) at end-effector poses `o_t_ee` (n×4×4), by two-stage linear
    least squares (Kubus, Kröger & Wahl 2008)."""
    raw = np.ascontiguousarray(raw_in_sensor, dtype=np.float64)
    poses = np.asarray(o_t_ee, dtype=np.float64)
    if raw.ndim != 2 or raw.shape[1] != 6 or poses.shape != (raw.shape[0], 4, 4):
        raise _size_error(f"expected raw (n, 6) and poses (n, 4, 4), got {raw.shape} and {poses.shape}")
    cm = np.ascontiguousarray(np.transpose(poses, (0, 2, 1))).ravel()
    c = _wrench_config(flange_t_sensor, flange_t_ee, None, None, gravity_in_base)
    out = ffi.new("tsk_identified_tool *")
    _check(lib.tsk_identify_tool(c, _ptr(raw.ravel()), _ptr(cm), raw.shape[0], out))
    return {"mass": out.mass, "com_in_sensor": _vec(out.com_in_sensor), "com_in_flange": _vec(out.com_in_flange), "bias": _vec(out.bias),
            "rms_force_residual": out.rms_force_residual, "rms_torque_residual": out.rms_torque_residual}


def tlx_raw(ratings, scale_max: float = THESIS_TLX_SCALE_MAX) -> float:
    """Raw TLX: mean of the six ratings MD, PD, TD, PE, EF, FR."""
    out = ffi.new("double *")
    _check(lib.tsk_tlx_raw(_ptr(_vector(ratings, 6, "ratings")), float(scale_max), out))
    return out[0]


def tlx_weighted(ratings, weights, scale_max: float = THESIS_TLX_SCALE_MAX) -> float:
    """Weighted TLX Σ wᵢrᵢ/15 with pairwise-comparison tallies `weights` (integers 0…5, sum 15)."""
    out = ffi.new("double *")
    _check(lib.tsk_tlx_weighted(_ptr(_vector(ratings, 6, "ratings")), _ptr(_vector(weights, 6, "weights")), float(scale_max), out))
    return out[0]


def force_statistics(samples, desired: float | None = None) -> dict:
    """Mean, unbiased variance and (with `desired`) mean absolute error of force samples [N]."""
    s = _array(samples, "samples")
    d = ffi.NULL if desired is None else ffi.new("double *", float(desired))
    out = ffi.new("tsk_force_statistics *")
    _check(lib.tsk_force_statistics_of(_ptr(s), s.shape[0], d, out))
    return {"mean": out.mean, "variance": out.variance, "mean_abs_error": out.mean_abs_error, "samples": int(out.samples)}


@dataclass
class RegionProperties:
    """Moments (OpenCV naming), area, centroid, major-axis angle [rad] and equal-moment ellipse axes."""

    m00: float
    m10: float
    m01: float
    m20: float
    m11: float
    m02: float
    mu20: float
    mu11: float
    mu02: float
    area: float
    centroid: np.ndarray
    orientation: float
    major_axis: float
    minor_axis: float

    @classmethod
    def _from(cls, p) -> "RegionProperties":
        m = p.moments
        return cls(m.m00, m.m10, m.m01, m.m20, m.m11, m.m02, m.mu20, m.mu11, m.mu02, p.area, _vec(p.centroid), p.orientation,
                   p.major_axis, p.minor_axis)


def contour_properties(xy) -> RegionProperties:
    """Properties of the closed polygon `xy` (n×2), like OpenCV contourArea/moments."""
    pts = _points(xy, "xy")
    out = ffi.new("tsk_region_properties *")
    _check(lib.tsk_contour_properties(_ptr(pts.ravel()), pts.shape[0], out))
    return RegionProperties._from(out[0])


def mask_properties(mask) -> RegionProperties:
    """Properties of a binary mask (2-D, nonzero = inside), like OpenCV moments(binaryImage=True)."""
    m = np.asarray(mask)
    if m.ndim != 2:
        raise _size_error(f"mask: expected a 2-D array, got shape {m.shape}")
    b = np.ascontiguousarray(m != 0, dtype=np.uint8)
    out = ffi.new("tsk_region_properties *")
    _check(lib.tsk_mask_properties(ffi.from_buffer("uint8_t[]", b), b.shape[1], b.shape[0], out))
    return RegionProperties._from(out[0])


def shape_metrics(xy, centre, radius: float) -> dict:
    """Thesis Table 6.1 metrics of the contour `xy` (n×2) against a circle, plus area and centroid."""
    pts = _points(xy, "xy")
    out = ffi.new("tsk_shape_metrics *")
    _check(lib.tsk_shape_metrics_of_contour(_ptr(pts.ravel()), pts.shape[0], _ptr(_vector(centre, 2, "centre")), float(radius), out))
    names = ["x_error", "y_error", "x_over_y", "area_ratio", "centre_offset", "x_extent", "y_extent", "area"]
    res = {k: getattr(out, k) for k in names}
    res["centroid"] = _vec(out.centroid)
    return res


class TableMapping:
    """Image pixel → table coordinates [m] through four markers (thesis §6.3.1): `markers_px`
    (4×2) map to the rectified corners (0, 0), (0, P), (P, P), (P, 0), P = `rectified_px`."""

    def __init__(self, markers_px, rectified_px: float = THESIS_RECTIFIED_PX, square_side_m: float = THESIS_TABLE_SQUARE_M):
        m = _points(markers_px, "markers_px", 4)
        self._m = ffi.new("tsk_table_mapping *")
        _check(lib.tsk_table_mapping_new(_ptr(m.ravel()), float(rectified_px), float(square_side_m), self._m))

    @property
    def homography(self) -> np.ndarray:
        """Image → rectified-pixel homography (3×3, h33 = 1)."""
        return _vec(self._m.image_to_rectified).reshape(3, 3)

    @property
    def metres_per_px(self) -> float:
        return self._m.metres_per_px

    def to_table(self, pixels) -> np.ndarray:
        """Table coordinates of pixels, shape (2,) or (n, 2)."""
        p = np.asarray(pixels, dtype=np.float64)
        pts = _points(p.reshape(1, 2) if p.ndim == 1 else p, "pixels")
        out = np.empty_like(pts)
        _check(lib.tsk_table_mapping_apply(self._m, _ptr(pts.ravel()), pts.shape[0], _out_ptr(out)))
        return out.reshape(p.shape)


def thickness_statistics(heights) -> dict:
    """Mean, unbiased variance, standard deviation, min and max of n ≥ 2 heights (Table 6.2)."""
    h = _array(heights, "heights")
    out = ffi.new("tsk_thickness_statistics *")
    _check(lib.tsk_thickness_statistics_of(_ptr(h), h.shape[0], out))
    return {"mean": out.mean, "variance": out.variance, "std_dev": out.std_dev, "min": out.min, "max": out.max}


def ultrasound_centre_deviation(image_width: float, artery_centre_x: float) -> float:
    """Δr = |L − 2r| / L (thesis eq 8.1)."""
    out = ffi.new("double *")
    _check(lib.tsk_ultrasound_centre_deviation(float(image_width), float(artery_centre_x), out))
    return out[0]

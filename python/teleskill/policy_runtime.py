"""Learned policies in the loop (thesis Ch. 8) over the C ABI: an ONNX model checked against
its spec (`Policy`), and the 1 kHz side that turns its N-step action chunks into a bounded,
smooth controller target (`PolicyExecutor`: bounds → N-step buffer → stale-policy watchdog →
jerk-limited target bridge).

    import teleskill
    pol = teleskill.Policy("model.onnx", "spec.json")
    ex = teleskill.PolicyExecutor(period=pol.period, steps=pol.steps, start_pose=pose7)
    ex.start(pol)                      # inference in the executor's own thread at the policy rate
    while running:
        ref = ex.step(observation, dt)  # every tick: ref["position"], ["orientation"], ["velocity"], ...

Or run your own policy and hand its chunks over with `ex.submit(waypoints, observation_time)`.
"""
from __future__ import annotations

import numpy as np

from ._core import TeleskillError, _check, constants, ffi, lib

__all__ = ["Policy", "PolicyExecutor", "POLICY_MAX_STEPS"]

POLICY_MAX_STEPS = constants["TSK_POLICY_MAX_STEPS"]
_OBS_FIELDS = (("position", 3), ("orientation", 4), ("twist", 6), ("wrench", 6), ("q", 7), ("dq", 7))


def _fill_observation(c, obs) -> None:
    """Copies a dict (time, position, orientation w-x-y-z, and optionally twist, wrench, q, dq)
    into a tsk_policy_observation."""
    c.time = float(obs["time"])
    for name, n in _OBS_FIELDS:
        v = obs.get(name)
        if v is None:
            if name in ("position", "orientation"):
                raise TeleskillError(int(lib.TSK_ERR_NULL_POINTER), f"observation: '{name}' is required")
            v = np.zeros(n)
        a = np.asarray(v, dtype=np.float64).ravel()
        if a.shape[0] != n:
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"observation {name}: expected {n} values, got {a.shape[0]}")
        getattr(c, name)[0:n] = a.tolist()


def _chunk_to_array(c) -> np.ndarray:
    n = int(c.len)
    out = np.empty((n, 7))
    for i in range(n):
        w = c.waypoints[i]
        out[i, :3] = list(w.position)
        out[i, 3:] = list(w.orientation)
    return out


class Policy:
    """An ONNX policy checked against its spec file at load (names, shapes, modalities,
    normalisation, action representation). Not thread-safe; `PolicyExecutor.start` takes it."""

    def __init__(self, model_path, spec_path):
        out = ffi.new("tsk_policy **")
        _check(lib.tsk_policy_load(str(model_path).encode(), str(spec_path).encode(), out))
        self._h = ffi.gc(out[0], lib.tsk_policy_free)
        info = ffi.new("tsk_policy_info *")
        _check(lib.tsk_policy_get_info(self._h, info))
        self.rate_hz, self.period, self.steps = float(info.rate_hz), float(info.period), int(info.steps)
        self.image_len, self.delta = int(info.image_len), bool(info.delta)
        self._obs = ffi.new("tsk_policy_observation *")
        self._act = ffi.new("tsk_policy_action *")
        self._callback = None

    def _handle(self):
        if self._h is None:
            raise TeleskillError(int(lib.TSK_ERR_NULL_POINTER), "this Policy was moved into a PolicyExecutor")
        return self._h

    def infer(self, obs, image=None):
        """One inference: observation dict (+ the image inputs' pixels in [0, 1], Σ C·H·W in
        input order) → (N, 7) absolute waypoints (position, quaternion w-x-y-z)."""
        _fill_observation(self._obs, obs)
        if image is None:
            _check(lib.tsk_policy_infer(self._handle(), self._obs, ffi.NULL, 0, self._act))
        else:
            px = np.ascontiguousarray(image, dtype=np.float32).ravel()
            _check(lib.tsk_policy_infer(self._handle(), self._obs, ffi.from_buffer("float[]", px), px.shape[0], self._act))
        return _chunk_to_array(self._act)

    def set_image_source(self, fn) -> None:
        """`fn(obs_dict) -> array of image_len pixels in [0, 1]` (or None: no frame), called on
        the inference thread (the executor's policy thread once started). None removes it."""
        if fn is None:
            _check(lib.tsk_policy_set_image_callback(self._handle(), ffi.NULL, ffi.NULL))
            self._callback = None
            return
        n_expected = self.image_len

        @ffi.callback("int32_t(void *, const tsk_policy_observation *, float *, size_t)")
        def trampoline(_user, c_obs, pixels, n):
            try:
                o = {"time": c_obs.time, **{name: np.array(list(getattr(c_obs, name))) for name, _ in _OBS_FIELDS}}
                img = fn(o)
                if img is None:
                    return 0
                a = np.ascontiguousarray(img, dtype=np.float32).ravel()
                if a.shape[0] != n or n != n_expected:
                    return 0
                ffi.memmove(pixels, ffi.from_buffer("float[]", a), 4 * n)
                return 1
            except Exception:  # an exception must not cross into the library's thread
                return 0

        _check(lib.tsk_policy_set_image_callback(self._handle(), trampoline, ffi.NULL))
        self._callback = trampoline  # keep the callback alive as long as the policy


class PolicyExecutor:
    """The 1 kHz side of a policy: chunks are checked against the bounds before anything
    follows them, buffered (temporal ensembling, ACT, or replacement), watched (no chunk for
    `stale_periods` periods → hold) and smoothed to a jerk-limited 1 kHz reference.

    `submit` may be called from one other thread while the loop steps; every other method from
    the loop's thread. `step` allocates nothing in the library."""

    def __init__(self, period: float, steps: int, start_pose, t0: float = 0.0, mode: str = "ensemble", **limits):
        cfg = ffi.new("tsk_policy_executor_config *")
        _check(lib.tsk_policy_executor_config_default(float(period), int(steps), cfg))
        if mode not in ("ensemble", "replace"):
            raise ValueError(f"mode must be 'ensemble' or 'replace', got {mode!r}")
        cfg.buffer_mode = constants["TSK_POLICY_ENSEMBLE"] if mode == "ensemble" else constants["TSK_POLICY_REPLACE"]
        for name, value in limits.items():
            if not hasattr(cfg, name) or name in ("period", "steps", "buffer_mode"):
                raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"unknown executor limit '{name}'")
            if name in ("workspace_min", "workspace_max"):
                getattr(cfg, name)[0:3] = [float(v) for v in value]
            else:
                setattr(cfg, name, value)
        pose = np.ascontiguousarray(start_pose, dtype=np.float64).ravel()
        if pose.shape[0] != 7:
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"start_pose: expected 7 values, got {pose.shape[0]}")
        out = ffi.new("tsk_policy_executor **")
        _check(lib.tsk_policy_executor_new(cfg, ffi.from_buffer("double[]", pose), float(t0), out))
        self._h = ffi.gc(out[0], lib.tsk_policy_executor_free)
        self.period, self.steps = float(period), int(steps)
        self._obs = ffi.new("tsk_policy_observation *")
        self._ref = ffi.new("tsk_policy_reference *")
        self._sub = ffi.new("tsk_policy_action *")
        self._policy = None

    def start(self, policy: Policy) -> None:
        """Moves `policy` into the executor's policy thread (the Policy object is then empty)."""
        slot = ffi.new("tsk_policy **", policy._handle())
        _check(lib.tsk_policy_executor_start(self._h, slot))
        ffi.gc(policy._h, None)  # the executor owns and frees it now
        self._policy, policy._h = policy, None  # keeps its image callback alive

    def submit(self, waypoints, observation_time: float, period: float | None = None) -> None:
        """Hands over a chunk from your own policy: (N, 7) absolute waypoints, the first for
        `observation_time + period`."""
        w = np.asarray(waypoints, dtype=np.float64).reshape(-1, 7)
        if not 1 <= w.shape[0] <= POLICY_MAX_STEPS:
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"a chunk has 1..{POLICY_MAX_STEPS} waypoints, got {w.shape[0]}")
        self._fill_chunk(w, observation_time, period)
        _check(lib.tsk_policy_executor_submit(self._h, self._sub))

    def check(self, waypoints, observation_time: float, period: float | None = None) -> None:
        """Raises TeleskillError (TSK_ERR_POLICY_REFUSED, with the reason) when the chunk would
        be refused by the bounds now."""
        w = np.asarray(waypoints, dtype=np.float64).reshape(-1, 7)
        self._fill_chunk(w, observation_time, period)
        _check(lib.tsk_policy_executor_check(self._h, self._sub))

    def _fill_chunk(self, w, observation_time, period):
        c = self._sub
        c.observation_time, c.period, c.len = float(observation_time), float(period or self.period), int(w.shape[0])
        for i, row in enumerate(w):
            c.waypoints[i].position[0:3] = row[:3].tolist()
            c.waypoints[i].orientation[0:4] = row[3:].tolist()

    def step(self, obs, dt: float = 1e-3) -> dict:
        """One tick: the controller target for now (position, orientation w-x-y-z, velocity,
        acceleration, goal_position, status 0 waiting / 1 following / 2 holding)."""
        _fill_observation(self._obs, obs)
        _check(lib.tsk_policy_executor_step(self._h, self._obs, float(dt), self._ref))
        r = self._ref
        return {
            "position": np.array(list(r.position)),
            "orientation": np.array(list(r.orientation)),
            "velocity": np.array(list(r.velocity)),
            "acceleration": np.array(list(r.acceleration)),
            "goal_position": np.array(list(r.goal_position)),
            "status": int(r.status),
        }

    def counters(self) -> dict:
        c = ffi.new("tsk_policy_counters *")
        _check(lib.tsk_policy_executor_get_counters(self._h, c))
        return {name: getattr(c, name) for name in dir(c)}

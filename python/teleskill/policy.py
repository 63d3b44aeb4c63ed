"""Learned policies (thesis Ch. 8): the recorded dataset, loadable with NumPy only.

Dataset layout (`teleskill-dataset/1`, written by the recorder; see rust/teleskill-policy/src/recorder.rs):

    DIR/dataset.json               {"format", "rate_hz", "horizon", "episodes": [...]}
    DIR/episode_000/samples.csv    one row per sample time (t, pose, twist, wrench, joint state,
                                   commanded pose, image file + time, action label a1..aN)
    DIR/episode_000/frames/*.pgm   8-bit single-channel frames named in the `image` column

    import teleskill.policy as tp
    ds = tp.load_dataset("demos")          # {"rate_hz", "horizon", "episodes": [episode dicts]}
    ep = ds["episodes"][0]
    ep["pose"]        # (T, 7) position [m] + quaternion (w, x, y, z)
    ep["actions"]     # (T, N, 7) the commanded poses at the next N sample times
    ep["images"]      # (T, H, W) float32 in [0, 1] (only with load_images=True)

This module's loaders use only the standard library and NumPy (no compiled teleskill library).
"""
import csv
import json
import os

import numpy as np

__all__ = ["DATASET_FORMAT", "load_dataset", "load_episode", "load_pgm"]

DATASET_FORMAT = "teleskill-dataset/1"

_GROUPS = {
    "pose": ("px", "py", "pz", "qw", "qx", "qy", "qz"),
    "twist": ("vx", "vy", "vz", "wx", "wy", "wz"),
    "wrench": ("fx", "fy", "fz", "mx", "my", "mz"),
    "q": tuple(f"q{i}" for i in range(1, 8)),
    "dq": tuple(f"dq{i}" for i in range(1, 8)),
    "command": ("cpx", "cpy", "cpz", "cqw", "cqx", "cqy", "cqz"),
}
_POSE = ("px", "py", "pz", "qw", "qx", "qy", "qz")


def load_pgm(path):
    """A binary (P5, 8-bit) PGM frame as float32 (H, W) in [0, 1]."""
    with open(path, "rb") as f:
        data = f.read()
    fields, pos = [], 0
    while len(fields) < 4:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos)
            continue
        end = pos
        while end < len(data) and not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    if fields[0] != b"P5" or int(fields[3]) != 255:
        raise ValueError(f"{path}: not an 8-bit binary PGM")
    w, h = int(fields[1]), int(fields[2])
    pix = np.frombuffer(data, np.uint8, w * h, pos + 1)
    return pix.reshape(h, w).astype(np.float32) / 255.0


def load_episode(path, horizon=None, load_images=False):
    """One episode directory -> dict of arrays (see the module doc)."""
    with open(os.path.join(path, "samples.csv"), newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty samples.csv")
    header, body = rows[0], rows[1:]
    col = {name: i for i, name in enumerate(header)}
    for name in ("t", "image", "image_t", *_POSE):
        if name not in col:
            raise ValueError(f"{path}: samples.csv lacks column {name}")
    if horizon is None:
        horizon = sum(1 for h in header if h.startswith("a") and h.endswith("_px"))
    num = lambda names: np.array([[float(r[col[n]]) for n in names] for r in body], float).reshape(len(body), len(names))
    ep = {"t": num(("t",))[:, 0], "image_files": [r[col["image"]] for r in body]}
    ep["image_t"] = np.array([float(r[col["image_t"]]) if r[col["image_t"]] else np.nan for r in body])
    for key, names in _GROUPS.items():
        ep[key] = num(names)
    ep["actions"] = np.stack([num(tuple(f"a{i}_{c}" for c in _POSE)) for i in range(1, horizon + 1)], 1) if horizon else np.zeros((len(body), 0, 7))
    if load_images:
        ep["images"] = np.stack([load_pgm(os.path.join(path, p)) for p in ep["image_files"]]) if body and all(ep["image_files"]) else None
    return ep


def load_dataset(path, load_images=False):
    """A dataset directory -> {"rate_hz", "horizon", "episodes": [episode dicts], "names": [...]}."""
    with open(os.path.join(path, "dataset.json")) as f:
        index = json.load(f)
    if index.get("format") != DATASET_FORMAT:
        raise ValueError(f"{path}: format {index.get('format')!r}, expected {DATASET_FORMAT!r}")
    eps = [load_episode(os.path.join(path, e), index["horizon"], load_images) for e in index["episodes"]]
    return {"rate_hz": index["rate_hz"], "horizon": index["horizon"], "episodes": eps, "names": list(index["episodes"])}


# --- the compiled runtime (tsk_policy_*); imported lazily so the loaders above need NumPy only

def _core():
    from . import _core as c
    return c


def _observation(c, obs):
    """A tsk_observation from a dict with keys time, position, orientation[, twist, wrench, q, dq]."""
    o = c.ffi.new("tsk_observation *")
    o.time = float(obs["time"])
    for key, n in (("position", 3), ("orientation", 4), ("twist", 6), ("wrench", 6), ("q", 7), ("dq", 7)):
        v = c._vector(obs.get(key, np.zeros(n)), n, key)
        for i in range(n):
            getattr(o, key)[i] = v[i]
    return o


class Policy:
    """An ONNX policy checked against its spec (tsk_policy_load); run it in a policy thread."""

    def __init__(self, model_path, spec_path):
        c = _core()
        out = c.ffi.new("tsk_policy **")
        c._check(c.lib.tsk_policy_load(str(model_path).encode(), str(spec_path).encode(), out))
        self._h = c.ffi.gc(out[0], c.lib.tsk_policy_free)
        info = c.ffi.new("tsk_policy_info *")
        c._check(c.lib.tsk_policy_info_get(self._h, info))
        self.steps, self.rate_hz, self.image_len = int(info.steps), float(info.rate_hz), int(info.image_len)

    def infer(self, observation, images=None):
        """Observation dict (+ frames in [0, 1], every image input's C·H·W in input order) ->
        (observation_time, period, waypoints (N, 7) = position + quaternion w,x,y,z)."""
        c = _core()
        o = _observation(c, observation)
        img = np.ascontiguousarray(np.zeros(0) if images is None else images, dtype=np.float32).ravel()
        chunk = c.ffi.new("tsk_action_chunk *")
        buf = c.ffi.from_buffer("float[]", img) if img.size else c.ffi.NULL
        c._check(c.lib.tsk_policy_infer(self._h, o, buf, img.size, chunk))
        wp = np.array([[*chunk.waypoints[i].position, *chunk.waypoints[i].orientation] for i in range(chunk.len)])
        return float(chunk.observation_time), float(chunk.period), wp


class PolicyExecutor:
    """The 1 kHz side of a policy (tsk_policy_executor_*): `push` chunks (policy thread), `step`
    each tick (loop thread) -> reference dict. Bounds, N-step buffer, watchdog, target bridge."""

    ENSEMBLE, REPLACE = 0, 1

    def __init__(self, start_position, start_orientation, period=0.05, steps=10, t0=0.0, **overrides):
        c = _core()
        cfg = c.ffi.new("tsk_policy_executor_config *")
        c._check(c.lib.tsk_policy_executor_config_default(float(period), int(steps), cfg))
        for k, v in overrides.items():
            if not hasattr(cfg, k):
                raise TypeError(f"unknown executor option {k}")
            if isinstance(v, (list, tuple, np.ndarray)):
                for i, x in enumerate(v):
                    getattr(cfg, k)[i] = x
            else:
                setattr(cfg, k, v)
        ex = c.ffi.new("tsk_policy_executor **")
        fd = c.ffi.new("tsk_policy_feed **")
        c._check(c.lib.tsk_policy_executor_new(cfg, c._ptr(c._vector(start_position, 3, "start_position")),
                                               c._ptr(c._vector(start_orientation, 4, "start_orientation")), float(t0), ex, fd))
        self._ex = c.ffi.gc(ex[0], c.lib.tsk_policy_executor_free)
        self._feed = c.ffi.gc(fd[0], c.lib.tsk_policy_feed_free)
        self._ref = c.ffi.new("tsk_reference *")
        self._status = c.ffi.new("int32_t *")
        self._chunk = c.ffi.new("tsk_action_chunk *")

    def push(self, observation_time, period, waypoints):
        c = _core()
        w = np.asarray(waypoints, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] != 7 or not 1 <= w.shape[0] <= 64:
            raise c.TeleskillError(int(c.lib.TSK_ERR_SIZE_MISMATCH), f"waypoints: expected (1..64, 7), got {w.shape}")
        ch = self._chunk
        ch.observation_time, ch.period, ch.len = float(observation_time), float(period), w.shape[0]
        for i, row in enumerate(w):
            for k in range(3):
                ch.waypoints[i].position[k] = row[k]
            for k in range(4):
                ch.waypoints[i].orientation[k] = row[3 + k]
        c._check(c.lib.tsk_policy_feed_push(self._feed, ch))

    def step(self, t, dt=1e-3):
        c = _core()
        c._check(c.lib.tsk_policy_executor_step(self._ex, float(t), float(dt), self._ref, self._status))
        r = self._ref
        return {"position": np.array(list(r.position)), "orientation": np.array(list(r.orientation)),
                "velocity": np.array(list(r.velocity)), "acceleration": np.array(list(r.acceleration)),
                "status": int(self._status[0])}

    def counters(self):
        c = _core()
        out = c.ffi.new("tsk_policy_counters *")
        c._check(c.lib.tsk_policy_executor_counters(self._ex, out))
        return {k: int(getattr(out, k)) for k in ("accepted", "rejected_non_finite", "rejected_workspace", "rejected_step",
                                                   "holds", "hold_ticks", "goal_clamped")}


__all__ += ["Policy", "PolicyExecutor"]

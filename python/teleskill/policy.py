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

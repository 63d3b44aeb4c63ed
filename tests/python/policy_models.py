"""Reference policies for the policy-runtime tests, built with the pip `onnx` package.

The architecture is thesis Ch. 8 (Fig. 8.4) at toy size:
  image [1,1,64,64] -> conv(4, 5x5, /2) -> LeakyReLU -> conv(8, 3x3, /2) -> LeakyReLU -> FC -> (mu, logvar)
  force [1,6]       -> FC -> LeakyReLU -> FC -> LeakyReLU -> FC -> (mu, logvar)
  pose  [1,7]       -> FC -> LeakyReLU -> FC -> LeakyReLU -> FC -> (mu, logvar)
  product of experts with a N(0, I) prior (Wu & Goodman 2018): T_i = exp(-logvar_i),
      z = sum(mu_i T_i) / (1 + sum T_i)          (the fused Gaussian's mean; its variance is 1/(1 + sum T_i))
  next-step decoder: z -> FC -> LReLU -> FC -> LReLU -> FC -> [1, D]
  N-step decoder:    z -> FC -> LReLU -> FC -> LReLU -> FC -> reshape [1, N, D]
Inputs are already normalised (teleskill applies the spec's mean/std); D = 6 (delta: dp, rotation vector).

Training (`train`) is the cheapest that fits this architecture in NumPy: encoders and the decoders' hidden
layers keep their random initialisation (a random-feature network), the image and force experts start with
a large variance (uninformative in free space), and the decoders' output layers are fitted in closed form by
ridge regression on the recorded dataset. It is not the thesis' variational training.

Usage: python3 policy_models.py reference OUT | abi-cases OUT | train DATASET OUT | faulty {jump,nan} OUT
"""
import json
import os
import sys

import numpy as np

SLOPE = 0.01  # LeakyReLU
FORMAT = "teleskill-policy-spec/1"


def lrelu(x):
    return np.where(x > 0, x, SLOPE * x)


def init(rng, z=16, h=64, n=10, d=6, img=64, lv_img=2.0, lv_force=2.0, lv_pose=-2.0):
    def fc(i, o, gain=1.0):
        return (rng.standard_normal((o, i)) * gain / np.sqrt(i)).astype(np.float32), (0.1 * rng.standard_normal(o)).astype(np.float32)

    w = {"cfg": dict(z=z, h=h, n=n, d=d, img=img)}
    w["c1"] = ((rng.standard_normal((4, 1, 5, 5)) / 5.0).astype(np.float32), np.zeros(4, np.float32))
    w["c2"] = ((rng.standard_normal((8, 4, 3, 3)) / 6.0).astype(np.float32), np.zeros(8, np.float32))
    flat = 8 * (img // 4) * (img // 4)
    w["img_mu"], w["img_lv"] = fc(flat, z), fc(flat, z, 0.1)
    w["img_lv"] = (w["img_lv"][0], w["img_lv"][1] + lv_img)
    for name, i, lv in (("force", 6, lv_force), ("pose", 7, lv_pose)):
        w[name + "1"], w[name + "2"] = fc(i, h, 2.0), fc(h, h, 1.5)
        w[name + "_mu"], w[name + "_lv"] = fc(h, z, 1.5), fc(h, z, 0.1)
        w[name + "_lv"] = (w[name + "_lv"][0], w[name + "_lv"][1] + lv)
    for name, o in (("next", d), ("nstep", n * d)):
        w[name + "1"], w[name + "2"], w[name + "3"] = fc(z, h, 3.0), fc(h, h, 1.5), fc(h, o, 0.5)
    return w


def conv2d(x, wb, stride, pad):
    wt, b = wb
    x = np.pad(x, ((0, 0), (0, 0), (pad, pad), (pad, pad)))
    bsz, c, hh, ww = x.shape
    o, _, k, _ = wt.shape
    oh, ow = (hh - k) // stride + 1, (ww - k) // stride + 1
    cols = np.empty((bsz, c, k, k, oh, ow), x.dtype)
    for i in range(k):
        for j in range(k):
            cols[:, :, i, j] = x[:, :, i:i + stride * oh:stride, j:j + stride * ow:stride]
    out = np.einsum("bckluv,ockl->bouv", cols, wt)
    return out + b[None, :, None, None]


def encode(w, image, force, pose):
    """NumPy forward of the encoders and fusion: z for a batch (float64)."""
    def gemm(x, wb):
        return x @ wb[0].T.astype(np.float64) + wb[1]

    x = lrelu(conv2d(image.astype(np.float64), w["c1"], 2, 2))
    x = lrelu(conv2d(x, w["c2"], 2, 1)).reshape(image.shape[0], -1)
    experts = [(gemm(x, w["img_mu"]), gemm(x, w["img_lv"]))]
    for name, v in (("force", force), ("pose", pose)):
        hdn = lrelu(gemm(lrelu(gemm(v, w[name + "1"])), w[name + "2"]))
        experts.append((gemm(hdn, w[name + "_mu"]), gemm(hdn, w[name + "_lv"])))
    num = sum(mu * np.exp(-lv) for mu, lv in experts)
    den = 1.0 + sum(np.exp(-lv) for _, lv in experts)
    return num / den


def decoder_features(w, z, name):
    def gemm(x, wb):
        return x @ wb[0].T.astype(np.float64) + wb[1]

    return lrelu(gemm(lrelu(gemm(z, w[name + "1"])), w[name + "2"]))


def build_onnx(w, override_nstep=None):
    """The ONNX graph of `w`. `override_nstep`: a constant [1, N, D] output instead of the decoder (fault models)."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    cfg = w["cfg"]
    z, n, d, img = cfg["z"], cfg["n"], cfg["d"], cfg["img"]
    inits, nodes = [], []

    def const(name, arr):
        inits.append(numpy_helper.from_array(np.asarray(arr, np.float32), name))
        return name

    def gemm(x, wb, out):
        nodes.append(helper.make_node("Gemm", [x, const(out + "_W", wb[0]), const(out + "_b", wb[1])], [out], transB=1))
        return out

    def lr(x, out):
        nodes.append(helper.make_node("LeakyRelu", [x], [out], alpha=SLOPE))
        return out

    nodes.append(helper.make_node("Conv", ["image", const("c1_W", w["c1"][0]), const("c1_b", w["c1"][1])], ["c1"], strides=[2, 2], pads=[2, 2, 2, 2], kernel_shape=[5, 5]))
    lr("c1", "c1a")
    nodes.append(helper.make_node("Conv", ["c1a", const("c2_W", w["c2"][0]), const("c2_b", w["c2"][1])], ["c2"], strides=[2, 2], pads=[1, 1, 1, 1], kernel_shape=[3, 3]))
    lr("c2", "c2a")
    nodes.append(helper.make_node("Flatten", ["c2a"], ["img_flat"], axis=1))
    experts = [(gemm("img_flat", w["img_mu"], "img_mu"), gemm("img_flat", w["img_lv"], "img_lv"))]
    for name in ("force", "pose"):
        h1 = lr(gemm(name, w[name + "1"], name + "_h1"), name + "_a1")
        h2 = lr(gemm(h1, w[name + "2"], name + "_h2"), name + "_a2")
        experts.append((gemm(h2, w[name + "_mu"], name + "_mu"), gemm(h2, w[name + "_lv"], name + "_lv")))
    precs, weighted = [], []
    for k, (mu, lv) in enumerate(experts):
        nodes.append(helper.make_node("Neg", [lv], [f"nlv{k}"]))
        nodes.append(helper.make_node("Exp", [f"nlv{k}"], [f"prec{k}"]))
        nodes.append(helper.make_node("Mul", [mu, f"prec{k}"], [f"wmu{k}"]))
        precs.append(f"prec{k}")
        weighted.append(f"wmu{k}")
    nodes.append(helper.make_node("Sum", weighted, ["poe_num"]))
    nodes.append(helper.make_node("Sum", precs + [const("prior_precision", np.ones((1, z)))], ["poe_den"]))
    nodes.append(helper.make_node("Div", ["poe_num", "poe_den"], ["z"]))
    for name in ("next", "nstep"):
        a1 = lr(gemm("z", w[name + "1"], name + "_h1"), name + "_a1")
        a2 = lr(gemm(a1, w[name + "2"], name + "_h2"), name + "_a2")
        gemm(a2, w[name + "3"], name + "_out")
    nodes.append(helper.make_node("Identity", ["next_out"], ["next_step"]))
    if override_nstep is None:
        nodes.append(helper.make_node("Reshape", ["nstep_out", "nstep_shape"], ["n_step"]))
        inits.append(numpy_helper.from_array(np.array([1, n, d], np.int64), "nstep_shape"))
    else:
        # a fault model: the decoder runs but its output is replaced by a constant (kept data-dependent by +0*x)
        nodes.append(helper.make_node("Reshape", ["nstep_out", "nstep_shape"], ["nstep_r"]))
        inits.append(numpy_helper.from_array(np.array([1, n, d], np.int64), "nstep_shape"))
        nodes.append(helper.make_node("Mul", ["nstep_r", const("zero", np.zeros((1, n, d)))], ["nstep_0"]))
        nodes.append(helper.make_node("Add", ["nstep_0", const("fault", override_nstep)], ["n_step"]))
    graph = helper.make_graph(
        nodes, "teleskill_toy_multimodal_policy",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 1, img, img]),
         helper.make_tensor_value_info("force", TensorProto.FLOAT, [1, 6]),
         helper.make_tensor_value_info("pose", TensorProto.FLOAT, [1, 7])],
        [helper.make_tensor_value_info("n_step", TensorProto.FLOAT, [1, n, d]),
         helper.make_tensor_value_info("next_step", TensorProto.FLOAT, [1, d])],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="teleskill-tests")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def spec_for(w, stats=None):
    cfg = w["cfg"]
    stats = stats or {}
    spec = {
        "format": FORMAT,
        "rate_hz": 20.0,
        "inputs": [
            {"name": "image", "modality": "image", "shape": [1, 1, cfg["img"], cfg["img"]]},
            {"name": "force", "modality": "wrench", "shape": [1, 6]},
            {"name": "pose", "modality": "pose", "shape": [1, 7]},
        ],
        "action": {"output": "n_step", "representation": "delta", "steps": cfg["n"], "shape": [1, cfg["n"], cfg["d"]]},
        "outputs": [{"name": "next_step", "shape": [1, cfg["d"]]}],
    }
    for i, key in enumerate(("image", "force", "pose")):
        if key in stats:
            spec["inputs"][i]["mean"], spec["inputs"][i]["std"] = [float(v) for v in stats[key][0]], [float(v) for v in stats[key][1]]
    if "action" in stats:
        spec["action"]["mean"], spec["action"]["std"] = [float(v) for v in stats["action"][0]], [float(v) for v in stats["action"][1]]
    return spec


def save(model, spec, out):
    import onnx
    os.makedirs(out, exist_ok=True)
    onnx.save(model, os.path.join(out, "model.onnx"))
    with open(os.path.join(out, "spec.json"), "w") as f:
        json.dump(spec, f, indent=1)


def reference(out, cases=3, seed=7):
    """Random-weight reference model + cases (raw inputs, onnxruntime outputs) in cases.json."""
    import onnxruntime as ort
    rng = np.random.default_rng(seed)
    w = init(rng)
    model = build_onnx(w)
    save(model, spec_for(w), out)
    sess = ort.InferenceSession(os.path.join(out, "model.onnx"), providers=["CPUExecutionProvider"])
    rows = []
    for _ in range(cases):
        feeds = {"image": rng.random((1, 1, 64, 64), dtype=np.float32),
                 "force": rng.standard_normal((1, 6)).astype(np.float32),
                 "pose": rng.standard_normal((1, 7)).astype(np.float32)}
        res = sess.run(None, feeds)
        outs = {o.name: r for o, r in zip(sess.get_outputs(), res)}
        rows.append({"inputs": {k: v.ravel().tolist() for k, v in feeds.items()},
                     "outputs": {k: {"shape": list(v.shape), "data": v.ravel().tolist()} for k, v in outs.items()}})
    with open(os.path.join(out, "cases.json"), "w") as f:
        json.dump(rows, f)


def quat_mul(a, b):
    """Hamilton product of (w, x, y, z) quaternions."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def rotvec_to_quat(v):
    """exp of a rotation vector as a (w, x, y, z) quaternion."""
    a = np.linalg.norm(v)
    if a < 1e-12:
        return np.array([1.0, *(0.5 * np.asarray(v))])
    return np.array([np.cos(a / 2), *(np.sin(a / 2) * np.asarray(v) / a)])


def abi_cases(out, cases=3, seed=13):
    """A reference model with normalisation statistics, and for `cases` observations the
    absolute waypoints the runtime must return, computed here from onnxruntime's output:
    normalise the inputs, run, de-normalise, then p_i = p_obs + dp_i, q_i = exp(w_i) * q_obs.
    Written as plain numbers (cases.txt) for the C test: K, N, then per case the pose (7),
    the force (6), the image (4096) and N rows of 7 expected numbers."""
    import onnxruntime as ort
    rng = np.random.default_rng(seed)
    w = init(rng)
    n, d = w["cfg"]["n"], w["cfg"]["d"]
    st = {"image": (np.array([0.4]), np.array([0.3])),
          "force": (rng.standard_normal(6), 0.5 + rng.random(6)),
          "pose": (np.r_[0.4, 0.0, 0.4, 0.0, 1.0, 0.0, 0.0], np.r_[[0.05] * 3, [0.5] * 4]),
          "action": (0.002 * rng.standard_normal(d), np.r_[[0.004] * 3, [0.01] * 3])}
    save(build_onnx(w), spec_for(w, st), out)
    sess = ort.InferenceSession(os.path.join(out, "model.onnx"), providers=["CPUExecutionProvider"])
    lines = [f"{cases} {n}"]
    for _ in range(cases):
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        pose = np.r_[0.4 + 0.05 * rng.standard_normal(3), q]
        force = rng.standard_normal(6) * 3
        image = rng.random(64 * 64).astype(np.float32)
        feeds = {"image": ((image - 0.4) / 0.3).astype(np.float32).reshape(1, 1, 64, 64),
                 "force": ((force - st["force"][0]) / st["force"][1]).astype(np.float32).reshape(1, 6),
                 "pose": ((pose - st["pose"][0]) / st["pose"][1]).astype(np.float32).reshape(1, 7)}
        outs = dict(zip([o.name for o in sess.get_outputs()], sess.run(None, feeds)))
        a = outs["n_step"].reshape(n, d).astype(np.float64) * st["action"][1] + st["action"][0]
        lines.append(" ".join(repr(float(v)) for v in pose))
        lines.append(" ".join(repr(float(v)) for v in force))
        lines.append(" ".join(repr(float(v)) for v in image))
        for i in range(n):
            qi = quat_mul(rotvec_to_quat(a[i, 3:]), pose[3:])
            lines.append(" ".join(repr(float(v)) for v in np.r_[pose[:3] + a[i, :3], qi]))
    with open(os.path.join(out, "cases.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")


def load_pgm(path):
    with open(path, "rb") as f:
        data = f.read()
    parts = data.split(b"\n", 3)
    width, height = (int(v) for v in parts[1].split())
    return np.frombuffer(parts[3], np.uint8, width * height).reshape(height, width).astype(np.float32) / 255.0


def load_episode(path):
    """One episode directory -> dict of NumPy arrays (NumPy + csv only)."""
    import csv
    with open(os.path.join(path, "samples.csv")) as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    cols = {name: [r[i] for r in body] for i, name in enumerate(header)}
    out = {k: np.array(v, float) for k, v in cols.items() if k != "image"}
    out["image"] = cols["image"]
    return out


def rotvec_between(q_from, q_to):
    """Rotation vector of q_to * q_from^-1 (w,x,y,z rows), small-angle-safe."""
    w1, v1 = q_from[:, :1], q_from[:, 1:]
    w2, v2 = q_to[:, :1], q_to[:, 1:]
    # q_to * conj(q_from)
    w = w2 * w1 + np.sum(v2 * v1, axis=1, keepdims=True)
    v = -w2 * v1 + w1 * v2 - np.cross(v2, v1)
    sgn = np.where(w < 0, -1.0, 1.0)
    w, v = w * sgn, v * sgn
    s = np.linalg.norm(v, axis=1, keepdims=True)
    ang = 2 * np.arctan2(s, w)
    return np.where(s > 1e-12, v * ang / np.maximum(s, 1e-300), 2 * v)


def dataset_arrays(dataset):
    with open(os.path.join(dataset, "dataset.json")) as f:
        index = json.load(f)
    n = index["horizon"]
    imgs, forces, poses, labels = [], [], [], []
    for ep in index["episodes"]:
        e = load_episode(os.path.join(dataset, ep))
        pose = np.stack([e[k] for k in ("px", "py", "pz", "qw", "qx", "qy", "qz")], 1)
        force = np.stack([e[k] for k in ("fx", "fy", "fz", "mx", "my", "mz")], 1)
        lab = []
        for i in range(1, n + 1):
            a = np.stack([e[f"a{i}_{k}"] for k in ("px", "py", "pz", "qw", "qx", "qy", "qz")], 1)
            lab.append(np.concatenate([a[:, :3] - pose[:, :3], rotvec_between(pose[:, 3:], a[:, 3:])], 1))
        labels.append(np.stack(lab, 1))
        imgs.append(np.stack([load_pgm(os.path.join(dataset, ep, p)) for p in e["image"]])[:, None])
        forces.append(force)
        poses.append(pose)
    return index, np.concatenate(imgs), np.concatenate(forces), np.concatenate(poses), np.concatenate(labels)


def train(dataset, out, seed=3, ridge=1e-6):
    index, img, force, pose, lab = dataset_arrays(dataset)
    n, d = lab.shape[1], lab.shape[2]
    rng = np.random.default_rng(seed)
    w = init(rng, n=n, d=d, h=256, z=32)

    def stats(x, floor):
        return x.mean(0), np.maximum(x.std(0), floor)

    s_img = (np.array([img.mean()]), np.array([max(img.std(), 1e-3)]))
    s_force = stats(force, 1.0)
    s_pose = stats(pose, np.array([0.01] * 3 + [0.05] * 4))
    flat = lab.reshape(-1, d)
    s_act = stats(flat, 1e-4)
    nz = lambda x, s: (x - s[0]) / s[1]
    z = encode(w, nz(img, s_img), nz(force, s_force), nz(pose, s_pose))
    for name, target in (("next", nz(lab[:, 0], s_act)), ("nstep", nz(lab, s_act).reshape(len(lab), -1))):
        feats = decoder_features(w, z, name)
        a = np.hstack([feats, np.ones((len(feats), 1))])
        sol = np.linalg.solve(a.T @ a + ridge * len(a) * np.eye(a.shape[1]), a.T @ target)
        w[name + "3"] = (sol[:-1].T.astype(np.float32), sol[-1].astype(np.float32))
        fit = a @ sol
        err = np.abs((fit - target) * np.tile(s_act[1], target.shape[1] // d)).max()
        print(f"{name}: {len(a)} samples, max training error {err * 1000:.3f} mm/mrad")
    st = {"image": s_img, "force": s_force, "pose": s_pose, "action": s_act}
    save(build_onnx(w), spec_for(w, st), out)
    np.savez(os.path.join(out, "weights.npz"), **{k: v[0] for k, v in w.items() if k != "cfg"})
    return w, st


def faulty(kind, out, seed=5):
    rng = np.random.default_rng(seed)
    w = init(rng)
    n, d = w["cfg"]["n"], w["cfg"]["d"]
    const = np.zeros((1, n, d), np.float32)
    if kind == "jump":
        const[0, :, 0] = 0.20  # every waypoint 20 cm away along x
    elif kind == "nan":
        const[0, 3, 2] = np.nan
    else:
        raise SystemExit(f"unknown fault {kind}")
    save(build_onnx(w, override_nstep=const), spec_for(w), out)


if __name__ == "__main__":
    cmd = sys.argv[1] if len(sys.argv) > 1 else ""
    if cmd == "reference":
        reference(sys.argv[2])
    elif cmd == "train":
        train(sys.argv[2], sys.argv[3])
    elif cmd == "abi-cases":
        abi_cases(sys.argv[2])
    elif cmd == "faulty":
        faulty(sys.argv[2], sys.argv[3])
    else:
        raise SystemExit(__doc__)

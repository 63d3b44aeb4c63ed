"""The learned-policy runtime through the Python bindings (cffi over the C ABI, tsk_policy_*):
inference equal to onnxruntime on the Chapter 8 toy model, and the closed loop in the built-in
simulator with the policy running in the executor's own thread at 20 Hz (N = 10) — the model
trained in NumPy on demonstrations the recorder wrote, the camera frames rendered by a Python
callback. Faulty chunks (a 20 cm jump, NaN) are refused and a silent policy is held."""
import json
import os
import sys
import time

import numpy as np
import pytest

import teleskill
from conftest import run_teleskill

sys.path.insert(0, os.path.dirname(__file__))
import policy_models  # noqa: E402

Q_READY = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
CAMERA_FIELD = 0.4  # m: the simulated top-view camera's field (rust/teleskill-policy/src/simloop.rs)


def read_cases(path):
    with open(path) as f:
        k, n = (int(v) for v in f.readline().split())
        rows = [np.array(line.split(), float) for line in f]
    cases = []
    for c in range(k):
        base = c * (3 + n)
        cases.append({"pose": rows[base], "force": rows[base + 1], "image": rows[base + 2].astype(np.float32),
                      "want": np.stack(rows[base + 3:base + 3 + n])})
    return cases


def test_inference_equals_onnxruntime(tmp_path):
    policy_models.abi_cases(str(tmp_path), cases=4, seed=21)
    pol = teleskill.Policy(tmp_path / "model.onnx", tmp_path / "spec.json")
    assert (pol.steps, pol.rate_hz, pol.image_len, pol.delta) == (10, 20.0, 4096, True)
    worst = 0.0
    for case in read_cases(tmp_path / "cases.txt"):
        obs = {"time": 3.0, "position": case["pose"][:3], "orientation": case["pose"][3:], "wrench": case["force"]}
        got = pol.infer(obs, image=case["image"])
        assert got.shape == (10, 7)
        want = case["want"]
        worst = max(worst, np.abs(got[:, :3] - want[:, :3]).max())
        sign = np.sign(np.sum(got[:, 3:] * want[:, 3:], axis=1, keepdims=True))
        worst = max(worst, np.abs(got[:, 3:] - sign * want[:, 3:]).max())
    assert worst <= 1e-5, worst
    with pytest.raises(teleskill.TeleskillError) as e:
        pol.infer({"time": 0.0, "position": [0.4, 0, 0.4], "orientation": [1, 0, 0, 0]}, image=np.zeros(10))
    assert e.value.status == teleskill.lib.TSK_ERR_POLICY_INPUT and "image" in str(e.value)
    with pytest.raises(teleskill.TeleskillError) as e:
        teleskill.Policy(tmp_path / "spec.json", tmp_path / "spec.json")
    assert e.value.status == teleskill.lib.TSK_ERR_POLICY_MODEL


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    demos = tmp_path_factory.mktemp("demos")
    run_teleskill("policy", "demo", "--out", demos, "--episodes", "6")
    model = tmp_path_factory.mktemp("model")
    policy_models.train(str(demos), str(model))
    ds = json.loads((demos / "dataset.json").read_text())
    ep0 = np.loadtxt(demos / ds["episodes"][0] / "samples.csv", delimiter=",", skiprows=1, usecols=range(1, 4))
    return model, ep0


def rotation_to_wxyz(r):
    """Shepperd's method: a rotation matrix -> unit quaternion (w, x, y, z)."""
    t = np.trace(r)
    if t > 0:
        s = 2 * np.sqrt(1 + t)
        q = [s / 4, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * np.sqrt(1 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0] * 4
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = s / 4
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


class Loop:
    """The built-in simulated Panda under the default controller, driven by an executor."""

    def __init__(self, executor_factory):
        self.model = teleskill.Model.panda()
        self.sim = teleskill.Simulator(self.model, Q_READY)
        self.ctrl = teleskill.Controller(self.model)
        self.out = self.ctrl.new_output()
        tip = self.sim.tip_pose()
        self.start = np.r_[tip[:3, 3], rotation_to_wxyz(tip[:3, :3])]
        self.centre = self.start[:3].copy()
        self.ex = executor_factory(self.start)

    def observation(self):
        q, dq, t, w = self.sim.state()
        tip = self.sim.tip_pose()
        return {"time": t, "position": tip[:3, 3], "orientation": rotation_to_wxyz(tip[:3, :3]), "wrench": w, "q": q, "dq": dq}

    def tick(self, obs):
        ref = self.ex.step(obs, 1e-3)
        self.ctrl.step(out=self.out, time=obs["time"], q=obs["q"], dq=obs["dq"], wrench_ext=obs["wrench"],
                       target_position=ref["position"], target_orientation=ref["orientation"],
                       target_velocity=ref["velocity"], target_acceleration=ref["acceleration"], target_time=obs["time"])
        self.sim.step(self.out.tau)
        return ref


def render(centre, position):
    """The simulated camera frame (64×64, a Gaussian spot at the tip; same model as the
    recorder's renderer, written independently here)."""
    n = 64
    px = (position[0] - centre[0]) / CAMERA_FIELD * n + n / 2
    py = (position[1] - centre[1]) / CAMERA_FIELD * n + n / 2
    c, r = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    img = np.exp(-((c - px) ** 2 + (r - py) ** 2) / 8.0)
    return (np.round(img * 255) / 255).astype(np.float32)


def test_closed_loop_policy_thread_in_the_simulator(trained):
    model_dir, demo = trained
    pol = teleskill.Policy(model_dir / "model.onnx", model_dir / "spec.json")
    loop = Loop(lambda start: teleskill.PolicyExecutor(pol.period, pol.steps, start))
    assert np.linalg.norm(loop.start[:3] - demo[0]) < 1e-3  # same start as the demonstration
    centre = loop.centre
    pol.set_image_source(lambda o: render(centre, o["position"]))
    loop.ex.start(pol)
    path, rate_flags = [], 0
    handed = 0
    for k in range(7000):
        obs = loop.observation()
        loop.tick(obs)
        c = loop.ex.counters()
        if c["observations"] > handed:  # lock-step: wait (wall clock) for the answer, as a fast policy would give
            handed = c["observations"]
            deadline = time.time() + 5.0
            while loop.ex.counters()["answered"] < handed and time.time() < deadline:
                time.sleep(0.0005)
        rate_flags |= loop.out.safety_flags
        if k % 10 == 0:
            path.append(obs["position"].copy())
    path = np.array(path)
    c = loop.ex.counters()
    print({k: c[k] for k in ("observations", "answered", "published", "accepted", "rejected_step", "holds", "policy_errors")})
    u = np.linspace(0, 1, 21)[:-1][None, :, None]
    dense = np.vstack([(demo[:-1, None] * (1 - u) + demo[1:, None] * u).reshape(-1, 3), demo[-1:]])
    d = np.min(np.linalg.norm(path[:, None, :] - dense[None, :, :], axis=2), axis=1)
    end = np.linalg.norm(path[-1] - demo[-1])
    print(f"Python closed loop: path error max {d.max() * 1e3:.2f} mm, final {end * 1e3:.2f} mm")
    assert np.linalg.norm(path[-1] - path[0]) > 0.1  # the task really happened
    assert d.max() < 5e-3 and end < 5e-3, (d.max(), end)
    assert c["policy_errors"] == 0 and c["answered"] == c["observations"] >= 139
    assert c["accepted"] >= 130 and c["rejected_step"] == 0 and c["holds"] == 0
    assert rate_flags & teleskill.constants.get("TSK_SAFETY_RATE_LIMITED", 0) == 0
    assert loop.ctrl.counters()["rate_limited"] == 0


def test_faulty_chunks_are_refused_and_a_silent_policy_is_held():
    loop = Loop(lambda start: teleskill.PolicyExecutor(0.05, 10, start))
    start = loop.start
    moved = 0.0
    for k in range(1500):
        obs = loop.observation()
        t = obs["time"]
        if k % 50 == 0 and k < 1000:
            chunk = np.tile(start, (10, 1))
            if (k // 50) % 2 == 0:
                chunk[:, 0] += 0.20  # a 20 cm jump
            else:
                chunk[3, 2] = np.nan
            with pytest.raises(teleskill.TeleskillError) as e:
                loop.ex.check(chunk, t)
            assert e.value.status == teleskill.lib.TSK_ERR_POLICY_REFUSED
            loop.ex.submit(chunk, t)
        ref = loop.tick(obs)
        moved = max(moved, np.linalg.norm(obs["position"] - start[:3]))
        assert np.isfinite(ref["position"]).all()
    c = loop.ex.counters()
    assert c["rejected_step"] == 10 and c["rejected_non_finite"] == 10 and c["accepted"] == 0
    assert moved < 1e-3, moved  # never moved towards a fault
    # a good policy that then goes silent: followed, then held after 3 periods without a jump
    t0 = loop.observation()["time"]
    here = loop.observation()["position"]
    for j in range(4):
        chunk = np.tile(np.r_[here, start[3:]], (10, 1))
        chunk[:, 0] += 0.002 * (np.arange(10) + 1 + 10 * j) / 10
        loop.ex.submit(chunk, t0 + 0.05 * j)
        for _ in range(50):
            ref = loop.tick(loop.observation())
    assert ref["status"] == teleskill.constants["TSK_POLICY_FOLLOWING"]
    last = ref["position"].copy()
    biggest = 0.0
    for _ in range(600):
        ref = loop.tick(loop.observation())
        biggest = max(biggest, np.linalg.norm(ref["position"] - last))
        last = ref["position"].copy()
    c = loop.ex.counters()
    assert ref["status"] == teleskill.constants["TSK_POLICY_HOLDING"] and c["holds"] == 1
    assert biggest < 1e-4  # < 0.1 m/s: no jump when the hold starts
    with pytest.raises(teleskill.TeleskillError):
        teleskill.PolicyExecutor(0.05, 10, start, max_step=-1.0)
    with pytest.raises(teleskill.TeleskillError):
        teleskill.PolicyExecutor(0.05, 10, start, no_such_limit=1.0)

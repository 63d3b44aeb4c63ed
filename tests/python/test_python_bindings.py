"""Python bindings (cffi over the C ABI, `pip install ./python`): the same dynamics case as
Pinocchio from Python, NumPy in and out, and clear exceptions for bad input."""
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

import teleskill
from conftest import PANDA_FINGER_LOCKS, REPO


@pytest.fixture(scope="module")
def pin_panda(panda_urdf):
    full = pin.buildModelFromUrdf(str(panda_urdf))
    locked = [full.getJointId("panda_finger_joint1"), full.getJointId("panda_finger_joint2")]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    return model, model.createData(), model.getFrameId("panda_link8")


@pytest.mark.parametrize("source", ["builtin", "urdf"])
def test_dynamics_match_pinocchio(source, panda_urdf, pin_panda):
    model = teleskill.Model.panda() if source == "builtin" else teleskill.Model.from_urdf(
        panda_urdf, "panda_link8", {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0})
    dyn = teleskill.Dynamics(model)
    pm, pd, fid = pin_panda
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(pm.lowerPositionLimit, pm.upperPositionLimit)
        dq = rng.uniform(-1, 1, 7)
        dyn.pipeline(q, dq)
        M = pin.crba(pm, pd, q)
        M = np.triu(M) + np.triu(M, 1).T
        g = pin.computeGeneralizedGravity(pm, pd, q)
        c = pin.nonLinearEffects(pm, pd, q, dq) - g
        J = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL_WORLD_ALIGNED)
        assert np.max(np.abs(dyn.mass_matrix - M)) <= 1e-12
        assert np.max(np.abs(dyn.gravity - g)) <= 1e-12
        assert np.max(np.abs(dyn.coriolis - c)) <= 1e-12
        assert np.max(np.abs(dyn.jacobian - J)) <= 1e-12
        J_local = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL)
        assert np.max(np.abs(dyn.jacobian_ee - J_local)) <= 1e-12
        lam = np.linalg.inv(J @ np.linalg.solve(M, J.T))
        assert np.max(np.abs(dyn.task_inertia - lam)) / max(1.0, np.max(np.abs(lam))) <= 1e-9
        tau = dyn.inverse_dynamics(q, dq, np.ones(7))
        assert np.max(np.abs(tau - pin.rnea(pm, pd, q, dq, np.ones(7)))) <= 1e-12


def test_bad_inputs_raise_clear_errors(tmp_path):
    dyn = teleskill.Dynamics(teleskill.Model.panda())
    with pytest.raises(teleskill.TeleskillError, match="expected 7 values"):
        dyn.pipeline(np.zeros(6), np.zeros(7))
    q = np.zeros(7)
    q[2] = np.nan
    with pytest.raises(teleskill.TeleskillError, match="NaN") as e:
        dyn.pipeline(q, np.zeros(7))
    assert e.value.status == teleskill.lib.TSK_ERR_NON_FINITE
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/><joint name='j' type='fixed'><parent link='a'/><child link='zz'/></joint></robot>")
    with pytest.raises(teleskill.TeleskillError, match="child link 'zz' does not exist"):
        teleskill.Model.from_urdf(bad, "a")
    with pytest.raises(teleskill.TeleskillError, match="cannot read"):
        teleskill.Model.from_urdf(tmp_path / "missing.urdf", "a")
    with pytest.raises(teleskill.TeleskillError, match="negative mass"):
        teleskill.Model.panda().set_load(-1.0, [0, 0, 0], np.eye(3) * 1e-3)


def test_load_set_and_cleared(pin_panda):
    model = teleskill.Model.panda()
    dyn = teleskill.Dynamics(model)
    q = np.array([0.1, -0.3, 0.2, -2.0, 0.1, 1.8, 0.5])
    dyn.pipeline(q, np.zeros(7))
    g0 = dyn.gravity
    model.set_load(0.5, [0.0, 0.0, 0.1], np.eye(3) * 1e-4)
    dyn.pipeline(q, np.zeros(7))
    assert np.max(np.abs(dyn.gravity - g0)) > 0.5
    model.set_load(0.0, [0, 0, 0], np.zeros((3, 3)))
    dyn.pipeline(q, np.zeros(7))
    assert np.array_equal(dyn.gravity, g0)


def _printed_vector(out: str, label: str) -> np.ndarray:
    line = next(ln for ln in out.splitlines() if ln.startswith(label))
    return np.array([float(x) for x in line[len(label):].strip(" []").split()])


def test_python_example_runs(pin_panda):
    """The example's printed g(q) and flange position equal Pinocchio's at the example's pose
    (to the 4 printed decimals), not numbers copied from teleskill's own output."""
    out = subprocess.run([sys.executable, str(REPO / "python" / "examples" / "01_dynamics.py")],
                         capture_output=True, text=True, check=True).stdout
    pm, pd, fid = pin_panda
    q = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
    g = pin.computeGeneralizedGravity(pm, pd, q)
    pin.framesForwardKinematics(pm, pd, q)
    p = pd.oMf[fid].translation
    printed_g = _printed_vector(out, "g(q):")
    printed_p = _printed_vector(out, "flange position:")
    assert printed_g.shape == (7,) and printed_p.shape == (3,)
    assert np.max(np.abs(printed_g - g)) <= 0.6e-4, (printed_g, g)
    assert np.max(np.abs(printed_p - p)) <= 0.6e-4, (printed_p, p)


def test_controller_and_simulator_from_python():
    out = subprocess.run([sys.executable, str(REPO / "python" / "examples" / "02_impedance.py")],
                         capture_output=True, text=True, check=True).stdout
    assert out.startswith("moved 0.1000 m along x"), out
    model = teleskill.Model.panda()
    ctrl = teleskill.Controller(model)
    q = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
    q_bad = q.copy()
    q_bad[1] = np.nan
    res = ctrl.step(q=q_bad, dq=np.zeros(7))
    assert res["status"] == 4 and np.all(np.isfinite(res["tau"]))
    with pytest.raises(teleskill.TeleskillError, match="expected 7 values"):
        ctrl.step(q=np.zeros(6))
    with pytest.raises(teleskill.TeleskillError, match="invalid controller configuration"):
        ctrl.set_stiffness([1, 1, -1, 1, 1, 1])


def test_homography_matches_opencv():
    cv2 = pytest.importorskip("cv2")
    rng = np.random.default_rng(3)
    for _ in range(5):
        # markers at the corners of a 500 px square, seen by a tilted camera (convex quads)
        src = (np.array([[0, 0], [500, 0], [500, 500], [0, 500]]) + rng.uniform(-40, 40, (4, 2))).astype(np.float32).astype(np.float64)
        dst = (np.array([[0, 0], [0.125, 0], [0.125, 0.125], [0, 0.125]]) + rng.uniform(-0.01, 0.01, (4, 2))).astype(np.float32).astype(np.float64)
        ours = teleskill.homography(src, dst)
        ref, _ = cv2.findHomography(src, dst, 0)
        assert np.max(np.abs(ours - ref)) / np.max(np.abs(ref)) <= 1e-9
    with pytest.raises(teleskill.TeleskillError, match="degenerate"):
        teleskill.homography([[0, 0], [1, 1], [2, 2], [3, 3]], [[0, 0], [1, 0], [1, 1], [0, 1]])


def test_ft_filter_from_python():
    f = teleskill.FtFilter(1e-3, [1e-4] * 6, [1e-2] * 6, gate=30.0)
    truth = np.array([2.0, -1.0, 5.0, 0.1, 0.0, -0.2])
    rng = np.random.default_rng(0)
    for _ in range(2000):
        est, st = f.step(truth + rng.normal(0, 0.1, 6))
    assert np.max(np.abs(est - truth)) < 0.05
    kept, st = f.step([np.nan] * 6)
    assert st == 1 and np.array_equal(kept, est)
    _, st = f.step(truth + 100.0)
    assert st == 2


def test_skill_rollout_through_the_abi_matches_the_cli(tmp_path):
    """A skill fitted by the CLI, rolled out through the C ABI from Python, equals the CLI's rollout."""
    from conftest import run_teleskill
    t = np.linspace(0.0, 2.0, 2001)
    s = t / 2.0
    mj = s**3 * (10 - 15 * s + 6 * s * s)
    x = np.stack([0.4 + 0.2 * mj, -0.1 + 0.1 * mj, 0.3 + 0.05 * np.sin(np.pi * s)], axis=1)
    ang = 0.8 * mj
    quat = np.stack([np.cos(ang / 2), np.zeros_like(ang), np.zeros_like(ang), np.sin(ang / 2)], axis=1)
    demo = tmp_path / "demo.csv"
    with demo.open("w") as f:
        f.write("t,x,y,z,qw,qx,qy,qz\n")
        for row in np.column_stack([t, x, quat]):
            f.write(",".join(f"{v:.17g}" for v in row) + "\n")
    skill_path = tmp_path / "skill.json"
    run_teleskill("dmp", "fit", "--demo", demo, "--out", skill_path)
    start = np.concatenate([x[0], quat[0]])
    goal = np.concatenate([x[-1] + [0.05, 0.0, -0.02], quat[-1]])
    traj = tmp_path / "traj.csv"
    run_teleskill("dmp", "rollout", "--skill", skill_path, "--start", ",".join(map(str, start)),
                  "--goal", ",".join(map(str, goal)), "--dt", "0.001", "--duration", "2.0", "--out", traj)
    cli = np.loadtxt(traj, delimiter=",", skiprows=1)
    ours = teleskill.Skill(skill_path).rollout(start, goal, dt=1e-3, duration=2.0)
    # the CLI's first row is the start pose; the ABI returns the poses after each step, by
    # default over the whole duration like the CLI
    assert ours.shape == (len(cli) - 1, 7)
    assert np.array_equal(teleskill.Skill(skill_path).rollout(start, goal), ours)  # the demo's duration is 2 s too
    assert np.max(np.abs(ours[:, :3] - cli[1:, 1:4])) < 1e-9
    assert np.max(np.abs(np.abs(np.sum(ours[:, 3:] * cli[1:, 4:8], axis=1)) - 1.0)) < 1e-9
    assert np.linalg.norm(ours[-1, :3] - goal[:3]) < 1e-3
    # learning through the ABI from the same samples gives the same skill as the CLI's fit
    fitted = teleskill.Skill.fit(np.column_stack([t, x, quat]), name="abi")
    again = fitted.rollout(start, goal, dt=1e-3, duration=2.0, steps=len(cli) - 1)
    assert np.max(np.abs(again - ours)) < 1e-12
    fitted.save(tmp_path / "abi_skill.json")
    reloaded = teleskill.Skill(tmp_path / "abi_skill.json").rollout(start, goal, dt=1e-3, duration=2.0, steps=100)
    assert np.array_equal(reloaded, again[:100])
    bad_demo = np.column_stack([t, x, quat])
    bad_demo[10, 0] = bad_demo[9, 0]  # non-monotonic time
    with pytest.raises(teleskill.TeleskillError, match="invalid skill parameter or demonstration: invalid demonstration"):
        teleskill.Skill.fit(bad_demo)
    bad = tmp_path / "bad.json"
    bad.write_text(skill_path.read_text()[:100])
    with pytest.raises(teleskill.TeleskillError, match="skill file"):
        teleskill.Skill(bad)


def test_frames_limits_metrics_and_urdf_string_match_pinocchio(panda_urdf, pin_panda):
    """Model/dynamics calls beyond the pipeline: a frame's pose by name, FK alone, position
    limits, singularity measures (numpy SVD), a URDF read from a string, and the hand payload
    moved to `set_end_effector` against Pinocchio with the same inertia appended."""
    text = panda_urdf.read_text()
    locks = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    model = teleskill.Model.from_urdf_string(text, "panda_link8", locks)
    dyn = teleskill.Dynamics(model)
    pm, pd, fid = pin_panda
    lo, hi = model.position_limits()
    np.testing.assert_array_equal(lo, pm.lowerPositionLimit)
    np.testing.assert_array_equal(hi, pm.upperPositionLimit)
    q = np.array([0.3, -0.5, 0.2, -2.1, 0.4, 1.7, -0.6])
    tip = dyn.forward_kinematics(q)
    pin.framesForwardKinematics(pm, pd, q)
    assert np.max(np.abs(tip - pd.oMf[fid].homogeneous)) <= 1e-12
    link4 = pm.getFrameId("panda_link4")
    assert np.max(np.abs(dyn.frame_pose("panda_link4") - pd.oMf[link4].homogeneous)) <= 1e-12
    assert np.array_equal(dyn.frame_pose(model.frame_index("panda_link4")), dyn.frame_pose("panda_link4"))
    with pytest.raises(teleskill.TeleskillError):
        model.frame_index("no_such_link")
    dyn.pipeline(q, np.zeros(7))
    J, M = dyn.jacobian, dyn.mass_matrix
    s = np.linalg.svd(J, compute_uv=False)
    met = dyn.singularity_metrics()
    assert abs(met["sigma_min_jacobian"] - s[-1]) <= 1e-12 * s[0]
    assert abs(met["manipulability"] - np.prod(s)) <= 1e-12 * np.prod(s)
    w = np.linalg.eigvalsh(J @ np.linalg.solve(M, J.T))
    assert abs(met["condition_task_inverse"] / (w[-1] / w[0]) - 1.0) <= 1e-9

    # a 0.8 kg tool 5 cm along the flange z with its own inertia: compare with Pinocchio
    mass, com, inertia = 0.8, np.array([0.01, 0.0, 0.05]), np.diag([2e-3, 3e-3, 1e-3])
    model.set_end_effector(mass, com, inertia)
    dyn.pipeline(q, np.zeros(7))
    pm2 = pin.Model(pm)
    frame = pm2.frames[fid]
    pm2.inertias[frame.parentJoint] += frame.placement.act(pin.Inertia(mass, com, inertia))
    pd2 = pm2.createData()
    assert np.max(np.abs(dyn.gravity - pin.computeGeneralizedGravity(pm2, pd2, q))) <= 1e-12
    M2 = pin.crba(pm2, pd2, q)
    assert np.max(np.abs(dyn.mass_matrix - (np.triu(M2) + np.triu(M2, 1).T))) <= 1e-12
    model.set_end_effector(0.0, [0, 0, 0], np.zeros((3, 3)))
    dyn.pipeline(q, np.zeros(7))
    assert np.max(np.abs(dyn.gravity - pin.computeGeneralizedGravity(pm, pd, q))) <= 1e-12


def test_only_what_the_last_call_computed_is_readable():
    """A workspace never hands out a mix of old and new values: after inverse dynamics only τ
    and the poses are readable; a call rejected for its arguments wrote nothing, so the earlier
    results stay readable and unchanged."""
    dyn = teleskill.Dynamics(teleskill.Model.panda())
    q = np.array([0.1, -0.3, 0.2, -2.0, 0.1, 1.8, 0.5])
    with pytest.raises(teleskill.TeleskillError, match="not computed"):
        dyn.mass_matrix
    dyn.pipeline(q, np.zeros(7))
    assert dyn.mass_matrix.shape == (7, 7)
    dyn.inverse_dynamics(q, np.zeros(7), np.zeros(7))
    with pytest.raises(teleskill.TeleskillError, match="not computed"):
        dyn.mass_matrix
    bad = q.copy()
    bad[0] = np.nan
    pose = dyn.tip_pose
    with pytest.raises(teleskill.TeleskillError):
        dyn.pipeline(bad, np.zeros(7))
    assert np.array_equal(dyn.tip_pose, pose)
    with pytest.raises(teleskill.TeleskillError, match="not computed"):
        dyn.mass_matrix


def test_dynamics_names_discoverable_and_errors_clear():
    """Quantities readable by name are listed by dir(); an unknown name raises an error naming the
    known ones; a call rejected for its arguments leaves the earlier results readable (it wrote
    nothing), and they still equal the values of the last successful call."""
    model = teleskill.Model.panda()
    dyn = teleskill.Dynamics(model)
    names = set(dir(dyn))
    for q in ("mass_matrix", "gravity_torque", "coriolis_torque", "jacobian_base", "jacobian_ee", "jdot_qdot",
              "task_inertia", "jbar", "nullspace_t", "task_coriolis", "task_gravity", "o_t_tip", "tau"):
        assert q in names and q in dyn.quantities
    with pytest.raises(teleskill.TeleskillError, match="unknown dynamics quantity 'Lambda'.*task_inertia"):
        dyn.get("Lambda")
    with pytest.raises(AttributeError, match="no attribute 'Lambda'.*task_inertia"):
        dyn.Lambda  # noqa: B018
    q = np.array([0.1, -0.3, 0.2, -2.0, 0.1, 1.8, 0.5])
    dyn.pipeline(q, np.zeros(7))
    lam = dyn.task_inertia
    assert np.array_equal(dyn.gravity, dyn.gravity_torque)  # the legacy alias reads the same quantity
    bad = q.copy()
    bad[2] = np.nan
    with pytest.raises(teleskill.TeleskillError, match="NaN or infinity"):
        dyn.pipeline(bad, np.zeros(7))
    with pytest.raises(teleskill.TeleskillError):
        dyn.pipeline(q[:6], np.zeros(7))
    assert np.array_equal(dyn.task_inertia, lam)


def test_controller_reusable_output_equals_the_dict_path():
    """`step(out=o)` fills one ControlOutput in place (the same array objects every step, views
    onto the C struct) with exactly the values the dict path returns for the same inputs; list
    inputs, float32 and strided arrays take the general conversion and give the same result."""
    model = teleskill.Model.panda()
    a, b = teleskill.Controller(model), teleskill.Controller(model)
    o = b.new_output()
    assert "tau" in dir(o) and set(o.keys()) == set(a.step(q=np.zeros(7) + 0.1, dq=np.zeros(7)))
    a2 = teleskill.Controller(model)
    q0 = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
    tau_obj = o.tau
    rng = np.random.default_rng(1)
    for k in range(50):
        q = q0 + 0.01 * rng.normal(size=7)
        dq = 0.1 * rng.normal(size=7)
        w = rng.normal(size=6)
        tgt = np.array([0.3, 0.05 * np.sin(k / 10), 0.5])
        kw = dict(time=k * 1e-3, q=q, dq=dq, wrench_ext=w, target_position=tgt, target_time=k * 1e-3)
        ref = a2.step(**kw)
        mixed = dict(kw, q=list(q), dq=np.repeat(dq, 2)[::2], wrench_ext=np.repeat(w, 2)[::2])
        got = b.step(out=o, **mixed if k % 2 else kw)
        assert got is o and o.tau is tau_obj
        for name in ref:
            assert np.array_equal(np.asarray(ref[name]), np.asarray(o[name])), (k, name)
    snap = o.to_dict()
    b.step(out=o, time=1.0, q=q0, dq=np.zeros(7))
    assert not np.array_equal(snap["tau"], o.tau)  # the snapshot is a copy, the view moved on
    with pytest.raises(ValueError):
        o.tau[0] = 1.0  # read-only views
    with pytest.raises(AttributeError, match="no field 'torque'.*tau"):
        o.torque  # noqa: B018
    with pytest.raises(teleskill.TeleskillError, match="unknown input field 'qd'"):
        b.step(out=o, qd=np.zeros(7))
    with pytest.raises(teleskill.TeleskillError, match="expected 7 values"):
        b.step(out=o, q=np.zeros(6))
    with pytest.raises(teleskill.TeleskillError, match="out must be a ControlOutput"):
        b.step(out={}, q=q0)


def test_failed_save_says_written_not_read(tmp_path):
    """A save into a directory that does not exist reports a write failure with the path."""
    demo = np.column_stack([np.linspace(0, 1, 50), np.linspace(0.3, 0.5, 50), np.zeros(50), np.full(50, 0.4),
                            np.ones(50), np.zeros(50), np.zeros(50), np.zeros(50)])
    skill = teleskill.Skill.fit(demo)
    target = tmp_path / "no_such_dir" / "skill.json"
    with pytest.raises(teleskill.TeleskillError) as e:
        skill.save(target)
    text = str(e.value)
    assert "read or written" in text and "could not be read\n" not in text, text

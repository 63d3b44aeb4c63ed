"""Dynamics of the Panda against Pinocchio (pip `pin`) on example-robot-data's URDF.

Pinocchio's model: the full URDF (arm + hand + two prismatic fingers) reduced with the finger
joints locked at 0 (buildReducedModel keeps their inertia), flange frame panda_link8. teleskill
is run twice: from the same URDF with the fingers locked, and as the built-in Panda.
"""
import numpy as np
import pinocchio as pin
import pytest

from conftest import PANDA_FINGER_LOCKS, teleskill_dynamics

N_RANDOM = 60
READY = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
# An exactly singular in-limit pose (found by maximising cond(J M⁻¹ Jᵀ) within the limits: ≈1e20)
# and a well-conditioned one; near-singular cases lie on the segment between them.
SINGULAR = np.array([0.5207, 0.0, 0.5796, -2.7599, -0.7272, 3.2584, -1.755])


@pytest.fixture(scope="module")
def pin_model(panda_urdf):
    full = pin.buildModelFromUrdf(str(panda_urdf))
    locked = [full.getJointId("panda_finger_joint1"), full.getJointId("panda_finger_joint2")]
    model = pin.buildReducedModel(full, locked, pin.neutral(full))
    return model, model.createData(), model.getFrameId("panda_link8")


def pin_reference(pin_model, q, dq):
    model, data, fid = pin_model
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(model, data, q)
    c = pin.nonLinearEffects(model, data, q, dq) - g
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    J_local = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
    T = data.oMf[fid].homogeneous.copy()
    pin.forwardKinematics(model, data, q, dq, np.zeros_like(dq))
    pin.updateFramePlacements(model, data)
    acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    jdot_qdot = np.concatenate([acc.linear, acc.angular])
    A = J @ np.linalg.solve(M, J.T)
    Lam = np.linalg.inv(A)
    Jbar = np.linalg.solve(M, J.T) @ Lam
    Nt = np.eye(len(q)) - J.T @ Jbar.T
    mu = Jbar.T @ c - Lam @ jdot_qdot
    p = Jbar.T @ g
    return dict(mass_matrix=M, gravity_torque=g, coriolis_torque=c, jacobian_base=J, jacobian_ee=J_local, o_t_tip=T, jdot_qdot=jdot_qdot, task_inertia=Lam, jbar=Jbar, nullspace_t=Nt,
                task_coriolis=mu, task_gravity=p, cond=np.linalg.cond(A))


def make_cases(pin_model):
    model = pin_model[0]
    rng = np.random.default_rng(20261212)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    cases = [(READY, np.zeros(7))]
    for _ in range(N_RANDOM):
        cases.append((rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, 7)))
    # near-singular: q2 ≈ 0 with a bent elbow (joints 1 and 3 aligned), and poses approaching SINGULAR
    for q4 in (-0.4, -1.2, -2.5):
        cases.append((np.array([0.2, 1e-6, -0.3, q4, 0.1, 1.2, 0.4]), rng.uniform(-1, 1, 7)))
    for t in (1e-2, 3e-3, 1e-3):
        cases.append((SINGULAR + t * (READY - SINGULAR), rng.uniform(-1, 1, 7)))
    return cases


@pytest.fixture(scope="module")
def cases(pin_model):
    return make_cases(pin_model)


@pytest.fixture(scope="module")
def refs(pin_model, cases):
    return [pin_reference(pin_model, q, dq) for q, dq in cases]


@pytest.fixture(scope="module")
def urdf_out(panda_urdf, cases, workdir):
    return teleskill_dynamics(["--urdf", panda_urdf, "--tip", "panda_link8", *PANDA_FINGER_LOCKS], cases, workdir, "pin_urdf")


@pytest.fixture(scope="module")
def builtin_out(cases, workdir):
    return teleskill_dynamics(["--builtin", "panda"], cases, workdir, "pin_builtin")


def max_abs(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


@pytest.mark.parametrize("which", ["urdf", "builtin"])
def test_matches_pinocchio(which, urdf_out, builtin_out, refs, cases):
    out = urdf_out if which == "urdf" else builtin_out
    assert len(out) == len(refs) >= 50
    worst = {}
    for i, (o, r) in enumerate(zip(out, refs)):
        assert not o["damped"], f"case {i}: damping unexpectedly active (cond {r['cond']:.3g})"
        for key in ("mass_matrix", "gravity_torque", "coriolis_torque", "jacobian_base", "jacobian_ee", "o_t_tip", "jdot_qdot"):
            err = max_abs(o[key], r[key])
            worst[key] = max(worst.get(key, 0.0), err)
            tol = 1e-12 if key != "jdot_qdot" else 1e-11
            assert err <= tol, f"case {i} {key}: |Δ| = {err:.3g}"
        for key in ("task_inertia", "jbar", "task_coriolis", "task_gravity"):
            rel = max_abs(o[key], r[key]) / max(1.0, float(np.max(np.abs(r[key]))))
            worst[key] = max(worst.get(key, 0.0), rel)
            assert rel <= 1e-9, f"case {i} {key}: relative |Δ| = {rel:.3g} (cond {r['cond']:.3g})"
        sv = np.linalg.svd(r["jacobian_base"], compute_uv=False)
        assert abs(o["sigma_min_jacobian"] - sv.min()) <= 1e-9 * sv.max(), f"case {i} sigma_min"
        assert abs(o["manipulability"] - np.prod(sv)) <= 1e-12 + 1e-7 * np.prod(sv), f"case {i} manipulability"
        assert abs(o["condition_task_inverse"] / r["cond"] - 1) <= 1e-5, f"case {i} cond"
        err = max_abs(o["nullspace_t"], r["nullspace_t"])
        worst["nullspace_t"] = max(worst.get("nullspace_t", 0.0), err)
        assert err <= 1e-8, f"case {i} Nt: |Δ| = {err:.3g}"
    print(f"\n{which}: worst errors vs Pinocchio: " + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))


def test_near_singular_cases_are_near_singular(refs):
    conds = [r["cond"] for r in refs[-6:]]
    assert max(conds) > 1e6, conds


def test_builtin_equals_urdf(urdf_out, builtin_out):
    for o, b in zip(urdf_out, builtin_out):
        for key in ("mass_matrix", "gravity_torque", "coriolis_torque", "jacobian_base", "o_t_tip", "jdot_qdot"):
            assert max_abs(o[key], b[key]) <= 1e-12, key
        for key in ("task_inertia", "jbar", "nullspace_t"):
            assert max_abs(o[key], b[key]) / max(1.0, float(np.max(np.abs(o[key])))) <= 1e-9, key


def test_singular_pose_is_damped_and_finite(workdir, pin_model):
    out = teleskill_dynamics(["--builtin", "panda"], [(SINGULAR, np.zeros(7))], workdir, "singular")[0]
    ref = pin_reference(pin_model, SINGULAR, np.zeros(7))
    assert ref["cond"] > 1e10
    assert out["damped"] is True and out["damping"] > 0
    for key in ("task_inertia", "jbar", "nullspace_t", "task_coriolis", "task_gravity"):
        assert np.all(np.isfinite(out[key])), key
    # damping bounds the effective inertia by about 1/threshold (1e7)
    assert np.max(np.abs(out["task_inertia"])) < 2e7
    # away from the singular direction Λ still maps like the exact one: J·J̄ stays a projector-like
    # matrix with eigenvalues in [0, 1]
    JJbar = out["jacobian_base"] @ out["jbar"]
    eig = np.linalg.eigvals(JJbar).real
    assert eig.min() > -1e-9 and eig.max() < 1 + 1e-9
    assert out["sigma_min_jacobian"] < 1e-4


def test_damping_is_continuous(workdir):
    """Λ along a path into the singular pose changes smoothly: no jump when damping switches on."""
    ts = np.geomspace(1e-2, 1e-7, 80)
    qs = [SINGULAR + t * (READY - SINGULAR) for t in ts]
    out = teleskill_dynamics(["--builtin", "panda"], [(q, np.zeros(7)) for q in qs], workdir, "continuity")
    damped = [o["damped"] for o in out]
    assert not damped[0] and damped[-1], "the path must cross the damping threshold"
    norms = np.array([np.linalg.norm(o["task_inertia"]) for o in out])
    steps = np.abs(np.diff(np.log(norms)))
    # a log-spaced path gives log-smooth growth; a switch-induced jump would show as an outlier
    assert steps.max() < 0.5, steps.max()

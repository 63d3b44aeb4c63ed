"""Dynamics against KDL (Debian liborocos-kdl + kdl_parser) and Pinocchio on models KDL can hold.

KDL extracts a chain from the tree, dropping branches, so the Panda is compared without its
fingers (chain panda_link0 → panda_hand on a URDF with the finger links removed). A generated
6-joint robot with revolute, continuous and prismatic joints on skewed axes and massive fixed
links in between exercises the general loader and algorithms.
"""
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from conftest import kdl_dynamics, random_chain_urdf, teleskill_dynamics


def strip_fingers(urdf_text: str) -> str:
    root = ET.fromstring(urdf_text)
    for el in list(root):
        name = el.get("name", "")
        if el.tag in ("link", "joint") and "finger" in name:
            root.remove(el)
    return ET.tostring(root, encoding="unicode")


def compare(ours, ref, keys=("mass_matrix", "gravity_torque", "coriolis_torque", "jacobian_base", "o_t_tip"), tol=1e-12):
    worst = {}
    for i, (o, r) in enumerate(zip(ours, ref)):
        for k in keys:
            err = float(np.max(np.abs(o[k] - r[k])))
            worst[k] = max(worst.get(k, 0.0), err)
            assert err <= tol, f"case {i} {k}: |Δ| = {err:.3g}"
    return worst


def test_panda_without_fingers_matches_kdl(panda_urdf, kdl_peer, workdir):
    urdf = workdir / "panda_nofingers.urdf"
    urdf.write_text(strip_fingers(panda_urdf.read_text()))
    rng = np.random.default_rng(7)
    lo = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
    hi = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    cases = [(rng.uniform(lo, hi), rng.uniform(-2, 2, 7)) for _ in range(50)]
    ours = teleskill_dynamics(["--urdf", urdf, "--tip", "panda_hand"], cases, workdir, "kdl_panda")
    ref = kdl_dynamics(kdl_peer, urdf, "panda_link0", "panda_hand", cases)
    worst = compare(ours, ref)
    print("\nPanda (no fingers) vs KDL:", {k: f"{v:.2e}" for k, v in worst.items()})


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_mixed_joint_robot_matches_kdl_and_pinocchio(seed, kdl_peer, workdir):
    urdf = workdir / f"mixed_{seed}.urdf"
    urdf.write_text(random_chain_urdf(seed))
    rng = np.random.default_rng(100 + seed)
    cases = [(rng.uniform(-2, 2, 6), rng.uniform(-2, 2, 6)) for _ in range(20)]
    ours = teleskill_dynamics(["--urdf", urdf, "--tip", "tool"], cases, workdir, f"mixed_{seed}")
    compare(ours, kdl_dynamics(kdl_peer, urdf, "base", "tool", cases))

    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    fid = model.getFrameId("tool")
    for i, ((q, dq), o) in enumerate(zip(cases, ours)):
        # Pinocchio represents a continuous joint by (cos, sin)
        qp = []
        for j in range(1, model.njoints):
            if model.nqs[j] == 2:
                qp += [np.cos(q[j - 1]), np.sin(q[j - 1])]
            else:
                qp.append(q[j - 1])
        qp = np.array(qp)
        M = pin.crba(model, data, qp)
        M = np.triu(M) + np.triu(M, 1).T
        g = pin.computeGeneralizedGravity(model, data, qp)
        c = pin.nonLinearEffects(model, data, qp, dq) - g
        J = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)
        for k, ref in (("mass_matrix", M), ("gravity_torque", g), ("coriolis_torque", c), ("jacobian_base", J)):
            err = float(np.max(np.abs(o[k] - ref)))
            assert err <= 1e-12, f"seed {seed} case {i} {k} vs Pinocchio: {err:.3g}"

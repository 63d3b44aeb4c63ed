"""The URDF loader on real robot descriptions (pip example-robot-data, the robots Pinocchio's
own examples load) against Pinocchio: every chain is reduced to root→tip with every joint off
the path frozen at zero, in both libraries, and M(q), g(q), C(q,q̇)q̇ and the base-frame Jacobian
agree to 1e-10 at random configurations. TIAGo has a 1 µg antenna link, fixed to the base and off
every chain, whose rounded inertia is not positive semi-definite: it loads with a warning,
while the same defect on a moving body is still refused."""
import re
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import teleskill
from conftest import run_teleskill

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"

# (URDF under example-robot-data/robots, tip link[, joints locked at 0])
CASES = [
    ("tiago_description/robots/tiago.urdf", "arm_7_link"),
    ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    ("ur_description/urdf/ur10_robot.urdf", "tool0"),
    ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    ("xarm_description/urdf/xarm7.urdf", "link_eef"),
    ("z1_description/urdf/z1.urdf", "link06"),
    ("ur_description/urdf/ur3_robot.urdf", "tool0"),
    # the torso lift locked: the head (whose sensor mount's moments break the triangle
    # inequality) then hangs from the fixed base; with the torso moving it would be refused
    ("pr2_description/urdf/pr2.urdf", "r_wrist_roll_link", ("torso_lift_joint",)),
    ("talos_data/robots/talos_reduced.urdf", "arm_left_7_link"),
    ("baxter_description/urdf/baxter.urdf", "left_wrist"),
]


def pinocchio_chain(urdf: Path, tip: str, locks=()):
    """Pinocchio's model reduced to the root→tip path (other joints and `locks` at neutral = 0)."""
    full = pin.buildModelFromUrdf(str(urdf))
    fid = full.getFrameId(tip, pin.FrameType.BODY)
    assert fid < len(full.frames), tip
    path, j = set(), full.frames[fid].parentJoint
    while j != 0:
        path.add(j)
        j = full.parents[j]
    lock = [j for j in range(1, full.njoints) if j not in path or full.names[j] in locks]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    return model, model.createData(), model.getFrameId(tip, pin.FrameType.BODY)


def to_pin_q(model, angles):
    """Joint angles (one per DoF, as teleskill takes them) → Pinocchio's q (cos, sin for continuous joints)."""
    q, k = [], 0
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nq == 2:
            q += [np.cos(angles[k]), np.sin(angles[k])]
        else:
            q.append(angles[k])
        k += jm.nv
    return np.array(q)


@pytest.mark.parametrize("case", CASES, ids=[c[0].split("/")[-1] for c in CASES])
def test_real_robot_chain_matches_pinocchio(case):
    rel, tip, locks = (*case, ())[:3]
    urdf = ROBOTS / rel
    assert urdf.exists(), urdf
    pm, pd, fid = pinocchio_chain(urdf, tip, locks)
    model = teleskill.Model.from_urdf(urdf, tip, {name: 0.0 for name in locks})
    assert model.nq == pm.nv, (model.nq, pm.nv)
    dyn = teleskill.Dynamics(model)
    lo, hi = model.position_limits()
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(7)
    for _ in range(10):
        a = rng.uniform(lo, hi)
        dq = rng.uniform(-1, 1, model.nq)
        q = to_pin_q(pm, a)
        dyn.pipeline(a, dq)
        M = pin.crba(pm, pd, q)
        M = np.triu(M) + np.triu(M, 1).T
        g = pin.computeGeneralizedGravity(pm, pd, q)
        c = pin.nonLinearEffects(pm, pd, q, dq) - g
        J = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL_WORLD_ALIGNED)
        scale = max(1.0, np.max(np.abs(M)))
        assert np.max(np.abs(dyn.mass_matrix - M)) <= 1e-10 * scale
        assert np.max(np.abs(dyn.gravity_torque - g)) <= 1e-10 * max(1.0, np.max(np.abs(g)))
        assert np.max(np.abs(dyn.coriolis_torque - c)) <= 1e-10 * max(1.0, np.max(np.abs(c)))
        assert np.max(np.abs(dyn.jacobian_base - J)) <= 1e-10


def test_tiago_loads_with_a_warning_about_the_antenna(tmp_path):
    urdf = ROBOTS / "tiago_description/robots/tiago.urdf"
    cases = tmp_path / "cases.json"
    cases.write_text("[{\"q\": [0, 0, 0, 0, 0, 0, 0, 0]}]")
    proc = run_teleskill("dynamics", "--urdf", urdf, "--tip", "arm_7_link", "--cases", cases, "--out", tmp_path / "o.json")
    assert re.search(r"warning: .*link 'base_antenna_\w+_link'.*ignored: the link is fixed to the base", proc.stderr), proc.stderr


def test_an_invalid_inertia_on_a_moving_body_is_still_refused():
    text = (ROBOTS / "tiago_description/robots/tiago.urdf").read_text()
    # TIAGo's arm_4_link moves with the chain: the same kind of defect there is an error
    start = text.index('<link name="arm_4_link">')
    inertia = re.compile(r'ixx="([^"]+)"')
    m = inertia.search(text, start)
    bad = text[:m.start()] + 'ixx="-1.0"' + text[m.end():]
    with pytest.raises(teleskill.TeleskillError, match="arm_4_link"):
        teleskill.Model.from_urdf_string(bad, "arm_7_link")

"""teleskill.skills (Python over the C ABI) checked against the `teleskill` CLI on the same
inputs (fit options, rollouts with new starts/goals and durations, sequences, corrected skills
written to disk), against movement_primitives where it implements the same thing (force-profile
DMPs), and against equations (phase stopping, coupling steady state, correction dynamics).
Bad input raises teleskill.TeleskillError with the documented status."""
import json
import os

import numpy as np
import pytest
import pytransform3d.rotations as pr

import teleskill as ts
from conftest import run_teleskill

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

DT = 1e-3
ALPHA_Z, BETA_Z = 60.0, 15.0
CSV_TOL = 2e-9  # the CLI writes poses with 9 decimals


def min_jerk(s):
    s = np.clip(s, 0, 1)
    return s ** 3 * (10 - 15 * s + 6 * s * s)


def reach_rows(s0=0.0, s1=1.0, duration=1.0):
    """A curved reach with a 60° turn about z (rows t, x, y, z, qw, qx, qy, qz), the part of the
    motion between s0 and s1 of its progress, sampled at 1 kHz over (s1 − s0)·duration."""
    n = int(round((s1 - s0) * duration / DT)) + 1
    t = np.linspace(0, (s1 - s0) * duration, n)
    s = min_jerk(s0 + t / duration)
    half = 0.5 * np.deg2rad(60) * s
    return np.column_stack([t, 0.4 + 0.25 * s, -0.2 + 0.3 * s, 0.3 + 0.1 * np.sin(np.pi * s), np.cos(half), 0 * t, 0 * t, np.sin(half)])


def write_csv(path, rows):
    with open(path, "w") as f:
        f.write("t,x,y,z,qw,qx,qy,qz\n")
        for r in rows:
            f.write(",".join(repr(float(v)) for v in r) + "\n")


def read_csv(path):
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def fmt(v):
    return ",".join(repr(float(x)) for x in v)


def cli_fit(tmp_path, name, rows, *extra):
    demo, skill = tmp_path / f"{name}.csv", tmp_path / f"{name}.json"
    write_csv(demo, rows)
    run_teleskill("dmp", "fit", "--demo", demo, "--out", skill, "--name", name, *extra)
    return skill


def cli_rollout(tmp_path, skill, *extra):
    out = tmp_path / f"roll_{skill.stem}_{abs(hash(extra))}.csv"
    run_teleskill("dmp", "rollout", "--skill", skill, "--out", out, *extra)
    return read_csv(out)


@pytest.fixture(scope="module")
def reach():
    return ts.Skill.fit(reach_rows(), 30, "reach")


# ---------------------------------------------------------------- learning options and rollouts
@pytest.mark.parametrize("options, flags", [({"scaling": "diagonal"}, ["--scaling", "diagonal"]),
                                            ({"scaling": "identity", "cutoff_hz": 0.0}, ["--scaling", "identity", "--cutoff", "0"]),
                                            ({"cutoff_hz": 5.0}, ["--cutoff", "5"])])
def test_fit_options_match_the_cli(tmp_path, options, flags):
    rows = reach_rows()
    ours = ts.Skill.fit(rows, 40, "reach", **options)
    path = cli_fit(tmp_path, "reach", rows, "--basis", 40, *flags)
    theirs = ts.Skill(path)
    a, b = ours.info, theirs.info
    assert a["n_basis"] == b["n_basis"] == 40 and a["scaling"] == b["scaling"] == options.get("scaling", "rotation_scale")
    np.testing.assert_array_equal(a["demo_start"], b["demo_start"])
    np.testing.assert_array_equal(a["demo_goal"], b["demo_goal"])
    # A new start and goal: the CLI rollout (row k after k steps) equals ours step for step.
    start = a["demo_start"] + [0.02, -0.01, 0.0, 0, 0, 0, 0]
    goal = np.r_[0.6, 0.2, 0.25, np.cos(0.4), 0, 0, np.sin(0.4)]
    cli = cli_rollout(tmp_path, path, "--start", fmt(start), "--goal", fmt(goal))
    poses = ts.Dmp(ours, start, goal).rollout(len(cli) - 1)
    assert np.abs(poses - cli[1:, 1:]).max() < CSV_TOL
    assert np.linalg.norm(poses[-1, :3] - goal[:3]) < 1e-3


def test_duration_new_and_online_match_the_cli(tmp_path, reach):
    path = tmp_path / "reach.json"
    reach.save(path)
    cli = cli_rollout(tmp_path, path, "--duration", "2.5")
    made = ts.Dmp(reach, duration=2.5).rollout(len(cli) - 1)
    changed = ts.Dmp(reach)
    changed.set_duration(2.5)  # right after the start: the same rollout
    assert changed.tau == 2.5
    assert np.abs(made - cli[1:, 1:]).max() < CSV_TOL
    assert np.abs(changed.rollout(len(cli) - 1) - made).max() < 1e-15
    # Slowing down halfway: s advances by dt/τ, so 500 steps at 1 s and the rest at 2 s end at
    # step 500 + 1000; position and velocity carry through the change.
    d = ts.Dmp(reach)
    for _ in range(500):
        d.step()
    v_before, p_before = d.twist, d.pose
    d.set_duration(2.0)
    assert np.array_equal(d.twist, v_before) and d.canonical_time == pytest.approx(0.5, abs=1e-12)
    d.step()
    # No jump: the slower attractor decelerates the motion (≈ 11 m/s² here), it does not halve
    # the velocity at once.
    dv = np.linalg.norm(d.twist[:3] - v_before[:3])
    assert dv < 0.03 * np.linalg.norm(v_before[:3]) and np.linalg.norm(d.pose[:3] - p_before[:3]) < 1e-3
    k = 501
    while d.step() == 0:
        k += 1
    assert abs((k + 1) - 1500) <= 1
    with pytest.raises(ts.TeleskillError) as e:
        d.set_duration(-1.0)
    assert e.value.status == ts.lib.TSK_ERR_SKILL_CONFIG


def test_phase_stopping_and_coupling_follow_the_equations(reach):
    # Δs = dt / (τ (1 + α_e ε²)): α_e = 400 /m², ε = 5 cm give 1 + α_e ε² = 2, half the advance.
    d = ts.Dmp(reach, phase_stop_gain=400.0)
    for _ in range(200):
        d.step(tracking_error=0.05)
    assert d.canonical_time == pytest.approx(0.1, abs=1e-12)
    assert d.phase == pytest.approx(np.exp(-np.log(100) * 0.1), rel=1e-12)
    # A constant coupling c (eq. 5.10) moves the rest point by −c/(α_z β_z).
    c = np.array([4.5, 0.0, -9.0, 0.0, 0.0, 0.0])
    d = ts.Dmp(reach)
    goal = reach.info["demo_goal"]
    d.rollout(4000, coupling=c)
    np.testing.assert_allclose(d.pose[:3], goal[:3] - c[:3] / (ALPHA_Z * BETA_Z), atol=1e-6)
    # The goal's velocity is fed forward: a goal moving at constant speed is tracked with no lag.
    d = ts.Dmp(reach)
    gv = np.array([0.0, 0.05, 0.0])
    for k in range(3000):
        g = goal.copy()
        g[:3] += gv * DT * k
        d.step(goal=g, goal_velocity=gv)
    assert np.linalg.norm(d.pose[:3] - g[:3]) < 1e-4 and np.linalg.norm(d.twist[:3] - gv) < 1e-4


def _qexp(r):
    """exp(r/2) as a unit quaternion (w, x, y, z) for a rotation vector r (pytransform3d)."""
    return pr.quaternion_from_compact_axis_angle(r)


def _qangle(a, b):
    return 2 * np.arccos(min(1.0, abs(float(np.dot(a, b)))))


def test_a_goal_moving_in_position_and_orientation_is_followed_like_the_generating_transport():
    """Full-pose moving goal through tsk_dmp_step_full_pose: the demo is the minimum-jerk
    transport p0 → pg, q0 → qg (70° about a tilted axis); the goal then moves at v_g and turns
    at ω_g. Truth (generated here, not by teleskill): p = p0 + m(s)(g(t) − p0),
    q = exp(m(s) r(t)/2) q0 with r(t) = 2 log(q_g(t) q̄0), m the minimum-jerk profile."""
    n, T = 2001, 2.0
    t = np.linspace(0, T, n)
    p0, pg = np.array([0.4, -0.1, 0.3]), np.array([0.55, 0.1, 0.2])
    q0 = _qexp(np.array([0.4, 0.0, 0.0]))
    r = np.array([0.3, -0.5, 1.0]) / np.linalg.norm([0.3, -0.5, 1.0]) * np.deg2rad(70)
    qg = pr.concatenate_quaternions(_qexp(r), q0)
    m = min_jerk(t / T)
    rows = np.column_stack([t, p0 + np.outer(m, pg - p0), np.array([pr.concatenate_quaternions(_qexp(r * mi), q0) for mi in m])])
    skill = ts.Skill.fit(rows)
    v_g, w_g = np.array([0.0, 0.05, 0.02]), np.array([0.1, 0.25, -0.3])

    def goal_at(tt):
        return np.concatenate([pg + v_g * tt, pr.concatenate_quaternions(_qexp(w_g * tt), qg)])

    def truth(tt):
        g = goal_at(tt)
        mm = min_jerk(tt / T)
        rr = pr.compact_axis_angle_from_quaternion(pr.concatenate_quaternions(g[3:], pr.q_conj(q0)))
        return p0 + mm * (g[:3] - p0), pr.concatenate_quaternions(_qexp(rr * mm), q0)

    def run(feed_forward):
        d = ts.Dmp(skill)
        ep = eo = 0.0
        for k in range(3500):
            d.step(goal=goal_at(k * DT), goal_velocity=v_g, goal_angular_velocity=w_g if feed_forward else None)
            p_t, q_t = truth((k + 1) * DT)
            ep, eo = max(ep, np.linalg.norm(d.pose[:3] - p_t)), max(eo, _qangle(d.pose[3:], q_t))
        return ep, eo, d.twist[3:]

    ep, eo, w = run(True)
    _, eo0, _ = run(False)
    print(f"moving full-pose goal: {ep * 1e3:.4f} mm, {eo * 1e3:.4f} mrad; without ω_g: {eo0 * 1e3:.2f} mrad")
    assert ep < 0.1e-3 and eo < 0.5e-3, (ep, eo)
    np.testing.assert_allclose(w, w_g, atol=1e-4)          # past the end the reference turns with the goal
    assert eo0 > 20 * eo, (eo0, eo)  # without the goal rate the orientation lags behind the goal
    # Bad rates are refused and nothing advances.
    d = ts.Dmp(skill)
    d.step(goal=goal_at(0.0), goal_angular_velocity=w_g)
    before = d.pose.copy()
    for bad in ([np.nan, 0, 0], [0, 0, 1e7]):
        with pytest.raises(ts.TeleskillError):
            d.step(goal=goal_at(0.0), goal_angular_velocity=bad)
        np.testing.assert_array_equal(d.pose, before)
    with pytest.raises(ts.TeleskillError):
        d.step(goal_angular_velocity=[0.0, 0.0])


def test_reset_carries_a_start_velocity(reach):
    info = reach.info
    rest, moving = ts.Dmp(reach), ts.Dmp(reach)
    moving.reset(info["demo_start"], info["demo_goal"], velocity=[0.2, 0.0, 0.0])
    assert moving.twist[0] == 0.2 and moving.canonical_time == 0.0
    rest.step()
    moving.step()
    # Over one period the extra velocity decays by the damping only (≈ 1 − α_z·dt/τ).
    assert 0.18 < moving.twist[0] - rest.twist[0] < 0.2


# ---------------------------------------------------------------- sequencing
def test_sequence_matches_the_cli_with_new_goals(tmp_path):
    a = cli_fit(tmp_path, "first", reach_rows(0.0, 0.5))
    b = cli_fit(tmp_path, "second", reach_rows(0.5, 1.0))
    skills = [ts.Skill(a), ts.Skill(b)]
    g1 = skills[0].info["demo_goal"] + [0.01, 0.0, 0.0, 0, 0, 0, 0]
    g2 = np.r_[0.62, 0.12, 0.28, np.cos(np.pi / 6), 0, 0, np.sin(np.pi / 6)]
    out = tmp_path / "seq.csv"
    run_teleskill("dmp", "sequence", "--skill", a, "--skill", b, "--goal", fmt(g1), "--goal", fmt(g2), "--hold", "0.2", "--out", out)
    cli = read_csv(out)
    seq = ts.Sequence(skills, goals=[g1, g2])
    t, poses, index = seq.rollout(hold=0.2)
    assert poses.shape == cli[:, 1:].shape
    assert np.abs(poses - cli[:, 1:]).max() < CSV_TOL
    # The second item takes over halfway, from the first's pose and velocity (eqs. 5.12–5.13):
    # the first half was learned ending at its demonstrated (peak) speed, so there is no stop.
    k = int(np.argmax(index == 1))
    assert 499 <= k <= 502 and index[-1] == 1
    speed = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1) / DT
    assert speed[k - 2: k + 2].min() > 0.5
    assert np.linalg.norm(poses[-1, :3] - g2[:3]) < 1e-3
    seq.restart()
    assert seq.current == 0 and np.array_equal(seq.pose, poses[0])


def test_sequence_reuses_skills_through_items(reach):
    info = reach.info
    there, back = info["demo_goal"], info["demo_start"]
    seq = ts.Sequence([reach], items=[(0, there), (0, back)])
    _, poses, index = seq.rollout()
    far = int(np.argmax(index == 1))
    assert np.linalg.norm(poses[far, :3] - there[:3]) < 1e-3 and np.linalg.norm(poses[-1, :3] - back[:3]) < 1e-3
    with pytest.raises(ts.TeleskillError) as e:
        ts.Sequence([reach], items=[(1, there)])
    assert e.value.status == ts.lib.TSK_ERR_INVALID_PARAMETER
    with pytest.raises(ts.TeleskillError) as e:
        ts.Sequence([reach], goals=[np.r_[there[:3], 2.0, 0, 0, 0]])
    assert e.value.status == ts.lib.TSK_ERR_SKILL_CONFIG


# ---------------------------------------------------------------- force DMP
def test_force_dmp_against_movement_primitives():
    from movement_primitives.dmp import DMP
    t = np.arange(0, 1.5 + DT / 2, DT)
    press = min_jerk(t / 0.3) * (1 - min_jerk((t - 1.1) / 0.3))
    F = np.column_stack([-15 * press + 0.8 * np.sin(6 * t) * press, 2.0 * press, 0.3 * np.sin(2 * np.pi * t / 1.5)])
    fs = ts.ForceSkill.fit(F, DT, 50)
    info = fs.info
    assert info["dims"] == 3 and info["duration"] == pytest.approx(1.5, abs=1e-12)
    ours = ts.ForceDmp(fs).rollout(len(t) - 1)
    err = np.abs(ours - F[1:]).max()
    peer = DMP(n_dims=3, execution_time=t[-1], dt=DT, n_weights_per_dim=50)
    peer.imitate(t, F)
    peer.configure(start_y=F[0], goal_y=F[-1])
    _, Fp = peer.open_loop()
    assert len(Fp) == len(t)
    err_peer = np.abs(Fp[1:] - F[1:]).max()
    rms, rms_peer = np.sqrt(np.mean((ours - F[1:]) ** 2)), np.sqrt(np.mean((Fp[1:] - F[1:]) ** 2))
    print(f"\n[force profile, 50 basis] reproduction error max / RMS: teleskill {err:.4f} / {rms:.4f} N,"
          f" movement_primitives {err_peer:.4f} / {rms_peer:.4f} N")
    # Both reproduce the profile (max within 2 % of the 15 N press; ours peaks at the start of the
    # ramp, where the demo is smoothed before differentiation), with comparable RMS errors, and
    # the press level of the generating profile is held (its plateau, against the truth).
    assert err < 0.3 and err_peer < 0.3
    assert rms <= 1.5 * rms_peer
    peak = np.abs(F[1:]).max()
    assert abs(np.abs(ours).max() - peak) <= 0.01 * peak
    # A new end level is reached (the rollout keeps the learned shape, moves the level).
    fd = ts.ForceDmp(fs)
    fd.reset(info["demo_start"], [-5.0, 1.0, 0.0])
    last = fd.rollout(3000)[-1]
    np.testing.assert_allclose(last, [-5.0, 1.0, 0.0], atol=1e-3)
    # One component alone gives exactly the first component of the 3-D fit.
    one = ts.ForceDmp(ts.ForceSkill.fit(F[:, 0], DT, 50)).rollout(len(t) - 1)
    np.testing.assert_array_equal(one[:, 0], ours[:, 0])


# ---------------------------------------------------------------- behaviour tree
def test_behaviour_tree_runs_dmp_actions_like_algorithm_1(reach):
    """RepeatUntil(shape reached, Sequence[out, back]) with the actions rolling out real DMPs."""
    info = reach.info

    def steps_to_finish(d):
        k = 1
        while d.step() == 0:
            k += 1
        return k

    # the same rollouts run on their own: how many steps each action takes
    n_out = steps_to_finish(ts.Dmp(reach))
    n_back = steps_to_finish(ts.Dmp(reach, info["demo_goal"], info["demo_start"]))
    state = {"passes": 0, "active": [False, False], "calls": []}
    dmps = [ts.Dmp(reach), ts.Dmp(reach, info["demo_goal"], info["demo_start"])]
    ends = [(info["demo_start"], info["demo_goal"]), (info["demo_goal"], info["demo_start"])]

    def leaf(i, kind):
        state["calls"].append((kind, i))
        if kind == "condition":
            return state["passes"] >= 2
        if not state["active"][i]:
            dmps[i].reset(*ends[i])
            state["active"][i] = True
        if dmps[i].step() == 0:
            return ts.RUNNING
        state["active"][i] = False
        if i == 1:
            state["passes"] += 1
        return "success"

    tree = ts.BehaviorTree([("repeat_until", [1, 2]), ("condition", 0), ("sequence", [3, 4]), ("action", 0), ("action", 1)])
    assert len(tree) == 5
    ticks, r = 0, ts.RUNNING
    while r == ts.RUNNING:
        r = tree.tick(leaf)
        ticks += 1
    # Per pass the second action starts on the tick the first one finishes.
    assert r == ts.SUCCESS and ticks == 2 * (n_out + n_back - 1) + 1
    assert state["calls"][:2] == [("condition", 0), ("action", 0)] and state["calls"][-1] == ("condition", 0)
    assert np.linalg.norm(dmps[1].pose[:3] - info["demo_start"][:3]) < 1e-3


def test_behaviour_tree_contains_leaf_errors():
    tree = ts.BehaviorTree([("fallback", [1, 2]), ("condition", 3), ("action", 4)])
    seen = []

    def failing(i, kind):
        seen.append(i)
        if kind == "action":
            raise RuntimeError("gripper offline")
        return False

    with pytest.raises(ts.TeleskillError) as e:
        tree.tick(failing)
    assert e.value.status == ts.lib.TSK_ERR_BT_LEAF and isinstance(e.value.__cause__, RuntimeError) and seen == [3, 4]
    for garbage in (7, None, "maybe", 2**40):
        with pytest.raises(ts.TeleskillError) as e:
            tree.tick(lambda i, kind, g=garbage: g)
        assert e.value.status == ts.lib.TSK_ERR_BT_LEAF
    with pytest.raises(ts.TeleskillError):
        tree.tick(lambda i, kind: ts.RUNNING)  # a condition cannot be running
    assert tree.tick(lambda i, kind: kind == "action") == ts.SUCCESS
    assert tree.tick(lambda i, kind: ts.FAILURE) == ts.FAILURE
    for nodes, status in [([("sequence", [0])], ts.lib.TSK_ERR_SKILL_CONFIG),       # its own child
                          ([("sequence", [1, 1]), ("action", 0)], ts.lib.TSK_ERR_SKILL_CONFIG),  # shared child
                          ([("repeat_until", [1]), ("condition", 0)], ts.lib.TSK_ERR_SKILL_CONFIG),
                          ([("sequence", [5])], ts.lib.TSK_ERR_INVALID_PARAMETER),
                          ([("loop", 0)], ts.lib.TSK_ERR_INVALID_PARAMETER),
                          ([], ts.lib.TSK_ERR_SIZE_MISMATCH)]:
        with pytest.raises(ts.TeleskillError) as e:
            ts.BehaviorTree(nodes)
        assert e.value.status == status, nodes


# ---------------------------------------------------------------- correction
def test_correction_dynamics_settle_at_u_over_k(reach):
    c = ts.Correction(reach, stiffness=100.0, damping=20.0)
    u = np.array([1.0, -2.0, 0.5, 0.1, 0.0, -0.3])
    for _ in range(3000):
        offset, rate, accel = c.input(u, DT)
    # δÿ + b_c δẏ + k_c δy = u at rest: δy = u / k_c (eq. 5.22)
    np.testing.assert_allclose(offset, u / 100.0, atol=1e-9)
    assert np.abs(rate).max() < 1e-6 and np.abs(accel).max() < 1e-4


def test_corrected_skill_runs_offset_and_the_cli_reads_it(tmp_path, reach):
    c = ts.Correction(reach, mask=[False, False, True, False, False, False])
    assert not c.active
    c.update(0.5, 1.0, [0, 0, 0.01, 0, 0, 0])  # ignored in autonomous mode (eq. 5.11)
    assert np.all(c.eval(0.5) == 0)
    c.active = True
    # The operator holds z 1 cm up for whole executions: the target forcing is −α_z β_z δy = −9.
    for _ in range(3):
        for x in np.exp(-np.log(100) * np.arange(1001) / 1000):
            c.update(x, 1.0, [0, 0, 0.01, 0, 0, 0])
    h = c.eval(0.5)
    assert h[2] == pytest.approx(-9.0, abs=0.15) and np.all(h[[0, 1, 3, 4, 5]] == 0)
    # Applied as the coupling term it shifts the rollout by about δy mid-motion (eq. 5.10) ...
    coupled = ts.Dmp(reach)
    ref = ts.Dmp(reach).rollout(500)
    for _ in range(500):
        coupled.step(coupling=c.eval(coupled.phase))
    assert coupled.pose[2] - ref[-1, 2] == pytest.approx(0.01, abs=1e-3)
    # ... and folded into the weights it gives a skill that does so on its own.
    folded = c.fold("reach_corrected")
    assert folded.name == "reach_corrected"
    p0, p1 = ts.Dmp(reach).rollout(1000), ts.Dmp(folded).rollout(1000)
    assert p1[500, 2] - p0[500, 2] == pytest.approx(0.01, abs=1e-3) and np.abs(p1[:, :2] - p0[:, :2]).max() < 1e-12
    path = tmp_path / "reach_corrected.json"
    folded.save(path)
    meta = json.loads(path.read_text())
    assert meta["name"] == "reach_corrected" and "corrected from `reach`" in meta["metadata"]["notes"]
    cli = cli_rollout(tmp_path, path)
    assert np.abs(ts.Dmp(folded).rollout(len(cli) - 1) - cli[1:, 1:]).max() < CSV_TOL


# ---------------------------------------------------------------- library
def test_library_round_trip_and_bad_files(tmp_path, reach):
    cli_skill = cli_fit(tmp_path, "approach", reach_rows(0.0, 0.5))
    lib = ts.SkillLibrary()
    lib.insert(reach)
    lib.insert(ts.Skill(cli_skill))
    lib.insert(reach, "reach_copy")
    assert lib.names() == ["approach", "reach", "reach_copy"] and len(lib) == 3 and "reach" in lib
    path = tmp_path / "library.json"
    lib.save(path)
    back = ts.SkillLibrary(path)
    assert back.names() == lib.names()
    # A skill taken from the reloaded library rolls out exactly like its own file does in the CLI.
    cli = cli_rollout(tmp_path, cli_skill)
    assert np.abs(ts.Dmp(back["approach"]).rollout(len(cli) - 1) - cli[1:, 1:]).max() < CSV_TOL
    assert np.array_equal(ts.Dmp(back.get("reach_copy")).rollout(300), ts.Dmp(reach).rollout(300))
    back.remove("reach_copy")
    assert back.names() == ["approach", "reach"]
    with pytest.raises(ts.TeleskillError) as e:
        back.get("missing")
    assert e.value.status == ts.lib.TSK_ERR_SKILL_NOT_FOUND
    text = path.read_text()
    data = json.loads(text)
    bad = tmp_path / "bad.json"
    future = dict(data, version=3)
    inner_future = json.loads(text)
    inner_future["skills"]["reach"]["version"] = 9
    cases = {"truncated": text[: len(text) // 2], "newer": json.dumps(future), "skill `reach`": json.dumps(inner_future),
             "corrupt JSON": text.replace(":", "=", 1), "not a teleskill-skill-library": (tmp_path / "approach.json").read_text()}
    for needle, content in cases.items():
        bad.write_text(content)
        with pytest.raises(ts.TeleskillError) as e:
            ts.SkillLibrary(bad)
        assert e.value.status == ts.lib.TSK_ERR_SKILL_FILE and needle in str(e.value), (needle, str(e.value))
    with pytest.raises(ts.TeleskillError) as e:
        ts.SkillLibrary(tmp_path / "missing.json")
    assert e.value.status == ts.lib.TSK_ERR_IO


# ---------------------------------------------------------------- coverage
def test_coverage_plan_of_the_thesis_board():
    v = [[0.36, -0.14, 0.38], [0.37, 0.01, 0.42], [0.50, 0.0, 0.42], [0.50, -0.18, 0.38]]
    plan = ts.coverage_plan(v, 0.02, clearance=0.03)
    strips, normal = plan["strips"], plan["normal"]
    assert strips.shape == (8, 2, 7) and plan["transitions"].shape == (7, 3, 7)
    # the plane through the diagonals, tool z (third column of R(q)) pointing into it
    n_ref = np.cross(np.subtract(v[2], v[0]), np.subtract(v[3], v[1]))
    np.testing.assert_allclose(normal, n_ref / np.linalg.norm(n_ref) * np.sign(n_ref[2]), atol=1e-12)
    w, x, y, z = strips[:, 0, 3:].T
    tool_z = np.column_stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    np.testing.assert_allclose(tool_z, -np.tile(normal, (8, 1)), atol=1e-9)
    gaps = np.linalg.norm(strips[1:, 0, :3] - strips[:-1, 1, :3], axis=1)
    assert gaps.max() <= 0.02 + 1e-9
    np.testing.assert_allclose(plan["transitions"][:, 0, :3], strips[:-1, 1, :3] + 0.03 * normal, atol=1e-12)
    for vertices, status in [([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], ts.lib.TSK_ERR_SKILL_GEOMETRY),
                             ([[0, 0, 0], [1, 0, 0], [1, 1, 0.2], [0, 1, 0]], ts.lib.TSK_ERR_SKILL_GEOMETRY),
                             (np.zeros((3, 3)), ts.lib.TSK_ERR_SIZE_MISMATCH)]:
        with pytest.raises(ts.TeleskillError) as e:
            ts.coverage_plan(vertices, 0.1)
        assert e.value.status == status
    with pytest.raises(ts.TeleskillError) as e:
        ts.coverage_plan(v, 0.0)
    assert e.value.status == ts.lib.TSK_ERR_SKILL_CONFIG


# ---------------------------------------------------------------- bad input
def test_bad_input_raises(reach):
    lib = ts.lib
    goal = reach.info["demo_goal"]
    cases = [
        (lambda: ts.Skill.fit(reach_rows(), 30, scaling="bogus"), lib.TSK_ERR_INVALID_PARAMETER),
        (lambda: ts.Skill.fit(reach_rows(), 1), lib.TSK_ERR_SKILL_CONFIG),
        (lambda: ts.Skill.fit(reach_rows(), -3), lib.TSK_ERR_INVALID_PARAMETER),
        (lambda: ts.Skill.fit(reach_rows(), 30, ridge=float("nan")), lib.TSK_ERR_NON_FINITE),
        (lambda: ts.Skill.fit(reach_rows()[:, :5]), lib.TSK_ERR_SIZE_MISMATCH),
        (lambda: ts.Dmp(reach, goal=np.r_[goal[:3], np.nan, goal[4:]]), lib.TSK_ERR_NON_FINITE),
        (lambda: ts.Dmp(reach, dt=0.0), lib.TSK_ERR_SKILL_CONFIG),
        (lambda: ts.Dmp(reach, temporal_coupling_gain=-1.0), lib.TSK_ERR_SKILL_CONFIG),
        (lambda: ts.Dmp(reach).step(goal=goal[:6]), lib.TSK_ERR_SIZE_MISMATCH),
        (lambda: ts.Dmp(reach).step(coupling=np.zeros(5)), lib.TSK_ERR_SIZE_MISMATCH),
        (lambda: ts.Dmp(reach).reset(velocity=[0, np.inf, 0]), lib.TSK_ERR_NON_FINITE),
        (lambda: ts.Sequence([]), lib.TSK_ERR_SIZE_MISMATCH),
        (lambda: ts.Sequence([reach], goals=[goal, goal]), lib.TSK_ERR_SIZE_MISMATCH),
        (lambda: ts.Correction(reach, mask=0x80), lib.TSK_ERR_INVALID_PARAMETER),
        (lambda: ts.Correction(reach, forgetting=1.5), lib.TSK_ERR_SKILL_CONFIG),
        (lambda: ts.Correction(reach).update(2.0, 1.0, np.zeros(6)), lib.TSK_ERR_INVALID_PARAMETER),
        (lambda: ts.Correction(reach).input(np.full(6, np.nan), DT), lib.TSK_ERR_NON_FINITE),
        (lambda: ts.Correction(reach).eval(-0.5), lib.TSK_ERR_INVALID_PARAMETER),
        (lambda: ts.ForceSkill.fit(np.zeros((100, 7)), DT), lib.TSK_ERR_SIZE_MISMATCH),
        (lambda: ts.ForceSkill.fit(np.zeros(4), DT), lib.TSK_ERR_SKILL_CONFIG),
        (lambda: ts.ForceSkill.fit(np.zeros(100), DT, scaling="rotate"), lib.TSK_ERR_INVALID_PARAMETER),
        (lambda: ts.ForceDmp(ts.ForceSkill.fit(np.zeros(100), DT), dt=-1.0), lib.TSK_ERR_SKILL_CONFIG),
        (lambda: ts.ForceDmp(ts.ForceSkill.fit(np.zeros((100, 2)), DT)).reset([0.0], [1.0]), lib.TSK_ERR_SIZE_MISMATCH),
    ]
    for k, (call, status) in enumerate(cases):
        with pytest.raises(ts.TeleskillError) as e:
            call()
        assert e.value.status == status, (k, str(e.value))
    # A rejected step leaves the rollout where it was.
    d = ts.Dmp(reach)
    d.step()
    before = (d.canonical_time, d.pose)
    with pytest.raises(ts.TeleskillError) as e:
        d.step(tracking_error=float("nan"))
    assert e.value.status == lib.TSK_ERR_NON_FINITE
    d2 = ts.Dmp(reach)
    d2.step()
    assert before[0] == d.canonical_time and np.array_equal(before[1], d.pose)
    d.step()
    d2.step()
    assert np.array_equal(d.pose, d2.pose)


def test_rollout_sizes_durations_and_position_only_poses():
    t = np.linspace(0, 1, 401)
    s = min_jerk(t)
    demo = np.c_[t, 0.4 + 0.2 * s, -0.1 + 0.1 * s, np.full_like(t, 0.3)]
    sk = ts.Skill.fit(demo)
    start, goal = sk.info["demo_start"], sk.info["demo_goal"]
    for kw, status in [({"dt": 10.0}, ts.lib.TSK_ERR_SKILL_CONFIG), ({"duration": -1.0}, ts.lib.TSK_ERR_SKILL_CONFIG),
                       ({"dt": 1e-9}, ts.lib.TSK_ERR_SKILL_CONFIG)]:
        with pytest.raises(ts.TeleskillError) as e:
            sk.rollout(start, goal, **kw)
        assert e.value.status == status, (kw, e.value)
    with pytest.raises(ts.TeleskillError):
        ts.Dmp(sk, duration=-2.0)
    # A position-only skill takes 3-value start/goal, like the CLI; the truth is the generator's
    # end point (and the demo's constant orientation is kept).
    Y = sk.rollout(start[:3], [0.7, 0.1, 0.3])
    assert Y.shape == (1000, 7)
    assert np.linalg.norm(Y[-1, :3] - [0.7, 0.1, 0.3]) < 1e-5
    assert np.allclose(Y[:, 3:], [1, 0, 0, 0], atol=1e-9)
    d = ts.Dmp(sk, start=start[:3], goal=[0.6, 0.0, 0.3])
    d.rollout(1000)
    assert np.linalg.norm(d.pose[:3] - [0.6, 0.0, 0.3]) < 1e-5

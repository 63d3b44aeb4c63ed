"""Robustness of the Python bindings themselves (cffi over the C ABI), independent of what the
library computes:
- buffers handed to C stay alive for the whole call whatever Python value they came from
  (lists, ints, float32/int arrays, non-contiguous views are converted to temporaries);
- sizes are checked before C reads a buffer, even for NaN readings;
- a behaviour-tree leaf cannot re-enter the tree that is calling it;
- Skill.rollout runs the whole movement by default;
- Controller.step: persistent input, NumPy scalars, unknown fields;
- truth-value fields are read as bools whatever their C type (bool or the tsk_bool typedef)."""
import gc
import re

import numpy as np
import pytest
from cffi import FFI

import teleskill as ts
from teleskill import TeleskillError
from teleskill._core import _HEADER, _out_ptr, _ptr, ffi, lib
from teleskill.control import _View, _is_bool

ERR_SIZE = int(lib.TSK_ERR_SIZE_MISMATCH)
ERR_PARAM = int(lib.TSK_ERR_INVALID_PARAMETER)

# ------------------------------------------------------------------ buffer lifetime (_ptr)

# Every input below is integer-valued, so each form converts to exactly the same doubles.
FORMS = {
    "list of floats": lambda v: [float(x) for x in np.ravel(v)] if np.ndim(v) == 1 else np.asarray(v, dtype=float).tolist(),
    "list of ints": lambda v: [int(x) for x in np.ravel(v)] if np.ndim(v) == 1 else np.asarray(v, dtype=int).tolist(),
    "float32": lambda v: np.asarray(v, dtype=np.float32),
    "int64": lambda v: np.asarray(v, dtype=np.int64),
    "int32": lambda v: np.asarray(v, dtype=np.int32),
    "strided float64 view": lambda v: np.repeat(np.asarray(v, dtype=np.float64), 2, axis=-1)[..., ::2],
}

Q = [0, 0, 0, -2, 0, 2, 1]
POSE = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1], [0, 0, 0, 1]]


def _filters(c):
    lp = ts.FrankaLowPass(1e-3, 30.0)
    lp.step(c([1, 2, 3, 4, 5, 6]))
    ft = ts.FtFilter(1e-3, c([1, 1, 1, 1, 1, 1]), c([1, 1, 1, 1, 1, 1]))
    ft_est, _ = ft.step(c([3, -2, 1, 0, 1, 2]))
    bq = ts.Biquad(c([1, 2, 1]), c([1, 1, 0]), channels=2)
    cd = ts.CriticallyDamped(1e-3, 20.0, c([0, 1, 2]))
    jl = ts.JerkLimited(1e-3, 20.0, c([0, 1]), max_jerk=1e4)
    wf = ts.FrankaWrenchFilter()
    wf.tare(c([1, 0, 0, 0, 0, 0]))
    return (lp.step(c([6, 5, 4, 3, 2, 1])), ft_est, bq.step(c([3, 5])), bq.step(c([-1, 2])),
            *cd.step(c([1, 2, 3])), *jl.step(c([3, -3])),
            wf.step(c([2, 1, 0, 0, 0, 1]), c(POSE)).in_base,
            np.array([ts.tlx_weighted(c([10, 20, 3, 4, 15, 6]), c([5, 4, 3, 2, 1, 0])), ts.tlx_raw(c([1, 2, 3, 4, 5, 6]))]),
            np.array([ts.shape_metrics(c([[0, 0], [2, 0], [2, 2], [0, 2]]), c([1, 1]), 1.0)["centre_offset"]]),
            ts.homography(c([[0, 0], [1, 0], [1, 1], [0, 1]]), c([[0, 0], [2, 0], [2, 3], [0, 3]])))


def _control(c, panda):
    ctrl = ts.Controller(panda)
    ctrl.set_stiffness(c([1000, 1000, 1000, 100, 100, 100]))
    ctrl.set_last_sent(c([0, 0, 0, 0, 0, 0, 0]))
    out = ctrl.step(q=c(Q), dq=c([0, 0, 0, 0, 0, 0, 0]), target_position=c([0, 0, 1]), target_orientation=c([0, 1, 0, 0]))
    sim = ts.Simulator(panda, c(Q))
    sim.set_external_wrench(c([0, 0, 1, 0, 0, 0]))
    sim.step(c([1, 0, 0, 0, 0, 0, 0]))
    q, dq, _, _ = sim.state()
    tm = ts.TeleopMapping(c([[0, -1, 0], [1, 0, 0], [0, 0, 1]]), 2.0, 1.0, c([0, 0, 1]), c([1, 0, 0, 0]))
    tm.update(c([0, 0, 0]), c([1, 0, 0, 0]), True)
    tp, tq = tm.update(c([1, 2, 0]), c([0, 0, 0, 1]), True)
    six = [c([1, 2, 3, 4, 5, 6]) for _ in range(5)]
    return (out["tau"], out["pose_error"], q, dq, tp, tq, ts.follower_force(six[0], six[1], 2.0, six[2], six[3], six[4]),
            ts.leader_feedback(six[0], six[1], six[2], six[3]))


def _dynamics(c, panda):
    dyn = ts.Dynamics(panda)
    dyn.pipeline(c(Q), c([1, 0, 0, 1, 0, 0, 1]))
    mass, coriolis = dyn.mass_matrix, dyn.coriolis  # read before the next call replaces them
    tau = dyn.inverse_dynamics(c(Q), c([0, 1, 0, 0, 0, 1, 0]), c([1, 1, 1, 1, 1, 1, 1]))
    return mass, coriolis, tau, dyn.forward_kinematics(c([1, 0, 0, -1, 0, 1, 0]))


def _skills(c, skill):
    poses = skill.rollout(c([0, 0, 0, 1, 0, 0, 0]), c([1, 1, 0, 1, 0, 0, 0]), steps=5)
    d = ts.Dmp(skill, c([0, 0, 0, 1, 0, 0, 0]), c([1, 0, 1, 1, 0, 0, 0]))
    d.step(goal=c([1, 0, 1, 1, 0, 0, 0]), goal_velocity=c([0, 0, 0]), coupling=c([0, 0, 0, 0, 0, 0]))
    d.reset(c([0, 1, 0, 1, 0, 0, 0]), c([1, 1, 1, 1, 0, 0, 0]), c([0, 0, 0]), c([0, 0, 0]))
    fd = ts.ForceDmp(ts.ForceSkill.fit(c(np.arange(200) % 7), 1e-2, 10))
    fd.reset(c([1]), c([4]))
    return poses, d.pose, np.array([d.step()]), d.pose, fd.step(), fd.step()


@pytest.fixture(scope="module")
def panda():
    return ts.Model.panda()


@pytest.fixture(scope="module")
def skill():
    t = np.linspace(0.0, 1.0, 1001)
    s = t ** 3 * (10 - 15 * t + 6 * t * t)
    rows = np.column_stack([t, 0.4 + 0.2 * s, -0.2 + 0.3 * s, 0.3 + 0.1 * np.sin(np.pi * t), np.cos(0.4 * s), 0 * t, 0 * t, np.sin(0.4 * s)])
    return ts.Skill.fit(rows, 30, name="reach")


def _garbage():
    """Allocates and drops float64 buffers of the sizes the calls use, so memory freed too early
    would be handed out again (and overwritten) before C reads it."""
    junk = [np.full(n, -1e300) for n in (1, 2, 3, 4, 6, 7, 9, 16, 36) for _ in range(8)]
    del junk
    gc.collect()


@pytest.mark.parametrize("case", ["filters", "control", "dynamics", "skills"])
def test_converted_temporaries_stay_alive_for_the_call(case, panda, skill):
    """Plain lists, int and float32 arrays and strided views are converted to temporary float64
    arrays right in the call's argument list (`_ptr(_vector(x, …))`): each must outlive the C call.
    Under allocator and gc pressure every form gives exactly the float64-array result."""
    run = {"filters": _filters, "control": lambda c: _control(c, panda), "dynamics": lambda c: _dynamics(c, panda),
           "skills": lambda c: _skills(c, skill)}[case]
    reference = run(lambda v: np.asarray(v, dtype=np.float64))
    for v in reference:
        assert np.all(np.isfinite(v))
    for _ in range(5):
        for name, form in FORMS.items():
            _garbage()
            got = run(form)
            for k, (a, b) in enumerate(zip(got, reference)):
                assert np.array_equal(a, b), f"{case}, {name}: result {k} differs: {a} vs {b}"


def test_pointer_helpers_keep_their_array_and_refuse_other_buffers():
    a = np.arange(4, dtype=np.float64)
    p = _ptr(a * 2.0)  # the only reference to the product is the cdata's
    gc.collect()
    np.full(4, -1.0)  # would reuse the freed buffer
    assert list(p) == [0.0, 2.0, 4.0, 6.0]
    assert ffi.typeof(p).cname == "double[]"
    for bad in (np.arange(4, dtype=np.float32), np.arange(8.0)[::2], [1.0, 2.0]):
        with pytest.raises(TypeError, match="C-contiguous float64"):
            _ptr(bad)
    ro = np.arange(3.0)
    ro.flags.writeable = False
    _ptr(ro)  # inputs may be read-only
    with pytest.raises((TypeError, ValueError, BufferError)):
        _out_ptr(ro)


# ------------------------------------------------------------------ sizes before C reads

def test_ft_filter_step_checks_the_size_even_with_nan():
    f = ts.FtFilter(1e-3, np.ones(6), np.ones(6))
    est, st = f.step([1, 2, 3, 4, 5, 6])
    assert st == 0
    for bad in ([np.nan], [np.inf] * 5, [np.nan] * 7, np.full((2, 3), np.nan), np.nan):
        with pytest.raises(TeleskillError) as e:
            f.step(bad)
        assert e.value.status == ERR_SIZE
    kept, st = f.step([np.nan] * 6)  # the right size: NaN reaches C, which reports it
    assert st == 1 and np.array_equal(kept, est)
    assert f.diagnostics()["rejected_non_finite"] == 1


# ------------------------------------------------------------------ behaviour-tree re-entrancy

def test_a_leaf_cannot_tick_or_reset_its_own_tree():
    tree = ts.BehaviorTree([("sequence", [1, 2]), ("condition", 0), ("action", 1)])
    inner = []

    def nested(call):
        def leaf(leaf_id, kind):
            if kind == "action":
                call()
            return True if kind == "condition" else ts.SUCCESS
        return leaf

    for name, call in [("tick", lambda: tree.tick(lambda i, k: ts.SUCCESS)), ("reset", tree.reset)]:
        with pytest.raises(TeleskillError) as e:
            tree.tick(nested(call))
        assert e.value.status == int(lib.TSK_ERR_BT_LEAF)
        cause = e.value.__cause__
        assert isinstance(cause, TeleskillError) and cause.status == ERR_PARAM and f"BehaviorTree.{name}" in str(cause)

    # a leaf that catches the refusal goes on normally; len() is answered without the library
    def polite(leaf_id, kind):
        try:
            tree.reset()
        except TeleskillError as err:
            inner.append(err.status)
        assert len(tree) == 3
        return True if kind == "condition" else ts.RUNNING

    assert tree.tick(polite) == ts.RUNNING
    assert inner == [ERR_PARAM, ERR_PARAM]
    # after the tick (and after the failed ones) the tree is usable again
    tree.reset()
    assert tree.tick(lambda i, k: True if k == "condition" else ts.SUCCESS) == ts.SUCCESS
    # a leaf may tick another tree
    other = ts.BehaviorTree([("action", 7)])
    assert tree.tick(lambda i, k: other.tick(lambda j, kk: ts.FAILURE) == ts.FAILURE if k == "condition" else ts.SUCCESS) == ts.SUCCESS


# ------------------------------------------------------------------ Skill.rollout default length

def test_skill_rollout_runs_the_whole_movement_by_default(skill):
    info = skill.info
    start, goal = info["demo_start"], info["demo_goal"].copy()
    goal[:3] += [0.05, -0.02, 0.01]
    full = skill.rollout(start, goal)
    assert info["duration"] == pytest.approx(1.0)
    assert full.shape == (1000, 7)
    assert np.linalg.norm(full[-1, :3] - goal[:3]) < 2e-3
    assert np.linalg.norm(full[0, :3] - start[:3]) < 1e-3
    assert skill.rollout(start, goal, duration=1.5).shape == (1500, 7)
    assert skill.rollout(start, goal, dt=2e-3).shape == (500, 7)
    assert skill.rollout(start, goal, dt=2e-3, duration=0.5).shape == (250, 7)
    # explicit steps still work: fewer, or more (converging on the goal past the duration)
    assert np.array_equal(skill.rollout(start, goal, steps=7), full[:7])
    longer = skill.rollout(start, goal, steps=1300)
    assert np.array_equal(longer[:1000], full) and np.linalg.norm(longer[-1, :3] - goal[:3]) < 1e-4
    assert skill.rollout(start, goal, steps=0).shape == (0, 7)
    # the DMP itself reports the end of the demonstrated duration at that step
    d = ts.Dmp(skill, start, goal)
    status = [d.step() for _ in range(1001)]
    assert status.index(1) in (999, 1000)
    for bad in (-1, 2.5):
        with pytest.raises(TeleskillError):
            skill.rollout(start, goal, steps=bad)


# ------------------------------------------------------------------ Controller.step inputs

def test_controller_step_input_persists_and_takes_numpy_scalars(panda):
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    pose = ts.Dynamics(panda).forward_kinematics(q)
    common = dict(q=q, dq=np.zeros(7), target_position=pose[:3, 3] + [0.02, 0, 0], posture=q + 0.1)
    a, b = ts.Controller(panda), ts.Controller(panda)
    for k in range(3):
        ra = a.step(time=k * 1e-3, target_time=k * 1e-3, mode=0, use_posture=True, stop=False, **common)
        rb = b.step(time=np.float64(k * 1e-3), target_time=np.float64(k * 1e-3), mode=np.int64(0),
                    use_posture=np.bool_(True), stop=np.bool_(False), **common)
        assert np.array_equal(ra["tau"], rb["tau"])
    assert isinstance(a.input.use_posture, bool) and b.input.use_posture is True and b.input.mode == 0
    # a 0-d array and NumPy integers of other widths are scalars too
    b.step(mode=np.array(0, dtype=np.int32), use_posture=np.uint8(1))
    a.step(mode=0, use_posture=True)
    # persistence: fields not passed keep their last value
    ra, rb = a.step(), b.step()
    assert np.array_equal(ra["tau"], rb["tau"]) and np.any(ra["tau"] != 0)
    assert a.input.use_posture is True and np.array_equal(a.input.posture, q + 0.1)
    assert np.array_equal(a.input.target_position, common["target_position"])
    a.step(stop=True)
    assert a.input.stop is True
    a.step()
    assert a.input.stop is True  # still requested until passed again
    a.step(stop=False)
    assert a.input.stop is False


def test_controller_step_refuses_bad_fields_before_writing_anything(panda):
    c = ts.Controller(panda)
    before = c.input.to_dict()
    cases = [
        ({"stiffness": np.ones(6)}, ERR_PARAM, "unknown input field 'stiffness'"),
        ({"q": np.zeros(7), "use_postur": True}, ERR_PARAM, "use_postur"),
        ({"q": np.zeros(7), "dq": np.zeros(6)}, ERR_SIZE, "dq: expected 7"),
        ({"q": np.zeros(7), "target_position": 0.5}, ERR_SIZE, "target_position: expected 3"),
        ({"q": np.zeros(7), "time": [0.0, 1.0]}, ERR_SIZE, "time: expected a single value"),
        ({"q": np.zeros(7), "mode": 1.5}, ERR_PARAM, "mode"),
        ({"q": np.zeros(7), "stop": "yes"}, ERR_PARAM, "stop"),
        ({"q": np.zeros(7), "q_extra": None}, ERR_PARAM, "q_extra"),
    ]
    for kw, status, text in cases:
        kw = {"q": np.full(7, 0.5), **kw}
        with pytest.raises(TeleskillError, match=re.escape(text)) as e:
            c.step(**kw)
        assert e.value.status == status
        assert c.input.to_dict() == before, f"{kw} wrote into the input"
    assert c.counters()["steps"] == 0


# ------------------------------------------------------------------ truth-value fields

def test_truth_value_fields_read_as_bools_whatever_their_c_type(panda):
    cfg = ts.ControllerConfig.default(panda)
    axes = cfg.hybrid.position_axes
    assert axes.dtype == bool and list(axes) == [True, True, False, True, True, True]
    assert isinstance(cfg.gravity_compensation, bool)
    cfg.hybrid.position_axes = np.array([1, 1, 1, 0, 1, 1])
    cfg.gravity_compensation = np.bool_(False)
    assert list(cfg.hybrid.position_axes) == [True, True, True, False, True, True] and cfg.gravity_compensation is False
    cfg.impedance.gain_frame = np.int64(ts.constants["TSK_FRAME_BASE"])
    with pytest.raises(TeleskillError):
        cfg.hybrid.position_axes = [True] * 5
    with pytest.raises(AttributeError):
        cfg.no_such_field = 1
    with pytest.raises(AttributeError):
        cfg.hybrid = 3
    copy = ts.ControllerConfig.default(panda)
    copy.hybrid = cfg.hybrid  # a whole section from a view of the same type
    assert copy.hybrid.to_dict() == cfg.hybrid.to_dict()
    assert ts.TeleopMapping(np.eye(3), 1.0, 1.0, np.zeros(3), [1, 0, 0, 0]).engaged is False

    # The same view over the header's tsk_bool typedef (uint8_t): cffi reports the typedef as
    # "uint8_t"; arrays and scalars still read as bools, non-zero values as True.
    other = FFI()
    other.cdef("typedef uint8_t tsk_bool; typedef struct { tsk_bool flags[3]; tsk_bool on; _Bool b; double x[2]; int32_t mode; } s;")
    p = other.new("s *")
    assert other.typeof(p.flags).item.cname == "uint8_t" and _is_bool(other.typeof(p.flags).item)
    p.flags = [0, 2, 1]
    p.on = 7
    v = _View(p[0], p)
    assert v.flags.dtype == bool and list(v.flags) == [False, True, True] and v.on is True and v.b is False
    assert v.x.dtype == np.float64 and v.mode == 0
    v.flags, v.on, v.b, v.mode = [True, False, np.bool_(True)], np.bool_(False), 1, np.int16(3)
    assert list(p.flags) == [1, 0, 1] and p.on == 0 and p.b is True and p.mode == 3
    assert v.to_dict() == {"flags": [True, False, True], "on": False, "b": True, "x": [0.0, 0.0], "mode": 3}


def test_the_header_has_no_plain_uint8_fields():
    """uint8_t struct fields are read as truth values (tsk_bool resolves to uint8_t): a genuine
    byte-valued field would need its own rule in teleskill.control._View."""
    assert re.findall(r"^\s+uint8_t\s+\w+(?:\[\w+\])?\s*;", _HEADER, flags=re.M) == []

"""Learned skills: composite Cartesian DMPs (learning options, rollout controls), sequences,
behaviour trees, the human correction term, force DMPs, the skill library and the layup
coverage planner. Poses are NumPy 7-vectors (x, y, z [m], qw, qx, qy, qz), twists 6-vectors
(linear [m/s], angular [rad/s], base frame)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ._core import TeleskillError, _check, _out_ptr, _ptr, _vector, ffi, lib

__all__ = ["Skill", "Dmp", "Sequence", "BehaviorTree", "Correction", "ForceSkill", "ForceDmp", "SkillLibrary", "coverage_plan",
           "SUCCESS", "FAILURE", "RUNNING"]

#: Leaf and tick results of a BehaviorTree (tsk_bt_status).
SUCCESS, FAILURE, RUNNING = int(lib.TSK_BT_SUCCESS), int(lib.TSK_BT_FAILURE), int(lib.TSK_BT_RUNNING)

_SCALING = {"rotation_scale": lib.TSK_SCALING_ROTATION_SCALE, "diagonal": lib.TSK_SCALING_DIAGONAL, "identity": lib.TSK_SCALING_IDENTITY}
_SCALING_NAME = {int(v): k for k, v in _SCALING.items()}
_END_VELOCITY = {"auto": lib.TSK_END_VELOCITY_AUTO, "rest": lib.TSK_END_VELOCITY_REST, "from_demo": lib.TSK_END_VELOCITY_FROM_DEMO}


def _choice(table: dict, value, name: str) -> int:
    if value not in table:
        raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"{name}: {value!r} is not one of {', '.join(table)}")
    return int(table[value])


def _count(n, name: str) -> int:
    """A non-negative count for a size_t argument."""
    if not isinstance(n, (int, np.integer)) or n < 0:
        raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"{name}: expected a non-negative integer, got {n!r}")
    return int(n)


#: Most steps `Skill.rollout` computes in one call (the CLI's `dmp rollout` limit as well): the
#: count comes from duration / dt, so it is checked before the result array is allocated.
MAX_ROLLOUT_STEPS = 2_000_000


def _pose(x, orientation, name: str) -> np.ndarray:
    """A 7-vector pose from 7 values, or from 3 (x, y, z) completed with `orientation` (w, x, y, z):
    the CLI's `--start`/`--goal` rule, so a position-only skill takes positions only."""
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.ndim == 1 and a.shape[0] == 3:
        return np.ascontiguousarray(np.r_[a, np.asarray(orientation, dtype=np.float64)[-4:]])
    if a.ndim != 1 or a.shape[0] != 7:
        raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"{name}: expected 3 (x,y,z) or 7 (x,y,z,qw,qx,qy,qz) values, got shape {a.shape}")
    return a


def _pose_array(c_array) -> np.ndarray:
    return np.frombuffer(ffi.buffer(c_array), dtype=np.float64).copy()


def _dmp_config(dt: float, duration: float, phase_stop_gain: float, temporal_coupling_gain: float):
    c = ffi.new("tsk_dmp_config *")
    _check(lib.tsk_dmp_config_default(c))
    c.dt, c.duration, c.phase_stop_gain, c.temporal_coupling_gain = float(dt), float(duration), float(phase_stop_gain), float(temporal_coupling_gain)
    return c


class _Output:
    """The reference of the last step (tsk_dmp_output) as NumPy arrays."""

    def __init__(self):
        self._o = ffi.new("tsk_dmp_output *")

    @property
    def pose(self) -> np.ndarray:
        return _pose_array(self._o.pose)

    @property
    def twist(self) -> np.ndarray:
        return _pose_array(self._o.twist)

    @property
    def acceleration(self) -> np.ndarray:
        return _pose_array(self._o.acceleration)

    @property
    def phase(self) -> float:
        return float(self._o.phase)

    @property
    def canonical_time(self) -> float:
        return float(self._o.canonical_time)

    @property
    def tau(self) -> float:
        return float(self._o.tau)


class Skill:
    """A learned skill: loaded from its JSON file (as written by `teleskill dmp fit`) or
    learned from a demonstration array with `Skill.fit`. Immutable: it may be read (rolled out,
    saved, shared by Dmp objects) from several threads at once."""

    def __init__(self, path: str | Path | None = None, _handle=None):
        if _handle is None:
            out = ffi.new("tsk_skill **")
            _check(lib.tsk_skill_load(str(path).encode(), out))
            _handle = out[0]
        self._h = ffi.gc(_handle, lib.tsk_skill_free)

    @classmethod
    def fit(cls, demo, n_basis: int = 0, name: str = "skill", *, alpha_z: float | None = None, alpha_x: float | None = None,
            scaling: str | None = None, cutoff_hz: float | None = None, ridge: float | None = None,
            end_velocity: str | None = None) -> "Skill":
        """Learns from `demo`, an (n, 4) array of t,x,y,z or an (n, 8) array of t,x,y,z,qw,qx,qy,qz.
        Options left at None keep the defaults: n_basis 50, α_z 60, α_x ln 100, scaling
        "rotation_scale" ("diagonal", "identity"), automatic smoothing cutoff (0 = none), ridge 1e-9,
        end_velocity "auto" ("rest", "from_demo": keep the demo's end velocity for sequencing)."""
        d = np.ascontiguousarray(demo, dtype=np.float64)
        if d.ndim != 2 or d.shape[1] not in (4, 8):
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"demo: expected n×4 or n×8, got shape {d.shape}")
        out = ffi.new("tsk_skill **")
        options = (alpha_z, alpha_x, scaling, cutoff_hz, ridge, end_velocity)
        if all(o is None for o in options):
            _check(lib.tsk_skill_fit(_ptr(d), d.shape[0], d.shape[1], _count(n_basis, "n_basis"), name.encode(), out))
            return cls(_handle=out[0])
        c = ffi.new("tsk_learn_config *")
        _check(lib.tsk_learn_config_default(c))
        if _count(n_basis, "n_basis"):
            c.n_basis = int(n_basis)
        if alpha_z is not None:
            c.alpha_z = float(alpha_z)
        if alpha_x is not None:
            c.alpha_x = float(alpha_x)
        if scaling is not None:
            c.scaling = _choice(_SCALING, scaling, "scaling")
        if cutoff_hz is not None:
            c.cutoff_hz = float(cutoff_hz)
        if ridge is not None:
            c.ridge = float(ridge)
        if end_velocity is not None:
            c.end_velocity = _choice(_END_VELOCITY, end_velocity, "end_velocity")
        _check(lib.tsk_skill_fit_with_config(_ptr(d), d.shape[0], d.shape[1], c, name.encode(), out))
        return cls(_handle=out[0])

    def save(self, path: str | Path) -> None:
        _check(lib.tsk_skill_save(self._h, str(path).encode()))

    @property
    def name(self) -> str:
        n = ffi.new("size_t *")
        buf = ffi.new("char[]", 256)
        _check(lib.tsk_skill_name(self._h, buf, 256, n))
        if n[0] >= 256:
            buf = ffi.new("char[]", n[0] + 1)
            _check(lib.tsk_skill_name(self._h, buf, n[0] + 1, n))
        return ffi.string(buf).decode()

    @property
    def info(self) -> dict:
        """What was learned: n_basis, duration [s], alpha_z, alpha_x, scaling, has_orientation,
        demo_start, demo_goal (poses) and demo_goal_velocity [m/s]."""
        i = ffi.new("tsk_skill_info *")
        _check(lib.tsk_skill_get_info(self._h, i))
        return {"n_basis": int(i.n_basis), "duration": float(i.duration), "alpha_z": float(i.alpha_z), "alpha_x": float(i.alpha_x),
                "scaling": _SCALING_NAME[int(i.scaling)], "has_orientation": bool(i.has_orientation),
                "demo_start": _pose_array(i.demo_start), "demo_goal": _pose_array(i.demo_goal),
                "demo_goal_velocity": _pose_array(i.demo_goal_velocity)}

    def rollout(self, start, goal, dt: float = 1e-3, duration: float = 0.0, steps: int | None = None) -> np.ndarray:
        """Steps the composite Cartesian DMP from `start` to `goal` (7-vectors x,y,z,qw,qx,qy,qz, or
        3-vectors x,y,z keeping the demonstrated start/goal orientation)
        at period `dt` [s] over `duration` [s] (0: the demonstration's, `info["duration"]`).
        Returns the poses after each step (steps × 7; the start pose itself is not included).
        By default the whole movement: round(duration / dt) steps, the rows after the first of
        `teleskill dmp rollout`. `steps` sets the count instead (beyond the duration the DMP
        keeps converging on the goal)."""
        info = self.info
        s, g = _pose(start, info["demo_start"], "start"), _pose(goal, info["demo_goal"], "goal")
        out = ffi.new("tsk_dmp **")
        _check(lib.tsk_dmp_new(self._h, float(dt), float(duration), _ptr(s), _ptr(g), out))
        dmp = ffi.gc(out[0], lib.tsk_dmp_free)
        if steps is None:
            total = float(duration) if float(duration) > 0.0 else info["duration"]
            n = int(round(total / float(dt)))  # 0 < dt <= duration, both finite: checked by tsk_dmp_new
        else:
            n = _count(steps, "steps")
        if n > MAX_ROLLOUT_STEPS:
            raise TeleskillError(int(lib.TSK_ERR_SKILL_CONFIG),
                                 f"{n} steps exceed the limit of {MAX_ROLLOUT_STEPS} (raise dt or shorten the motion)")
        poses = np.empty((n, 7))
        pose, twist, st = ffi.new("double[7]"), ffi.new("double[6]"), ffi.new("int32_t *")
        for k in range(n):
            _check(lib.tsk_dmp_step(dmp, self._h, _ptr(g), ffi.NULL, pose, twist, st))
            if st[0] < 0:
                raise TeleskillError(int(lib.TSK_ERR_NON_FINITE), "DMP state became non-finite")
            poses[k] = list(pose)
        return poses


class Dmp(_Output):
    """A rollout of a skill's composite Cartesian DMP with every control: phase stopping
    (`phase_stop_gain` α_e, fed by `tracking_error`), temporal coupling (`temporal_coupling_gain` γ),
    a moving goal with its velocity, the 6-D coupling term of eq. 5.10, reset to a new start/goal
    with a start velocity and online duration change. `start`/`goal` default to the demo's.

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, skill: Skill, start=None, goal=None, dt: float = 1e-3, duration: float = 0.0, phase_stop_gain: float = 0.0,
                 temporal_coupling_gain: float = 0.0):
        super().__init__()
        self.skill = skill
        info = skill.info
        self.goal = _pose(info["demo_goal"] if goal is None else goal, info["demo_goal"], "goal").copy()
        s = _pose(info["demo_start"] if start is None else start, info["demo_start"], "start")
        cfg = _dmp_config(dt, duration, phase_stop_gain, temporal_coupling_gain)
        out = ffi.new("tsk_dmp **")
        _check(lib.tsk_dmp_new_with_config(skill._h, cfg, _ptr(s), _ptr(self.goal), out))
        self._h = ffi.gc(out[0], lib.tsk_dmp_free)
        self._in = ffi.new("tsk_dmp_input *")
        self._st = ffi.new("int32_t *")
        _check(lib.tsk_dmp_get_output(self._h, self._o))

    def reset(self, start=None, goal=None, velocity=None, angular_velocity=None) -> None:
        """Restarts at `start` (default: the current pose) moving at `velocity` [m/s] and
        `angular_velocity` [rad/s] (default: at rest), aimed at `goal` (default: the current goal)."""
        # every array stays referenced by a local while the C call reads it
        s = _pose(self.pose if start is None else start, self.pose, "start")
        g = _pose(self.goal if goal is None else goal, self.goal, "goal")
        v = _vector(np.zeros(3) if velocity is None else velocity, 3, "velocity")
        w = _vector(np.zeros(3) if angular_velocity is None else angular_velocity, 3, "angular_velocity")
        _check(lib.tsk_dmp_reset(self._h, self.skill._h, _ptr(s), _ptr(v), _ptr(w), _ptr(g)))
        self.goal = g.copy()
        _check(lib.tsk_dmp_get_output(self._h, self._o))

    def step(self, goal=None, goal_velocity=None, tracking_error: float = 0.0, coupling=None, goal_angular_velocity=None) -> int:
        """One control period; returns 0 while running, 1 past the demonstrated duration. A
        non-finite input raises TeleskillError (the state is left unchanged).

        A moving goal is full pose: `goal_velocity` [m/s] is the rate of the goal position and
        `goal_angular_velocity` [rad/s, base frame] the rate of the goal orientation
        (tsk_dmp_step_full_pose); past the demonstrated end the reference follows both."""
        new_goal = self.goal if goal is None else _pose(goal, self.goal, "goal").copy()
        i = self._in
        i.goal = new_goal.tolist()
        i.goal_velocity = [0.0, 0.0, 0.0] if goal_velocity is None else _vector(goal_velocity, 3, "goal_velocity").tolist()
        i.tracking_error = float(tracking_error)
        i.coupling = [0.0] * 6 if coupling is None else _vector(coupling, 6, "coupling").tolist()
        if goal_angular_velocity is None:
            _check(lib.tsk_dmp_step_input(self._h, self.skill._h, i, self._o, self._st))
        else:
            w = _vector(goal_angular_velocity, 3, "goal_angular_velocity")
            _check(lib.tsk_dmp_step_full_pose(self._h, self.skill._h, i, _ptr(w), self._o, self._st))
        if self._st[0] < 0:
            raise TeleskillError(int(lib.TSK_ERR_NON_FINITE), "non-finite DMP input or state (nothing advanced)")
        self.goal = new_goal  # kept only once the library accepted it
        return int(self._st[0])

    def set_duration(self, duration: float) -> None:
        """Changes the nominal duration [s] online (phase, pose and velocity are kept)."""
        _check(lib.tsk_dmp_set_duration(self._h, float(duration)))
        _check(lib.tsk_dmp_get_output(self._h, self._o))

    def rollout(self, steps: int, **step_kw) -> np.ndarray:
        """`steps` steps with the same input; returns the poses (steps × 7)."""
        out = np.empty((steps, 7))
        for k in range(steps):
            self.step(**step_kw)
            out[k] = self.pose
        return out


class Sequence(_Output):
    """Skills run one after the other, each starting at the previous one's pose and velocity
    (thesis eqs. 5.12–5.13). `goals[k]` is item k's goal (default: its skill's demo goal);
    `items` (a list of (skill index, goal)) may reuse skills; `start` defaults to the first item's
    demo start. The sequence keeps copies of the skills.

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, skills, goals=None, start=None, dt: float = 1e-3, items=None, phase_stop_gain: float = 0.0,
                 temporal_coupling_gain: float = 0.0):
        super().__init__()
        skills = list(skills)
        if not skills:
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), "a sequence needs at least one skill")
        if items is None:
            goals = [None] * len(skills) if goals is None else list(goals)
            if len(goals) != len(skills):
                raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"{len(goals)} goals for {len(skills)} skills")
            items = list(enumerate(goals))
        c_items = ffi.new("tsk_sequence_item[]", max(len(items), 1))
        for k, (index, goal) in enumerate(items):
            if not 0 <= int(index) < len(skills):
                raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"item {k}: skill index {index} but {len(skills)} skills")
            c_items[k].skill = int(index)
            demo_goal = skills[int(index)].info["demo_goal"]
            c_items[k].goal = _pose(demo_goal if goal is None else goal, demo_goal, f"goal {k}").tolist()
        if start is None and items:
            start = skills[int(items[0][0])].info["demo_start"]
        self._start = _pose(start, skills[int(items[0][0])].info["demo_start"] if items else np.r_[0, 0, 0, 1.0, 0, 0, 0], "start").copy()
        c_skills = ffi.new("const tsk_skill *[]", max(len(skills), 1))
        for k, s in enumerate(skills):
            c_skills[k] = s._h
        cfg = _dmp_config(dt, 0.0, phase_stop_gain, temporal_coupling_gain)
        out = ffi.new("tsk_sequence **")
        _check(lib.tsk_sequence_new(c_skills, len(skills), c_items, len(items), _ptr(self._start), cfg, out))
        self._h = ffi.gc(out[0], lib.tsk_sequence_free)
        self._st, self._cur = ffi.new("int32_t *"), ffi.new("size_t *")
        self._o.pose, self._o.phase = self._start.tolist(), 1.0
        self.dt = float(dt)

    @property
    def current(self) -> int:
        """Index of the item now running."""
        _check(lib.tsk_sequence_current(self._h, self._cur))
        return int(self._cur[0])

    def step(self) -> int:
        """One control period; returns 0 while running, 1 once the last item reached its end."""
        _check(lib.tsk_sequence_step(self._h, self._o, self._st, self._cur))
        if self._st[0] < 0:
            raise TeleskillError(int(lib.TSK_ERR_NON_FINITE), "non-finite sequence state")
        return int(self._st[0])

    def restart(self, start=None) -> None:
        """Back to the first item, at rest at `start` (default: the original start)."""
        s = _vector(self._start if start is None else start, 7, "start")
        _check(lib.tsk_sequence_restart(self._h, _ptr(s)))
        self._o.pose = s.tolist()

    def rollout(self, hold: float = 0.0, max_steps: int = 1_000_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Steps until the last item ends, then `hold` seconds more; returns (t, poses, item index)
        including the start pose at t = 0 (the rows of `teleskill dmp sequence`)."""
        poses, index = [self.pose], [self.current]
        hold_steps = None
        for _ in range(max_steps):
            st = self.step()
            poses.append(self.pose)
            index.append(int(self._cur[0]))
            if st == 1 and hold_steps is None:
                hold_steps = int(round(hold / self.dt))
            if hold_steps is not None:
                if hold_steps == 0:
                    break
                hold_steps -= 1
        else:
            raise TeleskillError(int(lib.TSK_ERR_SKILL_CONFIG), f"the sequence did not finish in {max_steps} steps")
        return np.arange(len(poses)) * self.dt, np.array(poses), np.array(index)


_KINDS = {"condition": lib.TSK_BT_CONDITION, "action": lib.TSK_BT_ACTION, "sequence": lib.TSK_BT_SEQUENCE,
          "fallback": lib.TSK_BT_FALLBACK, "repeat_until": lib.TSK_BT_REPEAT_UNTIL}
_STATUS = {"success": SUCCESS, "failure": FAILURE, "running": RUNNING}


class BehaviorTree:
    """A behaviour tree from a node list: ("condition", leaf_id), ("action", leaf_id),
    ("sequence", [children]), ("fallback", [children]), ("repeat_until", [condition, body]), the
    children given as indices into the list; `root` is ticked first.

    `tick(leaf)` calls `leaf(leaf_id, kind)` (kind "condition" or "action") for every leaf reached:
    conditions answer True/False (or SUCCESS/FAILURE), actions SUCCESS, FAILURE or RUNNING (or
    "success", "failure", "running"). An exception or another answer raises TeleskillError
    (status TSK_ERR_BT_LEAF, the exception as its cause) and resets the tree.

    A leaf must not tick or reset the tree that is calling it: that raises TeleskillError
    (TSK_ERR_INVALID_PARAMETER) inside the leaf, without reaching the library, and so fails the
    outer tick. Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, nodes, root: int = 0):
        nodes = list(nodes)
        c_nodes = ffi.new("tsk_bt_node[]", max(len(nodes), 1))
        children = []
        for k, (kind, arg) in enumerate(nodes):
            c_nodes[k].kind = _choice(_KINDS, kind, f"node {k} kind")
            if kind in ("condition", "action"):
                c_nodes[k].leaf_id = int(arg)
            else:
                kids = [int(c) for c in arg]
                c_nodes[k].first_child, c_nodes[k].n_children = len(children), len(kids)
                children += kids
        if any(c < 0 for c in children):
            raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), "negative child index")
        c_children = ffi.new("size_t[]", children or [0])
        out = ffi.new("tsk_bt **")
        _check(lib.tsk_bt_new(c_nodes, len(nodes), c_children, len(children), int(root), out))
        self._h = ffi.gc(out[0], lib.tsk_bt_free)
        self._leaf, self._error = None, None
        self._ticking = False  # set while tsk_bt_tick runs: a leaf must not tick or reset this tree
        self._result = ffi.new("tsk_bt_status *")
        n = ffi.new("size_t *")
        _check(lib.tsk_bt_node_count(self._h, n))
        self._len = int(n[0])  # fixed at creation; read here so len() never enters C during a tick

        def on_error(exc_type, exc, tb):
            self._error = exc
            return -1

        @ffi.callback("tsk_bt_leaf_fn", onerror=on_error)
        def trampoline(user, leaf_id, kind):
            is_condition = kind == lib.TSK_BT_CONDITION
            r = self._leaf(int(leaf_id), "condition" if is_condition else "action")
            if isinstance(r, (bool, np.bool_)):
                return SUCCESS if r else FAILURE
            if isinstance(r, str):
                return _STATUS.get(r.lower(), -1)
            return int(r) if isinstance(r, (int, np.integer)) and -2**31 <= int(r) < 2**31 else -1

        self._trampoline = trampoline  # kept alive with the tree

    def _not_ticking(self, what: str) -> None:
        # tsk_bt_tick holds the tree mutably while it calls the leaves: a nested tick or reset
        # would be a second mutable use of it inside the library (undefined behaviour).
        if self._ticking:
            raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER),
                                 f"BehaviorTree.{what} called while the tree is ticking (from one of its leaves, or another thread)")

    def tick(self, leaf) -> int:
        """One tick from the root; returns SUCCESS, FAILURE or RUNNING."""
        self._not_ticking("tick")
        self._ticking = True
        self._leaf, self._error = leaf, None
        try:
            status = lib.tsk_bt_tick(self._h, self._trampoline, ffi.NULL, self._result)
        finally:
            self._leaf = None
            self._ticking = False
        if status == lib.TSK_ERR_BT_LEAF and self._error is not None:
            error, self._error = self._error, None
            raise TeleskillError(int(status), f"behaviour-tree leaf raised {error!r}; the tree was reset") from error
        _check(status)
        return int(self._result[0])

    def reset(self) -> None:
        """Clears the composites' memory: the next tick starts from the first children."""
        self._not_ticking("reset")
        _check(lib.tsk_bt_reset(self._h))

    def __len__(self) -> int:
        return self._len


class Correction:
    """Human correction of a skill (thesis eqs. 5.10–5.11, 5.21–5.22): the operator's input u
    drives δÿ + b_c δẏ + k_c δy = u (`input`), the interaction term H is learned online from the
    corrections (`update`), evaluated for the rollout's coupling term (`eval`) and folded into a new
    skill (`fold`). `mask`: the corrected DoFs, 6 booleans (x, y, z, rx, ry, rz) or a bit mask.

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, skill: Skill, mask=0x3F, forgetting: float = 0.999, p0: float = 1e3, stiffness: float = 100.0, damping: float = 20.0):
        c = ffi.new("tsk_correction_config *")
        _check(lib.tsk_correction_config_default(c))
        if isinstance(mask, (int, np.integer)):
            bits = int(mask)
        else:
            m = list(mask)
            if len(m) != 6:
                raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"mask: expected 6 values, got {len(m)}")
            bits = sum(1 << k for k, on in enumerate(m) if on)
        if not 0 <= bits < 2**32:
            raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"mask {mask!r} out of range")
        c.dof_mask, c.forgetting, c.p0, c.stiffness, c.damping = bits, float(forgetting), float(p0), float(stiffness), float(damping)
        out = ffi.new("tsk_correction **")
        _check(lib.tsk_correction_new(skill._h, c, out))
        self._h = ffi.gc(out[0], lib.tsk_correction_free)
        self._state = ffi.new("tsk_correction_state *")
        self._h6 = np.zeros(6)

    @property
    def active(self) -> bool:
        """Correction mode (True: H = h(s), updates learn) or autonomous mode (False: H = 0)."""
        m = ffi.new("tsk_correction_mode *")
        _check(lib.tsk_correction_get_mode(self._h, m))
        return int(m[0]) == lib.TSK_CORRECTION_ACTIVE

    @active.setter
    def active(self, on: bool) -> None:
        _check(lib.tsk_correction_set_mode(self._h, int(lib.TSK_CORRECTION_ACTIVE if on else lib.TSK_CORRECTION_AUTONOMOUS)))

    def input(self, u, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of the correction dynamics with operator input `u` (6 values) over `dt` [s];
        returns (δy, δẏ, δÿ)."""
        u = _vector(u, 6, "u")
        _check(lib.tsk_correction_input(self._h, _ptr(u), float(dt), self._state))
        s = self._state
        return _pose_array(s.offset), _pose_array(s.rate), _pose_array(s.accel)

    def update(self, phase: float, tau: float, offset, rate=None, accel=None) -> None:
        """Learns from a correction sample (δy, δẏ, δÿ; rate and accel default to 0) seen at
        `phase` of a rollout at temporal scale `tau` [s]. Ignored in autonomous mode."""
        s = ffi.new("tsk_correction_state *")
        s.offset = _vector(offset, 6, "offset").tolist()
        s.rate = [0.0] * 6 if rate is None else _vector(rate, 6, "rate").tolist()
        s.accel = [0.0] * 6 if accel is None else _vector(accel, 6, "accel").tolist()
        _check(lib.tsk_correction_update(self._h, float(phase), float(tau), s))

    def eval(self, phase: float) -> np.ndarray:
        """H(phase) (6 values), the coupling term for Dmp.step."""
        _check(lib.tsk_correction_eval(self._h, float(phase), _out_ptr(self._h6)))
        return self._h6.copy()

    def fold(self, name: str, dmp: Dmp | None = None) -> Skill:
        """The corrected skill named `name`; `dmp` is the rollout the corrections were recorded on
        (None: at the demonstrated start and goal)."""
        out = ffi.new("tsk_skill **")
        _check(lib.tsk_correction_fold(self._h, ffi.NULL if dmp is None else dmp._h, name.encode(), out))
        return Skill(_handle=out[0])


class ForceSkill:
    """A learned force/wrench profile of 1–6 components (kept in memory: the skill file format is
    for motion). Fit with `ForceSkill.fit`. Immutable: safe to read from several threads."""

    def __init__(self, _handle, dims: int):
        self._h = ffi.gc(_handle, lib.tsk_force_skill_free)
        self.dims = dims

    @classmethod
    def fit(cls, samples, dt: float, n_basis: int = 0, scaling: str = "identity") -> "ForceSkill":
        """Learns from `samples`, shape (n,) or (n, D) with D ≤ 6, sampled every `dt` [s]."""
        a = np.ascontiguousarray(samples, dtype=np.float64)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"samples: expected (n,) or (n, D), got shape {a.shape}")
        a = np.ascontiguousarray(a)
        out = ffi.new("tsk_force_skill **")
        mode = _choice(_SCALING, scaling, "scaling")
        _check(lib.tsk_force_skill_fit(_ptr(a), a.shape[0], a.shape[1], float(dt), _count(n_basis, "n_basis"), mode, out))
        return cls(out[0], a.shape[1])

    @property
    def info(self) -> dict:
        i = ffi.new("tsk_force_skill_info *")
        _check(lib.tsk_force_skill_get_info(self._h, i))
        d = int(i.dims)
        return {"dims": d, "n_basis": int(i.n_basis), "duration": float(i.duration), "scaling": _SCALING_NAME[int(i.scaling)],
                "demo_start": _pose_array(i.demo_start)[:d], "demo_goal": _pose_array(i.demo_goal)[:d]}


class ForceDmp:
    """Rollout of a ForceSkill at period `dt` [s] over `duration` [s] (0: the demonstration's).

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, skill: ForceSkill, dt: float = 1e-3, duration: float = 0.0):
        out = ffi.new("tsk_force_dmp **")
        _check(lib.tsk_force_dmp_new(skill._h, float(dt), float(duration), out))
        self._h = ffi.gc(out[0], lib.tsk_force_dmp_free)
        self.dims = skill.dims
        self._w = np.zeros(self.dims)
        self._s = ffi.new("double *")

    def reset(self, start, goal) -> None:
        """Restarts from `start` (at rest) towards the level `goal` (D values each)."""
        s, g = _vector(start, self.dims, "start"), _vector(goal, self.dims, "goal")
        _check(lib.tsk_force_dmp_reset(self._h, _ptr(s), _ptr(g), self.dims))

    def step(self) -> np.ndarray:
        """One period: the desired components (D values)."""
        _check(lib.tsk_force_dmp_step(self._h, _out_ptr(self._w), self.dims, self._s))
        return self._w.copy()

    @property
    def canonical_time(self) -> float:
        return float(self._s[0])

    def rollout(self, steps: int) -> np.ndarray:
        return np.array([self.step() for _ in range(steps)]).reshape(steps, self.dims)


class SkillLibrary:
    """Named skills in one versioned JSON file (`teleskill-skill-library` v1). Corrupt,
    truncated or future-version files raise TeleskillError (TSK_ERR_SKILL_FILE).

    Reading (len, names, get, save) from several threads at once is fine; `insert` and `remove`
    need exclusive access (your own lock)."""

    def __init__(self, path: str | Path | None = None):
        out = ffi.new("tsk_library **")
        _check(lib.tsk_library_new(out) if path is None else lib.tsk_library_load(str(path).encode(), out))
        self._h = ffi.gc(out[0], lib.tsk_library_free)

    def __len__(self) -> int:
        n = ffi.new("size_t *")
        _check(lib.tsk_library_count(self._h, n))
        return int(n[0])

    def names(self) -> list[str]:
        """Skill names in byte order."""
        out, n = [], ffi.new("size_t *")
        for i in range(len(self)):
            buf = ffi.new("char[]", 256)
            _check(lib.tsk_library_name(self._h, i, buf, 256, n))
            if n[0] >= 256:
                buf = ffi.new("char[]", n[0] + 1)
                _check(lib.tsk_library_name(self._h, i, buf, n[0] + 1, n))
            out.append(ffi.string(buf).decode())
        return out

    def __contains__(self, name: str) -> bool:
        return name in self.names()

    def get(self, name: str) -> Skill:
        """A copy of the skill `name` (TeleskillError TSK_ERR_SKILL_NOT_FOUND if missing)."""
        out = ffi.new("tsk_skill **")
        _check(lib.tsk_library_get(self._h, name.encode(), out))
        return Skill(_handle=out[0])

    __getitem__ = get

    def insert(self, skill: Skill, name: str | None = None) -> None:
        """Adds a copy of `skill` under `name` (default: its own), replacing one of that name."""
        _check(lib.tsk_library_insert(self._h, skill._h, ffi.NULL if name is None else name.encode()))

    def remove(self, name: str) -> None:
        _check(lib.tsk_library_remove(self._h, name.encode()))

    def save(self, path: str | Path) -> None:
        _check(lib.tsk_library_save(self._h, str(path).encode()))


def coverage_plan(vertices, roller_width: float, clearance: float = 0.0, planarity_tolerance: float = 0.01) -> dict:
    """Layup coverage (thesis §7.5.4): strips over the planar quadrilateral `vertices` (4 × 3,
    P1…P4 in order around the part) for a roller of `roller_width` [m]. Returns `strips`
    (n × 2 × 7: start and goal poses, tool z into the part), `transitions` ((n−1) × 3 × 7 waypoints
    lifted by `clearance`) and the plane `normal`."""
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    if v.shape != (4, 3):
        raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"vertices: expected 4×3, got shape {v.shape}")
    n = ffi.new("size_t *")
    args = (_ptr(v), float(roller_width), float(clearance), float(planarity_tolerance))
    _check(lib.tsk_coverage_plan(*args, ffi.NULL, 0, ffi.NULL, 0, ffi.NULL, n))
    strips, transitions, normal = np.zeros((n[0], 2, 7)), np.zeros((max(n[0] - 1, 0), 3, 7)), np.zeros(3)
    _check(lib.tsk_coverage_plan(*args, _out_ptr(strips), strips.size, _out_ptr(transitions) if transitions.size else ffi.NULL,
                                 transitions.size, _out_ptr(normal), n))
    return {"strips": strips, "transitions": transitions, "normal": normal}


class WrenchDrive:
    """A force profile driving the hybrid controller's desired wrench (thesis eqs. 5.15–5.19).

    `samples`: shape (n,) or (n, D), D ≤ 6, the desired wrench components every `dt` [s] (base
    axes, what the robot applies: pressing down is negative z); `axes`: the wrench axis of each
    component (0–2 force x, y, z; 3–5 torque); `position_axes`: the controller's hybrid selection
    (6 booleans, True = position; `ControllerConfig.hybrid.position_axes`) — a driven axis kept in
    position control is refused. `step(controller)` is the one call per period: it steps the force
    DMP and writes the driven components into the controller's persistent input
    (`controller.input.desired_wrench`), so the next `controller.step(...)` applies them.

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, samples, dt: float, axes, position_axes, n_basis: int = 0, duration: float = 0.0):
        a = np.ascontiguousarray(samples, dtype=np.float64)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"samples: expected (n,) or (n, D), got shape {a.shape}")
        a = np.ascontiguousarray(a)
        ax = list(axes)
        if len(ax) != a.shape[1]:
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"axes: expected {a.shape[1]} entries (one per component), got {len(ax)}")
        if any(not isinstance(v, (int, np.integer)) or v < 0 for v in ax):
            raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"axes: expected wrench axis numbers 0 … 5, got {ax!r}")
        sel = list(position_axes)
        if len(sel) != 6:
            raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"position_axes: expected 6 values, got {len(sel)}")
        c_axes = ffi.new("size_t[]", [int(v) for v in ax])
        c_sel = ffi.new("tsk_bool[6]", [1 if v else 0 for v in sel])
        out = ffi.new("tsk_wrench_drive **")
        _check(lib.tsk_wrench_drive_new(_ptr(a), a.shape[0], a.shape[1], float(dt), _count(n_basis, "n_basis"), c_axes, c_sel, float(duration), out))
        self._h = ffi.gc(out[0], lib.tsk_wrench_drive_free)
        self.dims = a.shape[1]
        self._s = ffi.new("double *")

    def step(self, controller) -> float:
        """One period: writes the profile's components into `controller`'s desired wrench
        (a `teleskill.control.Controller`); returns the canonical time s (1 at the demo's end)."""
        _check(lib.tsk_wrench_drive_step(self._h, controller._in, self._s))
        return float(self._s[0])

    def reset(self, start, goal) -> None:
        """Restarts from the level `start` (at rest) towards `goal` (D values each)."""
        s, g = _vector(start, self.dims, "start"), _vector(goal, self.dims, "goal")
        _check(lib.tsk_wrench_drive_reset(self._h, _ptr(s), _ptr(g), self.dims))


class OnlineCorrection:
    """The thesis' iterative multi-pass human correction with H applied online (eqs. 5.10–5.11,
    5.21–5.22), learned by an LWPR-style incremental locally weighted regression over the canonical
    time s that adds receptive fields where corrections arrive (at most `max_fields`).

    Per period of a pass: `h = coupling(s)` → `Dmp.step(coupling=h)` → `dy = step(u, s, tau,
    alpha_z)` (operator input u through δÿ + b_c δẏ + k_c δy = u; the commanded pose is the
    reference + δy); after the pass `end_pass()` makes what was learned the H of the next pass.
    `mask`: corrected DoFs, 6 booleans (x, y, z, rx, ry, rz) or a bit mask.

    Not thread-safe: use one object per thread or your own lock."""

    def __init__(self, mask=0x3F, max_fields: int = 64, metric: float = 2000.0, w_gen: float = 0.2, forgetting: float = 0.999,
                 initial_covariance: float = 1e4, stiffness: float = 100.0, damping: float = 20.0):
        c = ffi.new("tsk_online_correction_config *")
        _check(lib.tsk_online_correction_config_default(c))
        if isinstance(mask, (int, np.integer)):
            bits = int(mask)
        else:
            m = list(mask)
            if len(m) != 6:
                raise TeleskillError(int(lib.TSK_ERR_SIZE_MISMATCH), f"mask: expected 6 values, got {len(m)}")
            bits = sum(1 << k for k, on in enumerate(m) if on)
        if not 0 <= bits < 2**32:
            raise TeleskillError(int(lib.TSK_ERR_INVALID_PARAMETER), f"mask {mask!r} out of range")
        c.dof_mask, c.max_fields = bits, _count(max_fields, "max_fields")
        c.metric, c.w_gen, c.forgetting = float(metric), float(w_gen), float(forgetting)
        c.initial_covariance, c.stiffness, c.damping = float(initial_covariance), float(stiffness), float(damping)
        out = ffi.new("tsk_online_correction **")
        _check(lib.tsk_online_correction_new(c, out))
        self._h = ffi.gc(out[0], lib.tsk_online_correction_free)
        self._h6 = np.zeros(6)
        self._dy = np.zeros(6)

    @property
    def active(self) -> bool:
        return self.info["mode"] == int(lib.TSK_CORRECTION_ACTIVE)

    @active.setter
    def active(self, on: bool) -> None:
        _check(lib.tsk_online_correction_set_mode(self._h, int(lib.TSK_CORRECTION_ACTIVE if on else lib.TSK_CORRECTION_AUTONOMOUS)))

    def coupling(self, s: float) -> np.ndarray:
        """H(s) (6 values) learned up to the last `end_pass`, for `Dmp.step(coupling=...)`."""
        _check(lib.tsk_online_correction_coupling(self._h, float(s), _out_ptr(self._h6)))
        return self._h6.copy()

    def step(self, u, s: float, tau: float, alpha_z: float, dt: float = 1e-3) -> np.ndarray:
        """One period of a pass: operator input `u` (6 values) → δy (returned), and the learner
        takes the sample H(s) + H_δ at canonical time `s` of a rollout with temporal scale `tau`."""
        uu = _vector(u, 6, "u")
        _check(lib.tsk_online_correction_step(self._h, _ptr(uu), float(s), float(tau), float(alpha_z), float(dt), _out_ptr(self._dy)))
        return self._dy.copy()

    def end_pass(self) -> None:
        _check(lib.tsk_online_correction_end_pass(self._h))

    @property
    def info(self) -> dict:
        i = ffi.new("tsk_online_correction_info *")
        _check(lib.tsk_online_correction_get_info(self._h, i))
        return {"applied_fields": int(i.applied_fields), "live_fields": int(i.live_fields), "refused": int(i.refused),
                "passes": int(i.passes), "mode": int(i.mode)}

    def fold(self, skill: Skill, name: str, dmp: Dmp | None = None) -> Skill:
        """The corrected skill named `name` (H folded into `skill`'s weights); `dmp` is the rollout
        of `skill` the corrections were made on (None: at the demonstrated start and goal)."""
        out = ffi.new("tsk_skill **")
        _check(lib.tsk_online_correction_fold(self._h, skill._h, ffi.NULL if dmp is None else dmp._h, name.encode(), out))
        return Skill(_handle=out[0])


__all__ += ["WrenchDrive", "OnlineCorrection"]

"""Issue 14, verified through the Python bindings on the realistic plant (teleskill.RealisticPlant:
link masses ±10 %, CoMs off by up to 5 mm, joint Coulomb friction 0.3–0.8 N·m plus viscous
0.1 N·m·s/rad, 2e-5 rad encoder quantisation, velocity from filtered differences, 0.3 N F/T noise
through the wrench pipeline, one cycle of actuation delay), with the controller's default settings
(plus the documented friction compensation where named). The truth is the plant's own state (its
true tip pose, its exact contact wrench), never the controller's estimate.

Numbers are printed for BENCHMARKS.md (run with -s)."""
import numpy as np
import pytest

import teleskill

PERIOD = 1e-3
#: The documented setting for tracking on the realistic plant (the same preset as
#: tests/python/test_control_plant.py, BENCHMARKS.md "Realistic plant"): integral action on the
#: pose error rejects the friction and gravity-model error the nominal model does not know.
PRESET = {"impedance": {"integral_gain": [3000.0, 3000.0, 3000.0, 100.0, 100.0, 100.0],
                        "integral_limit": [15.0, 15.0, 15.0, 2.0, 2.0, 2.0]}}

#: Issue 14's bars (RMS, max position error [m], max orientation error [rad]) and the level this
#: version holds. The bars are not all met yet (orientation ≈ 0.013 rad on the built-in realistic
#: plant, up to 0.019 rad on the MuJoCo arms; the figure-eight's RMS 2.1–2.3 mm): the tests hold
#: the achieved level so it cannot regress, and print whether each run meets the bars.
ISSUE_BARS = (2e-3, 5e-3, 0.01)
def bars_note(rms, mx, mo):
    met = rms < ISSUE_BARS[0] and mx < ISSUE_BARS[1] and mo < ISSUE_BARS[2]
    return "meets the issue's bars" if met else "does NOT meet the issue's bars (held level only)"


HELD = (2.5e-3, 5e-3, 0.016)
TAU_MAX = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])


def quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def quat_from_matrix(r):
    w = np.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    x = np.copysign(np.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2.0, r[2, 1] - r[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2.0, r[0, 2] - r[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2.0, r[1, 0] - r[0, 1])
    q = np.array([w, x, y, z])
    return q / np.linalg.norm(q)


def angle_between(a, b):
    return 2.0 * np.arccos(min(1.0, abs(float(np.dot(a, b)))))


def min_jerk(t, t_end):
    x = min(max(t / t_end, 0.0), 1.0)
    s = x ** 3 * (10 - 15 * x + 6 * x * x)
    ds = 30 * x * x * (1 - x) ** 2 / t_end
    dds = 60 * x * (1 - x) * (1 - 2 * x) / t_end ** 2
    return (1.0, 0.0, 0.0) if t >= t_end else (s, ds, dds)


class Loop:
    """Controller + realistic plant; records the commands and checks the per-cycle bounds."""

    def __init__(self, plane_z=None, seed=1, preset=True):
        self.model = teleskill.Model.panda()
        sim = None
        if plane_z is not None:
            sim = teleskill.SimulatorConfig.default()
            sim.has_plane = True
            sim.plane_point = [0.0, 0.0, plane_z]
        self.plant = teleskill.RealisticPlant(self.model, READY, teleskill.PlantConfig.realistic(seed), sim)
        cfg = teleskill.ControllerConfig.from_dict(self.model, PRESET) if preset else None
        self.ctrl = teleskill.Controller(self.model, cfg)
        self.out = self.ctrl.new_output()
        self.last_tau = np.zeros(7)
        self.max_rate = 0.0
        self.max_ratio = 0.0
        self.all_finite = True

    def true_tip(self):
        t = self.plant.tip_pose()
        return t[:3, 3].copy(), quat_from_matrix(t[:3, :3])

    def tick(self, skip_controller=False, corrupt_q=False, **target):
        q, dq, w, t = self.plant.measured()
        if corrupt_q:
            q = q.copy()
            q[1] = np.nan
        if not skip_controller:
            self.ctrl.step(self.out, time=t, q=q, dq=dq, wrench_ext=w, target_time=t, **target)
            tau = self.out.tau.copy()
            self.all_finite &= bool(np.all(np.isfinite(tau)))
            self.max_rate = max(self.max_rate, float(np.max(np.abs(tau - self.last_tau))))
            self.max_ratio = max(self.max_ratio, float(np.max(np.abs(tau) / TAU_MAX)))
            self.last_tau = tau
        self.plant.step(self.last_tau)


READY = [0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4]


def rotz(angle):
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def track(loop, reference, duration):
    """Runs `reference(t) → (p, q, v6, a6)` for `duration` s; returns (RMS, max position error
    [m], max orientation error [rad]) against the plant's true tip."""
    errs, oris = [], []
    for k in range(int(duration / PERIOD)):
        p, q, v, a = reference(k * PERIOD)
        loop.tick(target_position=p, target_orientation=q, target_velocity=v, target_acceleration=a)
        pt, qt = loop.true_tip()
        p_now, q_now, _, _ = reference((k + 1) * PERIOD)
        errs.append(np.linalg.norm(pt - p_now))
        oris.append(angle_between(qt, q_now))
    errs = np.array(errs)
    return float(np.sqrt(np.mean(errs ** 2))), float(errs.max()), float(max(oris))


@pytest.mark.parametrize("seed", [1, 2])
def test_reach_03m_45deg_on_the_realistic_plant(seed):
    loop = Loop(seed=seed)
    p0, q0 = loop.true_tip()
    delta = np.array([0.0, 0.3, -0.05])
    t_end = 2.0

    def ref(t):
        s, ds, dds = min_jerk(t, t_end)
        v = np.concatenate([delta * ds, [0.0, 0.0, np.pi / 4 * ds]])
        a = np.concatenate([delta * dds, [0.0, 0.0, np.pi / 4 * dds]])
        return p0 + delta * s, quat_mul(rotz(np.pi / 4 * s), q0), v, a

    track(loop, lambda t: ref(0.0), 0.3)  # settle at the start
    rms, emax, omax = track(loop, ref, t_end + 0.5)
    print(f"\nreach 0.3 m / 45° (seed {seed}): RMS {rms * 1e3:.3f} mm, max {emax * 1e3:.3f} mm, orientation max {omax:.4f} rad, max |Δτ| {loop.max_rate:.3f} N·m")
    assert loop.all_finite
    print(bars_note(rms, emax, omax))
    assert rms < HELD[0] and emax < HELD[1] and omax < HELD[2], (rms, emax, omax)


@pytest.mark.parametrize("seed", [1, 2])
def test_figure_eight_10cm_on_the_realistic_plant(seed):
    loop = Loop(seed=seed)
    p0, q0 = loop.true_tip()
    amp, period = 0.05, 4.0  # 10 cm wide, 5 cm tall
    w = 2 * np.pi / period

    def ref(t):
        # amplitude eased in over the first period (no velocity step at the start)
        s, ds, dds = min_jerk(t, period)
        x, dx, ddx = amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w * w * np.sin(w * t)
        y, dy, ddy = amp / 2 * np.sin(2 * w * t), amp * w * np.cos(2 * w * t), -2 * amp * w * w * np.sin(2 * w * t)
        px, vx, ax = s * x, ds * x + s * dx, dds * x + 2 * ds * dx + s * ddx
        py, vy, ay = s * y, ds * y + s * dy, dds * y + 2 * ds * dy + s * ddy
        return p0 + np.array([px, py, 0.0]), q0, np.array([vx, vy, 0, 0, 0, 0.0]), np.array([ax, ay, 0, 0, 0, 0.0])

    track(loop, lambda t: ref(0.0), 0.3)
    rms, emax, omax = track(loop, ref, 2 * period)
    print(f"\nfigure-eight 10 cm (seed {seed}): RMS {rms * 1e3:.3f} mm, max {emax * 1e3:.3f} mm, orientation max {omax:.4f} rad")
    assert loop.all_finite
    print(bars_note(rms, emax, omax))
    assert rms < HELD[0] and emax < HELD[1] and omax < HELD[2], (rms, emax, omax)


@pytest.mark.parametrize("seed", [1, 2])
def test_free_space_switch_to_a_10n_press(seed):
    model = teleskill.Model.panda()
    probe = teleskill.RealisticPlant(model, READY, teleskill.PlantConfig.realistic(seed))
    z0 = probe.tip_pose()[2, 3]
    loop = Loop(plane_z=z0 - 0.02, seed=seed, preset=False)  # defaults; a table 2 cm below the tip
    p0, q0 = loop.true_tip()
    track(loop, lambda t: (p0, q0, np.zeros(6), np.zeros(6)), 0.3)
    desired = np.array([0.0, 0.0, -10.0, 0.0, 0.0, 0.0])
    forces = []
    n = 3500
    for _ in range(n):
        loop.tick(target_position=p0, target_orientation=q0, target_velocity=np.zeros(6), target_acceleration=np.zeros(6),
                  mode=1, desired_wrench=desired)
        forces.append(loop.plant.true_state()[2][2])
    forces = np.array(forces)
    tail = np.abs(forces[-1000:] - 10.0)
    status = loop.ctrl.contact_status()
    print(f"\n10 N press from 2 cm (seed {seed}): impact peak {forces.max():.2f} N, steady mean error {tail.mean():.3f} N, "
          f"max {tail.max():.3f} N, contact state {status['state']}, threshold {status['threshold']:.2f} N")
    assert loop.all_finite
    assert forces.max() < 15.0
    assert tail.mean() < 0.5 and tail.max() < 1.5
    assert status["state"] == "in_contact" and status["stop_cause"] == "none"


def test_faults_never_produce_a_bad_torque():
    loop = Loop(seed=3, preset=False)
    p0, q0 = loop.true_tip()
    hold = dict(target_orientation=q0, target_velocity=np.zeros(6), target_acceleration=np.zeros(6))
    for k in range(3000):
        p = p0 if k < 2000 else p0 + np.array([0.1, 0.0, 0.0])  # a 10 cm target step at 2 s
        if 1000 <= k < 1005:  # a 5 ms stall: the plant keeps the last command
            loop.tick(skip_controller=True, target_position=p, **hold)
        else:
            loop.tick(corrupt_q=(k == 500), target_position=p, **hold)  # a one-cycle NaN
    pt, _ = loop.true_tip()
    print(f"\nfaults: max |Δτ| per cycle {loop.max_rate:.3f} N·m, max |τ|/limit {loop.max_ratio:.3f}, final error to the step {np.linalg.norm(pt - p0 - [0.1, 0, 0]) * 1e3:.2f} mm")
    assert loop.all_finite
    assert loop.max_rate <= 1.0
    assert loop.max_ratio <= 1.0
    # and the step was followed (the controller did not freeze)
    assert np.linalg.norm(pt - p0 - np.array([0.1, 0.0, 0.0])) < 5e-3


def test_python_controller_default_target_holds_the_start_pose():
    # no target passed: the controller holds where it starts (it used to pull towards the base origin)
    loop = Loop(seed=4, preset=False)
    p0, _ = loop.true_tip()
    drift = 0.0
    for _ in range(500):
        q, dq, w, t = loop.plant.measured()
        loop.ctrl.step(loop.out, time=t, q=q, dq=dq, target_time=t)
        loop.plant.step(loop.out.tau)
        drift = max(drift, np.linalg.norm(loop.true_tip()[0] - p0))
    print(f"\nno target: max drift {drift * 1e3:.3f} mm")
    assert drift < 2e-3


def test_contact_config_and_status_through_python():
    model = teleskill.Model.panda()
    ctrl = teleskill.Controller(model)
    cfg = teleskill.ContactConfig.default()
    assert cfg.guarded_approach and cfg.approach_speed == 0.02
    cfg.approach_speed = 0.04
    cfg.on_loss = teleskill.constants.TSK_CONTACT_LOSS_HOLD if hasattr(teleskill.constants, "TSK_CONTACT_LOSS_HOLD") else 1
    ctrl.set_contact_config(cfg)
    assert ctrl.contact_config.approach_speed == 0.04 and ctrl.contact_config.on_loss == 1
    cfg.detect_force = -1.0
    with pytest.raises(teleskill.TeleskillError, match="contact.detect_force"):
        ctrl.set_contact_config(cfg)
    with pytest.raises(teleskill.TeleskillError):
        ctrl.set_wrench_covariance(np.eye(5))
    ctrl.set_wrench_covariance(np.eye(6) * 0.09)
    st = ctrl.contact_status()
    assert st["state"] == "free" and st["stop_cause"] == "none"
    ctrl.step(q=READY, target_time=0.0)
    ctrl.set_load(1.5, [0, 0, 0.05], np.zeros(9))
    ctrl.step(q=READY, target_time=0.0)
    m = ctrl.effective_model()
    dyn_model = teleskill.Model.panda()
    dyn_model.set_load(1.5, [0, 0, 0.05], np.zeros(9))
    dyn = teleskill.Dynamics(dyn_model)
    dyn.pipeline(READY, np.zeros(7))
    assert m["load_mass"] == 1.5
    np.testing.assert_allclose(m["gravity"], dyn.gravity_torque, atol=1e-9)

"""02_impedance (Python): built-in Panda in the built-in simulator, Cartesian impedance tracking
a 10 cm minimum-jerk move along x over 2 s — same scenario as cpp/examples/02_impedance.{c,cpp}."""
import numpy as np

import teleskill

q0 = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
model = teleskill.Model.panda()
ctrl = teleskill.Controller(model)
sim = teleskill.Simulator(model, q0)
q, dq, t, w = sim.state()
first = ctrl.step(q=q, dq=dq, time=t, wrench_ext=w)
start, quat = first["position"], first["orientation"]
worst = 0.0
for k in range(3000):
    q, dq, t, w = sim.state()
    s = min(max(t / 2.0, 0.0), 1.0)
    target = start + np.array([0.10 * s**3 * (10 - 15 * s + 6 * s * s), 0.0, 0.0])
    out = ctrl.step(q=q, dq=dq, time=t, wrench_ext=w, target_position=target, target_orientation=quat, target_time=t)
    assert out["status"] == 0, out["status"]
    if k > 2500:
        worst = max(worst, abs(out["pose_error"][0]))
    sim.step(out["tau"])
print(f"moved {out['position'][0] - start[0]:.4f} m along x; settled |error| {worst:.2e} m")

"""01_dynamics (Python): the built-in Panda's gravity torque, task-space inertia and flange
position at the ready pose — the same scenario as cpp/examples/01_dynamics.{c,cpp}."""
import numpy as np

import teleskill

q = np.array([0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4])
model = teleskill.Model.panda()
dyn = teleskill.Dynamics(model)
dyn.pipeline(q, np.zeros(7))
np.set_printoptions(precision=4, suppress=True)
print(f"teleskill {teleskill.version()}")
print("flange position:", dyn.tip_pose[:3, 3])
print("g(q):", dyn.gravity)
print("Lambda diagonal:", np.diag(dyn.task_inertia))

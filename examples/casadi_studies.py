"""CasADi studies on the Denso HSR: inverse kinematics, a time-optimal timing of the seed's
sweep, and the generated Functions inside your own Opti problem.

Run from anywhere after ``pip install -e .``:  python examples/casadi_studies.py
"""

from __future__ import annotations

import casadi
import numpy as np

from derive.studies.optimize import inverse_kinematics, modules_for, time_scaling
from derive.studies.trajectory import seed_sweep

hsr = modules_for("denso_hsr")  # .numpy and .casadi: the generated modules, in memory

# 1. Inverse kinematics: position plus the yaw a SCARA controls, IPOPT under the hood.
target = hsr.numpy.forward([0.4, -0.9, 30.0, 1.2])
q = inverse_kinematics("denso_hsr", target)
print("IK solution q =", np.round(q, 6))
print("position error [mm] =", np.linalg.norm(hsr.numpy.forward(q)[:3, 3] - target[:3, 3]))

# 2. Shortest timing of the seed's sweep: tool speed <= 800 mm/s, joint rates <= 2-3 rad/s.
timing = time_scaling("denso_hsr", seed_sweep().q, tool_speed_limit=800.0,
                      joint_velocity_limits=[2.0, 3.0, 50.0, 3.0])
print(f"sweep duration: {timing.times[-1]:.3f} s (the seed's sinusoids take 1 s)")

# 3. Your own problem: the generated casadi.Functions accept Opti variables.
opti = casadi.Opti()
joints = opti.variable(hsr.robot.dof)
position = hsr.casadi.forward(joints)[:3, 3]
linear_jacobian = hsr.casadi.jacobian(joints)[:3, :2]  # columns of phi and theta
opti.minimize(-casadi.det(linear_jacobian[:2, :]) ** 2)  # most manipulable ...
opti.subject_to(position[0] == 300.0)  # ... on the line x = 300 mm
opti.subject_to(opti.bounded(-np.pi, joints[:2], np.pi))
opti.subject_to(joints[2:] == 0)
opti.set_initial(joints, [0.1, 1.0, 0.0, 0.0])
opti.solver("ipopt", {"expand": True, "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})
best = opti.solve().value(joints)
print("most manipulable configuration on x = 300 mm:", np.round(best, 4))

"""Instructions per bound call, ours against Pinocchio's Python, counted by
callgrind: a figure the machine's load does not move (bench/report.py's
timings do).

    for n in 1000 3000; do valgrind --tool=callgrind --callgrind-out-file=/dev/null \\
        .venv/bin/python bench/bindings_icount.py four $n 2>&1 | grep Collected; done

The instructions of one call are (I(3000) - I(1000)) / 2000 minus the same for
`noop` (the Python loop and lambda). Cases: noop, wrist (one
Kinematics.wrist_position), four (W, T, J_W, g: four calls), kinematics (one
Kinematics.kinematics), pin (Pinocchio's four on the exported URDF).
"""

import sys
from pathlib import Path

import numpy as np

import freewrist as fw

sys.path.insert(0, str(Path(__file__).resolve().parent))

kin = fw.Kinematics(fw.ApolloModel())
q6 = np.asarray(fw.nominal_joints())
q3 = q6[:3].copy()
case, n = sys.argv[1], int(sys.argv[2])
if case == "pin":
    from pinocchio_model import PinocchioApollo

    ref = PinocchioApollo(fw.ApolloModel())
calls = {
    "noop": lambda: None,
    "wrist": lambda: kin.wrist_position(q3),
    "four": lambda: (kin.wrist_position(q3), kin.tip_position(q6), kin.wrist_jacobian(q3), kin.gravity_torque(q3)),
    "kinematics": lambda: kin.kinematics(q6),
    "pin": lambda: (ref.wrist_position(q3), ref.tip_position(q6), ref.wrist_jacobian(q3), ref.gravity_torque(q3)),
}
f = calls[case]
for _ in range(n):
    f()

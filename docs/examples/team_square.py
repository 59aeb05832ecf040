"""Teams: four unicycles keep a square, avoid an obstacle and each other, and take their barycenter to a goal.

Each robot is driven through a point 2 cm ahead of its axle, u_i = (v_i, omega_i); the
team's input is u = (u_1, ..., u_4) and TeamState.of stacks the points' Jacobians.
The stack, highest priority first (the cascade, inequalities for the safety distances):

1. each robot's obstacle clearance and every close pair's clearance, side by side;
2. the square about the barycenter;
3. the barycenter to the goal.
"""

import numpy as np

import hqp
from hqp import robots
from hqp.tasks import Barycenter, EachRobot, Formation, ObstacleClearance, RobotClearance, TeamState

V_MAX, OMEGA_MAX, DT = 0.05, np.radians(130), 0.05
SQUARE = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])  # offsets from the barycenter [m]
OBSTACLE, GOAL = np.array([0.60, 0.03]), np.array([1.20, 0.0])

robot = robots.Unicycle(v_max=V_MAX, omega_max=OMEGA_MAX)
points = [robots.OffsetPoint(offset=0.02, v_max=V_MAX, omega_max=OMEGA_MAX) for _ in SQUARE]

stack = [
    [
        EachRobot(task=ObstacleClearance(center=OBSTACLE, safe_distance=0.08, gain=2.0), within=0.15),
        RobotClearance(safe_distance=0.06, detection_distance=0.15, gain=2.0),
    ],
    Formation(offsets=SQUARE),
    Barycenter(goal=GOAL, gain=0.5),
]
bounds = [p.bounds() for p in points]  # each robot's (v, omega) limits, side by side
lb, ub = np.concatenate([b[0] for b in bounds]), np.concatenate([b[1] for b in bounds])
controller = hqp.Controller(stack, method="hqp", lb=lb, ub=ub)

# the axles 2 cm behind the square's corners, heading along x
states = [np.array([x - 0.02, y, 0.0]) for x, y in SQUARE]
to_obstacle = to_robot = np.inf
for _ in range(1200):  # 60 s at 50 ms
    team = TeamState.of(points, states)
    u = controller.solve(team).u.reshape(-1, 2)
    states = [robot.step(s, ui, DT) for s, ui in zip(states, u)]
    p = team.positions
    to_obstacle = min(to_obstacle, float(np.min(np.linalg.norm(p - OBSTACLE, axis=1))))
    to_robot = min(to_robot, float(np.min(np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(p)))))

final = TeamState.of(points, states).positions
barycenter = final.mean(axis=0)
formation_rms = float(np.sqrt(np.mean(np.sum((final - barycenter - SQUARE) ** 2, axis=1))))
print(
    f"barycenter {barycenter.round(4)} m (goal {GOAL}), formation RMS error {100 * formation_rms:.2f} cm, "
    f"closest to the obstacle {100 * to_obstacle:.2f} cm, closest two robots {100 * to_robot:.2f} cm"
)

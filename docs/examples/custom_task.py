"""Tutorial: a behaviour of your own, in a stack under the obstacle task.

The new task: keep the robot on the horizontal line y = y_line (say, a corridor's
centre line). Its task variable is the point's y coordinate; its Jacobian with respect
to the point's position (x, y) is [0, 1]. That is all a task has to say.
"""

import numpy as np

import hqp
from hqp import robots
from hqp.tasks import MoveToGoal, ObstacleAvoidance, PointState, Task, TaskValue


class FollowLine(Task):
    """sigma = y_p, J = [0, 1], sigma_d = y_line [m]."""

    def __init__(self, y_line: float, **kwargs):
        super().__init__(**kwargs)
        self.y_line = y_line

    def evaluate(self, point: PointState) -> TaskValue:
        return TaskValue(sigma=[point.position[1]], jacobian=[[0.0, 1.0]], sigma_d=[self.y_line])


# the robot: a unicycle driven through a point 2 cm ahead of its axle, u = (v, omega)
robot = robots.Unicycle(v_max=0.05, omega_max=np.radians(130))
point_of = robots.OffsetPoint(offset=0.02, v_max=0.05, omega_max=np.radians(130))

# the obstacle task carries the paper's activation: closer than 10 cm and the level below
# driving toward it; line and goal share the level below, the line weighted twice the goal
obstacle = ObstacleAvoidance(center=(0.30, 0.01), safe_distance=0.08, detection_distance=0.10, gain=10.0)
line = FollowLine(0.0, gain=2.0, weight=2.0, name="follow_line")
goal = MoveToGoal(goal=(0.60, 0.0), gain=1.0, name="move_to_goal")

lb, ub = point_of.bounds()
controller = hqp.Controller([obstacle, [line, goal]], method="strict", lb=lb, ub=ub)
state = np.array([0.0, 0.03, 0.0])
closest = np.inf
for _ in range(400):  # 20 s at 50 ms
    u = controller.solve(PointState.of(point_of, state)).u  # u = (v, omega), scaled into the limits
    state = robot.step(state, u, 0.05)
    closest = min(closest, float(np.linalg.norm(point_of.position(state) - obstacle.center)))

final = point_of.position(state)
print(f"final point {final.round(4)} m, closest approach to the obstacle {100 * closest:.2f} cm")

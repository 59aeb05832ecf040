"""Make the figures of docs/robots.md: ``python docs/make_figures.py`` (writes docs/figures/)."""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import hqp
import robots
from hqp.tasks import MoveToGoal, ObstacleAvoidance, PointState, stack

OUT = Path(__file__).parent / "figures"
SAT = robots.SATURATION["move_to_goal"]
GOAL, OBSTACLE, DT = np.array([0.40, -0.03]), np.array([0.20, -0.05]), 0.05


def closed_loop(cp, method, start, with_obstacle, steps=500):
    loop = hqp.HierarchySolver(method) if method != "hqp" else hqp.HierarchySolver("hqp", "daqp")
    uni = robots.Unicycle(v_max=SAT.v_max, omega_max=SAT.omega_max)
    lb, ub = cp.bounds()
    state = np.array(start, float)
    path = [state.copy()]
    goal = MoveToGoal(goal=GOAL)
    obstacle = ObstacleAvoidance(center=OBSTACLE, gain=10.0)
    for _ in range(steps):
        point = PointState.of(cp, state)
        tasks = [obstacle, goal] if with_obstacle and obstacle.is_active(point, goal.velocity(point)) else [goal]
        u = loop.solve(stack(point, tasks), lb=lb, ub=ub).u
        state = (
            cp.drive.step(state, u, DT)
            if isinstance(cp, robots.WheelSpeeds)
            else uni.step(state, cp.command(state, u), DT)
        )
        path.append(state.copy())
    return np.array(path)


def robots_figure():
    holo = robots.HolonomicPoint(controller=robots.HeadingController(v_max=SAT.v_max, omega_max=SAT.omega_max))
    offset = robots.OffsetPoint(offset=0.02, v_max=SAT.v_max, omega_max=SAT.omega_max)
    wheels = robots.WheelSpeeds(
        drive=robots.DifferentialDrive(wheel_radius=0.008, wheelbase=0.053, wheel_speed_max=SAT.v_max / 0.008),
        offset=0.02,
    )
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.3))
    start = [0.0, 0.0, 2.5]  # facing away from the goal
    for cp, label, method in (
        (holo, "holonomic point + heading controller (nsb)", "nsb"),
        (offset, "offset point, u = (v, ω) (hqp, limits as bounds)", "hqp"),
        (wheels, "wheel speeds, u = (ω_R, ω_L) (hqp, wheel limits)", "hqp"),
    ):
        path = closed_loop(cp, method, start, with_obstacle=False)
        pts = np.array([cp.position(s) for s in path])
        a.plot(100 * pts[:, 0], 100 * pts[:, 1], label=label)
    a.plot(*(100 * GOAL), "g*", ms=12)
    a.set(
        title="move-to-goal from a start facing away (θ₀ = 2.5 rad)", xlabel="x [cm]", ylabel="y [cm]", aspect="equal"
    )
    a.legend(fontsize=7, loc="lower right")
    circle = np.linspace(0, 2 * np.pi, 200)
    b.plot(100 * (OBSTACLE[0] + 0.08 * np.cos(circle)), 100 * (OBSTACLE[1] + 0.08 * np.sin(circle)), "k-", lw=0.8)
    for method, style in (("nsb", "--"), ("strict", "-")):
        path = closed_loop(offset, method, [0.0, 0.0, 0.0], with_obstacle=True, steps=600)
        pts = np.array([offset.position(s) for s in path])
        b.plot(100 * pts[:, 0], 100 * pts[:, 1], style, label=f"{method} on u = (v, ω)")
    b.plot(*(100 * GOAL), "g*", ms=12)
    b.set(
        title="offset point with the obstacle: Eq. (6) in (v, ω) stalls",
        xlabel="x [cm]",
        ylabel="y [cm]",
        aspect="equal",
    )
    b.legend(fontsize=8)
    fig.tight_layout()
    OUT.mkdir(exist_ok=True)
    fig.savefig(OUT / "control_points.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    robots_figure()
    print(f"figures written to {OUT}")

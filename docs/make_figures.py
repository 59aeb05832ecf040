"""Make the figures of the docs: ``python docs/make_figures.py`` (writes docs/figures/, prints timings).

robots.md: control_points.png. teams.md: team_square.png. reproduction.md: the paper's Figs. 10-12 (fig10_12.png) and
14-17 (fig14_paths.png, fig15_timeline.png, fig17_velocities.png), our missions
(corridor.png, patrol.png), and the wall time of every shipped mission.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import hqp
from hqp import robots
from hqp.tasks import (
    Barycenter,
    EachRobot,
    Formation,
    MoveToGoal,
    ObstacleAvoidance,
    ObstacleClearance,
    PointState,
    RobotAvoidance,
    RobotClearance,
    TeamState,
)

OUT = Path(__file__).parent / "figures"
SAT = robots.SATURATION["move_to_goal"]
GOAL, OBSTACLE, DT = np.array([0.40, -0.03]), np.array([0.20, -0.05]), 0.05


def closed_loop(cp, method, start, with_obstacle, steps=500):
    uni = robots.Unicycle(v_max=SAT.v_max, omega_max=SAT.omega_max)
    lb, ub = cp.bounds()
    state = np.array(start, float)
    path = [state.copy()]
    goal = MoveToGoal(goal=GOAL)
    obstacle = ObstacleAvoidance(center=OBSTACLE, gain=10.0)  # the paper's activation, applied by the controller
    options = {"solver": "daqp"} if method == "hqp" else {}
    ctrl = hqp.Controller([obstacle, goal] if with_obstacle else [goal], method=method, lb=lb, ub=ub, **options)
    for _ in range(steps):
        u = ctrl.solve(PointState.of(cp, state)).u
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


MISSIONS = Path(__file__).parent.parent / "missions"


def team_stacks(obstacle, square):
    """The two team stacks of teams.md: NSB with per-robot and per-pair rules; the cascade, set-based."""
    nsb = [
        EachRobot(task=ObstacleAvoidance(center=obstacle, safe_distance=0.08, detection_distance=0.10, gain=10.0)),
        RobotAvoidance(safe_distance=0.06, detection_distance=0.10, gain=10.0),
        Formation(offsets=square, gain=0.5),
        Barycenter(goal=(1.2, 0.0), gain=0.1),
    ]
    cascade = [
        [
            EachRobot(task=ObstacleClearance(center=obstacle, safe_distance=0.08, gain=2.0), within=0.15),
            RobotClearance(safe_distance=0.06, detection_distance=0.15, gain=2.0),
        ],
        Formation(offsets=square),
        Barycenter(goal=(1.2, 0.0)),
    ]
    return {"nsb": nsb, "hqp": cascade}


def team_figure():
    """Four holonomic points in a square round an obstacle: NSB and the set-based cascade."""
    obstacle, v_max = np.array([0.60, 0.03]), 0.05
    square = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    fig, axes = plt.subplots(3, 1, figsize=(10, 8.5), gridspec_kw={"height_ratios": [1, 1, 1.1]})
    styles = {"nsb": "-", "hqp": "--"}
    for row, (method, stack) in enumerate(team_stacks(obstacle, square).items()):
        ctrl = hqp.Controller(stack, method=method, lb=[-v_max] * 8, ub=[v_max] * 8)
        p, path, to_obstacle, to_robot = square.copy(), [square.copy()], [], []
        for _ in range(1400):
            p = p + DT * ctrl.solve(TeamState.holonomic(p)).u.reshape(4, 2)
            path.append(p.copy())
            to_obstacle.append(np.min(np.linalg.norm(p - obstacle, axis=1)))
            to_robot.append(np.min(np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(4)))
        path = np.array(path)
        ax = axes[row]
        ax.add_patch(plt.Circle(100 * obstacle, 8, fill=False, ls="--", color="tab:red", label="safety circle, 8 cm"))
        ax.plot(*(100 * obstacle), "x", color="tab:red")
        for k in (0, 180, 240, 300, len(path) - 1):  # the square at 0, 9, 12, 15 s (passing) and at the end
            ring = np.vstack((path[k], path[k][:1]))
            label = "the team at 0, 9, 12, 15, 70 s" if k == 0 else None
            ax.plot(100 * ring[:, 0], 100 * ring[:, 1], color="0.75", lw=0.6, label=label)
        for i in range(4):
            ax.plot(100 * path[:, i, 0], 100 * path[:, i, 1], lw=1.4, label=f"robot {i}")
        ax.plot(120, 0, "*", color="k", ms=10, label="barycenter goal")
        names = [" + ".join(t.label for t in (level if isinstance(level, list) else [level])) for level in stack]
        ax.set(aspect="equal", xlim=(-15, 135), ylim=(-16, 16), ylabel="y [cm]")
        ax.set_title(f"method={method!r}:  " + "  >  ".join(names), fontsize=9)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
        t = DT * np.arange(1, len(to_obstacle) + 1)
        low = axes[2]
        low.plot(t, 100 * np.array(to_obstacle), styles[method], color="tab:red", label=f"{method}: robot to obstacle")
        low.plot(t, 100 * np.array(to_robot), styles[method], color="tab:blue", label=f"{method}: robot to robot")
    axes[1].set_xlabel("x [cm]")
    axes[2].axhline(8, color="tab:red", ls=":", lw=0.8)
    axes[2].axhline(6, color="tab:blue", ls=":", lw=0.8)
    axes[2].set(xlabel="t [s]", ylabel="smallest distance [cm]", ylim=(0, 25), xlim=(0, 40))
    axes[2].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    fig.savefig(OUT / "team_square.png", dpi=100)
    plt.close(fig)


def mission_figures():
    from hqp.mission import load_mission
    from hqp.sim import Simulation, outputs
    from hqp.sim.summary import summarize

    move = load_mission(MISSIONS / "move_to_goal.yaml")
    runs = {m: Simulation(move, coordination=m).run() for m in ("layered", "motor_schema", "nsb")}
    outputs.figure(move, runs, OUT / "fig10_12.png")

    kick = load_mission(MISSIONS / "kick_to_goal.yaml")
    results = []
    for seed in range(8):
        trace = Simulation(kick, seed=seed).run()
        results.append((seed, trace, summarize(kick, trace, "nsb", None, seed)["result"]))
    fig, ax = plt.subplots(figsize=(8, 5.5))
    f, g = kick.world.field, kick.world.goal
    ax.plot(
        100 * np.array([f.x_min, f.x_max, f.x_max, f.x_min, f.x_min]),
        100 * np.array([f.y_min, f.y_min, f.y_max, f.y_max, f.y_min]),
        "k-",
        lw=0.6,
    )
    ax.plot([100 * g.center[0]] * 2, [100 * (g.center[1] - g.width / 2), 100 * (g.center[1] + g.width / 2)], "g-", lw=5)
    for seed, trace, result in results:
        pts, ball = trace.robot().point, trace.robot().ball
        (line,) = ax.plot(
            100 * pts[:, 0],
            100 * pts[:, 1],
            "-",
            lw=1,
            label=f"seed {seed}: {result['kicks']} kick(s), {'scored' if result['scored'] else 'missed'}",
        )
        ax.plot(100 * ball[:, 0], 100 * ball[:, 1], "--", color=line.get_color(), lw=1)
        ax.plot(100 * ball[-1, 0], 100 * ball[-1, 1], "o", color=line.get_color(), mfc="none")
    ax.plot(100 * ball[0, 0], 100 * ball[0, 1], "ko")
    ax.plot(100 * kick.world.rest[0], 100 * kick.world.rest[1], "ks", mfc="none", ms=8)
    ax.set(
        title="kick-to-goal, 8 seeds: robot (solid) and ball (dashed)", xlabel="x [cm]", ylabel="y [cm]", aspect="equal"
    )
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(OUT / "fig14_paths.png", dpi=100)
    plt.close(fig)
    two = next((t for _, t, r in results if r["scored"] and r["kicks"] >= 2), results[0][1])
    outputs.figure(kick, {"a run with a second kick": two}, OUT / "fig15_timeline.png")
    one = next(t for _, t, r in results if r["scored"] and r["kicks"] == 1)
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
    cmd = one.robot().command
    a.plot(one.t, 100 * cmd[:, 0])
    a.set(ylabel="v [cm/s]", title="commanded velocities, a one-kick run (cf. Fig. 17)")
    b.plot(one.t, np.degrees(cmd[:, 1]))
    b.set(ylabel="ω [deg/s]", xlabel="t [s]")
    fig.tight_layout()
    fig.savefig(OUT / "fig17_velocities.png", dpi=100)
    plt.close(fig)

    timings = []
    for name in ("move_to_goal", "kick_to_goal", "corridor", "patrol"):
        m = load_mission(MISSIONS / f"{name}.yaml")
        trace = Simulation(m).run()
        if name in ("corridor", "patrol"):
            outputs.figure(m, {m.coordination.method: trace}, OUT / f"{name}.png")
        timings.append((name, m.simulation.duration, trace.wall_time, float(np.mean(trace.step_times))))
    print("| mission | simulated [s] | wall [s] | faster than real time | controller per step [ms] |")
    print("| --- | --- | --- | --- | --- |")
    for name, dur, wall, step in timings:
        print(f"| {name} | {dur:.0f} | {wall:.2f} | {dur / wall:.0f}x | {1000 * step:.2f} |")


def team_mission_figures():
    """The team missions' figures (formation under three schemes, escort, flock, the IR-SIM platoon), step times."""
    from hqp.mission import load_mission
    from hqp.sim import simulation_for, team_outputs

    form = load_mission(MISSIONS / "formation.yaml")
    runs = {m: simulation_for(form, coordination=m).run() for m in ("nsb", "motor_schema", "layered")}
    team_outputs.figure(form, runs, OUT / "formation_compare.png")
    timings = [("formation (nsb)", 4, runs["nsb"])]
    for name in ("escort", "flock", "irsim_platoon"):
        m = load_mission(MISSIONS / f"{name}.yaml")  # irsim_platoon: the irsim extra
        trace = simulation_for(m).run()
        team_outputs.figure(m, {m.coordination.method: trace}, OUT / f"{name}.png")
        timings.append((f"{name} ({m.coordination.method})", len(trace.names), trace))
    print("| mission | robots | simulated [s] | wall [s] | faster than real time | controller per step [ms] |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, n, tr in timings:
        dur, wall, step = tr.t[-1], tr.wall_time, 1000 * np.mean(tr.step_times)
        print(f"| {name} | {n} | {dur:.0f} | {wall:.2f} | {dur / wall:.0f}x | {step:.2f} |")


if __name__ == "__main__":
    OUT.mkdir(exist_ok=True)
    robots_figure()
    team_figure()
    mission_figures()
    team_mission_figures()
    print(f"figures written to {OUT}")

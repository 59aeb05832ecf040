"""hqp against IR-SIM's RVO on the circle swap: N robots to the antipodal points, 20 and 100 robots.

Both run in the same IR-SIM world (missions/irsim/swap.yaml, scaled for 100 robots): hqp through
hqp.integrations.irsim (inter-robot clearance on top, each robot's goal below; methods hqp, nsb,
strict), RVO as IR-SIM's own behaviour. IR-SIM's flags count arrivals and collisions; the
controller's time and IR-SIM's step are timed apart. Prints a table and writes
docs/figures/irsim_swap.png (python docs/examples/irsim_swap.py; a few minutes here).
"""

import copy
import tempfile
import time
from pathlib import Path

import irsim
import numpy as np
import yaml

from hqp.integrations.irsim import IrsimController

WORLD = Path(__file__).resolve().parents[2] / "missions" / "irsim" / "swap.yaml"
FIGURE = Path(__file__).resolve().parents[1] / "figures" / "irsim_swap.png"
METHODS = ("hqp", "nsb", "strict", "rvo")  # hqp's three methods, IR-SIM's RVO
RVO = {"name": "rvo", "vxmax": 1.0, "vymax": 1.0, "acce": 1.0, "factor": 1.0, "mode": "rvo", "wander": False}


def world(robots: int, behaviour: dict | None) -> str:
    w = yaml.safe_load(WORLD.read_text())
    scale = 1 if robots <= 20 else 2  # 100 robots: a circle of 10 m in a 24 m world
    w["world"]["width"] = w["world"]["height"] = 12 * scale
    w["world"]["offset"] = [-6 * scale, -6 * scale]
    w["robot"][0]["number"] = robots
    w["robot"][0]["distribution"]["radius"] = 5.0 * scale
    if behaviour is not None:
        w["robot"][0]["behavior"] = copy.deepcopy(behaviour)
    path = Path(tempfile.mkdtemp()) / "swap.yaml"
    path.write_text(yaml.safe_dump(w))
    return str(path)


def run(robots: int, method: str, steps: int = 1500) -> dict:
    env = irsim.make(world(robots, RVO if method == "rvo" else None), headless=True, display=False)
    controller = IrsimController.from_env(env, method=method) if method != "rvo" else None
    least, collided, arrived_at, control, stepping, paths = np.inf, set(), None, [], [], []
    for k in range(steps):
        t0 = time.perf_counter()
        commands = controller.step(env) if controller else None  # hqp's hierarchy over the team
        t1 = time.perf_counter()
        env.step(commands)  # IR-SIM: kinematics, collisions, arrival (RVO: its behaviour too)
        control.append(t1 - t0)
        stepping.append(time.perf_counter() - t1)
        c = np.array([r.state.ravel()[:2] for r in env.robot_list])
        paths.append(c)
        d = np.linalg.norm(c[:, None] - c[None], axis=2) + np.eye(robots) * 1e9
        least = min(least, float(d.min()))
        collided |= {r.name for r in env.robot_list if r.collision}
        if all(r.arrive for r in env.robot_list):
            arrived_at = (k + 1) * env.step_time
            break
    arrived = sum(r.arrive for r in env.robot_list)
    env.end(0)  # its logger sinks now: collected inside a later irsim.make, they deadlock loguru
    return {
        "arrived": arrived,
        "collided": len(collided),
        "least": least,
        "time": arrived_at,
        "control": float(np.median(control)),
        "world": float(np.median(stepping)),
        "paths": np.array(paths),
    }


def main() -> None:
    results = {(n, m): run(n, m) for n in (20, 100) for m in METHODS}
    print(
        "| robots | method | arrived | robots in a collision | closest centres [m] | all arrived at [s] "
        "| controller [ms] | per robot [µs] | IR-SIM step [ms] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for (n, m), r in results.items():
        when = f"{r['time']:.1f}" if r["time"] else f"not in {len(r['paths']) * 0.1:.0f} s"
        own = "-" if m == "rvo" else f"{1000 * r['control']:.2f} | {1e6 * r['control'] / n:.0f}"
        own = "- | -" if m == "rvo" else own
        print(
            f"| {n} | {m} | {r['arrived']}/{n} | {r['collided']} | {r['least']:.3f} | {when} | {own} "
            f"| {1000 * r['world']:.2f} |"
        )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(METHODS), figsize=(4.2 * len(METHODS), 4.6))
    for ax, m in zip(axes, METHODS):
        r = results[(20, m)]
        for i in range(r["paths"].shape[1]):
            ax.plot(r["paths"][:, i, 0], r["paths"][:, i, 1], lw=0.8)
        ax.set(
            title=f"{m}: {r['arrived']}/20 arrived, {r['collided']} collided\nclosest centres {r['least']:.2f} m",
            xlabel="x [m]",
            ylabel="y [m]",
            aspect="equal",
        )
    fig.tight_layout()
    fig.savefig(FIGURE, dpi=90)
    print(f"wrote {FIGURE}")


if __name__ == "__main__":
    main()

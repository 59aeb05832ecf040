"""The numbers the docs quote from runs, recomputed from fresh runs: the pages cannot drift from the code.

``python docs/claims.py`` runs every claim and lists those a page states differently;
``python docs/claims.py --write`` puts the fresh numbers into the pages.
``tests/test_docs_claims.py`` runs the same claims (the long ones under ``-m slow``).

A claim is a page, a regular expression matching the sentence that states the numbers
(a group around each), and the text those numbers have in a fresh run, formatted as the
page writes them. Every run is deterministic (fixed seeds). A run whose trajectory
depends on the last bits of the CPU's floating-point kernels (crowds of robots: a
different rounding, a different pass of two robots) is quoted by what does not change
(arrived, no collision, a margin kept), with a claim that checks exactly that, or by a
number with the spread measured between CPUs, which the page states and the claim allows
(``tolerance``).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


@dataclass(frozen=True)
class Claim:
    """``pattern`` in ``page`` states ``values()`` (each group of the pattern one of them)."""

    name: str
    page: str
    pattern: str
    values: Callable[[], tuple[str, ...]]
    slow: bool = False
    #: how far each fresh number may be from the page's (the spread between CPUs the page states); exact if empty
    tolerance: tuple[float, ...] = ()

    def agrees(self, stated: tuple[str, ...], fresh: tuple[str, ...]) -> bool:
        """``True`` if the fresh numbers are the page's, each to within its tolerance."""
        if not self.tolerance:
            return stated == fresh
        return len(stated) == len(fresh) and all(
            abs(float(a) - float(b)) <= tol + 1e-9 for a, b, tol in zip(stated, fresh, self.tolerance, strict=True)
        )

    def stated(self) -> tuple[str, ...]:
        """The numbers the page states (the pattern's groups); an error if the page lacks the sentence."""
        text = self.path.read_text("utf-8")
        found = re.search(self.pattern, text)
        if found is None:
            raise LookupError(f"{self.page}: no sentence matches {self.pattern!r} ({self.name})")
        return found.groups()

    def write(self, values: tuple[str, ...]) -> bool:
        """Put ``values`` into the page's sentence; ``True`` if the page changed."""
        path = self.path
        text = path.read_text("utf-8")
        found = re.search(self.pattern, text)
        if found is None:
            raise LookupError(f"{self.page}: no sentence matches {self.pattern!r} ({self.name})")
        pieces, pos = [], 0
        for k, value in enumerate(values, start=1):
            pieces += [text[pos : found.start(k)], value]
            pos = found.end(k)
        new = "".join(pieces) + text[pos:]
        if new != text:
            path.write_text(new, "utf-8")
        return new != text

    @property
    def path(self) -> Path:
        return ROOT / self.page if self.page == "README.md" else DOCS / self.page


# -- runs (each made once) ----------------------------------------------------------------------
@cache
def run(mission: str, *overrides: str, method: str | None = None, seed: int | None = None):
    """``(spec, trace, summary)`` of ``mission`` (a path under the repository) run as ``hqp run`` would."""
    from hqp.mission import load_mission
    from hqp.sim import simulation_for
    from hqp.sim.summary import summarize

    spec = load_mission(ROOT / mission, list(overrides))
    sim = simulation_for(spec, coordination=method, seed=seed)
    trace = sim.run()
    return spec, trace, summarize(spec, trace, sim.method, sim.solver_name, sim.seed)


@cache
def example(script: str) -> str:
    """What ``python docs/examples/<script>`` prints."""
    done = subprocess.run(
        [sys.executable, str(DOCS / "examples" / script)], capture_output=True, text=True, check=True, timeout=600
    )
    return done.stdout


def number(text: str, pattern: str) -> float:
    found = re.search(pattern, text)
    if found is None:
        raise LookupError(f"{pattern!r} not in the output {text!r}")
    return float(found.group(1))


def result(mission: str, *overrides: str, method: str | None = None, seed: int | None = None) -> dict:
    return run(mission, *overrides, method=method, seed=seed)[2]["result"]


def cm(x: float, digits: int = 2) -> str:
    return f"{100 * x:.{digits}f}"


def mm(x: float, digits: int = 1) -> str:
    return f"{1000 * x:.{digits}f}"


# -- what the pages quote -----------------------------------------------------------------------
def _custom_task() -> tuple[str, ...]:
    out = example("custom_task.py")
    x, closest = number(out, r"final point \[\s*([-\d.]+)"), number(out, r"obstacle ([\d.]+) cm")
    return f"{x:.2f}", f"{closest:.2f}"


def _kicks(seeds: int) -> tuple[int, int, int, int]:
    """Over seeds ``0..seeds-1`` of kick_to_goal: scored and at rest, those with more kicks, scored, at rest."""
    rows = [result("missions/kick_to_goal.yaml", seed=s) for s in range(seeds)]
    at_rest = [r["scored"] and r["goal_reached"] for r in rows]
    return (
        sum(at_rest),
        sum(ok and r["kicks"] > 1 for ok, r in zip(at_rest, rows)),
        sum(r["scored"] for r in rows),
        sum(at_rest),
    )


def _formation_row(method: str) -> tuple[str, ...]:
    r = result("missions/formation.yaml", method=method)
    error = f"{1000 * r['final_error']:.0f}" if not r["goal_reached"] else mm(r["final_error"])
    return error, mm(r["formation_error"]), cm(r["min_clearance"]["obstacle"]), cm(r["min_robot_distance"], 1)


def _team_square() -> tuple[str, ...]:
    out = example("team_square.py")
    obstacle, robots = number(out, r"obstacle ([\d.]+) cm"), number(out, r"robots ([\d.]+) cm")
    return f"{obstacle:.2f}", f"{robots:.0f}"


def _flock(*overrides: str) -> tuple[str, ...]:
    r = result("missions/flock.yaml", *overrides)
    return cm(r["min_robot_distance"]), mm(r["inside_robot_distance"])


def _irsim_obstacles_row(method: str, sensing: str) -> tuple[str, ...]:
    """Arrival time and the body's least distance to the circle and to the square (shapely, from the world file)."""
    import shapely
    import yaml

    _, trace, summary = run("missions/irsim_obstacles.yaml", f"controller.sensing={sensing}", method=method)
    world = yaml.safe_load((ROOT / "missions" / "irsim" / "obstacles.yaml").read_text())
    circle, square = world["obstacle"]
    body = world["robot"][0]["shape"]["radius"]
    centres = shapely.points(np.array(trace.pose)[:, 0, :2])
    disc = shapely.Point(circle["state"][:2]).buffer(circle["shape"]["radius"], quad_segs=256)
    box = shapely.Polygon(square["shape"]["vertices"])
    gaps = [float(shapely.distance(centres, shape).min()) - body for shape in (disc, box)]
    return f"{summary['result']['all_arrived_at']:.1f}", cm(gaps[0], 1), cm(gaps[1], 1)


def _irsim_swap() -> tuple[str, ...]:
    """The swap under each method: every robot arrived, none collided, the bodies at least the margin apart."""
    out = []
    for method in ("hqp", "nsb", "strict"):
        spec, _, summary = run("missions/irsim_swap.yaml", method=method)
        r = summary["result"]
        out.append(f"{r['arrived']}/{r['robots']}" if r["collisions"] == 0 else f"{r['collisions']} collided")
        margin = spec.controller.margin
        if r["min_body_gap"] < margin - 0.005:  # the margin, less the rate bound over one step
            out[-1] += f" (bodies {cm(r['min_body_gap'], 1)} cm apart)"
    if len(set(out)) == 1:
        return (out[0], cm(spec.controller.margin, 0))
    return ("; ".join(out), "?")


CLAIMS = [
    Claim(
        "custom task: final point and closest approach",
        "tutorial.md",
        r"\(the goal,\s+(\d\.\d\d) m on the line\) and the closest approach to the obstacle \((\d\.\d\d) cm:",
        _custom_task,
    ),
    Claim(
        "mission tutorial: inside the rock's safe distance",
        "mission_tutorial.md",
        r"`\(warning: (\d\.\d) mm inside its safe distance\)`",
        lambda: (mm(result("docs/examples/my_mission.yaml")["inside_safe_distance"]["rock"]),),
    ),
    Claim(
        "reproduction: motor schema's clearance",
        "reproduction.md",
        r"minimum clearance (\d\.\d\d) cm with the",
        lambda: (cm(result("missions/move_to_goal.yaml", method="motor_schema")["min_clearance"]["obstacle"]),),
    ),
    Claim(
        "reproduction: NSB's closest approach",
        "reproduction.md",
        r"\(its closest approach\s+(\d\.\d\d) cm\), then goes to the goal",
        lambda: (cm(result("missions/move_to_goal.yaml", method="nsb")["min_clearance"]["obstacle"]),),
    ),
    Claim(
        "reproduction: kicks over 20 seeds",
        "reproduction.md",
        r"Over seeds 0–19 the mission scores and ends at the rest position in\s+(\d+), (\d+) of them with more "
        r"than one kick; (\d+) score",
        lambda: tuple(str(v) for v in _kicks(20)[:3]),
    ),
    Claim(
        "reproduction: kicks over 30 seeds",
        "reproduction.md",
        r"Over seeds 0–29: (\d+) score, (\d+) score and end at rest",
        lambda: tuple(str(v) for v in _kicks(30)[2:]),
    ),
    Claim(
        "teams: formation under nsb",
        "teams.md",
        r"\| `nsb` \| (\d+\.\d) mm \| (\d+\.\d) mm \| (\d+\.\d\d) cm \| (\d+\.\d) cm \|",
        lambda: _formation_row("nsb"),
    ),
    Claim(
        "teams: formation under motor schema",
        "teams.md",
        r"\| `motor_schema` \| (\d+\.\d) mm \| (\d+\.\d) mm \| (\d+\.\d\d) cm \| (\d+\.\d) cm \|",
        lambda: _formation_row("motor_schema"),
    ),
    Claim(
        "teams: formation under layered",
        "teams.md",
        r"\| `layered` \| (\d+) mm \(stalls\) \| (\d+\.\d) mm \| (\d+\.\d\d) cm \| (\d+\.\d) cm \|",
        lambda: _formation_row("layered"),
    ),
    Claim(
        "teams: motor schema enters the safe distance",
        "teams.md",
        r"the top robot enters it by (\d\.\d) mm",
        lambda: (mm(0.08 - result("missions/formation.yaml", method="motor_schema")["min_clearance"]["obstacle"]),),
    ),
    Claim(
        "teams: layered stops short",
        "teams.md",
        r"the team stops (\d+) cm short",
        lambda: (cm(result("missions/formation.yaml", method="layered")["final_error"], 0),),
    ),
    Claim(
        "teams: the unicycle square",
        "teams.md",
        r"approaches: (\d\.\d\d) cm to the obstacle, (\d+) cm between robots",
        _team_square,
    ),
    Claim(
        "teams: the flock's closest pair",
        "teams.md",
        r"The closest pair comes to (\d\.\d\d) cm, (\d\.\d) mm inside its 7 cm",
        _flock,
        slow=True,
        tolerance=(0.02, 0.2),
    ),
    Claim(
        "teams: the 100-robot flock's closest pair",
        "teams.md",
        r"\(the closest pair at (\d\.\d\d) cm, (\d\.\d) mm inside its 7 cm",
        lambda: _flock("team.pattern.size=100", "tasks.compact.variance=0.24", "simulation.duration=20"),
        slow=True,
        tolerance=(0.02, 0.2),
    ),
    *(
        Claim(
            f"irsim: the obstacle world under {method}, {sensing}",
            "irsim.md",
            rf"\| {method} \| {sensing} \| (\d+\.\d) s \| (\d+\.\d) cm \| (\d+\.\d) cm \|",
            lambda method=method, sensing=sensing: _irsim_obstacles_row(method, sensing),
            slow=True,
        )
        for method in ("hqp", "nsb", "strict")
        for sensing in ("world", "lidar")
    ),
    Claim(
        "irsim: the swap",
        "irsim.md",
        r"`hqp run missions/irsim_swap.yaml`: (\S+) arrived and none collides, under `hqp`, `nsb` and\s+`strict` "
        r"alike; the bodies stay at least the (\d+) cm margin apart",
        _irsim_swap,
        slow=True,
    ),
    Claim(
        "irsim: the platoon past the rock",
        "irsim.md",
        r"\(the closest point (\d\.\d) cm outside its 0\.8 m safe\s+distance\)",
        lambda: (cm(result("missions/irsim_platoon.yaml")["min_clearance"]["obstacle_4"] - 0.8, 1),),
        slow=True,
    ),
    Claim(
        "irsim: one robot under its own tasks",
        "irsim.md",
        r"It arrives without a collision, (\d+\.\d) cm from\s+the circle's centre and (\d+\.\d) cm from the "
        r"square's edges",
        lambda: tuple(cm(v, 1) for v in result("missions/irsim_solo.yaml")["min_clearance"].values()),
        slow=True,
    ),
]


def check(claims: list[Claim] = CLAIMS) -> list[str]:
    """The claims a page states differently from a fresh run, as ``"page: name: stated ... run ..."``."""
    out = []
    for claim in claims:
        stated, fresh = claim.stated(), claim.values()
        if not claim.agrees(stated, fresh):
            out.append(f"{claim.page}: {claim.name}: the page states {stated}, a fresh run gives {fresh}")
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="put the fresh numbers into the pages")
    parser.add_argument("--fast", action="store_true", help="only the claims that are not slow")
    args = parser.parse_args()
    claims = [c for c in CLAIMS if not (args.fast and c.slow)]
    if args.write:
        changed = [c for c in claims if not c.agrees(c.stated(), fresh := c.values()) and c.write(fresh)]
        for c in changed:
            print(f"updated {c.page}: {c.name}")
        return 0
    stale = check(claims)
    for line in stale:
        print(line)
    print(json.dumps({"claims": len(claims), "stale": len(stale)}))
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())

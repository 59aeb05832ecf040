"""Problem sets of the solver benchmark: named, versioned, rebuilt identically from their seeds.

* ``missions`` — every control-step hierarchy of the shipped missions, in sequence
  (so warm start can be measured), recorded by running each mission;
* ``random`` — families by size ``n`` and number of levels, with dependent rows,
  conflicts, inequality rows and bounds (seeded);
* ``teams`` — ``N`` planar robots (``n = 2N``): pairwise clearance inequalities at
  the top level, a formation task below, speed bounds;
* ``feasible`` — a few hundred small hierarchies built to be hard on the back-ends
  but always solvable (``n`` 2-30, 2-5 levels, inequality rows at every level,
  conflicting and dependent rows, ``u = 0`` inside the hard constraints): how often
  a back-end needs the cascade's recovery.

A :class:`Problem` holds one or more hierarchies (a mission's sequence, or one).
``save``/``load`` write and read a set as ``.npz`` files anyone can re-run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..level import Level

Array = NDArray[np.float64]
VERSION = "1"


@dataclass
class Hier:
    """One hierarchy as plain arrays: ``levels`` of ``(A, b, G, h)``, bounds and hard rows."""

    levels: list[tuple[Array, Array, Array, Array]]
    lb: Array | None = None
    ub: Array | None = None
    G: Array | None = None
    h: Array | None = None

    @property
    def n(self) -> int:
        return self.levels[0][0].shape[1]  # A is (m, n) even with no rows

    @property
    def equality_only(self) -> bool:
        return all(G.shape[0] == 0 for _, _, G, _ in self.levels) and self.G is None

    def as_levels(self) -> list[Level]:
        return [
            Level(
                A=A if A.shape[0] else None,
                b=b if A.shape[0] else None,
                G=G if G.shape[0] else None,
                h=h if G.shape[0] else None,
                name=f"L{k}",
            )
            for k, (A, b, G, h) in enumerate(self.levels)
        ]

    def bounds(self) -> dict:
        return {"lb": self.lb, "ub": self.ub, "G": self.G, "h": self.h}


@dataclass
class Problem:
    """A benchmark problem: an id, its set, and its hierarchies (a sequence for missions)."""

    id: str
    set: str
    hierarchies: list[Hier]
    meta: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.hierarchies[0].n

    @property
    def depth(self) -> int:
        """The largest number of levels among its hierarchies."""
        return max(len(h.levels) for h in self.hierarchies)


def _level(rng: np.random.Generator, n: int, m: int, p: int, pool: list[Array]) -> tuple[Array, ...]:
    A = rng.standard_normal((m, n))
    if m and pool and rng.random() < 0.5:  # a row dependent on the levels above
        above = np.vstack(pool)
        A[-1] = rng.standard_normal(above.shape[0]) @ above
    if m > 1 and rng.random() < 0.3:  # rank deficiency inside the level
        A[0] = A[-1] * 1.5
    return A, rng.standard_normal(m) * 2.0, rng.standard_normal((p, n)), rng.standard_normal(p)


def random_problem(n: int, depth: int, seed: int) -> Problem:
    """A random hierarchy of ``depth`` levels over ``n`` variables (rows per level ~ n / depth)."""
    rng = np.random.default_rng([n, depth, seed])
    rows = max(1, n // depth)
    levels, pool = [], []
    for _ in range(depth):
        m = int(rng.integers(max(1, rows // 2), rows + 1))
        p = int(rng.integers(0, max(1, rows // 2) + 1))
        lv = _level(rng, n, m, p, pool)
        pool.append(lv[0])
        levels.append(lv)
    lb, ub = -rng.uniform(0.5, 2.0, n), rng.uniform(0.5, 2.0, n)
    return Problem(f"random/n{n}-L{depth}-s{seed}", "random", [Hier(levels, lb, ub)], {"seed": seed})


def feasible_problem(seed: int) -> Problem:
    """A random hierarchy that has a lexicographic optimum, made to be hard on the back-ends.

    ``n`` from 2 to 30 and 2 to 5 levels; each level has up to ``n/2`` equality rows
    (the last one often a combination of the rows above, the first sometimes a
    multiple of the last) and 1 to ``n/2`` inequality rows (sometimes a pair that
    cannot both hold); bounds (70 %) and hard rows (50 %) that ``u = 0`` meets, so the
    hard constraints are never empty.
    """
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 31))
    depth = int(rng.integers(2, 6))
    levels, pool = [], []
    for _ in range(depth):
        m = int(rng.integers(0, max(2, n // 2) + 1))
        p = int(rng.integers(1, max(2, n // 2) + 1))
        A = rng.standard_normal((m, n))
        if m and pool and rng.random() < 0.5:  # a row dependent on the levels above
            above = np.vstack(pool)
            A[-1] = rng.standard_normal(above.shape[0]) @ above
        if m > 1 and rng.random() < 0.3:  # rank deficiency inside the level
            A[0] = A[-1] * rng.uniform(0.5, 2.0)
        G = rng.standard_normal((p, n))
        h = rng.standard_normal(p)
        if p > 1 and rng.random() < 0.3:  # a pair of rows that cannot both hold
            G[1] = -G[0]
            h[1] = -h[0] - rng.uniform(0.1, 1.0)
        levels.append((A, rng.standard_normal(m) * 2.0, G, h))
        if m:
            pool.append(A)
    lb = ub = G0 = h0 = None
    if rng.random() < 0.7:
        lb, ub = -rng.uniform(0.1, 2.0, n), rng.uniform(0.1, 2.0, n)
    if rng.random() < 0.5:
        rows = int(rng.integers(1, 4))
        G0, h0 = rng.standard_normal((rows, n)), rng.uniform(0.0, 1.0, rows)
    return Problem(f"feasible/s{seed}", "feasible", [Hier(levels, lb, ub, G0, h0)], {"seed": seed})


def team_problem(robots: int, seed: int = 0) -> Problem:
    """``robots`` planar points: clearance >= 0.1 m between every pair (top), formation (below), |u_i| <= 0.2."""
    rng = np.random.default_rng([robots, seed])
    n = 2 * robots
    side = int(np.ceil(np.sqrt(robots)))
    p = rng.uniform(0, 0.15 * side, (robots, 2))
    slots = 0.15 * np.array([(i % side, i // side) for i in range(robots)], dtype=float)[::-1]
    d, lam = 0.1, 1.0
    rows, rhs = [], []
    for i in range(robots):
        for j in range(i + 1, robots):
            diff = p[i] - p[j]
            dist = float(np.hypot(*diff))
            if dist > 4 * d:  # far pairs cannot meet within a step: no row (as a real team would)
                continue
            r = diff / max(dist, 1e-9)
            g = np.zeros(n)
            g[2 * i : 2 * i + 2], g[2 * j : 2 * j + 2] = -r, r  # -(d/dt)|p_i - p_j| <= lam (dist - d)
            rows.append(g)
            rhs.append(lam * (dist - d))
    G = np.array(rows) if rows else np.zeros((0, n))
    top = (np.zeros((0, n)), np.zeros(0), G, np.array(rhs))
    formation = (np.eye(n), (slots - p).reshape(-1), np.zeros((0, n)), np.zeros(0))
    return Problem(
        f"teams/N{robots}", "teams", [Hier([top, formation], np.full(n, -0.2), np.full(n, 0.2))], {"robots": robots}
    )


def mission_problem(path: Path, steps: int | None = None, kind: str = "missions") -> Problem:
    """Every hierarchy a mission solves, in order (recorded from a run of its file)."""
    from ..mission import load_mission
    from ..sim import simulation_for
    from ..solver import HierarchySolver

    mission = load_mission(path)
    if steps is not None:
        mission = mission.model_copy(
            update={"simulation": mission.simulation.model_copy(update={"duration": steps * mission.simulation.dt})}
        )
    sim = simulation_for(mission)
    recorded: list[Hier] = []
    inner = sim.coordinator.solver
    method = inner.method if inner is not None else "nsb"
    if method not in ("nsb", "strict", "hqp", "weighted"):  # the literal schemes solve no hierarchy
        method = "nsb"

    class Recorder(HierarchySolver):
        """Records every hierarchy the run's controllers solve, then solves it."""

        def solve_hierarchy(self, hierarchy, *, t0=None):
            recorded.append(
                Hier(
                    [(lv.A, lv.b, lv.G, lv.h) for lv in hierarchy.levels],
                    *(None if a is None else np.asarray(a, float) for a in (hierarchy.lb, hierarchy.ub)),
                    *(None if a is None else np.asarray(a, float) for a in (hierarchy.G, hierarchy.h)),
                )
            )
            return super().solve_hierarchy(hierarchy, t0=t0)

    sim.coordinator.use_solver(Recorder(method) if method in ("nsb", "strict") else Recorder(method, inner.solver))
    sim.run()
    # keep bounds only where finite (the holonomic point has none)
    for hr in recorded:
        if hr.lb is not None and not np.isfinite(hr.lb).any():
            hr.lb = hr.ub = None
    return Problem(f"{kind}/{mission.name}", kind, recorded, {"steps": len(recorded)})


MISSIONS_DIR = Path(__file__).resolve().parent.parent.parent / "missions"


def problem_set(name: str, *, quick: bool = False) -> list[Problem]:
    """The problems of set ``name`` (``missions``, ``team-missions``, ``random``, ``teams`` or ``feasible``)."""
    if name == "missions":
        files = (
            ["move_to_goal.yaml"]
            if quick
            else ["move_to_goal.yaml", "kick_to_goal.yaml", "corridor.yaml", "patrol.yaml"]
        )
        return [mission_problem(MISSIONS_DIR / f, steps=100 if quick else None) for f in files]
    if name == "team-missions":
        files = ["formation.yaml"] if quick else ["formation.yaml", "escort.yaml", "flock.yaml"]
        return [mission_problem(MISSIONS_DIR / f, steps=100 if quick else None, kind=name) for f in files]
    if name == "random":
        sizes = [2, 10, 50] if quick else [2, 5, 10, 20, 50, 100, 200]
        depths = [2, 4] if quick else [2, 3, 4, 6]
        seeds = [0] if quick else [0, 1]
        return [random_problem(n, d, s) for n in sizes for d in depths for s in seeds]
    if name == "teams":
        return [team_problem(N) for N in ([2, 10] if quick else [2, 5, 10, 20, 50, 100])]
    if name == "feasible":
        return [feasible_problem(seed) for seed in range(20 if quick else 300)]
    raise ValueError(f"unknown problem set {name!r}; expected missions, team-missions, random, teams or feasible")


def save(problems: list[Problem], folder: Path) -> None:
    """One ``.npz`` per problem under ``folder/<set>/``."""
    for pb in problems:
        target = folder / f"{pb.id}.npz"
        target.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"version": np.array(VERSION), "steps": np.array(len(pb.hierarchies))}
        for s, hr in enumerate(pb.hierarchies):
            arrays[f"{s}/depth"] = np.array(len(hr.levels))
            for k, lv in enumerate(hr.levels):
                for name, arr in zip("AbGh", lv):
                    arrays[f"{s}/{k}/{name}"] = arr
            for name in ("lb", "ub", "G", "h"):
                if getattr(hr, name) is not None:
                    arrays[f"{s}/{name}"] = getattr(hr, name)
        np.savez_compressed(target, **arrays)


def load(path: Path, set_name: str, problem_id: str) -> Problem:
    """A problem written by :func:`save`."""
    data = np.load(path)
    hiers = []
    for s in range(int(data["steps"])):
        levels = [tuple(data[f"{s}/{k}/{c}"] for c in "AbGh") for k in range(int(data[f"{s}/depth"]))]
        extra = [data.get(f"{s}/{c}", None) for c in ("lb", "ub", "G", "h")]
        hiers.append(Hier(levels, *extra))
    return Problem(problem_id, set_name, hiers)


def team_hierarchy_levels(robots: int, seed: int = 0) -> tuple[list[Level], Array, Array]:
    r"""A team's three levels, built sparse (issue "Teams at scale"): ``(levels, lb, ub)``.

    ``robots`` planar points on a jittered grid (15 cm apart), :math:`u_i = \dot p_i`:
    every pair closer than 25 cm keeps 10 cm (set-based, top); a formation on the
    grid's neighbour graph, :math:`p_i - p_j \to s_i - s_j` (below); the barycenter to
    a goal (last); :math:`|u| \le 0.05` m/s per component.
    """
    rng = np.random.default_rng([robots, seed, 12])
    n = 2 * robots
    side = int(np.ceil(np.sqrt(robots)))
    slots = 0.15 * np.array([(i % side, i // side) for i in range(robots)], dtype=float)
    p = slots + rng.uniform(-0.04, 0.04, slots.shape)
    d, lam, reach = 0.1, 1.0, 0.25
    # pairs within reach, through a sort on x (no N^2 table for a thousand robots)
    order = np.argsort(p[:, 0])
    rows, cols, vals, rhs = [], [], [], []
    for a, i in enumerate(order):
        for j in order[a + 1 :]:
            if p[j, 0] - p[i, 0] > reach:
                break
            diff = p[i] - p[j]
            dist = float(np.hypot(*diff))
            if dist < reach:
                r = diff / max(dist, 1e-9)
                k = len(rhs)
                rows += [k] * 4
                cols += [2 * i, 2 * i + 1, 2 * j, 2 * j + 1]
                vals += [-r[0], -r[1], r[0], r[1]]
                rhs.append(lam * (dist - d))
    G = sparse.csr_matrix((vals, (rows, cols)), shape=(len(rhs), n))
    edges = [(i, i + 1) for i in range(robots) if (i + 1) % side and i + 1 < robots]
    edges += [(i, i + side) for i in range(robots - side)]
    er, ec, ev, eb = [], [], [], []
    for k, (i, j) in enumerate(edges):
        for axis in (0, 1):
            row = 2 * k + axis
            er += [row, row]
            ec += [2 * i + axis, 2 * j + axis]
            ev += [1.0, -1.0]
            eb.append(lam * ((slots[i, axis] - slots[j, axis]) - (p[i, axis] - p[j, axis])))
    A = sparse.csr_matrix((ev, (er, ec)), shape=(2 * len(edges), n))
    goal = p.mean(axis=0) + np.array([1.0, 0.5])
    B = sparse.csr_matrix(np.kron(np.ones((1, robots)) / robots, np.eye(2)))
    levels = [
        Level(G=G, h=np.array(rhs), name="clearance"),
        Level(A=A, b=np.array(eb), name="formation"),
        Level(A=B, b=lam * (goal - p.mean(axis=0)), name="barycenter"),
    ]
    return levels, np.full(n, -0.05), np.full(n, 0.05)

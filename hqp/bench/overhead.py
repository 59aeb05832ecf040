"""How much ``hqp.solve`` costs over the bare computation it wraps, measured in one run.

The problem is the paper's case study 5.1 at one robot position: obstacle
avoidance (one row) over move-to-goal (``J = I``), two variables, bounds of
0.05 m/s on each velocity component. For each method and back-end it times

* the library call (``HierarchySolver.solve`` with the solver built once, as in a
  control loop, and the one-shot ``hqp.solve``),
* the bare computation doing the same work: numpy's Eq. (6) for ``nsb``; for a QP
  back-end, the library's own calls on exactly the QPs the cascade builds (captured
  from one solve by a recording back-end, converted to the library's format before
  timing, with the settings the cascade uses),

and prints medians and the ratio library / bare. Absolute times on a shared
machine mean little; the ratios are measured in the same run.

The **whole step** row is what a control loop pays: from the robot's state to its
next state — the point and its Jacobian, the tasks (with the obstacle's activation),
the hierarchy, the composition, the heading controller, the saturation and the exact
arc — through the library's API (a :class:`hqp.Controller` over the paper's two
tasks, NSB) against the same controller written by hand in numpy
(:func:`hand_written_step`), both over the same 400-step run of case study 5.1.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import HierarchySolver, Level, installed_solvers, solve
from ..backends import QP, Backend, make_backend
from ..backends.direct import BIG, daqp_arguments, quadprog_arguments, stacked_rows
from ..methods.compiled_cascade import STATUS as compiled_status_text

#: robot position and paper's numbers [m, m/s]
P, P_OBSTACLE, P_GOAL, SAFE, LAMBDA1 = (0.13, -0.045), (0.20, -0.05), (0.40, -0.03), 0.08, 10.0
BOUND = 0.05


def paper_levels() -> list[Level]:
    """The two levels of case study 5.1 at the benchmark's robot position."""
    p, po, pg = np.array(P), np.array(P_OBSTACLE), np.array(P_GOAL)
    dist = float(np.linalg.norm(p - po))
    rhat = (p - po) / dist
    return [
        Level(A=rhat, b=[LAMBDA1 * (SAFE - dist)], name="obstacle_avoidance"),
        Level(A=np.eye(2), b=pg - p, name="move_to_goal"),
    ]


#: the paper's saturation and our heading gain, as in missions/move_to_goal.yaml [m/s, rad/s, 1/s, s]
V_MAX, OMEGA_MAX, HEADING_GAIN, DT = 0.05, math.radians(130.0), 10.0, 0.05


def hand_written_step() -> Callable[[np.ndarray], np.ndarray]:
    """Case study 5.1's controller and robot step, by hand: Eq. (6) in closed form, numpy for vectors."""
    po, pg = np.array(P_OBSTACLE), np.array(P_GOAL)
    d, det, lam = SAFE, 0.10, LAMBDA1

    def step(pose: np.ndarray) -> np.ndarray:
        p = pose[:2]
        v2 = pg - p  # move-to-goal: J = I, Lambda = I
        r = p - po
        dist = math.hypot(r[0], r[1])
        rhat = r / dist
        if dist < det and rhat @ v2 < 0:  # the paper's activation
            v1 = rhat * (lam * (d - dist))  # J1^+ lambda1 (d - |p - po|)
            u = v1 + v2 - rhat * (rhat @ v2)  # Eq. (6): v1 + N1 v2, N1 = I - rhat rhat^T
        else:
            u = v2
        e = (math.atan2(u[1], u[0]) - pose[2] + math.pi) % (2 * math.pi) - math.pi  # heading controller
        v = min(math.hypot(u[0], u[1]) * max(math.cos(e), 0.0), V_MAX)
        w = max(-OMEGA_MAX, min(OMEGA_MAX, HEADING_GAIN * e))
        half = 0.5 * w * DT  # exact arc over the step
        chord = v * DT * (math.sin(half) / half if half else 1.0)
        mid = pose[2] + half
        return np.array([pose[0] + chord * math.cos(mid), pose[1] + chord * math.sin(mid), pose[2] + 2 * half])

    return step


def library_step(method: str = "nsb") -> Callable[[np.ndarray], np.ndarray]:
    """The same through the library: a Controller over the paper's tasks, the holonomic point, the unicycle."""
    from .. import robots
    from ..controller import Controller
    from ..tasks import MoveToGoal, ObstacleAvoidance, PointState

    # no dead band (v_dead=0): the hand-written loop has none, and then both give the same poses
    heading = robots.HeadingController(gain=HEADING_GAIN, v_max=V_MAX, omega_max=OMEGA_MAX, v_dead=0.0)
    cp = robots.HolonomicPoint(controller=heading)
    unicycle = robots.Unicycle(v_max=V_MAX, omega_max=OMEGA_MAX)
    obstacle = ObstacleAvoidance(center=P_OBSTACLE, safe_distance=SAFE, detection_distance=0.10, gain=LAMBDA1)
    controller = Controller([obstacle, MoveToGoal(goal=P_GOAL, gain=1.0)], method=method)

    def step(pose: np.ndarray) -> np.ndarray:
        u = controller.solve(PointState.of(cp, pose)).u
        return unicycle.step(pose, cp.command(pose, u), DT)

    return step


def episode(step: Callable[[np.ndarray], np.ndarray], steps: int = 400) -> Callable[[], np.ndarray]:
    """``steps`` steps from the paper's start, the obstacle active on part of them."""

    def run() -> np.ndarray:
        pose = np.zeros(3)
        for _ in range(steps):
            pose = step(pose)
        return pose

    return run


def median_time(fn: Callable[[], object], *, repeat: int, number: int) -> float:
    """Median over ``repeat`` batches of the mean time of ``number`` calls, after a warm-up [s]."""
    return interleaved_medians([fn], repeat=repeat, number=number)[0]


def interleaved_batches(fns: Sequence[Callable[[], object]], *, repeat: int, number: int) -> list[list[float]]:
    """Per function of ``fns``, the mean time of a call in each of ``repeat`` batches, the batches taken in turn [s].

    On a shared machine the load changes within a run; taking one batch of each in
    turn gives the functions the same conditions, so that their ratio means something.
    """
    for fn in fns:
        for _ in range(max(number // 4, 5)):
            fn()
    samples: list[list[float]] = [[] for _ in fns]
    for _ in range(repeat):
        for fn, out in zip(fns, samples):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            out.append((time.perf_counter() - t0) / number)
    return samples


def interleaved_medians(fns: Sequence[Callable[[], object]], *, repeat: int, number: int) -> list[float]:
    """:func:`median_time` of each of ``fns``, their batches taken in turn (:func:`interleaved_batches`) [s]."""
    return [statistics.median(out) for out in interleaved_batches(fns, repeat=repeat, number=number)]


def paired_ratio(numerator: Sequence[float], denominator: Sequence[float]) -> float:
    """The median of the batch-by-batch ratios of two :func:`interleaved_batches` series.

    Each pair of batches ran back to back, under the same load; the median of their
    ratios cancels the load's drift over the run, which the ratio of two medians
    does not (two medians may come from different moments).
    """
    return statistics.median(a / b for a, b in zip(numerator, denominator))


class _Recorder(Backend):
    """Wraps a back-end and keeps the QPs it is given (passed to the solver as its back-end)."""

    def __init__(self, inner: Backend) -> None:
        super().__init__(inner.settings)
        self.inner, self.name, self.qps = inner, inner.name, []

    def solve(self, qp: QP, slot: int = 0):
        self.qps.append(qp)
        return self.inner.solve(qp, slot)


def captured_qps(solver: str, levels: list[Level], lb: np.ndarray, ub: np.ndarray) -> list[QP]:
    """The QPs the cascade hands to ``solver`` on this hierarchy."""
    recorder = _Recorder(make_backend(solver, "high", {})[0])
    HierarchySolver("hqp", recorder).solve(levels, lb=lb, ub=ub)
    return recorder.qps


def bare_call(solver: str, qps: list[QP]) -> Callable[[], None]:
    """The back-end library's own calls on ``qps``, arguments prepared beforehand.

    For ProxQP and OSQP: one persistent object per QP, given the data again and
    re-solved, what a hand-written control loop with these libraries would do.
    """
    settings = make_backend(solver, "high", {})[0].settings  # the same settings as the library's
    if solver == "daqp":
        import daqp

        args = [daqp_arguments(qp) for qp in qps]
        return lambda: [daqp.solve(*a, **settings) for a in args]
    if solver == "quadprog":
        import quadprog

        args = [quadprog_arguments(qp) for qp in qps]
        return lambda: [quadprog.solve_qp(*a) for a in args]
    if solver == "proxqp":
        return _bare_proxqp(qps, settings)
    if solver == "osqp":
        return _bare_osqp(qps, settings)
    import qpsolvers

    name = solver.removeprefix("qpsolvers:")
    problems = [qpsolvers.Problem(qp.P, qp.q, qp.G, qp.h, None, None, qp.lb, qp.ub) for qp in qps]
    return lambda: [qpsolvers.solve_problem(pb, solver=name, **settings) for pb in problems]


def _bare_proxqp(qps: list[QP], settings: dict) -> Callable[[], None]:
    from proxsuite import proxqp
    from scipy import sparse

    works = []
    for qp in qps:
        C, lo, hi = stacked_rows(qp, big=np.inf)
        P, Cs = sparse.csc_matrix(qp.P), sparse.csc_matrix(C) if C.size else None
        work = proxqp.sparse.QP(qp.n, 0, C.shape[0])
        for key, value in settings.items():
            setattr(work.settings, key, value)
        args = (P, qp.q, None, None, Cs, lo if C.size else None, hi if C.size else None)
        work.init(*args)
        work.solve()
        works.append((work, args))

    def calls() -> None:
        for work, args in works:
            work.update(*args)
            work.solve()

    return calls


def _bare_osqp(qps: list[QP], settings: dict) -> Callable[[], None]:
    import osqp
    from scipy import sparse

    works = []
    for qp in qps:
        A, lo, hi = stacked_rows(qp, big=BIG)
        work = osqp.OSQP()
        work.setup(sparse.csc_matrix(np.triu(qp.P)), qp.q, sparse.csc_matrix(A), lo, hi, **settings)
        works.append((work, {"q": qp.q, "l": lo, "u": hi}))

    def calls() -> None:
        for work, data in works:
            work.update(**data)
            work.solve(raise_error=False)

    return calls


@dataclass
class Row:
    """One line of the report: times in seconds."""

    method: str
    solver: str
    library: float
    one_shot: float
    bare: float
    bare_what: str
    paired: float | None = None  # the batch-by-batch ratio (paired_ratio), where the batches were interleaved
    paired_one_shot: float | None = None  # the same for the one-shot call, where measured so
    realtime: float | None = None  # a whole run's simulated time over its wall time, where one was timed

    @property
    def ratio(self) -> float:
        """The library over the bare: the paired ratio where there is one, else the ratio of the medians."""
        return self.library / self.bare if self.paired is None else self.paired

    @property
    def one_shot_ratio(self) -> float:
        """The one-shot call over the bare (``nan`` where it was not measured)."""
        if self.paired_one_shot is not None:
            return self.paired_one_shot
        return self.one_shot / self.bare if self.one_shot == self.one_shot else float("nan")


def two_daqp_calls(levels: list[Level], lb: np.ndarray, ub: np.ndarray) -> Callable[[], None]:
    """Two bare ``daqp.solve`` calls, each level's ``H = A^T A + eps I`` and ``f = -A^T b`` built from its rows.

    The baseline of issue 20: what the two levels' QPs cost with nothing around them (no
    null space, no certificate, no recovery) — less than a cascade must do, more than the
    back-end alone.
    """
    import daqp

    from ..solver import EPSILON

    settings = make_backend("daqp", "high", {})[0].settings
    rows = [(level.A, level.b) for level in levels]
    eye = np.eye(levels[0].n)
    empty = np.zeros((0, levels[0].n))

    def calls() -> None:
        for A, b in rows:
            H = A.T @ A + EPSILON * eye
            f = -(A.T @ b)
            daqp.solve(H, f, empty, ub, lb, np.zeros(ub.shape[0], dtype=np.intc), **settings)

    return calls


def cascade_by_hand(levels: list[Level], lb: np.ndarray, ub: np.ndarray) -> Callable[[], np.ndarray]:
    r"""The cascade's least work on equality levels and bounds, by hand: what any Python cascade costs at least.

    Level :math:`k` solves :math:`\min_z \tfrac12\|A_k(u + Zz) - b_k\|^2 + \tfrac12\epsilon\|z\|^2` under
    :math:`lb \le u + Zz \le ub` with one ``daqp.solve`` (the bounds as simple bounds while
    :math:`Z = I`, as rows after), certifies its answer with the bound of
    :mod:`hqp.methods.certificate` (the cheap form, one pass over box and rows), and passes on
    :math:`Z` times the null space of :math:`A_k Z` (an SVD). No validation, no recovery,
    no report: the floor under ``HierarchySolver("hqp", "daqp")``, which must give the same
    ``u`` (``tests/test_overhead.py``).
    """
    import daqp

    from ..solver import EPSILON

    settings = make_backend("daqp", "high", {})[0].settings
    gap = make_backend("daqp", "high", {})[1].gap
    rows = [(level.A, level.b) for level in levels]
    n = levels[0].n
    eye = np.eye(n)

    def cascade() -> np.ndarray:
        u, Z = np.zeros(n), None
        for k, (A, b) in enumerate(rows):
            M = A if Z is None else A @ Z
            r = b - A @ u
            m = M.shape[1]
            H = M.T @ M + EPSILON * eye[:m, :m]
            f = -(M.T @ r)
            C = np.zeros((0, m)) if Z is None else Z
            bu, bl = ub - u, lb - u
            x, _, flag, info = daqp.solve(H, f, C, bu.copy(), bl.copy(), np.zeros(n, dtype=np.intc), **settings)
            if flag != 1:
                raise RuntimeError(f"level {k}: daqp exit flag {flag}")
            lam = info["lam"]
            values = x if Z is None else C @ x
            rho = H @ x + f + (lam if Z is None else C.T @ lam)
            room_u, room_l = bu - values, values - bl
            comp = np.maximum(lam, 0.0) @ room_u + np.maximum(-lam, 0.0) @ room_l
            if comp + rho @ rho / (2 * EPSILON) > gap * (1.0 + 0.5 * float(r @ r)):
                raise RuntimeError(f"level {k}: not certified")
            u = u + (x if Z is None else Z @ x)
            if k < len(rows) - 1:
                _, sv, vt = np.linalg.svd(M)
                rank = int((sv > 1e-9 * max(1.0, sv[0])).sum())
                null = vt[rank:].T
                Z = null if Z is None else Z @ null
        return u

    return cascade


def bare_nsb(levels: list[Level]) -> Callable[[], np.ndarray]:
    """Eq. (6) in plain numpy on the same rows, the pseudo-inverses as :math:`J^T(JJ^T)^{-1}` (full row rank)."""
    J1, r1 = levels[0].A, levels[0].b
    J2, r2 = levels[1].A, levels[1].b
    eye = np.eye(J1.shape[1])

    def eq6() -> np.ndarray:
        P1 = J1.T @ np.linalg.inv(J1 @ J1.T)
        P2 = J2.T @ np.linalg.inv(J2 @ J2.T)
        return P1 @ r1 + (eye - P1 @ J1) @ (P2 @ r2)

    return eq6


def run(
    *,
    repeat: int = 15,
    number: int = 200,
    solvers: list[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[Row]:
    """Measure every method and back-end; returns the rows of the report (``progress`` is told each row)."""
    say = progress or (lambda what: None)
    levels = paper_levels()
    lb, ub = np.full(2, -BOUND), np.full(2, BOUND)
    rows = _whole_steps(repeat, number, say)
    t_numpy = median_time(bare_nsb(levels), repeat=repeat, number=number)
    for method in ("nsb", "strict"):
        say(method)
        loop = HierarchySolver(method)
        lib = median_time(lambda loop=loop: loop.solve(levels), repeat=repeat, number=number)
        one = median_time(lambda m=method: solve(levels, method=m), repeat=repeat, number=number)
        rows.append(Row(method, "numpy", lib, one, t_numpy, "numpy Eq. (6)"))
    say("hqp on daqp against two bare daqp.solve calls")
    rows += _against_two_daqp_calls(levels, lb, ub, repeat, number)
    installed = installed_solvers()
    for solver in solvers or [s for s in installed if not s.startswith("qpsolvers:")]:
        say(f"hqp on {solver}")
        loop = HierarchySolver("hqp", solver)
        lib = median_time(lambda loop=loop: loop.solve(levels, lb=lb, ub=ub), repeat=repeat, number=number)
        one = median_time(lambda s=solver: solve(levels, solver=s, lb=lb, ub=ub), repeat=repeat, number=number)
        if solver == "daqp_hierarchical":
            bare, what = _bare_daqp_hierarchy(levels, lb, ub), "one daqp.solve(break_points)"
        else:
            qps = captured_qps(solver, levels, lb, ub)
            bare = median_time(bare_call(solver, qps), repeat=repeat, number=number)
            what = f"{len(qps)} bare {solver} calls"
        rows.append(Row("hqp", solver, lib, one, bare, what))
    return rows


def _whole_steps(repeat: int, number: int, say: Callable[[str], None]) -> list[Row]:
    """The whole step, per step of a 400-step episode (each episode timed as one call), paired with the hand loop."""
    rows = []
    episodes = max(2, number // 50)
    for method in ("nsb", "hqp"):
        say(f"whole step, {method}")
        hand, lib = interleaved_batches(
            [episode(hand_written_step()), episode(library_step(method))], repeat=repeat, number=episodes
        )
        solver = "daqp" if method == "hqp" else "numpy"
        lib_step, hand_step = statistics.median(lib) / 400, statistics.median(hand) / 400
        paired = paired_ratio(lib, hand)
        rows.append(Row(f"step/{method}", solver, lib_step, float("nan"), hand_step, "by hand", paired))
    if MISSION.is_file():
        say("whole run of move_to_goal.yaml")
        rows.append(_whole_run(MISSION, repeat))
    return rows


#: the paper's mission, in the repository (``hqp overhead`` times its whole run when it is there)
MISSION = Path(__file__).resolve().parents[2] / "missions" / "move_to_goal.yaml"


def _whole_run(path: Path, repeat: int) -> Row:
    """``hqp.sim``'s run of the mission per step (supervisor, vision and link, quantised wheels, the trace).

    Paired with the hand-written loop's 400 steps run just before each run: the run's own
    clock (``Trace.wall_time``, the loop without building the simulation) over its steps.
    """
    from ..mission import load_mission
    from ..sim import simulation_for

    mission = load_mission(path)
    hand = episode(hand_written_step())
    simulation_for(mission).run()  # warm-up
    runs, hands = [], []
    for _ in range(max(repeat, 5)):
        t0 = time.perf_counter()
        hand()
        hands.append((time.perf_counter() - t0) / 400)
        trace = simulation_for(mission).run()
        runs.append(trace.wall_time / len(trace.t))
    step = statistics.median(runs)
    nan = float("nan")
    paired = paired_ratio(runs, hands)
    return Row(
        "run/nsb",
        "numpy",
        step,
        nan,
        statistics.median(hands),
        "by hand",
        paired,
        realtime=mission.simulation.dt / step,
    )


def _against_two_daqp_calls(levels: list[Level], lb: np.ndarray, ub: np.ndarray, repeat: int, number: int) -> list[Row]:
    """The cascade by hand, and ``hqp`` on DAQP persistent and one-shot, paired with two bare ``daqp.solve`` calls."""
    persistent = HierarchySolver("hqp", "daqp")
    with _compiled("0"):  # the same cascade in Python, beside it (HQP_COMPILED is read when a solver is made)
        python = HierarchySolver("hqp", "daqp")
    bare, loop, one, floor, in_python = interleaved_batches(
        [
            two_daqp_calls(levels, lb, ub),
            lambda: persistent.solve(levels, lb=lb, ub=ub),
            lambda: solve(levels, solver="daqp", lb=lb, ub=ub),
            cascade_by_hand(levels, lb, ub),
            lambda: python.solve(levels, lb=lb, ub=ub),
        ],
        repeat=repeat,
        number=number,
    )
    by_hand = Row(
        "by hand",
        "daqp (the floor)",
        statistics.median(floor),
        float("nan"),
        statistics.median(bare),
        "2 daqp.solve, H, f built",
        paired_ratio(floor, bare),
    )
    return [
        by_hand,
        Row(
            "hqp",
            f"daqp ({persistent.solve(levels, lb=lb, ub=ub).cascade})",
            statistics.median(loop),
            statistics.median(one),
            statistics.median(bare),
            "2 daqp.solve, H, f built",
            paired_ratio(loop, bare),
            paired_ratio(one, bare),
        ),
        Row(
            "hqp",
            f"daqp ({python.solve(levels, lb=lb, ub=ub).cascade})",
            statistics.median(in_python),
            float("nan"),
            statistics.median(bare),
            "2 daqp.solve, H, f built",
            paired_ratio(in_python, bare),
        ),
    ]


@contextmanager
def _compiled(value: str) -> Iterator[None]:
    """``HQP_COMPILED`` set to ``value`` while solvers are made (:func:`hqp.methods.compiled_cascade.wanted`)."""
    saved = os.environ.get("HQP_COMPILED")
    os.environ["HQP_COMPILED"] = value
    try:
        yield
    finally:
        if saved is None:
            del os.environ["HQP_COMPILED"]
        else:
            os.environ["HQP_COMPILED"] = saved


def _bare_daqp_hierarchy(levels: list[Level], lb: np.ndarray, ub: np.ndarray) -> float:
    import daqp

    from ..methods.daqp_hierarchy import daqp_hierarchy_arguments
    from ..problem import build_hierarchy
    from ..solver import EPSILON

    args, extra = daqp_hierarchy_arguments(build_hierarchy(levels, lb=lb, ub=ub), epsilon=EPSILON)
    settings = make_backend("daqp_hierarchical", "high", {})[0].settings
    return median_time(lambda: daqp.solve(*args, **extra, **settings), repeat=15, number=200)


def format_report(rows: list[Row]) -> str:
    """The table printed by ``hqp overhead``."""
    head = (
        f"{'method':<8} {'solver':<24} {'loop [us]':>10} {'one-shot [us]':>14} {'bare [us]':>10} "
        f"{'ratio':>6} {'one-shot':>8}  bare"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        one_shot = "-" if r.one_shot != r.one_shot else f"{r.one_shot * 1e6:.1f}"  # NaN: not measured
        one_ratio = "-" if r.one_shot_ratio != r.one_shot_ratio else f"{r.one_shot_ratio:.2f}"
        lines.append(
            f"{r.method:<8} {r.solver:<24} {r.library * 1e6:>10.1f} {one_shot:>14} "
            f"{r.bare * 1e6:>10.1f} {r.ratio:>6.2f} {one_ratio:>8}  {r.bare_what}"
        )
    lines.append("")
    lines.append(
        "loop: HierarchySolver built once, solve() per step; one-shot: hqp.solve(); ratio = loop / bare, "
        "one-shot = one-shot / bare"
    )
    lines.append(
        "by hand, daqp (the floor): the cascade's least work written by hand in numpy (a daqp.solve per level, "
        "the certificate's bound, an SVD for the null space; no checks, no recovery, no report), batches interleaved"
    )
    lines.append(
        "daqp (2 calls, H f): against two daqp.solve calls with H = A'A + eps I and f = -A'b built from each "
        "level's rows, no cascade around them (issue 20's baseline), batches interleaved; hqp on daqp runs the "
        "small cascade here (2 inputs): 'small (compiled)' in C on DAQP's C API (hqp.methods.compiled_cascade: "
        f"{compiled_status_text}), 'small' the same steps in Python floats (HQP_COMPILED=0); the other back-ends "
        "the general cascade"
    )
    lines.append("step/* ratio: the median of the ratios of batches run back to back (the load's drift cancels)")
    for r in rows:
        if r.realtime is not None:
            lines.append(
                f"{r.method}: missions/move_to_goal.yaml through hqp.sim (supervisor, vision and link, the Khepera's "
                f"quantised wheels, the trace) per step, each run paired with the hand loop's: {r.realtime:.0f}x "
                "real time (the median run's)"
            )
    lines.append(
        "step/*: the whole control step (point, tasks, activation, hierarchy, solve, heading controller, "
        "saturation, exact arc) through hqp.Controller, against the same step written by hand in numpy"
    )
    return "\n".join(lines)

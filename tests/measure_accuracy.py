"""Measure every back-end of the cascade against the lexicographic certificate (docs/engine.md's table).

Run from the repository root: ``python tests/measure_accuracy.py [count]``. The hierarchies are
the benchmark's ``feasible`` set (``hqp.bench.problems.feasible_problem``): n from 2 to 30, 2 to 5
levels, conflicts, dependent rows, inequality rows at every level, bounds and hard rows that
u = 0 meets. Each solution is checked by ``tests/reference.py``'s certificate.
"""

import os
import sys
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from reference import conditional_optima

import hqp
from hqp.bench.problems import feasible_problem

warnings.simplefilter("ignore")
SOLVERS = ["daqp", "quadprog", "clarabel", "piqp", "proxqp", "osqp", "highs", "daqp_hierarchical"]


def main(count: int = 300) -> None:
    problems = [feasible_problem(seed).hierarchies[0] for seed in range(count)]
    print("| back-end | refused | recovery needed | refined | median error | worst error | errors > 1e-6 |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for solver in SOLVERS:
        refused, recovered, refined, errs = 0, 0, 0, []
        for hr in problems:
            try:
                sol = hqp.solve(hr.as_levels(), solver=solver, **hr.bounds())
            except hqp.HQPError:
                refused += 1
                continue
            recovered += bool(sol.recovered)
            refined += bool(sol.refined)
            best = conditional_optima(hr.levels, hr.n, sol.u, hr.lb, hr.ub, hr.G, hr.h)
            errs.append(max(0.0, float(np.max((sol.costs - best) / (1 + np.abs(best))))))
        e = np.array(errs)
        print(
            f"| {solver} | {refused}/{count} | {recovered}/{count} | {refined}/{count} | {np.median(e):.1e} | "
            f"{e.max():.1e} | "
            f"{(e > 1e-6).sum()} |",
            flush=True,
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 300)

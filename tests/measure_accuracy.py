"""Measure every back-end of the cascade against the lexicographic certificate (docs/engine.md's table).

Run from the repository root: ``python tests/measure_accuracy.py``.
"""

import os
import sys
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from reference import conditional_optima
from strategies import make_case

import hqp

warnings.simplefilter("ignore")
SOLVERS = ["daqp", "quadprog", "proxqp", "osqp", "clarabel", "piqp", "highs", "daqp_hierarchical"]


def main(count: int = 200) -> None:
    cases = [make_case(np.random.default_rng(seed)) for seed in range(count)]
    print("| back-end | failed (clear error) | median error | worst error | errors > 1e-4 |")
    print("| --- | --- | --- | --- | --- |")
    for solver in SOLVERS:
        fails, errs = 0, []
        for c in cases:
            try:
                sol = hqp.solve(c.levels(), solver=solver, lb=c.lb, ub=c.ub, G=c.G0, h=c.h0)
            except hqp.HQPError:
                fails += 1
                continue
            best = conditional_optima(c.rows, c.n, sol.u, c.lb, c.ub, c.G0, c.h0)
            errs.append(max(0.0, float(np.max((sol.costs - best) / (1 + np.abs(best))))))
        e = np.array(errs)
        print(f"| {solver} | {fails}/{count} | {np.median(e):.1e} | {e.max():.1e} | {(e > 1e-4).sum()} |", flush=True)


if __name__ == "__main__":
    main()

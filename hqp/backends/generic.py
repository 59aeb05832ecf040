"""Any qpsolvers back-end, through ``qpsolvers.solve_problem``: breadth over speed."""

from __future__ import annotations

import contextlib
import time
import warnings
from typing import Any

import numpy as np

from .base import QP, Backend, OneSided, QPResult
from .direct import silence_c_stdout


class QpsolversBackend(Backend):
    """Calls ``qpsolvers.solve_problem(..., solver=name, **settings)`` once per QP."""

    def __init__(self, solver: str, settings: dict[str, Any] | None = None) -> None:
        super().__init__(settings)
        import qpsolvers

        self._qpsolvers = qpsolvers
        self.solver = solver
        self.name = f"qpsolvers:{solver}"

    def solve(self, qp: QP, slot: int = 0) -> QPResult:
        qps = self._qpsolvers
        rows = qp.one_sided()
        G, h = (rows.G, rows.h) if rows.h.shape[0] else (None, None)
        problem = qps.Problem(qp.P, qp.q, G, h, None, None, qp.lb, qp.ub)
        t0 = time.perf_counter()
        # OSQP's polish prints even when told not to; HiGHS prints its banner on the first solve
        loud = self.settings.get("polishing") or self.solver == "highs"
        quiet = silence_c_stdout() if loud else contextlib.nullcontext()
        try:
            with warnings.catch_warnings(), quiet:
                # qpsolvers warns on non-optimal exits; the status is reported instead
                warnings.simplefilter("ignore")
                sol = qps.solve_problem(problem, solver=self.solver, **self.settings)
        except Exception as exc:
            return QPResult(
                None, False, f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}", time.perf_counter() - t0
            )
        dt = time.perf_counter() - t0
        if not sol.found or sol.x is None:
            return QPResult(None, False, "not found", dt)
        return QPResult(sol.x, True, "optimal", dt, 0, *_multipliers(qp, rows, sol))


def _multipliers(qp: QP, rows: OneSided, sol) -> tuple:
    """The multipliers of a qpsolvers solution, ``(z, z_box)`` in the engine's convention, or ``(None, None)``."""
    k = rows.h.shape[0]
    z = sol.z if k else np.zeros(0)
    has_box = qp.lb is not None or qp.ub is not None
    z_box = sol.z_box if has_box else np.zeros(qp.n)
    if z is None or z_box is None or np.shape(z) != (k,) or np.shape(z_box) != (qp.n,):
        return None, None
    return rows.signed(np.asarray(z, dtype=np.float64), qp.rows), np.asarray(z_box, dtype=np.float64)

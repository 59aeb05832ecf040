"""Any qpsolvers back-end, through ``qpsolvers.solve_problem``: breadth over speed."""

from __future__ import annotations

import contextlib
import time
import warnings
from typing import Any

from .base import QP, Backend, QPResult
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
        problem = qps.Problem(qp.P, qp.q, qp.G, qp.h, None, None, qp.lb, qp.ub)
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
        return QPResult(sol.x, True, "optimal", dt)

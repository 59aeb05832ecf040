"""Solving one QP of a method, and recovering when the back-end misses it.

Every QP the cascade builds is feasible by construction: a level's own rows are
soft (slacks), the rows held from the levels above are relaxed where they are
active so that the previous point stays feasible, and the hard constraints were met
by the level above. So a back-end that reports "infeasible", "not found", an
iteration limit or a point off its constraints has failed numerically; that is not
an answer. :class:`Attempts` then tries, in order, and stops at the first point it
can accept:

1. the back-end the solver was made with, on the QP as built;
2. the same back-end with each of its retry settings (``Backend.retry_settings``:
   DAQP's proximal iterations, its remedy for nearly singular Hessians);
3. the same again with the held rows relaxed by the preset's tolerance instead of
   the cascade's tiny margin (a degenerate vertex of many nearly active rows is what
   makes active-set methods fail; a wider margin opens it);
4. each other installed exact back-end (:data:`FALLBACKS`), in the same way.

A point is accepted when it is finite and meets the QP's rows within the
back-end's tolerance. Every attempt after the first is recorded in the solution
(:class:`hqp.Recovery`); when all fail the caller raises :class:`hqp.SolverError`
listing them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..backends import QP, Backend, Preset, installed_solvers, make_backend

Array = NDArray[np.float64]

#: exact back-ends tried, in this order, when the first one misses (those installed)
FALLBACKS = ("daqp", "quadprog", "clarabel", "proxqp", "piqp")


@dataclass
class Answer:
    """The accepted point of one QP and how it was reached."""

    x: Array
    path: str  #: the back-end that produced ``x``
    label: str  #: the attempt that produced it (the back-end, and its margin when relaxed)
    tolerance: float  #: the accuracy of ``x`` [row units]
    failed: list[str] = field(default_factory=list)  #: the attempts before, ``"what: why"``
    relaxed: float | None = None  #: the held rows' margin, when the answer needed a wider one
    #: the violation of the QP's rows ``x`` was accepted within [row units] (the tolerance, scaled by the rows' sizes)
    accepted: float = 0.0


@dataclass
class Outcome:
    """What :meth:`Attempts.solve` did: an answer (or ``None``) and the back-end time it took."""

    answer: Answer | None
    failed: list[str]
    solve_time: float
    iterations: int


class Attempts:
    """The back-end a solver was made with, then the recovery of the module docstring.

    Args:
        backend: the first back-end, with its preset.
        preset: its settings and tolerance.
        accuracy: the preset the fallbacks are made at.
        recover: ``False`` tries the first back-end once and reports its miss
            (to see a back-end as it is).
        fallbacks: the back-ends tried after the first one (names or instances);
            ``None``: the installed ones of :data:`FALLBACKS`.

    """

    def __init__(
        self,
        backend: Backend,
        preset: Preset,
        accuracy: str,
        *,
        recover: bool = True,
        fallbacks: Sequence[str | Backend] | None = None,
    ) -> None:
        self.backend = backend
        self.preset = preset
        self.accuracy = accuracy
        self.recover = recover
        self._names = fallbacks
        self._fallbacks: list[tuple[Backend, Preset]] | None = None  # made on the first miss

    def reset(self) -> None:
        """Drop every back-end's workspaces."""
        self.backend.reset()
        for backend, _ in self._fallbacks or []:
            backend.reset()

    def fallbacks(self) -> list[tuple[Backend, Preset]]:
        """The back-ends tried after the first one, with their presets (made on first use)."""
        if self._fallbacks is None:
            if self._names is None:
                have = set(installed_solvers())
                names: Sequence[str | Backend] = [s for s in FALLBACKS if s in have and s != self.backend.name]
            else:
                names = self._names
            self._fallbacks = [make_backend(s, self.accuracy, {}) for s in names]
        return self._fallbacks

    def solve(
        self,
        build: Callable[[float | None], QP],
        *,
        slot: int,
        relaxable: bool,
        check_feasible: Callable[[], None] | None = None,
    ) -> Outcome:
        """Solve ``build(None)``; ``build(margin)`` is the QP with held rows relaxed by ``margin``.

        ``check_feasible`` is called once after the first miss; it raises when the
        hard constraints themselves are infeasible (level 0), so no fallback is tried
        on a problem that has no answer.
        """
        # the common case in a few calls: the first back-end on the QP as built
        qp = build(None)
        res = self.backend.solve_or_fail(qp, slot=slot)
        x, why, bound = _accept(qp, res, self.preset)
        if x is not None:
            name = self.backend.name
            answer = Answer(x, name, name, self.preset.tolerance, accepted=bound)
            return Outcome(answer, [], res.solve_time, res.iterations)
        return self._recover(build, qp, res, why, slot=slot, relaxable=relaxable, check_feasible=check_feasible)

    def _recover(self, build, qp, res, why, *, slot, relaxable, check_feasible) -> Outcome:
        """The rest of the module docstring's order, after the first back-end missed ``qp``."""
        failed = [f"{self.backend.name}: {why}"]
        solve_time, iterations = res.solve_time, res.iterations
        if not self.recover:
            return Outcome(None, failed, solve_time, iterations)
        if check_feasible is not None:
            check_feasible()
        built: dict[float | None, QP] = {None: qp}
        plan = self._plan(relaxable)
        next(plan)  # the first back-end on the QP as built: the miss that brought us here
        for backend, preset, margin, label, variant in plan:
            qp = built.get(margin)
            if qp is None:
                qp = built[margin] = build(margin)
            res = variant.solve_or_fail(qp, slot=slot)
            solve_time += res.solve_time
            iterations += res.iterations
            x, why, bound = _accept(qp, res, preset)
            if x is not None:
                answer = Answer(x, backend.name, label, preset.tolerance, failed, margin, bound)
                return Outcome(answer, failed, solve_time, iterations)
            failed.append(f"{label}: {why}")
        return Outcome(None, failed, solve_time, iterations)

    def _plan(self, relaxable: bool):
        """Every attempt in the module docstring's order: ``(back-end, preset, margin, label, variant)``."""
        for backend, preset in [(self.backend, self.preset), *self.fallbacks()]:
            for margin in (None, preset.tolerance) if relaxable else (None,):
                for label, variant in _variants(backend, margin):
                    yield backend, preset, margin, label, variant


def _variants(backend: Backend, margin: float | None):
    """``(label, back-end)``: the back-end as made, then (made only when asked for) with each retry setting."""
    where = "" if margin is None else f" with held rows relaxed by {margin:g}"
    yield backend.name + where, backend
    for retry in backend.retry_settings:
        if all(backend.settings.get(key) == value for key, value in retry.items()):
            continue  # already asked that way
        said = ", ".join(f"{key}={value:g}" for key, value in retry.items())
        yield f"{backend.name} with {said}{where}", type(backend)({**backend.settings, **retry})


def _accept(qp: QP, res, preset: Preset) -> tuple[Array | None, str, float]:
    """The point to keep from a back-end's result, or ``None`` and why not; and the violation it was held to."""
    if not res.found:
        return None, res.status, 0.0
    x = res.x
    viol = qp.violation(x)
    if viol == np.inf:
        return None, "a point with NaN or inf", 0.0
    bound = _bound(qp, preset)
    if viol > bound:
        return None, f"a point violating its constraints by {viol:.3g} (tolerance {preset.tolerance:g})", bound
    return x, "", bound


def _bound(qp: QP, preset: Preset) -> float:
    """The violation a point of ``qp`` is accepted within: the tolerance, relative to the rows' sizes."""
    return preset.tolerance * (1.0 + (abs(qp.h).max() if qp.h is not None and qp.h.shape[0] else 0.0))

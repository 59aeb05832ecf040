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
3. the same again with every side active at the previous level's solution given a
   margin of :data:`MARGIN` (a degenerate vertex, a point exactly on many rows at once,
   is what makes active-set methods fail; a margin opens it);
4. each other installed exact back-end (:data:`FALLBACKS`), in the same way;
5. all of them with the margin widened to their preset's tolerance.

A point found with a margin is polished back onto the QP as built (the rows exact
again); where that polish is not certified, the point is kept only if no level above
loses more than its certified gap by it, and the margin is reported
(``Solution.hold_tolerance``). A margin is never tried once a feasible point was seen:
the QP as built is feasible then, and a margin would only give levels away.

A point is accepted when it is finite, meets the QP's rows within the back-end's
tolerance, and is *certified* optimal: the bound of :mod:`hqp.methods.certificate`,
computed from the back-end's multipliers, puts its objective within the preset's gap
tolerance (:data:`hqp.backends.presets.GAP`, relative to the level's cost) of the
optimum. A feasible point the bound does not certify is polished on its active set
first (the KKT system of the rows its multipliers say act); a polished point that the
bound certifies is the answer, recorded as a recovery; otherwise the order above goes
on. Every attempt after the first is recorded in the solution (:class:`hqp.Recovery`);
when all fail the caller raises :class:`hqp.SolverError` listing them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..backends import QP, Backend, Preset, installed_solvers, make_backend
from .certificate import certify, onto_active, polish

Array = NDArray[np.float64]

#: the margin the back-end that missed is asked again with, before the next back-end [row units]
MARGIN = 1e-10
#: exact back-ends tried, in this order, when the first one misses (those installed)
FALLBACKS = ("daqp", "quadprog", "clarabel", "proxqp", "piqp")


class Answer(NamedTuple):
    """The accepted point of one QP and how it was reached."""

    x: Array
    path: str  #: the back-end that produced ``x``
    label: str  #: the attempt that produced it (the back-end, and its margin when relaxed)
    tolerance: float  #: the accuracy of ``x`` [row units]
    failed: tuple[str, ...] = ()  #: the attempts before, ``"what: why"``
    relaxed: float | None = None  #: the held rows' margin, when the answer needed a wider one
    #: the violation of the QP's rows at ``x`` [row units] (within the tolerance, scaled by the rows' sizes)
    accepted: float = 0.0
    #: ``x`` is the back-end's point polished to hold the rows exactly (it met them within its tolerance only)
    refined: bool = False


class Outcome(NamedTuple):
    """What :meth:`Attempts.solve` did: an answer (or ``None``) and the back-end time it took."""

    answer: Answer | None
    failed: tuple[str, ...]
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
        mu: a lower bound of the smallest eigenvalue of every QP's ``P`` (the
            regularisation), which the certificate needs.

    """

    def __init__(
        self,
        backend: Backend,
        preset: Preset,
        accuracy: str,
        *,
        recover: bool = True,
        fallbacks: Sequence[str | Backend] | None = None,
        mu: float,
    ) -> None:
        self.backend = backend
        self.preset = preset
        self.accuracy = accuracy
        self.recover = recover
        self.mu = mu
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
        keeps_above: Callable[[Array], str] | None = None,
        check_feasible: Callable[[], None] | None = None,
    ) -> Outcome:
        """Solve ``build(None)``; ``build(margin)`` is the QP with held rows relaxed by ``margin``.

        ``keeps_above`` is given for a QP with held rows, which may then be relaxed: it
        judges a point found with relaxed rows, returning why it gives away what a level
        above achieved (beyond that level's certified gap), or ``""``.
        ``check_feasible`` is called once, before the first attempt on another back-end or
        with a margin (and at the end, when there was none): it raises when the hard
        constraints themselves are infeasible (level 0), so no fallback is tried on a
        problem that has no answer. Not before the first back-end's own retries: DAQP's
        "infeasible" on a feasible QP with a nearly singular Hessian is answered by its
        proximal retry, and the feasibility LP (HiGHS, 1-2 ms) cost more than both calls.
        """
        # the common case in a few calls: the first back-end on the QP as built
        qp = build(None)
        res = self.backend.solve_or_fail(qp, slot=slot)
        x, why, violation, refined = _accept(qp, res, self.preset, self.mu)
        name = self.backend.name
        if x is not None and not why:
            answer = Answer(x, name, name, self.preset.tolerance, accepted=violation, refined=refined)
            return Outcome(answer, (), res.solve_time, res.iterations)
        failed = [f"{name}: {why}"]
        if x is not None and self.recover:  # feasible, not certified: polished, and certified then
            label = f"{name}, polished on its active set"
            answer = Answer(x, name, label, self.preset.tolerance, tuple(failed), None, violation)
            return Outcome(answer, tuple(failed), res.solve_time, res.iterations)
        return self._recover(build, qp, res, failed, slot=slot, keeps_above=keeps_above, check_feasible=check_feasible)

    def _recover(self, build, qp, res, failed, *, slot, keeps_above, check_feasible) -> Outcome:
        """The rest of the module docstring's order, after the first back-end missed ``qp``."""
        solve_time, iterations = res.solve_time, res.iterations
        if not self.recover:
            return Outcome(None, tuple(failed), solve_time, iterations)
        built: dict[float | None, QP] = {None: qp}
        plan = self._plan(keeps_above is not None)
        next(plan)  # the first back-end on the QP as built: the miss that brought us here
        # a feasible point seen (a miss of optimality only): the QP as built is feasible, a
        # wider margin would only give the levels above away
        feasible = failed[-1].split(": ", 1)[-1].startswith(_NOT_CERTIFIED)
        for backend, preset, margin, label, variant in plan:
            if margin is not None and feasible:
                continue
            if check_feasible is not None and (backend is not self.backend or margin is not None):
                check_feasible()  # past the first back-end's own retries: a problem without an answer stops here
                check_feasible = None
            qp = built.get(margin)
            if qp is None:
                qp = built[margin] = build(margin)
            res = variant.solve_or_fail(qp, slot=slot)
            solve_time += res.solve_time
            iterations += res.iterations
            x, why, violation, refined = _accept(qp, res, preset, self.mu)
            feasible = feasible or why.startswith(_NOT_CERTIFIED)
            if x is not None and margin is not None:
                # found with the held rows relaxed: polished back on the QP as built, the rows held
                # exactly; else kept only if no level above loses more than its gap by it
                exact = _certified_polish(built[None], x, res.z, res.z_box, preset, self.mu)
                if exact is not None:
                    x, violation, margin = exact[0], exact[1], None
                    label = f"{label}, polished on the QP as built"
                else:
                    lost = keeps_above(x)
                    if lost:
                        x, why = None, lost
            if x is not None:
                if why:
                    failed.append(f"{label}: {why}")
                    label = f"{label}, polished on its active set"
                answer = Answer(x, backend.name, label, preset.tolerance, tuple(failed), margin, violation, refined)
                return Outcome(answer, tuple(failed), solve_time, iterations)
            failed.append(f"{label}: {why}")
        if check_feasible is not None:
            check_feasible()
        return Outcome(None, tuple(failed), solve_time, iterations)

    def _plan(self, relaxable: bool):
        """Every attempt in the module docstring's order: ``(back-end, preset, margin, label, variant)``."""
        for backend, preset in self._backends():
            for margin in (None, MARGIN) if relaxable else (None,):
                for label, variant in _variants(backend, margin):
                    yield backend, preset, margin, label, variant
        if relaxable:
            for backend, preset in self._backends():
                for label, variant in _variants(backend, preset.tolerance):
                    yield backend, preset, preset.tolerance, label, variant

    def _backends(self):
        """The first back-end, then the fallbacks, found only when reached.

        Finding them imports qpsolvers, which imports every back-end it knows (0.1-0.2 s, once a
        process), and the first back-end's own retries answer most misses.
        """
        yield self.backend, self.preset
        yield from self.fallbacks()


def _variants(backend: Backend, margin: float | None):
    """``(label, back-end)``: the back-end as made, then (made only when asked for) with each retry setting."""
    where = "" if margin is None else f" with active rows relaxed by {margin:g}"
    yield backend.name + where, backend
    for retry in backend.retry_settings:
        if all(backend.settings.get(key) == value for key, value in retry.items()):
            continue  # already asked that way
        said = ", ".join(f"{key}={value:g}" for key, value in retry.items())
        yield f"{backend.name} with {said}{where}", type(backend)({**backend.settings, **retry})


class _Verdict(NamedTuple):
    """What :func:`_accept` made of a back-end's result."""

    x: Array | None  #: the point kept, ``None`` if none
    why: str  #: why the back-end's own point was not kept as it was ("" when it was)
    violation: float  #: the point's violation of the QP's rows [row units]
    refined: bool = False  #: the point is the back-end's, polished to hold the rows exactly (not a miss)


def _accept(qp: QP, res, preset: Preset, mu: float) -> _Verdict:
    """The point to keep from a back-end's result, or ``None`` and why not.

    A point kept with a reason is not the back-end's own: it was polished, and the reason
    says why its own point was not certified. A certified point that violates the rows by
    more than :data:`EXACT` (relative to their sides) is moved onto the rows it holds
    (:func:`~hqp.methods.certificate.onto_active`), kept when still certified and closer: a
    row of a level above violated by even 1e-11 can cost a level in between its multiplier
    times that (up to 5e5 times on random hierarchies).
    """
    if not res.found:
        return _Verdict(None, res.status, 0.0)
    x = res.x
    cert = certify(qp, x, res.z, res.z_box, mu, preset.gap)
    if not math.isfinite(cert.scale + cert.violation) and not np.isfinite(x).all():
        return _Verdict(None, "a point with NaN or inf", 0.0)
    if not cert.violation <= preset.tolerance:  # within the tolerance relative to the rows' sizes, at most
        bound = _bound(qp, preset)
        if not cert.violation <= bound:
            why = f"a point violating its constraints by {cert.violation:.3g} (tolerance {preset.tolerance:g})"
            return _Verdict(None, why, 0.0)
    if cert.holds(preset.gap):
        if cert.violation > EXACT and cert.violation > EXACT * _size(qp):
            on = onto_active(qp, x)
            again = certify(qp, on, res.z, res.z_box, mu, preset.gap)
            if again.violation < cert.violation and again.holds(preset.gap):
                return _Verdict(on, "", again.violation, refined=True)
        return _Verdict(x, "", cert.violation)
    why = f"{_NOT_CERTIFIED} (gap bound {cert.gap / cert.scale:.2g}, tolerance {preset.gap:g})"
    exact = _certified_polish(qp, x, res.z, res.z_box, preset, mu)
    if exact is not None:
        return _Verdict(exact[0], why, exact[1])
    return _Verdict(None, why + " (its polish neither)", 0.0)


#: a certified point violating the QP's rows by more than this (relative to their sides) is polished
EXACT = 1e-12


def _certified_polish(qp: QP, x: Array, z, z_box, preset: Preset, mu: float) -> tuple[Array, float] | None:
    """``x`` polished on ``qp`` (:func:`~hqp.methods.certificate.polish`): the point and its violation, if certified."""
    polished = polish(qp, x, z, z_box)
    if polished is None:
        return None
    cert = certify(qp, *polished, mu, preset.gap)
    if cert.violation <= max(preset.tolerance, _bound(qp, preset)) and cert.holds(preset.gap):
        return polished[0], cert.violation
    return None


_NOT_CERTIFIED = "optimality not certified"


def _bound(qp: QP, preset: Preset) -> float:
    """The violation a point of ``qp`` is accepted within: the tolerance, relative to the rows' finite sides."""
    return preset.tolerance * _size(qp)


def _size(qp: QP) -> float:
    """``1 +`` the largest finite side of the rows: what a violation is relative to."""
    size = 0.0
    for side in (qp.h, qp.g):
        if side is not None and side.shape[0]:
            size = max(size, float(np.abs(side[np.isfinite(side)]).max(initial=0.0)))
    return 1.0 + size

"""The result of :func:`hqp.solve`: the input ``u`` and what every level achieved."""

from __future__ import annotations

import enum
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from .level import Level

Array = NDArray[np.float64]


class Status(enum.StrEnum):
    """How a :class:`Solution` was reached (a string too: ``Status.OPTIMAL == "optimal"``)."""

    #: every level solved to its optimum
    OPTIMAL = "optimal"
    #: a closed-form method (nsb, strict) scaled ``u`` into its bounds (``Solution.saturation_scale``)
    SATURATED = "optimal (saturated)"
    #: no task was in its stack: ``u = 0``
    NO_TASK = "no task active"


@dataclass(frozen=True)
class LevelReport:
    """What one level achieved at the returned ``u``.

    Attributes:
        name: the level's name (``"level k"`` when it has none).
        residual: equality residual ``A u - b``, shape ``(m,)``.
        violation: inequality violation ``max(0, G u - h)``, shape ``(p,)`` (``slack``, its old name,
            still reads it, with a deprecation warning).
        cost: the level cost ``0.5 (|A u - b|^2_W + |violation|^2_W)``.
        optimised: ``False`` when the level was skipped because the levels above it
            left no freedom (empty null space) — it cannot move ``u``.

    """

    name: str
    residual: Array
    violation: Array
    cost: float
    optimised: bool = True

    @property
    def slack(self) -> Array:
        """Deprecated name of :attr:`violation` (it is a violation, not a slack)."""
        warnings.warn("LevelReport.slack is now LevelReport.violation", DeprecationWarning, stacklevel=2)
        return self.violation


@dataclass(frozen=True)
class Recovery:
    """What was done when the back-end a solver was made with missed one QP.

    Attributes:
        level: the level's index (``None`` for a single-QP method).
        level_name: the level's name.
        failed: each attempt that failed, ``"what: why"``, in order.
        answered: the attempt whose point was taken.

    """

    level: int | None
    level_name: str | None
    failed: tuple[str, ...]
    answered: str

    def __str__(self) -> str:
        where = "the QP" if self.level is None else f"level {self.level} ({self.level_name!r})"
        return f"{where}: {'; '.join(self.failed)}; answered by {self.answered}"


class LazyLevels(Sequence):
    """The levels a solution was solved from, made on first access (a control loop rarely asks)."""

    __slots__ = ("_levels", "_make")

    def __init__(self, make: Callable[[], Sequence[Level]]) -> None:
        self._make = make
        self._levels: tuple[Level, ...] | None = None

    def _get(self) -> tuple[Level, ...]:
        if self._levels is None:
            self._levels = tuple(self._make())
        return self._levels

    def __getitem__(self, k):  # type: ignore[override]
        return self._get()[k]

    def __len__(self) -> int:
        return len(self._get())


#: :attr:`Solution.cascade`: the cascade of method ``hqp`` that gave ``u``
SMALL = "small"  #: the small cascade (hqp.methods.small_cascade): Python floats, a DAQP call a level
#: the same small cascade compiled (hqp.methods.compiled_cascade): C, DAQP's C API
SMALL_COMPILED = "small (compiled)"
_OPTIMAL = Status.OPTIMAL  # (an enum member read from its class costs 0.14 us, every solve)
DENSE = "dense"  #: the general dense cascade (hqp.methods.cascade)
SPARSE = "sparse"  #: the sparse cascade (hqp.methods.sparse_cascade)
#: the small cascade did not accept a level's point as DAQP gave it: the general one solved from the start
DENSE_AFTER_SMALL = "dense (the small cascade declined)"
#: a sparse back-end missed a level: the dense cascade solved it (also in ``recovered``)
DENSE_AFTER_SPARSE = "dense (the sparse cascade missed)"


@dataclass(frozen=True)
class Solution:
    """Outcome of one hierarchical solve.

    Attributes:
        u: the input vector, shape ``(n,)``.
        method: ``"nsb"``, ``"strict"``, ``"hqp"`` or ``"weighted"``.
        solver: the back-end the solver was made with (e.g. ``"daqp"``,
            ``"qpsolvers:clarabel"``), or ``"numpy"`` for the closed-form methods;
            ``level_solvers`` says which one answered each level.
        status: a :class:`Status`: ``OPTIMAL``, ``SATURATED`` when a closed-form method
            scaled ``u`` into the bounds, ``NO_TASK`` when no task was in.
        activation_unsettled: a :class:`hqp.Controller` still took rows in at its last
            activation pass (its ``activation_passes``): the rows in may not be those the
            solved motion would keep.
        levels: one :class:`LevelReport` per level, highest priority first (computed
            on first access, so a control loop that only needs ``u`` does not pay for it).
        inputs: the levels that were solved, as given (a :class:`hqp.Controller`
            makes them only when asked for).
        optimised: per level, whether it was optimised (``False`` past an empty null space).
        build_time: seconds spent building the problems (this library's work).
        solve_time: seconds spent inside the back-end calls (0 for closed forms).
        hold_tolerance: the largest margin by which higher-level inequality rows
            were relaxed when held at the lower levels (0 when none was held).
        saturation_scale: factor ``s`` in ``(0, 1]`` that closed-form methods
            applied to bring ``u`` into ``[lb, ub]`` (1 when no scaling was needed).
        iterations: back-end iterations summed over the levels, when reported.
        recovered: one :class:`Recovery` per QP the first back-end missed (empty
            when none was): what failed and what answered instead.
        level_solvers: per level, the back-end whose point was taken (``None`` for a
            level not optimised; ``"none (rows met)"``: its rows held at the point from above,
            ``"none (rows met below)"``: held as constraints of the level below, whose point met
            them; no QP of its own either way, docs/engine.md).
        refined: the levels whose back-end point met the rows only within the back-end's
            tolerance, polished by the engine onto its active set (certified, held exactly):
            a refinement, not a miss.
        not_met_below: the sparse cascade's levels of inequality rows held as met whose rows the
            level below could not meet: each then solved on its own (the answer the same, a QP
            spent on the guess; docs/engine.md).
        cascade: method ``hqp``: which cascade gave ``u`` — ``"small (compiled)"`` (the small
            cascade in C, :mod:`hqp.methods.compiled_cascade`), ``"small"`` (the same in Python:
            the extension not built, or rows not C-contiguous float64), ``"dense"``,
            ``"sparse"``, ``"dense (the small cascade declined)"`` (the small cascade's speed
            path was not taken: the general cascade solved the hierarchy from its start),
            ``"dense (the sparse cascade missed)"``; empty for the other methods and for
            DAQP's own hierarchical solver.
        declined: where ``cascade`` is ``"dense (the small cascade declined)"``, why: the
            level and what was not accepted (DAQP's exit flag, the certificate, the null
            space, the bounds or hard rows at the end); where the compiled cascade could not
            read a level's arrays in place (another cascade answered), that; ``""`` otherwise.

    """

    u: Array
    method: str
    solver: str
    status: Status
    inputs: Sequence[Level] = field(repr=False)
    optimised: list[bool] = field(repr=False)
    build_time: float = 0.0
    solve_time: float = 0.0
    hold_tolerance: float = 0.0
    saturation_scale: float = 1.0
    iterations: int = 0
    recovered: tuple[Recovery, ...] = ()
    level_solvers: tuple[str | None, ...] = ()
    refined: tuple[int, ...] = ()
    not_met_below: tuple[int, ...] = ()
    activation_unsettled: bool = False
    cascade: str = ""
    declined: str = ""

    @property
    def saturated(self) -> bool:
        """A closed-form method scaled ``u`` into its bounds."""
        return self.saturation_scale < 1.0

    @classmethod
    def _of(cls, fields: dict[str, object]) -> Solution:
        """Build from every field's value without the frozen dataclass's ``object.__setattr__`` a field.

        A dict, not keywords: eighteen keywords cost 2.8 us a call here, a dict literal 1.3.
        """
        sol = object.__new__(cls)
        sol.__dict__.update(fields)
        return sol

    @classmethod
    def _closed_form(
        cls,
        u: Array,
        method: str,
        inputs: Sequence[Level],
        optimised: list[bool],
        build_time: float,
        scale: float = 1.0,
        *,
        solver: str = "numpy",
        status: Status | None = None,
    ) -> Solution:
        """A solution no back-end took part in (``nsb``, ``strict``, no task in), saturated by ``scale``."""
        sol = object.__new__(cls)
        # the other fields keep their defaults, which the dataclass holds on the class;
        # item by item: a third cheaper than update() with keywords, once per control step
        d = sol.__dict__
        d["u"] = u
        d["method"] = method
        d["solver"] = solver
        d["status"] = status or (Status.OPTIMAL if scale == 1.0 else Status.SATURATED)
        d["inputs"] = inputs
        d["optimised"] = optimised
        d["build_time"] = build_time
        d["saturation_scale"] = scale
        return sol

    @cached_property
    def levels(self) -> list[LevelReport]:
        reports = []
        for k, (level, opt) in enumerate(zip(self.inputs, self.optimised)):
            name = level.name or f"level {k}"
            res, viol = level.residuals(self.u)
            reports.append(LevelReport(name, res, viol, level.cost(self.u), opt))
        return reports

    def level(self, key: int | str) -> LevelReport:
        """The report of a level by index or by name."""
        if isinstance(key, int):
            return self.levels[key]
        for report in self.levels:
            if report.name == key:
                return report
        raise KeyError(f"no level named {key!r}; levels: {[r.name for r in self.levels]}")

    @property
    def costs(self) -> Array:
        """Level costs, highest priority first (the lexicographic objective)."""
        return np.array([r.cost for r in self.levels])

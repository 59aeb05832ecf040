"""The mission's supervisor: a finite-state machine whose transitions fire on conditions.

Every step, the first transition leaving the current state whose condition holds
(:mod:`hqp.mission.conditions`) moves it on; the state's stack is what the coordination
composes. A timer counts from when the state was entered.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..mission.conditions import Context, Kind, condition

Array = NDArray[np.float64]


class Supervisor:
    """The state machine of ``mission.supervisor``, at its initial state."""

    def __init__(self, mission: Any) -> None:
        self.mission = mission
        self.state: str = mission.supervisor.initial
        self.entered = 0.0  #: when the state was entered [s]
        self._leaving: dict[str, list[tuple[str, Kind]]] = {}
        for tr in mission.supervisor.transitions:
            self._leaving.setdefault(tr.from_, []).append((tr.to, condition(tr.when)))

    def step(self, t: float, points: Array, sensed: Any, truth: Any) -> str:
        """The state at ``t`` [s], after the first transition that holds (``points``: the controlled points, (N, 2))."""
        leaving = self._leaving.get(self.state)
        if leaving:
            ctx = Context(t, self.entered, points, sensed, truth, self.mission)
            for to, when in leaving:
                if when.holds(ctx):
                    self.state, self.entered = to, t
                    break
        return self.state

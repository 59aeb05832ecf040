r"""When a task is in its stack: a distance to be within, a direction of approach, hysteresis.

The paper's obstacle avoidance (Sect. 5.1 a) is active "only when the vehicle is
closer than 10 cm **and** the lower-priority velocity points toward the obstacle";
without the second half the task would hold the robot at the detection distance even
while the goal leads away. For a task with a scalar :math:`\sigma` (a distance):

.. math::

    \text{active} \iff \sigma < \sigma_{\text{within}}
    \;\wedge\; \big(\neg\text{approaching} \vee J_\sigma J_s v_{\text{below}} < 0\big),

with :math:`v_{\text{below}}` the motion the rest of the stack would give without the
task's level: Eq. (6) over the levels below (each judged by its own rules), then over
the levels above as they were decided. On the paper's two levels it is the input the
level below asks on its own (Eq. 5). ``release`` adds hysteresis: once active, the task stays active until
:math:`\sigma \ge \sigma_{\text{release}}` (and, if ``approaching``, as long as the
motion below does not lead away), so that noise around the threshold does not make
it blink.

A stack applies the rule, not the task: :class:`hqp.Controller` evaluates each
task's activation every step, keeps the hysteresis state, and leaves inactive tasks
(and empty levels) out of the hierarchy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError


@dataclass(frozen=True)
class Activation:
    """The rule of the module docstring.

    Args:
        within: active only while σ is below this [the task's unit, m for distances];
            ``None``: no distance condition.
        approaching: active only while the input of the level below decreases σ.
        release: with ``within``, stay active until σ reaches this (>= ``within``).

    """

    within: float | None = None
    approaching: bool = False
    release: float | None = None

    def __post_init__(self) -> None:
        for name in ("within", "release"):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise InputError(f"activation: {name}: expected a finite number > 0 or None, found {value!r}")
            object.__setattr__(self, name, float(value))
        if not isinstance(self.approaching, bool):
            raise InputError(f"activation: approaching: expected true or false, found {self.approaching!r}")
        if self.release is not None:
            if self.within is None:
                raise InputError("activation: release needs within (the distance it releases from)")
            if self.release < self.within:
                raise InputError(f"activation: release ({self.release}) must be >= within ({self.within})")

    def within_reach(self, sigma: float, was_active: bool) -> bool:
        """The distance half of the rule (hysteresis included), which needs no rate."""
        if self.within is None:
            return True
        threshold = self.release if (was_active and self.release is not None) else self.within
        return sigma < threshold

    def active(self, sigma: float, rate: float, was_active: bool) -> bool:
        """Whether the task is in, given σ, its rate under the level below, and the last step's answer."""
        return self.within_reach(sigma, was_active) and (not self.approaching or rate < 0.0)

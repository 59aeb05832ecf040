"""``stay_in_field``: set-based rows that keep the controlled point inside the field."""

from __future__ import annotations

from typing import Literal

from ...tasks import StayInField
from ..fields import NonNegative, Positive
from .base import TaskType, register


@register
class StayInFieldSpec(TaskType):
    """Set-based: stay inside the field, shrunk by margin [m]."""

    set_based = True
    type: Literal["stay_in_field"]
    margin: NonNegative = 0.0
    gain: Positive = 1.0

    def check(self, mission):
        return [] if mission.world.field is not None else [((), "stay_in_field needs world.field")]

    def build(self, mission, *, name, gain):
        f = mission.world.field
        return StayInField(
            x_min=f.x_min,
            x_max=f.x_max,
            y_min=f.y_min,
            y_max=f.y_max,
            margin=self.margin,
            gain=gain or self.gain,
            name=name,
        )

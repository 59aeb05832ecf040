"""``keep_heading``: turn the robot to a heading and keep it there (a task added in one module).

The whole of a task type: its keys, and the task object it builds. Its rows act on
the heading through the control point (``offset`` and ``wheels`` points turn the robot
with ``u``; the holonomic point's ``u`` does not, so there it asks nothing).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from ...tasks import HeadingAlignment
from ..fields import Positive, Real
from .base import TaskType, register


@register
class KeepHeadingSpec(TaskType):
    """Turn the robot to heading [rad] and hold it (error wrapped to [-pi, pi))."""

    type: Literal["keep_heading"]
    heading: Real = Field(description="the heading to keep [rad]")
    gain: Positive = Field(1.0, description="Lambda [1/s]")

    def build(self, mission, *, name, gain):
        return HeadingAlignment(heading=self.heading, gain=gain or self.gain, name=name)

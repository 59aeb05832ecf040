"""The value types of mission files (SI units) and the base of every section: unknown keys are errors."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field


def _finite(x: float) -> float:
    if not math.isfinite(x):
        raise ValueError(f"expected a finite number, found {x}")
    return x


Real = Annotated[float, AfterValidator(_finite)]
Positive = Annotated[float, AfterValidator(_finite), Field(gt=0)]
NonNegative = Annotated[float, AfterValidator(_finite), Field(ge=0)]
Vec2 = tuple[Real, Real]


class Spec(BaseModel):
    """Base of every section: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True)

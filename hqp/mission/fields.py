"""The value types of mission files (SI units) and the base of every section: unknown keys are errors.

Numbers are finite and at most :data:`MAX_MAGNITUDE` in size (a pose of 1e308 m is a typo,
and its squares overflow); ``true`` is not a number. A :data:`Name` — of a task, a state,
a robot, an obstacle, the mission — is printable text of at most :data:`MAX_NAME`
characters with no space at either end, kept in Unicode's composed form (NFC), so that
two names that look alike are equal or different for every tool.
"""

from __future__ import annotations

import math
import unicodedata
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field

#: the largest magnitude a number of a mission file may have (metres, seconds, gains alike)
MAX_MAGNITUDE = 1e6
#: the longest name [characters]
MAX_NAME = 100
#: the longest free text (a description) [characters]
MAX_TEXT = 10_000


def _not_a_flag(x: Any) -> Any:
    if isinstance(x, bool):
        raise ValueError(f"expected a number, found {str(x).lower()}")
    return x


def _finite(x: float) -> float:
    if not math.isfinite(x):
        raise ValueError(f"expected a finite number, found {x}")
    if abs(x) > MAX_MAGNITUDE:
        raise ValueError(f"expected a number of magnitude at most {MAX_MAGNITUDE:g}, found {x:g}")
    return x


def _name(text: str) -> str:
    text = unicodedata.normalize("NFC", text)
    if not text:
        raise ValueError("expected a name, found an empty one")
    if text != text.strip():
        raise ValueError(f"expected a name without spaces at its ends, found {text!r}")
    if not text.isprintable():
        raise ValueError(f"expected printable text, found {text!r}")
    if len(text) > MAX_NAME:
        raise ValueError(f"expected a name of at most {MAX_NAME} characters, found {len(text)}")
    return text


Real = Annotated[float, BeforeValidator(_not_a_flag), AfterValidator(_finite)]
Positive = Annotated[float, BeforeValidator(_not_a_flag), AfterValidator(_finite), Field(gt=0)]
NonNegative = Annotated[float, BeforeValidator(_not_a_flag), AfterValidator(_finite), Field(ge=0)]
Vec2 = tuple[Real, Real]
Name = Annotated[str, AfterValidator(_name)]
Text = Annotated[str, Field(max_length=MAX_TEXT)]


def same_names(names: list[str]) -> list[tuple[int, int]]:
    """``(i, j)``, ``j`` the first index, for every name equal to an earlier one (the names already in NFC)."""
    first: dict[str, int] = {}
    out = []
    for i, name in enumerate(names):
        if name in first:
            out.append((i, first[name]))
        first.setdefault(name, i)
    return out


def distinct_keys(value: Any) -> Any:
    """A mapping's keys as names: two that are one name in Unicode's composed form are refused (not merged)."""
    if isinstance(value, dict):
        seen: dict[str, str] = {}
        for key in value:
            if isinstance(key, str):
                one = unicodedata.normalize("NFC", key)
                if one in seen:
                    raise ValueError(f"{seen[one]!r} and {key!r} are the same name (Unicode's composed form)")
                seen[one] = key
    return value


Names = BeforeValidator(distinct_keys)


class Spec(BaseModel):
    """Base of every section: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True)

"""Field types of the scenario schema and of controller configurations (a leaf module: it imports
no other part of hybridnav but :mod:`hybridnav.limits`)."""

from __future__ import annotations

import math
import re
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field

from hybridnav.limits import LIMITS, limit, short_repr

__all__ = [
    "StrictModel",
    "Angle",
    "Vec2",
    "Pose",
    "PositiveFloat",
    "NonNegativeFloat",
    "Finite",
    "Coordinate",
    "Name",
    "Text",
    "parse_angle",
]

_ANGLE = re.compile(r"^\s*(-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)\s*(deg|rad)\s*$")


class StrictModel(BaseModel):
    """Base of every scenario model: unknown keys, NaN and infinity are errors; frozen."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=False, defer_build=True)


def parse_angle(value: Any) -> Any:
    """Accept a number (radians) or a string ``"<number> deg"`` / ``"<number> rad"``."""
    if isinstance(value, str):
        m = _ANGLE.match(value)
        if not m:
            raise ValueError(f"an angle is a number (radians) or a string like '90 deg' or '1.5 rad'; got {short_repr(value)}")
        number = float(m.group(1))
        return math.radians(number) if m.group(2) == "deg" else number
    return value


def _finite(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"must be a finite number, got {short_repr(value)}")
    return value


def _within_world(value: float) -> float:
    bound = limit("coordinate")
    if abs(value) > bound:
        raise ValueError(f"a coordinate must lie within +-{bound:g} m (limit coordinate; raise it with "
                         f"{LIMITS['coordinate'].env}=N); got {value:g}")
    return value


#: the control characters (Unicode category Cc), and those of them a description may hold
_CONTROL = re.compile("[\x00-\x1f\x7f-\x9f]")
_CONTROL_IN_TEXT = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f]")


def _no_control_characters(text: str, pattern: re.Pattern[str]) -> str:
    found = pattern.search(text)
    if found:
        raise ValueError(f"may not contain control characters; got {found.group()!r} at character {found.start() + 1}")
    return text


def _printable_name(text: str) -> str:
    return _no_control_characters(text, _CONTROL)


def _printable_text(text: str) -> str:
    """Tabs and line breaks allowed."""
    return _no_control_characters(text, _CONTROL_IN_TEXT)


Finite = Annotated[float, Field(allow_inf_nan=False)]
#: a position in metres (x or y), bounded so that grids and distances never overflow
Coordinate = Annotated[float, Field(allow_inf_nan=False), AfterValidator(_within_world)]
#: a name or id: 1 to 200 characters, no control characters (NUL, escape, newline...)
Name = Annotated[str, Field(min_length=1, max_length=200), AfterValidator(_printable_name)]
#: free text (descriptions): tabs and line breaks allowed, other control characters not
Text = Annotated[str, AfterValidator(_printable_text)]
Angle = Annotated[float, BeforeValidator(parse_angle), AfterValidator(_finite)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vec2 = tuple[Coordinate, Coordinate]
Pose = tuple[Coordinate, Coordinate, Angle]

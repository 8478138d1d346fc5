"""Field types shared by the scenario schema and controller configurations."""

from __future__ import annotations

import math
import re
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field

__all__ = [
    "StrictModel",
    "Angle",
    "Vec2",
    "Pose",
    "PositiveFloat",
    "NonNegativeFloat",
    "Finite",
    "parse_angle",
]

_ANGLE = re.compile(r"^\s*(-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)\s*(deg|rad)\s*$")


class StrictModel(BaseModel):
    """Base of every scenario model: unknown keys, NaN and infinity are errors; frozen."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=False)


def parse_angle(value: Any) -> Any:
    """Accept a number (radians) or a string ``"<number> deg"`` / ``"<number> rad"``."""
    if isinstance(value, str):
        m = _ANGLE.match(value)
        if not m:
            raise ValueError(f"an angle is a number (radians) or a string like '90 deg' or '1.5 rad'; got {value!r}")
        number = float(m.group(1))
        return math.radians(number) if m.group(2) == "deg" else number
    return value


def _finite(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError(f"must be a finite number, got {value!r}")
    return value


Finite = Annotated[float, Field(allow_inf_nan=False)]
Angle = Annotated[float, BeforeValidator(parse_angle), AfterValidator(_finite)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vec2 = tuple[Finite, Finite]
Pose = tuple[Finite, Finite, Angle]

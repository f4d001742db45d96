"""Shared pydantic building blocks: finite numbers only, fixed-length vectors, strict objects."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from .bounds import (  # noqa: F401 - re-exported: the request models import them from here
    LENGTH_RANGE, MAX_CONTACTS, MAX_COORDINATE, MAX_DIRECTION_ENTRY, MAX_FINGERS, MAX_FORCE, MAX_JOINT_POSITION,
    MAX_JOINTS_PER_FINGER, MAX_MATRIX_COLUMNS, MAX_MATRIX_ENTRY, MAX_MOMENT, MAX_NAME_LENGTH, STIFFNESS_RANGE,
)

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE, allow_inf_nan=False)]
DirectionEntry = Annotated[float, Field(ge=-MAX_DIRECTION_ENTRY, le=MAX_DIRECTION_ENTRY, allow_inf_nan=False)]
Length = Annotated[float, Field(ge=LENGTH_RANGE[0], le=LENGTH_RANGE[1], allow_inf_nan=False)]
ForceValue = Annotated[float, Field(ge=-MAX_FORCE, le=MAX_FORCE, allow_inf_nan=False)]
MomentValue = Annotated[float, Field(ge=-MAX_MOMENT, le=MAX_MOMENT, allow_inf_nan=False)]
Stiffness = Annotated[float, Field(ge=STIFFNESS_RANGE[0], le=STIFFNESS_RANGE[1], allow_inf_nan=False)]
MatrixEntry = Annotated[float, Field(ge=-MAX_MATRIX_ENTRY, le=MAX_MATRIX_ENTRY, allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vector3 = Annotated[list[Coordinate], Field(min_length=3, max_length=3,
                                            description="3-vector [x, y, z] [m], each within +-1e3 m")]
Direction3 = Annotated[list[DirectionEntry], Field(min_length=3, max_length=3,
                                                   description="3-vector [x, y, z], any non-zero length")]
Wrench = Annotated[list[MomentValue], Field(min_length=6, max_length=6,
                                           description="[fx, fy, fz, mx, my, mz] in [N] (each within +-1e7 N) and "
                                                       "[N·m] (within +-1e10 N·m)")]
Name = Annotated[str, Field(min_length=1, max_length=MAX_NAME_LENGTH, pattern=r"^[^\x00-\x1f]+$")]


class StrictModel(BaseModel):
    """Unknown fields are rejected (a typo should not be silently ignored); NaN and infinities too; strict types
    (no "1.5" for a number, no 0 for a boolean), so what validates is exactly what the published schema allows."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=True)

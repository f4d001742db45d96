"""Shared pydantic building blocks: finite numbers only, fixed-length vectors, strict objects."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

#: Hard caps that bound the work of any single request before settings-based limits apply.
MAX_NAME_LENGTH = 64
MAX_CONTACTS = 1000
MAX_FINGERS = 128
MAX_JOINTS_PER_FINGER = 32
MAX_MATRIX_COLUMNS = 3000  # n <= 6 * MAX_CONTACTS / 2: plenty for any hand

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Vector3 = Annotated[list[FiniteFloat], Field(min_length=3, max_length=3, description="3-vector [x, y, z]")]
Wrench = Annotated[list[FiniteFloat], Field(min_length=6, max_length=6,
                                           description="[fx, fy, fz, mx, my, mz] in [N] and [N·m]")]
Name = Annotated[str, Field(min_length=1, max_length=MAX_NAME_LENGTH, pattern=r"^[^\x00-\x1f]+$")]


class StrictModel(BaseModel):
    """Unknown fields are rejected (a typo should not be silently ignored); NaN and infinities too; strict types
    (no "1.5" for a number, no 0 for a boolean), so what validates is exactly what the published schema allows."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, strict=True)

"""Enum-valued inputs given as strings: coerced to their enum, or refused naming the allowed values.

Every enum-valued option a caller may pass as text (objective, friction_cone, contact model, joint type, ...) goes
through :func:`as_choice` in the dataclass that holds it, so ``OptimizeOptions(objective="min_torque")`` is the same
options as ``OptimizeOptions(objective=Objective.MIN_TORQUE)`` and a misspelt value fails where it is given, never
compared with ``is`` later and silently taken for another choice.
"""

from __future__ import annotations

from enum import Enum
from typing import TypeVar

from .errors import InvalidOptionsError

E = TypeVar("E", bound=Enum)


def allowed_values(choices: type[Enum]) -> str:
    """'a', 'b' or 'c': the values of an enum as a refusal lists them."""
    values = [repr(member.value) for member in choices]
    return values[0] if len(values) == 1 else ", ".join(values[:-1]) + " or " + values[-1]


def as_choice(value: object, choices: type[E], field: str) -> E:
    """``value`` as a member of ``choices`` (a member, or its value as a string); InvalidOptionsError otherwise."""
    if isinstance(value, choices):
        return value
    if isinstance(value, str):
        try:
            return choices(value)
        except ValueError:
            pass
    raise InvalidOptionsError(f"must be one of {allowed_values(choices)}, got {value!r}", field=field)


def as_choice_text(value: object, allowed: tuple[str, ...], field: str) -> str:
    """``value`` when it is one of the strings ``allowed``; InvalidOptionsError naming them otherwise."""
    if isinstance(value, str) and value in allowed:
        return value
    listed = ", ".join(repr(a) for a in allowed[:-1]) + " or " + repr(allowed[-1])
    raise InvalidOptionsError(f"must be one of {listed}, got {value!r}", field=field)

"""Domain exceptions of graspforce's solver, rooted at :class:`GraspError`.

The service maps these to HTTP problem responses; the solver never raises an HTTP type.
Each exception carries the request field it concerns (a JSON-path-like string) when one applies.
"""

from __future__ import annotations


class GraspError(Exception):
    """Base class of every error raised by the solver package."""

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field

    def __str__(self) -> str:  # pragma: no cover - trivial
        return f"{self.field}: {self.message}" if self.field else self.message


class InvalidGraspError(GraspError):
    """The grasp description is inconsistent (bad geometry, shapes, names, parameters)."""


class InvalidOptionsError(GraspError):
    """The optimization options are inconsistent with each other or with the grasp."""


class SolverNotFoundError(GraspError):
    """A solver name that no installed backend provides."""

    def __init__(self, name: str, available: list[str], *, field: str | None = "options.solver") -> None:
        super().__init__(
            f"unknown or unavailable solver {name!r}; available: {', '.join(sorted(available))}",
            field=field,
        )
        self.name = name
        self.available = sorted(available)


class SolverFailureError(GraspError):
    """A backend raised or returned garbage; wrapped so callers see one exception type."""

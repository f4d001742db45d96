"""The sizes that bound one request's work, and its solver time budget, without any web framework.

The library API (``graspforce.optimize(...)``), the command line and the HTTP service all answer within these;
the service's :class:`~graspforce.app.config.Settings` carries the same fields with the same defaults and the same
environment names (``GRASPFORCE_MAX_CONTACTS``, ...).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, fields

ENV_PREFIX = "GRASPFORCE_"


@dataclass(frozen=True)
class RequestLimits:
    """max_contacts, max_joints and max_components (n, the columns of W) per request; solver_time_limit [s]: one
    budget for every solve of a request (retries, cross-checks, diagnosis and quality's solves share it); scenes:
    max_scene_bodies, max_scene_geoms and max_asset_bytes (their assets decoded, all together)."""

    max_contacts: int = 200
    max_joints: int = 256
    max_components: int = 1200
    solver_time_limit: float = 1.0
    max_scene_bodies: int = 500
    max_scene_geoms: int = 2000
    max_asset_bytes: int = 8 * 1024 * 1024

    def __post_init__(self) -> None:
        for spec in fields(self):
            value = getattr(self, spec.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise ValueError(f"{spec.name} must be a positive number, got {value!r}")

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] | None = None) -> RequestLimits:
        """The limits the environment sets (GRASPFORCE_MAX_CONTACTS, ...), the defaults for the others."""
        environ = os.environ if environ is None else environ
        values = {}
        for spec in fields(cls):
            text = environ.get(ENV_PREFIX + spec.name.upper())
            if text is None:
                continue
            kind = int if spec.type in ("int", int) else float
            try:
                values[spec.name] = kind(text)
            except ValueError:
                raise ValueError(f"{ENV_PREFIX}{spec.name.upper()} must be a{'n integer' if kind is int else ' number'}, "
                                 f"got {text!r}") from None
        return cls(**values)

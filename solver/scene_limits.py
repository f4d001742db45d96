"""The bounds of a scene request (solver.hand_models.scene), in a module of their own: the service states them at
every request, and the scene machinery (MuJoCo's compiler front end, the XML checks) loads only for a scene."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SceneLimits:
    """The largest scene a request may send: bodies, geoms, contacts (of the object), asset bytes (decoded, all)."""

    max_bodies: int = 500
    max_geoms: int = 2000
    max_contacts: int = 200
    max_asset_bytes: int = 8 * 1024 * 1024

"""The paper's three grasps (Zhang & Gruver 1996, Figs. 2-4) as request documents.

Used as the OpenAPI request examples and by the tests. Every finger is a planar-abduction chain:
joint 1 about the world z axis, joints 2 and 3 about the finger's tangent t = z x u, where u is the
unit vector from the object's axis toward the finger; the contact sits on the finger's distal link.
"""

from __future__ import annotations

import math
from typing import Any

RADIUS = 0.03  # [m] sphere (Fig. 2) and cylinder (Figs. 3, 4) radius
GRAVITY = 9.81


def _round(v: list[float]) -> list[float]:
    return [round(x, 12) + 0.0 for x in v]


def _finger(name: str, angle_deg: float, joints: int = 3, height: float = 0.0) -> tuple[dict[str, Any], list[float], list[float]]:
    """A finger reaching the object at ``angle_deg`` around z; returns (finger, contact point, inward normal)."""
    a = math.radians(angle_deg)
    u = [math.cos(a), math.sin(a), 0.0]
    t = [-math.sin(a), math.cos(a), 0.0]
    p = [RADIUS * u[0], RADIUS * u[1], height]
    base = [p[0] + 0.08 * u[0], p[1] + 0.08 * u[1], height - 0.06]
    middle = [p[0] + 0.04 * u[0], p[1] + 0.04 * u[1], height - 0.02]
    chain = [
        {"name": f"{name}_abd", "type": "revolute", "axis": [0.0, 0.0, 1.0], "point": _round(base)},
        {"name": f"{name}_mcp", "type": "revolute", "axis": _round(t), "point": _round(base)},
        {"name": f"{name}_pip", "type": "revolute", "axis": _round(t), "point": _round(middle)},
    ][:joints]
    if joints == 2:  # a two-joint thumb: abduction, then flexion at the middle point
        chain = [chain[0], {"name": f"{name}_mcp", "type": "revolute", "axis": _round(t), "point": _round(middle)}]
    return {"name": name, "joints": chain}, _round(p), _round([-u[0], -u[1], 0.0])


def fig2_dexterous() -> dict[str, Any]:
    """Fig. 2: three hard fingertips on a sphere, 3 joints each: n = 9, m = 9, Nc = 6 (dexterous)."""
    fingers, contacts = [], []
    for name, angle in (("index", 90.0), ("middle", 210.0), ("thumb", 330.0)):
        finger, p, normal = _finger(name, angle)
        fingers.append(finger)
        contacts.append({"name": f"{name}_tip", "model": "point_friction", "position": p, "normal": normal,
                         "mu": 0.6, "finger": name, "link": 3})
    return {"object": {"origin": [0.0, 0.0, 0.0]}, "hand": {"fingers": fingers}, "contacts": contacts,
            "wrench": [0.0, 0.0, -0.2 * GRAVITY, 0.0, 0.0, 0.0], "options": {"objective": "min_torque"}}


def fig3_intermediate() -> dict[str, Any]:
    """Fig. 3: two line contacts on distal links plus one point contact on a cylinder (axis z):
    n = 13, m = 9, Nc = 2 (intermediate)."""
    fingers, contacts = [], []
    for name, angle, model in (("index", 60.0, "line"), ("middle", 180.0, "line"), ("thumb", 300.0, "point_friction")):
        finger, p, normal = _finger(name, angle)
        fingers.append(finger)
        contact = {"name": f"{name}_contact", "model": model, "position": p, "normal": normal, "mu": 0.6,
                   "finger": name, "link": 3}
        if model == "line":
            contact.update({"direction": [0.0, 0.0, 1.0], "length": 0.04})
        contacts.append(contact)
    return {"object": {"origin": [0.0, 0.0, 0.0]}, "hand": {"fingers": fingers}, "contacts": contacts,
            "wrench": [0.0, 0.0, -0.3 * GRAVITY, 0.0, 0.0, 0.0], "options": {"objective": "min_torque"}}


def fig4_power() -> dict[str, Any]:
    """Fig. 4: three point contacts on the fingers plus one line contact with the palm, m = 8:
    n = 14, Nc = 0 (power). The palm touches the object along a segment parallel to x (a line along z, the
    object's axis, would leave the rolling about that axis free and make the configuration singular)."""
    fingers, contacts = [], []
    for name, angle, joints in (("index", 30.0, 3), ("middle", 150.0, 3), ("thumb", 90.0, 2)):
        finger, p, normal = _finger(name, angle, joints=joints)
        fingers.append(finger)
        contacts.append({"name": f"{name}_contact", "model": "point_friction", "position": p, "normal": normal,
                         "mu": 0.5, "finger": name, "link": joints})
    contacts.append({"name": "palm", "model": "line", "position": [0.0, -RADIUS, 0.0], "normal": [0.0, 1.0, 0.0],
                     "direction": [1.0, 0.0, 0.0], "length": 0.05, "mu": 0.5, "finger": None})
    return {"object": {"origin": [0.0, 0.0, 0.0]}, "hand": {"fingers": fingers}, "contacts": contacts,
            "wrench": [0.0, -0.5 * GRAVITY, 0.0, 0.0, 0.0, 0.0], "options": {"objective": "min_torque"}}


PAPER_GRASPS = {
    "fig2_dexterous": fig2_dexterous,
    "fig3_intermediate": fig3_intermediate,
    "fig4_power": fig4_power,
}

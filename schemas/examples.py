"""The paper's three grasps (Zhang & Gruver 1996, Figs. 2-4) as request documents.

Used as the OpenAPI request examples and by the tests. Every finger is a planar-abduction chain:
joint 1 about the world z axis, joints 2 and 3 about the finger's tangent t = z x u, where u is the
unit vector from the object's axis toward the finger; the contact sits on the finger's distal link.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from graspforce.solver.linalg import cross3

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


def fig2_compliant() -> dict[str, Any]:
    """Fig. 2 with a compliance model: fingertip pads 2 kN/m normal, 1 kN/m tangential; compliant abduction joints."""
    doc = fig2_dexterous()
    for contact in doc["contacts"]:
        contact["stiffness"] = [2000.0, 1000.0, 1000.0]
    doc["joint_stiffness"] = {"index_abd": 5.0, "middle_abd": 5.0, "thumb_abd": 8.0}
    return doc


#: Named request examples of /openapi.json: the paper's grasps and one with stiffness.
REQUEST_EXAMPLES = {**PAPER_GRASPS, "fig2_compliant": fig2_compliant}


def fingertip_grasp(k: int, *, radius: float = 0.04, mu: float = 0.8, models: list[str] | None = None,
                    wrench: list[float] | None = None) -> dict[str, Any]:
    """k fingertips spread over a sphere (Fibonacci lattice, so the grasp is force-closed), one 3R finger each,
    shaped like the paper's fingers (abduction, then two flexion joints); contact i uses ``models[i]``
    (default hard fingers). Hard fingertips give n = m = 3k and a dexterous grasp."""
    fingers, contacts = [], []
    golden = math.pi * (3.0 - math.sqrt(5.0))
    for i in range(k):
        z = 1.0 - 2.0 * (i + 0.5) / k
        r = math.sqrt(max(0.0, 1.0 - z * z))
        u = [r * math.cos(golden * i), r * math.sin(golden * i), z]
        a = _unit(_cross(u, [0.3, 0.5, 0.8]))
        b = _cross(a, u)
        p = [radius * x for x in u]
        base = [p[j] + 0.08 * u[j] - 0.06 * a[j] for j in range(3)]
        middle = [p[j] + 0.04 * u[j] - 0.02 * a[j] for j in range(3)]
        fingers.append({"name": f"f{i}", "joints": [
            {"name": f"f{i}_abd", "type": "revolute", "axis": a, "point": base},
            {"name": f"f{i}_mcp", "type": "revolute", "axis": b, "point": base},
            {"name": f"f{i}_pip", "type": "revolute", "axis": b, "point": middle},
        ]})
        model = "point_friction" if models is None else models[i]
        contact: dict[str, Any] = {"name": f"c{i}", "model": model, "position": p, "normal": [-x for x in u],
                                   "direction": b, "finger": f"f{i}", "link": 3}
        if model != "point_frictionless":
            contact["mu"] = mu
        if model in ("soft_finger", "soft_rolling"):
            contact["torsion"] = 0.005
        if model == "soft_rolling":
            contact["rolling"] = 0.002
        elif model == "line":
            contact["length"] = 0.02
        elif model == "plane":
            contact["half_extents"] = [0.01, 0.006]
        contacts.append(contact)
    return {"hand": {"fingers": fingers}, "contacts": contacts,
            "wrench": wrench if wrench is not None else [0.0, 0.0, -2.0, 0.01, 0.0, 0.0],
            "options": {"objective": "min_torque"}}


def _cross(a: list[float], b: list[float]) -> list[float]:
    return cross3(np.array(a), np.array(b)).tolist()


def _unit(v: list[float]) -> list[float]:
    norm = math.sqrt(sum(x * x for x in v))
    return [x / norm for x in v]


#: One prismatic finger closing on a box against a fixed base, as URDF and as MJCF (docs/api.md's worked examples).
FINGER_URDF = ("<robot name='finger'><link name='base'/><link name='pad'/><joint name='slide' type='prismatic'>"
               "<parent link='base'/><child link='pad'/><origin xyz='-0.05 0 0'/><axis xyz='1 0 0'/>"
               "<limit lower='-0.1' upper='0.1' effort='10' velocity='1'/></joint></robot>")
FINGER_MJCF = ("<mujoco><worldbody><body name='base'><body name='pad' pos='-0.05 0 0'><joint name='slide' "
               "type='slide' axis='1 0 0'/></body></body></worldbody></mujoco>")


def _finger_request(hand: dict[str, Any]) -> dict[str, Any]:
    return {"hand": hand,
            "contacts": [{"model": "point_friction", "mu": 0.5, "link": "pad", "position": [-0.03, 0, 0],
                          "normal": [1, 0, 0]},
                         {"model": "point_friction", "mu": 0.5, "link": "base", "position": [0.03, 0, 0],
                          "normal": [-1, 0, 0]}],
            "wrench": [0, 0, -1, 0, 0, 0], "options": {"objective": "min_force"}}


def urdf_finger() -> dict[str, Any]:
    """A URDF hand: one prismatic finger closing on a box against its base."""
    return _finger_request({"urdf": FINGER_URDF})


def mjcf_finger() -> dict[str, Any]:
    """An MJCF hand: the same finger, as MuJoCo compiles it."""
    return _finger_request({"mjcf": FINGER_MJCF})


MODEL_HAND_EXAMPLES = {"urdf_finger": urdf_finger, "mjcf_finger": mjcf_finger}

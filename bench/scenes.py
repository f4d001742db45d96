"""Benchmark grasps: the paper's three figures and k-fingertip grasps on a sphere."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from schemas.examples import PAPER_GRASPS

RADIUS = 0.04  # [m]


def many_contact_document(k: int) -> dict[str, Any]:
    """k hard fingertips spread over a sphere (Fibonacci lattice, so the grasp is force-closed), one 3R finger
    each, shaped like the paper's fingers: n = 3k, m = 3k, dexterous."""
    fingers, contacts = [], []
    golden = math.pi * (3.0 - math.sqrt(5.0))
    for i in range(k):
        z = 1.0 - 2.0 * (i + 0.5) / k
        r = math.sqrt(1.0 - z * z)
        u = np.array([r * math.cos(golden * i), r * math.sin(golden * i), z])
        a = np.cross(u, [0.3, 0.5, 0.8])
        a /= np.linalg.norm(a)
        b = np.cross(a, u)
        p = RADIUS * u
        base, middle = p + 0.08 * u - 0.06 * a, p + 0.04 * u - 0.02 * a
        fingers.append({"name": f"f{i}", "joints": [
            {"name": f"f{i}_abd", "type": "revolute", "axis": list(a), "point": list(base)},
            {"name": f"f{i}_mcp", "type": "revolute", "axis": list(b), "point": list(base)},
            {"name": f"f{i}_pip", "type": "revolute", "axis": list(b), "point": list(middle)},
        ]})
        contacts.append({"name": f"c{i}", "model": "point_friction", "position": list(p), "normal": list(-u),
                         "mu": 0.8, "finger": f"f{i}", "link": 3})
    return {"hand": {"fingers": fingers}, "contacts": contacts, "wrench": [0.0, 0.0, -2.0, 0.01, 0.0, 0.0],
            "options": {"objective": "min_torque"}}


def benchmark_documents() -> dict[str, dict[str, Any]]:
    docs = {name: make() for name, make in PAPER_GRASPS.items()}
    for k in (5, 20, 50):
        docs[f"{k}_contacts"] = many_contact_document(k)
    return docs

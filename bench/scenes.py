"""Benchmark grasps: the paper's three figures and k-fingertip grasps on a sphere (n = m = 3k)."""

from __future__ import annotations

from typing import Any

from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp


def benchmark_documents() -> dict[str, dict[str, Any]]:
    docs = {name: make() for name, make in PAPER_GRASPS.items()}
    for k in (5, 20, 50):
        docs[f"{k}_contacts"] = fingertip_grasp(k)
    return docs

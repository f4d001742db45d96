"""A random campaign on fresh seeds: the service's quality answers against independent statements.

Each seed draws a grasp (a random hand with palm contacts, prismatic joints and singular configurations, or mixed-model
fingertips moved rigidly, frictionless contacts among them) and a quality request around it: cone edges, a torque
scale or the default, a normal-force budget, one to three task wrenches (pure forces, pure moments, mixed), and
sometimes couplings S, torque limits, contact stiffness and a nominal fh2. The answer, taken through the service as a
user sends it, is compared with tests/reference_quality.py: the closure margin with its cvxpy program, epsilon and
the volume with a plain scipy ConvexHull of primitive wrenches written from the world geometry, and each task's
resistance with its cvxpy program. A 5xx error is always a failure.

The test suite runs fixed seeds of the same measures (tests/solver/test_quality.py); this looks for what those miss.
Run: make quality-campaign [SEEDS=300 START=...]
"""

from __future__ import annotations

import sys

import cvxpy as cp
import numpy as np
from scipy.spatial import QhullError

from graspforce.app.config import Settings
from graspforce.app.services import run_item
from graspforce.schemas.requests import QualityRequest
from graspforce.solver.quality import CLOSURE_MARGIN_TOL
from tests.campaign import draw_couplings_and_limits, draw_stiffness, random_grasp, run, validated
from tests.reference_quality import (
    reference_closure_margin, reference_distance, reference_hull, reference_primitives, reference_task_resistance,
)

#: The tolerances: the closure margin [share of the unit normal-force sum] and a task's largest scale (relative to the
#: force budget) as tests/solver/test_quality.py; epsilon and the volume (in the torque-scaled wrench space) to the
#: precision rule's 1e-7 relative: the service's hull is Qhull's on joggled input, whose facets move with the joggle.
CLOSURE_ATOL = 1e-6
EPSILON_RTOL, EPSILON_ATOL = 1e-7, 1e-9
VOLUME_RTOL, VOLUME_ATOL = 1e-7, 1e-10
SCALE_RTOL, SCALE_ATOL = 1e-5, 1e-8
#: A hull thinner than this is flat (volume, epsilon): the service's joggled hull and a plain one may disagree on it.
FLAT_VOLUME, FLAT_EPSILON = 1e-9, 1e-6
#: The origin's distance to a flat hull below which it is in the hull (epsilon 0), and the absolute tolerance of
#: epsilon against that distance: the distance programs' precision.
FLAT_DISTANCE_ATOL = 1e-7
#: A task the reference balances only at scale 0 (its direction has a part outside R(W)) is what the service calls
#: unbalanceable; the reference's zero is this small [share of the force budget].
ZERO_SCALE = 1e-7
#: A direction d has a part outside R(W) when its least-squares residual is above this share of |d| (the service's own
#: test is its rank decision; this one is numpy's lstsq, to confirm an unbalanceable task the reference calls
#: infeasible: then not even s = 0 meets the other constraints, and the service names the first reason).
OUTSIDE_RANGE = 1e-6


def draw(seed: int) -> tuple[dict, dict]:
    """(request document, what the reference needs beyond the grasp) of one seed."""
    rng = np.random.default_rng(seed)
    doc = random_grasp(seed, rng)
    budget = float(10 ** rng.uniform(-1, 2))
    tasks = []
    for _ in range(int(rng.integers(1, 4))):
        force, moment = rng.normal(0, 1, 3), rng.normal(0, 0.05, 3)
        kind = rng.random()
        tasks.append(list(np.concatenate((force * (kind > 0.15), moment * (kind < 0.85)))))
    spec: dict = {"cone_edges": int(rng.integers(3, 13)), "max_normal_force": budget, "task_wrenches": tasks}
    if rng.random() < 0.3:
        spec["torque_scale"] = float(10 ** rng.uniform(-2, 0))
    options: dict = {"quality": spec}
    reference: dict = {"max_normal_force": budget}
    draw_couplings_and_limits(rng, doc, options, reference)
    draw_stiffness(rng, doc, reference)
    doc["options"] = options
    return doc, reference


def request(seed: int) -> tuple[dict, dict, object] | None:
    """campaign.validated() of the seed's draw, read as a quality request."""
    return validated(seed, *draw(seed), QualityRequest)


def check(seed: int, settings: Settings) -> tuple[str, list[str]]:
    """(what the seed came to: compared | rejected | reference failed, what disagrees: empty when nothing)."""
    drawn = request(seed)
    if drawn is None:
        return "rejected", []
    doc, reference, grasp = drawn
    answer = run_item("quality", doc, settings)
    if not answer["ok"]:
        if answer["error"]["status"] >= 500:
            return "compared", [f"{seed}: {answer['error']['status']} {answer['error'].get('detail')}"]
        return "rejected", []
    quality = answer["result"]["quality"]
    problems = []
    try:
        problems += _closure(seed, grasp, quality, answer["result"]["ranks"]["W"])
        problems += _hull(seed, grasp, quality)
        problems += _tasks(seed, grasp, quality, reference)
    except cp.error.SolverError:  # neither of cvxpy's solvers finished: no verdict
        return "reference failed", problems
    return "compared", problems


def _closure(seed: int, grasp, quality: dict, rank_W: int) -> list[str]:
    theirs = reference_closure_margin(grasp)
    ours = quality["closure_margin"]
    if (ours is None) != (theirs is None):
        return [f"{seed}: closure margin {ours!r} against the reference's {theirs!r}"]
    if ours is not None and abs(ours - theirs) > CLOSURE_ATOL:
        return [f"{seed}: closure margin {ours!r} against the reference's {theirs!r}"]
    # docs/api.md: force closure is rank W = 6 and a closure margin above CLOSURE_MARGIN_TOL
    if quality["force_closure"] != (rank_W == 6 and theirs is not None and theirs > CLOSURE_MARGIN_TOL):
        if theirs is None or abs(theirs - CLOSURE_MARGIN_TOL) > CLOSURE_ATOL:
            return [f"{seed}: force_closure {quality['force_closure']} at rank W {rank_W} and the reference's "
                    f"closure margin {theirs!r}"]
    return []


def _hull(seed: int, grasp, quality: dict) -> list[str]:
    points = reference_primitives(grasp, quality["torque_scale"], quality["cone_edges"])
    try:
        epsilon, volume = reference_hull(points)
    except QhullError:  # Qhull's exact merging calls it flat: ours, joggled, must then be thin indeed
        return _thin_hull(seed, points, quality)
    if quality["volume"] == 0.0:  # the service found the wrenches flat (rank W < 6, or a flat hull)
        if volume < FLAT_VOLUME:
            return []
        return [f"{seed}: volume 0 against the hull's {volume!r}"]
    problems = []
    if abs(quality["epsilon"] - epsilon) > EPSILON_RTOL * abs(epsilon) + EPSILON_ATOL:
        problems.append(f"{seed}: epsilon {quality['epsilon']!r} against the hull's {epsilon!r}")
    if abs(quality["volume"] - volume) > VOLUME_RTOL * abs(volume) + VOLUME_ATOL:
        problems.append(f"{seed}: volume {quality['volume']!r} against the hull's {volume!r}")
    return problems


def _thin_hull(seed: int, points: np.ndarray, quality: dict) -> list[str]:
    """A hull plain Qhull calls flat: the service's volume is at most the box of the points' principal extents, and
    epsilon, when the service's hull is flat too or the origin is outside it, is minus the origin's distance to the
    hull (the reference's cvxpy program, which needs no hull; 0 when the hull holds the origin)."""
    centered = points - points.mean(axis=0)
    _, _, axes = np.linalg.svd(centered, full_matrices=False)
    box = float(np.prod(np.ptp(centered @ axes.T, axis=0)))
    problems = []
    if quality["volume"] > box * (1 + 1e-9) + VOLUME_ATOL:
        problems.append(f"{seed}: volume {quality['volume']!r} above the principal box's {box!r}")
    if quality["volume"] == 0.0 or quality["epsilon"] < 0.0:
        distance = reference_distance(points)
        expected = -distance if distance > FLAT_DISTANCE_ATOL else 0.0
        if abs(quality["epsilon"] - expected) > EPSILON_RTOL * distance + FLAT_DISTANCE_ATOL:
            problems.append(f"{seed}: epsilon {quality['epsilon']!r} against minus the distance {-distance!r}")
    elif quality["epsilon"] > FLAT_EPSILON:
        problems.append(f"{seed}: epsilon {quality['epsilon']!r} where the plain hull is flat")
    return problems


def _outside_range(grasp, d: np.ndarray) -> bool:
    x = np.linalg.lstsq(grasp.W, d, rcond=None)[0]
    return bool(np.linalg.norm(grasp.W @ x - d) > OUTSIDE_RANGE * np.linalg.norm(d))


def _tasks(seed: int, grasp, quality: dict, reference: dict) -> list[str]:
    problems = []
    budget = reference["max_normal_force"]
    for k, task in enumerate(quality["task_resistance"]):
        status, scale, _ = reference_task_resistance(grasp, np.array(task["wrench"]), **reference)
        status = status.removesuffix("_inaccurate")  # cvxpy's verdict at a looser tolerance: the same verdict
        ours = task["status"]
        if ours == "unbalanceable" and status == "optimal" and abs(scale) < ZERO_SCALE * budget:
            continue
        if ours == "unbalanceable" and status == "infeasible" and _outside_range(grasp, np.array(task["wrench"])):
            continue
        if ours != status:
            problems.append(f"{seed} task {k}: {ours} against the reference's {status} ({task['message']})")
        elif ours == "optimal" and abs(task["max_scale"] - max(scale, 0.0)) > \
                SCALE_RTOL * abs(scale) + SCALE_ATOL * budget:
            problems.append(f"{seed} task {k}: max_scale {task['max_scale']!r} against the reference's {scale!r}")
    return problems


def main() -> int:
    return run(check, "quality campaign")


if __name__ == "__main__":
    sys.exit(main())

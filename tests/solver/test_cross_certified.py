"""A QP backend's max_margin optimum on pyramids is judged against Clarabel's certified one on the margin both
maximized (the pyramid margin), not on the exact cones' margins of the two forces, which two points of the pyramid
optimum (or a point short of it) do not order.

Campaign seed 224441: six contacts (frictionless, soft fingers, planes, a line), torque limits and a 17.1 N cap;
the best pyramid margin is 7.9913e-6 N. qpsolvers' Clarabel stopped 3.3e-8 N short of it (7.9586e-6) at a point
whose exact-cone margin (8.58e-6) was above the certified force's (8.33e-6), so it passed as optimal; HiGHS and SCS,
at the optimum, were refused as not optimal for the same reason and retried."""

from __future__ import annotations

import copy

import pytest

from graspforce.app.config import Settings
from graspforce.app.services import run_item
from tests.campaign import draw

QP_SOLVERS = ("clarabel", "highs", "scs", "ecos")


@pytest.fixture(scope="module")
def answers():
    doc, _ = draw(224441)
    assert doc["options"]["objective"] == "max_margin" and doc["options"]["friction_cone"] == "pyramid"
    out = {}
    for solver in ("auto",) + QP_SOLVERS:
        item = copy.deepcopy(doc)
        item["options"]["solver"] = solver
        answer = run_item("optimize", item, Settings())
        assert answer["ok"], answer["error"]
        out[solver] = answer["result"]
    return doc, out


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_every_backend_reaches_the_certified_pyramid_margin(answers, solver):
    doc, out = answers
    certified = out["auto"]  # Clarabel's own API on the pyramids, with its KKT certificate
    assert certified["solver"]["name"] == "clarabel" and certified["status"] == "optimal"
    tolerance = 1e-6 * abs(certified["objective_value"]) + 1e-9 * doc["options"]["max_normal_force"]
    assert out[solver]["status"] == "optimal"
    assert abs(out[solver]["objective_value"] - certified["objective_value"]) <= tolerance, out[solver]["solver"]


@pytest.mark.parametrize("solver", ["highs", "scs"])
def test_a_backend_at_the_optimum_is_not_refused(answers, solver):
    _, out = answers
    first = out[solver]["solver"]["attempts"][0]
    assert first == f"{solver}/pyramid-full: optimal", first


def test_a_backend_short_of_the_optimum_is_refused_and_retried(answers):
    _, out = answers
    attempts = out["clarabel"]["solver"]["attempts"]
    assert "not optimal" in attempts[0] and attempts[1].startswith("clarabel/pyramid-reduced: optimal"), attempts

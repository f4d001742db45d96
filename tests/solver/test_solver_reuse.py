"""A Clarabel solver built for one form is updated in place for the next form of its structure only where the answer
is then a function of the form alone: forms of order one (no equilibration, whose scaling a solver keeps from the
data it was built for). Full forms of point contacts under the Euclidean metric are such forms since their
non-zeros, not only their shapes, are part of the key; this checks that an updated solver answers bit for bit what
a new one does, and that the other forms get a solver of their own."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bench.targets import service_forms
from graspforce.schemas.examples import fingertip_grasp
from graspforce.solver.conic import clarabel_
from tests.helpers import random_rotation, transform_document

TIME_LIMIT = 10.0


def _moved(doc: dict, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    return transform_document(doc, random_rotation(rng), rng.normal(0, 0.1, 3))


def _forms(docs: list[dict]):
    return service_forms([json.dumps(doc).encode() for doc in docs])


@pytest.fixture
def empty_cache():
    clarabel_._local.solvers = None
    yield
    clarabel_._local.solvers = None


def _solved_alone(form):
    clarabel_._local.solvers = None
    return clarabel_.solve_conic(form, TIME_LIMIT)


@pytest.mark.parametrize("objective", ["min_torque", "min_force", "max_margin"])
def test_an_updated_full_form_solver_answers_what_a_new_one_does(objective, empty_cache):
    docs = []
    for seed in range(4):
        doc = _moved(fingertip_grasp(20), seed)
        doc["options"] = {"objective": objective, **({"max_normal_force": 10.0} if objective == "max_margin" else {})}
        docs.append(doc)
    forms = _forms(docs)
    assert all(form.formulation == "full" and form.well_scaled for form in forms)
    alone = [_solved_alone(form) for form in forms]
    clarabel_._local.solvers = None
    in_turn = [clarabel_.solve_conic(form, TIME_LIMIT) for form in forms]
    cache = clarabel_._local.solvers
    keys = {form.structure_key for form in forms}
    assert len(cache) == len(keys) < len(forms)  # solvers were updated, not built anew
    for one, other in zip(alone, in_turn):
        assert one.kind == other.kind == "solved" and one.iterations == other.iterations
        for name in ("x", "s", "z"):
            np.testing.assert_array_equal(getattr(one, name), getattr(other, name))


def test_full_forms_of_other_patterns_do_not_share_a_solver(empty_cache):
    least_torque, least_force = fingertip_grasp(20), fingertip_grasp(20)
    least_force["options"] = {"objective": "min_force"}  # the same A; P = I instead of J J^T's finger blocks
    first, second = _forms([least_torque, least_force])
    assert first.A.shape == second.A.shape and first.P.shape == second.P.shape and first.cones == second.cones
    assert first.well_scaled and second.well_scaled and first.structure_key != second.structure_key
    clarabel_.solve_conic(first, TIME_LIMIT)
    clarabel_.solve_conic(second, TIME_LIMIT)
    assert len(clarabel_._local.solvers) == 2


def test_full_forms_under_a_compliant_metric_get_a_solver_of_their_own(empty_cache, monkeypatch):
    doc = fingertip_grasp(20)
    for contact in doc["contacts"]:
        contact["stiffness"] = [2000.0, 1000.0, 1000.0]
    forms = _forms([doc, _moved(doc, 3)])
    assert all(form.formulation == "full" for form in forms)
    assert not any(form.well_scaled for form in forms) and all(form.structure_key is None for form in forms)
    built = []
    original = clarabel_._new_solver
    monkeypatch.setattr(clarabel_, "_new_solver", lambda form, settings: built.append(form) or original(form, settings))
    for form in forms:
        clarabel_.solve_conic(form, TIME_LIMIT)
    assert len(built) == len(forms)


def test_full_forms_past_the_polish_width_are_solved_equilibrated_and_unpolished():
    """The polish's dense LU grows as the cube of its width: a full form wider than FULL_FORM_POLISH_MAX (20
    fingertips with torque limits: 266) keeps the previous treatment, equilibrated on a solver of its own."""
    from graspforce.solver.optimize.standard_form import FULL_FORM_POLISH_MAX

    plain = fingertip_grasp(20)
    limited = fingertip_grasp(20)
    limited["options"] = {"torque_limits": [2.0] * sum(len(f["joints"]) for f in limited["hand"]["fingers"])}
    narrow, wide = _forms([plain, limited])
    assert sum(narrow.A.shape) <= FULL_FORM_POLISH_MAX < sum(wide.A.shape)
    assert narrow.well_scaled and narrow.A_dense is not None and narrow.structure_key is not None
    assert not wide.well_scaled and wide.A_dense is None and wide.structure_key is None

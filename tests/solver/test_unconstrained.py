"""conic.unconstrained: where no constraint is active, the objective's unconstrained minimizer is the optimum.

The truths it is held to:
- hand-solved grasps: no load gives no force and no torque; Fig. 4's weight is carried without a joint torque;
- Clarabel on the same forms, an independent iterative solver: never better than a closed-form optimum, and a
  constraint active (a dual clearly nonzero) wherever the closed form declines;
- the independent cvxpy statement of the tests (tests/reference_socp.py) for the objective;
- numpy's own solve and lstsq, bit for bit, and stacks equal to forms alone, bit for bit.
"""

import json

import numpy as np
import pytest

import graspforce
from bench.datasets import dataset
from bench.targets import service_forms
from graspforce.schemas.examples import fig2_dexterous, fig3_intermediate, fig4_power
from graspforce.solver.conic import solve_conic
from graspforce.solver.conic.unconstrained import unconstrained_optima, unconstrained_optimum
from graspforce.solver.linalg import least_squares, solve_squares
from tests.helpers import grasp_of
from tests.reference_socp import reference_solve

#: The objective agrees with the cvxpy statement to this, relative to the objective's natural size (the load times
#: the lever, squared: a zero optimum is where cvxpy's own solve ends 1e-11 above it), as every optimum must.
OBJECTIVE_RTOL = 1e-7


def _agrees(value: float, reference: float, doc: dict) -> bool:
    load = np.linalg.norm(doc["wrench"][:3]) + np.linalg.norm(doc["wrench"][3:]) / _lever(doc)
    return abs(value - reference) <= OBJECTIVE_RTOL * max(abs(reference), (load * _lever(doc)) ** 2)


def _lever(doc: dict) -> float:
    origin = np.array(doc.get("object", {}).get("origin", [0.0, 0.0, 0.0]))
    return max(np.linalg.norm(np.array(c["position"]) - origin) for c in doc["contacts"])


def _forms(make, count: int, seed: int = 1):
    return service_forms(dataset(make, count, seed))


def _objective(form, x: np.ndarray) -> float:
    P = form.P_dense
    return float(0.5 * x @ P @ x + form.q @ x)


def test_no_load_is_held_by_no_force_in_closed_form():
    doc = fig2_dexterous()
    doc["wrench"] = [0.0] * 6
    doc["options"] = {"objective": "min_force", "include_bases": False}
    answer = graspforce.optimize(doc)
    assert answer["status"] == "optimal"
    assert answer["solver"]["name"] == "unconstrained" and answer["solver"]["iterations"] == 0
    assert answer["solver"]["attempts"] == ["unconstrained/reduced: optimal"]
    assert not np.any(answer["contact_forces"]) and not np.any(answer["joint_torques"])
    assert answer["objective_value"] == 0.0


def test_fig4_weight_is_carried_without_joint_torques_and_agrees_with_cvxpy():
    doc = fig4_power()
    answer = graspforce.optimize(doc)
    assert answer["solver"]["name"] == "unconstrained"
    weight, lever = np.linalg.norm(doc["wrench"][:3]), _lever(doc)
    # zero torques are the least possible: this is the optimum, by hand
    assert np.max(np.abs(answer["joint_torques"])) <= 1e-12 * weight * lever
    f = np.array(answer["contact_forces"])
    grasp = grasp_of(doc)
    assert np.linalg.norm(grasp.W @ f + np.array(doc["wrench"])) <= 1e-12 * weight
    status, value, _ = reference_solve(grasp, np.array(doc["wrench"], dtype=float), objective="min_torque")
    assert status == "optimal"
    assert answer["objective_value"] <= value and _agrees(answer["objective_value"], value, doc)
    # the solver named explicitly is the solver used
    clarabel = graspforce.optimize({**doc, "options": {**doc.get("options", {}), "solver": "clarabel"}})
    assert clarabel["solver"]["name"] == "clarabel" and clarabel["solver"]["iterations"] > 0


@pytest.mark.parametrize("make", [fig4_power, fig3_intermediate, fig2_dexterous])
def test_clarabel_is_never_better_and_has_an_active_constraint_where_the_closed_form_declines(make):
    forms = _forms(make, 60, seed=5)
    found = 0
    for form in forms:
        closed = unconstrained_optimum(form)
        reference = solve_conic(form, 10.0)
        assert reference.kind == "solved"
        if closed is not None:
            found += 1
            assert closed.iterations == 0 and not np.any(closed.z)
            best, ours = _objective(form, reference.x), _objective(form, closed.x)
            assert ours <= best + 1e-9 * max(1.0, abs(best))
            forces = form.force_map @ closed.x + form.force_offset
            theirs = form.force_map @ reference.x + form.force_offset
            assert np.max(np.abs(forces - theirs)) <= 1e-4 * max(1.0, np.max(np.abs(theirs)))
        else:
            assert np.max(np.abs(reference.z)) > 1e-6  # some constraint is active at the optimum
    if make is fig4_power:
        assert found >= 2  # Fig. 4's idle contacts under a load the others carry alone
    else:
        assert found == 0


def test_dataset_answers_agree_with_cvxpy_where_no_constraint_is_active():
    lines = dataset(fig4_power, 80, seed=7)
    checked = 0
    for line in lines:
        answer = graspforce.optimize(line)
        if answer["solver"]["name"] != "unconstrained":
            continue
        doc = json.loads(line)
        status, value, _ = reference_solve(grasp_of(doc), np.array(doc["wrench"], dtype=float), objective="min_torque")
        assert status == "optimal"
        assert _agrees(answer["objective_value"], value, doc), (answer["objective_value"], value)
        checked += 1
    assert checked >= 2


def test_stacks_give_each_form_its_own_answer_bit_for_bit():
    forms = (_forms(fig4_power, 40, seed=3) + _forms(fig2_dexterous, 10) + _forms(fig3_intermediate, 10)
             + service_forms([json.dumps(fig4_power()).encode()] * 3))
    order = np.random.default_rng(0).permutation(len(forms))
    forms = [forms[i] for i in order]
    stacked = unconstrained_optima(forms)
    found = 0
    for form, many in zip(forms, stacked):
        alone = unconstrained_optimum(form)
        assert (alone is None) == (many is None)
        if alone is not None:
            found += 1
            assert np.array_equal(alone.x, many.x) and np.array_equal(alone.s, many.s)
    assert found >= 4


def test_the_solves_are_numpys_bit_for_bit_and_stacks_solve_each_matrix_as_alone():
    rng = np.random.default_rng(4)
    for size in (1, 3, 9, 20):
        A = rng.normal(size=(7, size, size)) * 10.0 ** rng.integers(-4, 4)
        B = rng.normal(size=(7, size, 1))
        X, L = solve_squares(A, B), least_squares(A, B)
        for k in range(7):
            assert np.array_equal(X[k], np.linalg.solve(A[k], B[k]))
            assert np.array_equal(solve_squares(A[k], B[k]), X[k])
            assert np.array_equal(L[k], np.linalg.lstsq(A[k], B[k], rcond=None)[0])
            assert np.array_equal(least_squares(A[k], B[k]), L[k])
    singular = np.array([[1.0, 2.0], [2.0, 4.0]])
    assert np.isnan(solve_squares(singular, np.ones((2, 1)))).all()
    assert np.allclose(least_squares(singular, np.array([[1.0], [2.0]]))[:, 0], np.linalg.pinv(singular) @ [1.0, 2.0])

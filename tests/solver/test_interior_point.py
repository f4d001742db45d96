"""graspforce's own interior-point method (conic.interior_point, compiled in conic._interior_point): against problems
solved by hand (projections onto a second-order cone and an orthant, a least-norm point of a plane), against an
independent cvxpy statement of random small cone programs, against Clarabel on the service's own forms, stacks against
forms alone to the last bit, and the service's way around it: an answer whose certificate fails goes to Clarabel, the
same alone and in a batch."""

from __future__ import annotations

import json

import cvxpy as cp
import numpy as np
import pytest

import graspforce
from bench.datasets import dataset
from bench.targets import service_forms
from graspforce.schemas.examples import fig2_dexterous, fig3_intermediate, fig4_power, fingertip_grasp
from graspforce.solver.conic import ConicResult, _interior_point, solve_conic
from graspforce.solver.conic.certificate import cone_plan
from graspforce.solver.conic.form import plain_form
from graspforce.solver.conic.interior_point import (INTERIOR_POINT, INTERIOR_POINT_MAX_WIDTH,
                                                    INTERIOR_POINT_TOLERANCE, interior_point_many,
                                                    takes_interior_point)
from graspforce.solver.conic.polish import certified_answers

#: A converged answer's objective against the exact one: the stopping tolerance bounds the gap, relative to
#: max(1, |objective|), and so the objective's error.
OBJECTIVE_RTOL = 10 * INTERIOR_POINT_TOLERANCE


def _solve(P, q, A, b, cones):
    """The kernel on one form: (x, s, z, iterations, status)."""
    plan = cone_plan(tuple(cones))
    X, S, Z, iterations, status = _interior_point.solve_stack(
        np.ascontiguousarray(A, dtype=float)[None], np.ascontiguousarray(P, dtype=float)[None],
        np.ascontiguousarray(q, dtype=float)[None], np.ascontiguousarray(b, dtype=float)[None], *plan, 50,
        INTERIOR_POINT_TOLERANCE)
    return X[0], S[0], Z[0], int(iterations[0]), int(status[0])


def _projection_onto_cone(c):
    """The Euclidean projection of c onto {x0 >= |x1|}, by hand: c itself inside, 0 inside the polar cone, else
    (c0 + |c1|) / 2 (1, c1 / |c1|)."""
    c0, c1 = c[0], c[1:]
    r = np.linalg.norm(c1)
    if r <= c0:
        return c.copy()
    if r <= -c0:
        return np.zeros_like(c)
    return (c0 + r) / 2 * np.concatenate(([1.0], c1 / r))


@pytest.mark.parametrize("c", [[2.0, 1.0, -0.5], [0.3, 1.2, -0.9], [-1.0, 0.1, 0.2], [0.0, 3.0, 4.0]])
def test_the_projection_onto_a_second_order_cone_is_the_hand_solved_one(c):
    """min 1/2 |x - c|^2 s.t. x in Q: P = I, q = -c, A = -I, b = 0 (s = x)."""
    c = np.array(c)
    x, s, z, iterations, status = _solve(np.eye(3), -c, -np.eye(3), np.zeros(3), [("soc", 3)])
    assert status == _interior_point.CONVERGED and iterations > 0
    np.testing.assert_allclose(x, _projection_onto_cone(c), atol=1e-4)  # an interior point, before the polish
    np.testing.assert_allclose(s, x, atol=1e-12)


def test_an_orthant_and_an_equality_are_the_hand_solved_ones():
    """min 1/2 |x - c|^2 s.t. x >= 0: x = max(c, 0); min 1/2 |x|^2 s.t. a'x = 1: x = a / |a|^2."""
    c = np.array([1.5, -2.0, 0.25, -0.1])
    x, *_, status = _solve(np.eye(4), -c, -np.eye(4), np.zeros(4), [("nonneg", 4)])
    assert status == _interior_point.CONVERGED
    np.testing.assert_allclose(x, np.maximum(c, 0), atol=1e-4)
    a = np.array([1.0, 2.0, -2.0])
    # the plane and a cone that is inactive at its least-norm point (x0 + 10 >= |x[1:]|)
    A = np.vstack((a, -np.eye(3)))
    b = np.concatenate(([1.0], [10.0, 0.0, 0.0]))
    x, s, z, _, status = _solve(np.eye(3), np.zeros(3), A, b, [("zero", 1), ("soc", 3)])
    assert status == _interior_point.CONVERGED
    np.testing.assert_allclose(x, a / (a @ a), atol=1e-8)
    assert s[0] == 0.0  # a zero cone's slack
    assert z[0] == pytest.approx(-1 / (a @ a), rel=1e-6)  # the plane's multiplier: x + z0 a = 0


def _random_program(rng, n, cones):
    """A random feasible, bounded program: P = M'M (M of rank n), A random, b = A x0 + s0 with s0 inside the cones
    (s0 = 0 on equality rows)."""
    m = sum(dim for _, dim in cones)
    M = rng.normal(size=(n, n))
    P, q, A = M.T @ M, rng.normal(size=n), rng.normal(size=(m, n))
    s0, row = np.zeros(m), 0
    for kind, dim in cones:
        if kind == "nonneg":
            s0[row:row + dim] = rng.uniform(0.1, 1.0, dim)
        elif kind == "soc":
            tail = rng.normal(size=dim - 1)
            s0[row:row + dim] = np.concatenate(([np.linalg.norm(tail) + rng.uniform(0.1, 1.0)], tail))
        row += dim
    return P, q, A, A @ rng.normal(size=n) + s0


def _cvxpy_optimum(P, q, A, b, cones):
    """The independent statement: cvxpy's own constraints on A x and b, solved by Clarabel through cvxpy."""
    x = cp.Variable(P.shape[0])
    s = b - A @ x
    constraints, row = [], 0
    for kind, dim in cones:
        part = s[row:row + dim]
        constraints.append(part == 0 if kind == "zero" else part >= 0 if kind == "nonneg"
                           else cp.SOC(part[0], part[1:]))
        row += dim
    problem = cp.Problem(cp.Minimize(0.5 * cp.quad_form(x, cp.psd_wrap(P)) + q @ x), constraints)
    problem.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    assert problem.status == "optimal"
    return problem.value


@pytest.mark.parametrize("seed", range(12))
def test_random_programs_meet_the_cvxpy_optimum(seed):
    rng = np.random.default_rng(seed)
    cones = [("zero", int(rng.integers(0, 3))), ("nonneg", int(rng.integers(1, 4)))] + \
            [("soc", int(rng.integers(2, 5))) for _ in range(int(rng.integers(1, 4)))]
    cones = [(kind, dim) for kind, dim in cones if dim]
    P, q, A, b = _random_program(rng, int(rng.integers(3, 7)), cones)
    x, s, z, _, status = _solve(P, q, A, b, cones)
    assert status == _interior_point.CONVERGED
    best = _cvxpy_optimum(P, q, A, b, cones)
    value = 0.5 * x @ P @ x + q @ x
    assert abs(value - best) <= OBJECTIVE_RTOL * max(1.0, abs(best))
    # the polish takes it to a KKT point the certificate passes at rounding
    form = plain_form(q, A, b, cones, formulation="test", P=P)
    form.A_dense, form.quadratic = A, True
    polished, (residuals, failure) = certified_answers([form], [ConicResult("solved", x, s, z, 1, 0.0, "")])[0]
    assert not failure and polished.message.endswith("polished")
    polished_value = 0.5 * polished.x @ P @ polished.x + q @ polished.x
    assert abs(polished_value - best) <= 1e-9 * max(1.0, abs(best))


def _forms(make, count, seed=5):
    return [form for form in service_forms(dataset(make, count, seed=seed)) if takes_interior_point(form)]


@pytest.mark.parametrize("make", [fig2_dexterous, fig3_intermediate, fig4_power], ids=["fig2", "fig3", "fig4"])
def test_the_service_forms_are_solved_and_polished_to_clarabels_optimum(make):
    forms = _forms(make, 48)
    assert len(forms) == 48
    answers = interior_point_many(forms)
    converged = sum(answer.kind == "solved" for answer in answers)
    assert converged >= 46  # stalls near the tolerance are rare; the certificate judges them all
    assert max(answer.iterations for answer in answers if answer.kind == "solved") <= 25
    for form, answer in zip(forms, answers):
        ours, (_, failure) = certified_answers([form], [answer])[0]
        theirs, (_, their_failure) = certified_answers([form], [solve_conic(form, 1.0)])[0]
        assert not failure and not their_failure
        objective = lambda x: 0.5 * x @ form.P_dense @ x + form.q @ x  # noqa: E731
        assert objective(ours.x) == pytest.approx(objective(theirs.x), rel=1e-10, abs=1e-12)
        if make is not fig4_power:  # Fig. 4's optima are not strictly complementary: forces to about sqrt(gap)
            f_ours, f_theirs = form.force_map @ ours.x, form.force_map @ theirs.x
            np.testing.assert_allclose(f_ours, f_theirs, rtol=0, atol=1e-10 * np.abs(f_theirs).max())


@pytest.mark.parametrize("make", [fig2_dexterous, fig3_intermediate], ids=["fig2", "fig3"])
def test_max_margins_best_margin_is_clarabels(make):
    """max_margin's first stage (a linear objective: the margin unique, its forces not) under a 30 N cap."""
    lines = []
    for line in dataset(make, 24, seed=5):
        doc = json.loads(line)
        doc["options"] = {**doc.get("options", {}), "objective": "max_margin", "max_normal_force": 30.0}
        lines.append(json.dumps(doc).encode())
    forms = [form for form in service_forms(lines) if takes_interior_point(form)]
    assert len(forms) == 24 and all(form.margin_index is not None and not form.quadratic for form in forms)
    for form, answer in zip(forms, interior_point_many(forms)):
        assert answer.kind == "solved"
        ours, (_, failure) = certified_answers([form], [answer])[0]
        theirs, (_, their_failure) = certified_answers([form], [solve_conic(form, 1.0)])[0]
        assert not failure and not their_failure
        assert form.margin(ours.x) == pytest.approx(form.margin(theirs.x), rel=1e-12, abs=1e-12)


def test_a_form_in_a_stack_gets_the_bits_it_gets_alone():
    forms = _forms(fig3_intermediate, 16) + _forms(fig2_dexterous, 16)  # two structures, interleaved below
    order = [k for pair in zip(range(16), range(16, 32)) for k in pair]
    together = interior_point_many([forms[k] for k in order])
    for k, answer in zip(order, together):
        alone = interior_point_many([forms[k]])[0]
        assert (alone.kind, alone.iterations, alone.message) == (answer.kind, answer.iterations, answer.message)
        for ours, theirs in ((alone.x, answer.x), (alone.s, answer.s), (alone.z, answer.z)):
            assert ours.tobytes() == theirs.tobytes()


def test_programs_with_equality_rows_in_a_stack_get_the_bits_they_get_alone():
    """Every vector of the kernel's workspace is shared by the forms of a stack: nothing of one form (its equality
    rows included, which the cone-row vectors never write) reaches the next."""
    rng = np.random.default_rng(3)
    cones = [("zero", 2), ("nonneg", 2), ("soc", 3), ("soc", 4)]
    programs = [_random_program(rng, 5, cones) for _ in range(6)]
    plan = cone_plan(tuple(cones))
    stacked = [np.ascontiguousarray(np.array([program[k] for program in programs])) for k in (2, 0, 1, 3)]
    together = _interior_point.solve_stack(*stacked, *plan, 50, INTERIOR_POINT_TOLERANCE)
    assert (together[4] == _interior_point.CONVERGED).all()
    for i, (P, q, A, b) in enumerate(programs):
        x, s, z, iterations, status = _solve(P, q, A, b, cones)
        assert (iterations, status) == (together[3][i], together[4][i])
        for alone, stack in ((x, together[0][i]), (s, together[1][i]), (z, together[2][i])):
            assert alone.tobytes() == stack.tobytes()


def test_an_infeasible_program_is_not_called_converged():
    """x0 <= -1 and x in Q: no point; the method stops without converging (Clarabel tells infeasibility)."""
    A = np.vstack(([1.0, 0.0, 0.0], -np.eye(3)))
    b = np.array([-1.0, 0.0, 0.0, 0.0])
    *_, status = _solve(np.eye(3), np.zeros(3), A, b, [("nonneg", 1), ("soc", 3)])
    assert status != _interior_point.CONVERGED


def test_which_forms_take_it():
    assert all(takes_interior_point(form) for form in service_forms(dataset(fig2_dexterous, 4)))
    wide = service_forms(dataset(lambda: fingertip_grasp(20), 2))
    assert not any(takes_interior_point(form) for form in wide)
    assert all(sum(form.A.shape) > INTERIOR_POINT_MAX_WIDTH for form in wide)


def _lines(make, count, **options):
    """Requests of ``make`` under random motions and loads (bench.datasets), with ``options``."""
    out = []
    for line in dataset(make, count, seed=9):
        doc = json.loads(line)
        doc["options"] = {**doc.get("options", {}), **options}
        out.append(doc)
    return out


def _batch(docs):
    """The documents of one batch (services.run_items, as /v1/batch/optimize and `graspforce run` answer)."""
    from graspforce.app.config import Settings
    from graspforce.app.services import run_items

    return [item["result"] for item in run_items("optimize", docs, Settings())]


def _without_timings(doc) -> bytes:
    """The answer's JSON bytes without its wall-clock fields."""
    import orjson

    from graspforce.app.datasets import strip_timings

    return orjson.dumps(strip_timings(dict(doc)), option=orjson.OPT_SERIALIZE_NUMPY)


def test_the_service_answers_with_it_and_a_batch_gives_the_same_bytes():
    docs = _lines(fig2_dexterous, 6) + _lines(fig3_intermediate, 6)
    alone = [graspforce.optimize(doc) for doc in docs]
    assert all(answer["solver"]["attempts"] == ["interior-point/reduced: optimal"] for answer in alone)
    assert [_without_timings(d) for d in _batch(docs)] == [_without_timings(d) for d in alone]


def test_an_answer_that_fails_its_certificate_goes_to_clarabel_alone_and_in_a_batch(monkeypatch):
    """An interior-point answer moved off the optimum (the certificate fails even after the polish, whose Newton
    steps do not reach rounding from there): Clarabel answers, alone and in a batch alike, with its own answer."""
    honest = _interior_point.solve_stack

    def off_the_optimum(*args):
        X, S, Z, iterations, status = honest(*args)
        return X + 50.0, S, Z - 50.0, iterations, status

    docs = _lines(fig2_dexterous, 4)
    reference = [graspforce.optimize(doc) for doc in _lines(fig2_dexterous, 4, solver="clarabel")]
    monkeypatch.setattr(_interior_point, "solve_stack", off_the_optimum)
    alone = [graspforce.optimize(doc) for doc in docs]
    for ours, batched, theirs in zip(alone, _batch(docs), reference):
        assert ours["solver"]["name"] == batched["solver"]["name"] == "clarabel"
        assert ours["solver"]["attempts"] == batched["solver"]["attempts"]
        replaced, answered = ours["solver"]["attempts"]
        assert replaced.startswith("interior-point/reduced: not certified (") and answered == "clarabel/reduced: optimal"
        assert np.asarray(ours["contact_forces"]).tobytes() == np.asarray(batched["contact_forces"]).tobytes() \
            == np.asarray(theirs["contact_forces"]).tobytes()

"""Right answers at every supported scale, certified optima, and answers that depend on the request alone."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import graspforce
from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from graspforce.solver import analyze
from graspforce.solver.optimize import FrictionCone, Objective, OptimizeOptions, Status, optimize
from graspforce.solver.optimize.problem import BackendResult, SolverInfo
from tests.helpers import grasp_of, transform_document
from tests.reference_socp import reference_solve

RTOL = 1e-6
#: Torques that are ~0 at the optimum agree to this fraction of the grasp's torque size (forces x levers).
NEAR_ZERO = 1e-4
GRASPS = [lambda: PAPER_GRASPS["fig2_dexterous"](), lambda: PAPER_GRASPS["fig3_intermediate"](),
          lambda: PAPER_GRASPS["fig4_power"](), lambda: fingertip_grasp(4, models=["soft_finger", "line", "plane",
                                                                                  "point_friction"])]


def _scaled(doc: dict, length: float, load: float) -> tuple[dict, np.ndarray]:
    scaled = transform_document(doc, np.eye(3), np.zeros(3), scale=length)
    w = np.asarray(doc["wrench"], dtype=float) * load
    w[3:] *= length
    scaled["wrench"] = list(w)
    return scaled, w


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 3), st.sampled_from(["min_torque", "min_force", "max_margin"]),
       st.floats(-3, 3), st.floats(-4, 6))
def test_answers_scale_with_lengths_and_loads(which, objective, log_length, log_load):
    """Lengths x s in [1e-3, 1e3], loads x k in [1e-4, 1e6]: the same status; forces scale by k (moments by k s),
    revolute torques by k s, the objective accordingly; and the optimum equals an independent cvxpy solve of the
    scaled problem, stated in units where it is of order one (an unscaled cvxpy statement is itself inaccurate by
    up to 40x at these extremes, which is why the service nondimensionalizes). min_force sums squared N and N·m, so
    with moment components it has no scaling law: it is compared with cvxpy on the scaled problem directly."""
    s, k = 10.0 ** log_length, 10.0 ** log_load
    doc = GRASPS[which]()
    bound = 20.0
    options = lambda load: OptimizeOptions(objective=Objective(objective),  # noqa: E731
                                           max_normal_force=bound * load if objective == "max_margin" else None)
    base, w0 = _scaled(doc, 1.0, 1.0)
    big, w1 = _scaled(doc, s, k)
    ga, gb = grasp_of(base), grasp_of(big)
    a, b = optimize(analyze(ga), w0, options(1.0)), optimize(analyze(gb), w1, options(k))
    assert a.status is b.status is Status.OPTIMAL, (a.message, b.message)
    moments = ga.moment_mask.any()
    factor = {"min_torque": (k * s) ** 2, "min_force": k * k, "max_margin": k}[objective]
    if objective == "min_force" and moments:
        if abs(log_length) <= 1 and abs(log_load) <= 2:
            status, value, _ = reference_solve(gb, w1, objective=objective, objective_scale=k * k)
            assert status == "optimal" and abs(b.objective_value - value) <= 1e-6 * abs(value) + 1e-9 * k * k
    else:
        status, value, _ = reference_solve(ga, w0, objective=objective, max_normal=options(1.0).max_normal_force)
        assert status == "optimal"
        assert abs(b.objective_value - factor * value) <= 1e-6 * factor * abs(value) + 1e-9 * factor, \
            (b.objective_value, factor * value)
    if objective == "max_margin":
        assert b.objective_value == pytest.approx(k * a.objective_value, rel=RTOL)
    elif objective == "min_torque":
        scale = k * s * np.abs(ga.J).max() * np.abs(a.f).max()  # the size torques have in this grasp
        # optimal torques near zero (a power grasp) are resolved to NEAR_ZERO of that size at the far ends of the range
        assert b.objective_value == pytest.approx((k * s) ** 2 * a.objective_value, rel=RTOL, abs=(NEAR_ZERO * scale) ** 2)
        np.testing.assert_allclose(b.tau, k * s * a.tau, atol=max(RTOL * np.abs(b.tau).max(), NEAR_ZERO * scale))
    elif not moments:
        assert b.objective_value == pytest.approx(k * k * a.objective_value, rel=RTOL)
        np.testing.assert_allclose(b.f, k * a.f, atol=RTOL * k * np.abs(a.f).max())


def _parallel_jaw(half_width: float, load: float) -> dict:
    return {"hand": {"fingers": [
        {"name": "l", "joints": [{"name": "l", "type": "prismatic", "axis": [1, 0, 0]}]},
        {"name": "r", "joints": [{"name": "r", "type": "prismatic", "axis": [-1, 0, 0]}]}]},
        "contacts": [{"model": "point_friction", "mu": 0.5, "position": [-half_width, 0, 0], "normal": [1, 0, 0],
                      "finger": "l"},
                     {"model": "point_friction", "mu": 0.5, "position": [half_width, 0, 0], "normal": [-1, 0, 0],
                      "finger": "r"}],
        "wrench": [0, 0, -load, 0, 0, 0]}


@pytest.mark.parametrize("half_width", [1e-3, 1.0, 1e3])
def test_parallel_jaw_holds_a_box_at_every_width(half_width):
    """0.5 kg at mu 0.5: each jaw needs fn = 4.905 N whatever the width (rank W = 5, the rotation about the jaw axis
    is free, so the moment part of the load must be zero)."""
    doc = _parallel_jaw(half_width, 0.5 * 9.81)
    solution = optimize(analyze(grasp_of(doc)), np.array(doc["wrench"]))
    assert solution.status is Status.OPTIMAL
    np.testing.assert_allclose(solution.tau, [4.905, 4.905], rtol=1e-7)
    assert solution.residuals["duality_gap"] < 1e-7


def test_outside_the_supported_range_is_a_422_naming_the_field(client):
    for doc, field in ((_parallel_jaw(1e6, 4.9), "contacts[0].position"), (_parallel_jaw(0.05, 1e20), "wrench"),
                       (_parallel_jaw(0.05, 1e200), "wrench")):
        r = client.post("/v1/optimize", json=doc)
        assert r.status_code == 422, r.text
        assert any(e["field"].startswith(field) for e in r.json()["errors"]), r.json()["errors"]


@pytest.fixture
def client():
    from fastapi.testclient import TestClient

    from graspforce.app.main import app
    with TestClient(app) as c:
        yield c


class _FeasibleButWrong:
    """A backend that returns the optimum plus an extra squeeze: still balanced and inside the cones, not optimal."""

    name = "wrong"
    cone_types = ("exact",)

    def solve(self, problem, formulation=None):
        from graspforce.solver.optimize.clarabel_ import ClarabelBackend
        right = ClarabelBackend().solve(problem, None)
        squeeze = problem.B[:, 0] * np.sign(problem.B[problem.analysis.grasp.friction.normal_rows[0], 0])
        return BackendResult(Status.OPTIMAL, right.f + 0.5 * squeeze, SolverInfo(name="wrong", formulation="test"))


def test_a_feasible_but_not_optimal_backend_is_caught(monkeypatch):
    import graspforce.solver.optimize.solve as solve_module
    doc = PAPER_GRASPS["fig2_dexterous"]()
    analysis = analyze(grasp_of(doc))
    good = optimize(analysis, np.array(doc["wrench"]))
    monkeypatch.setattr(solve_module, "resolve_backend", lambda name, cone: _FeasibleButWrong())
    caught = optimize(analysis, np.array(doc["wrench"]), OptimizeOptions(objective=Objective.MIN_TORQUE))
    assert "not optimal" in caught.info.attempts[0]
    assert caught.status is Status.OPTIMAL and caught.info.name == "clarabel"  # the retry answered
    assert caught.objective_value == pytest.approx(good.objective_value, rel=1e-9)


def test_a_clarabel_answer_with_a_broken_certificate_is_retried(monkeypatch):
    """A full form's answer that fails its certificate and that the polish does not mend (here: left unpolished; a
    1% error in x is within its reach, see the next test) is retried in the other formulation."""
    import graspforce.solver.optimize.clarabel_ as clarabel_module
    from graspforce.solver.conic import polish

    monkeypatch.setattr(polish, "polishable", lambda form, result: False)
    original = clarabel_module.solve_conic
    calls = []

    def tampered(form, time_limit, careful=False, fine=False):
        result = original(form, time_limit, careful, fine)
        calls.append(form.formulation)
        if len(calls) == 1 and result.x is not None:
            result.x = result.x * 1.01  # a primal that no longer matches its dual
        return result
    monkeypatch.setattr(clarabel_module, "solve_conic", tampered)
    doc = fingertip_grasp(9)
    solution = optimize(analyze(grasp_of(doc)), np.array(doc["wrench"]))
    assert "certificate failed" in solution.info.attempts[0]
    assert solution.status is Status.OPTIMAL and len(calls) >= 2


def test_a_full_form_answer_off_its_optimum_is_polished_to_it(monkeypatch):
    """The same tampered answer (x 1% off, its dual as Clarabel left it) is mended by the polish in place: certified
    at the first attempt, at the optimum the untampered solve reaches."""
    import graspforce.solver.optimize.clarabel_ as clarabel_module
    original = clarabel_module.solve_conic
    doc = fingertip_grasp(9)
    analysis = analyze(grasp_of(doc))
    good = optimize(analysis, np.array(doc["wrench"]))

    def tampered(form, time_limit, careful=False, fine=False):
        result = original(form, time_limit, careful, fine)
        if result.x is not None:
            result.x = result.x * 1.01
        return result
    monkeypatch.setattr(clarabel_module, "solve_conic", tampered)
    solution = optimize(analysis, np.array(doc["wrench"]))
    assert solution.info.formulation == "full" and solution.info.attempts == ["clarabel/full: optimal"]
    np.testing.assert_allclose(solution.f, good.f, rtol=0, atol=1e-8 * np.abs(good.f).max())


def test_a_qp_backend_that_raises_is_retried_on_clarabels_pyramids(monkeypatch):
    """A QP backend that raises on a valid problem (ECOS on a P it cannot factor: "matrix P is not positive
    definite") gives a solver_error attempt and the retry answers: Clarabel on the same pyramids. It was a 500."""
    from graspforce.solver.optimize import qpsolvers_

    doc = PAPER_GRASPS["fig2_dexterous"]()
    analysis = analyze(grasp_of(doc))
    options = dict(objective=Objective.MIN_TORQUE, friction_cone=FrictionCone.PYRAMID)
    reference = optimize(analysis, np.array(doc["wrench"]), OptimizeOptions(**options))
    library = qpsolvers_._qpsolvers()

    def raising(problem, solver=None, **kwargs):
        raise ValueError("matrix P is not positive definite")

    monkeypatch.setattr(library, "solve_problem", raising)
    answer = optimize(analysis, np.array(doc["wrench"]), OptimizeOptions(solver="osqp", **options))
    assert answer.info.attempts[0].startswith("osqp/reduced: solver_error (osqp failed: matrix P is not positive")
    assert answer.status is Status.OPTIMAL and answer.info.name == "clarabel"
    # the retry takes the other formulation (full), whose optimum is the same one
    np.testing.assert_allclose(answer.f, reference.f, rtol=0, atol=1e-9 * np.abs(reference.f).max())


def test_a_clarabel_panic_is_retried_alone_and_in_a_batch_alike(monkeypatch):
    """Clarabel raising (a PanicException, wrapped as SolverFailureError) on the first form, where the interior-point
    method gave no answer: the single path and the batch lane both take the retry, and give the same answer."""
    import graspforce.solver.optimize.batch as batch_module
    import graspforce.solver.optimize.clarabel_ as clarabel_module
    from graspforce.solver.conic import ConicResult
    from graspforce.solver.errors import SolverFailureError
    from graspforce.solver.optimize.batch import optimize_many

    def no_answer(forms):
        return [ConicResult("error", None, None, None, 0, 0.0, "failed") for _ in forms]

    monkeypatch.setattr(clarabel_module, "interior_point_many", no_answer)
    monkeypatch.setattr(batch_module, "interior_point_many", no_answer)

    original = clarabel_module.solve_conic

    def panics_on_the_quick_reduced_form(form, time_limit, careful=False, fine=False):
        if form.formulation == "reduced" and not careful:
            raise SolverFailureError("clarabel failed: a panic")
        return original(form, time_limit, careful, fine)

    monkeypatch.setattr(clarabel_module, "solve_conic", panics_on_the_quick_reduced_form)
    docs = [transform_document(PAPER_GRASPS["fig2_dexterous"](), np.eye(3), np.array([0.01 * k, 0.0, 0.0]))
            for k in range(3)]
    requests = [(analyze(grasp_of(doc)), np.array(doc["wrench"]), None) for doc in docs]
    together = optimize_many(requests)
    for request, batched in zip(requests, together):
        alone = optimize(*request)
        assert alone.info.attempts[0] == "clarabel/reduced: solver_error (clarabel failed: a panic)"
        assert alone.status is Status.OPTIMAL and batched.status is Status.OPTIMAL
        assert batched.info.attempts == alone.info.attempts
        np.testing.assert_array_equal(batched.f, alone.f)


def test_the_campaign_request_ecos_failed_on_is_answered():
    """The request (campaign seed 199236: six mixed fingertips, pyramids, torque limits) on which ECOS raised."""
    from graspforce.solver.optimize import qpsolvers_
    from tests.campaign import draw

    if "ecos" not in qpsolvers_.available():
        pytest.skip("ecos is not installed")
    doc, _ = draw(199236)
    doc["options"]["solver"] = "ecos"
    answer = graspforce.optimize(doc)
    assert answer["status"] in ("optimal", "infeasible", "solver_error")
    assert answer["status"] == graspforce.optimize({**doc, "options": {**doc["options"], "solver": "auto"}})["status"]


def test_answers_depend_on_the_request_alone():
    """The same grasps in different orders and interleavings through one process give identical bits."""
    from tests.helpers import random_rotation
    rng = np.random.default_rng(4)
    docs = []
    for i in range(12):
        doc = transform_document(GRASPS[i % 4](), random_rotation(rng), rng.normal(0, 0.1, 3))
        doc["wrench"] = list(np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.01, 3))))
        docs.append(doc)

    def run(order):
        out = {}
        for i in order:
            s = optimize(analyze(grasp_of(docs[i])), np.array(docs[i]["wrench"]))
            out[i] = (s.status.value, None if s.f is None else s.f.tobytes(), None if s.tau is None else s.tau.tobytes())
        return out
    first = run(range(12))
    for order in (list(reversed(range(12))), list(rng.permutation(12)), [i for i in range(12) for _ in (0, 1)]):
        again = run(order)
        assert all(again[i] == first[i] for i in range(12))


def test_one_time_budget_bounds_every_solve_of_a_request():
    """A request whose solver time limit is spent by its first solve gets no retry, no cross-check and no diagnosis:
    a solver_error that says so, never an unbounded chain of solves."""
    doc = fingertip_grasp(40, models=["plane"] * 40)
    analysis = analyze(grasp_of(doc))
    solution = optimize(analysis, np.array(doc["wrench"]), OptimizeOptions(time_limit=1e-4))
    assert solution.status is Status.SOLVER_ERROR
    assert any("time limit" in a and "spent" in a for a in solution.info.attempts), solution.info.attempts
    assert len([a for a in solution.info.attempts if a.startswith("clarabel/")]) == 1

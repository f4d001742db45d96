"""Force optimization against an independent cvxpy formulation, and its statuses."""

import numpy as np
import pytest

from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from graspforce.solver import analyze
from graspforce.solver.metric import Metric
from graspforce.solver.errors import InvalidOptionsError, SolverNotFoundError
from graspforce.solver.optimize import FrictionCone, Objective, OptimizeOptions, Status, optimize
from graspforce.solver.optimize import clarabel_
from graspforce.solver.optimize.problem import BackendResult, ForceProblem, SolverInfo
from tests.helpers import grasp_of, random_rotation, transform_document
from tests.random_grasps import random_document
from tests.reference_socp import reference_solve

OBJECTIVE_RTOL = 1e-6
OBJECTIVE_ATOL = 1e-9  # near-zero optima (a power grasp's torque) are compared absolutely


def _compare(grasp, wrench, options, **reference_kwargs):
    ours = optimize(analyze(grasp), wrench, options)
    status, value, _ = reference_solve(grasp, wrench, objective=options.objective.value,
                                       min_normal=options.min_normal_force, max_normal=options.max_normal_force,
                                       torque_limits=options.torque_limits, **reference_kwargs)
    assert ours.status.value == status, (ours.status, status, ours.message)
    if status == "optimal":
        assert abs(ours.objective_value - value) <= OBJECTIVE_RTOL * abs(value) + OBJECTIVE_ATOL, (ours.objective_value, value)
        _assert_honest(grasp, wrench, ours)
    return ours


def _assert_honest(grasp, wrench, solution):
    f, tau = solution.f, solution.tau
    scale = max(1.0, np.abs(f).max())
    assert np.linalg.norm(grasp.W @ f + wrench) < 1e-7 * scale
    assert np.array_equal(tau, grasp.J.T @ f)
    assert solution.margins.min() >= -1e-7 * scale
    parts = solution.components
    assert np.allclose(parts.active + parts.passive + parts.controllable_internal + parts.uncontrollable_internal, f, atol=1e-9 * scale)


@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
@pytest.mark.parametrize("objective", ["min_torque", "min_force", "max_margin"])
def test_paper_grasps_match_reference(name, objective):
    doc = PAPER_GRASPS[name]()
    options = OptimizeOptions(objective=Objective(objective), max_normal_force=8.0 if objective == "max_margin" else None)
    _compare(grasp_of(doc), np.array(doc["wrench"]), options)


MODEL_MIXES = [None, ["soft_finger"] * 4, ["line", "point_friction", "plane", "soft_finger"],
               ["plane", "line", "line", "point_friction", "soft_finger"]]


@pytest.mark.parametrize("seed", range(12))
def test_random_grasps_match_reference(seed):
    rng = np.random.default_rng(seed)
    models = MODEL_MIXES[seed % len(MODEL_MIXES)]
    k = 4 if models is None or len(models) == 4 else len(models)
    load = np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.02, 3)))
    doc = fingertip_grasp(k, mu=float(rng.uniform(0.4, 1.0)), models=models, wrench=list(load))
    doc = transform_document(doc, random_rotation(rng), rng.normal(0, 0.1, 3))
    grasp, wrench = grasp_of(doc), np.array(doc["wrench"])
    objective = Objective(["min_torque", "min_force", "max_margin"][seed % 3])
    options = OptimizeOptions(objective=objective, max_normal_force=20.0 if objective is Objective.MAX_MARGIN else None,
                              min_normal_force=0.1 * (seed % 2))
    _compare(grasp, wrench, options)


@pytest.mark.parametrize("seed", range(4))
def test_torque_limits_match_reference(seed):
    rng = np.random.default_rng(100 + seed)
    doc = fingertip_grasp(4, mu=0.7, wrench=list(np.concatenate((rng.normal(0, 1, 3), [0, 0, 0]))))
    grasp = grasp_of(doc)
    free = optimize(analyze(grasp), np.array(doc["wrench"]))
    limits = tuple(float(x) for x in 0.8 * np.abs(free.tau).max() * np.ones(grasp.m))
    for objective in (Objective.MIN_FORCE, Objective.MAX_MARGIN):
        solution = _compare(grasp, np.array(doc["wrench"]), OptimizeOptions(objective=objective, torque_limits=limits))
        if solution.status is Status.OPTIMAL:
            assert np.all(np.abs(solution.tau) <= np.array(limits) * (1 + 1e-7))


@pytest.mark.parametrize("seed", range(6))
def test_large_grasps_match_reference(seed):
    """Grasps beyond REDUCED_MAX_COMPONENTS take the full formulation, solved without equilibration (point contacts
    under the Euclidean metric: a form of order one) on a reused solver, then polished."""
    rng = np.random.default_rng(300 + seed)
    k = (8, 12, 20)[seed % 3]
    load = np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.02, 3)))
    doc = transform_document(fingertip_grasp(k, mu=float(rng.uniform(0.4, 1.0)), wrench=list(load)),
                             random_rotation(rng), rng.normal(0, 0.1, 3))
    grasp, wrench = grasp_of(doc), np.array(doc["wrench"])
    objective = Objective(["min_torque", "min_force", "max_margin"][seed % 3])
    options = OptimizeOptions(objective=objective, max_normal_force=20.0 if objective is Objective.MAX_MARGIN else None,
                              min_normal_force=0.1 * (seed % 2))
    solution = _compare(grasp, wrench, options)
    # every stage answered at its first attempt (max_margin's least-squares stage is the second entry)
    assert solution.info.formulation == "full"
    assert all(attempt.endswith("clarabel/full: optimal") for attempt in solution.info.attempts)


@pytest.mark.parametrize("objective", ["min_torque", "min_force", "max_margin"])
def test_both_formulations_reach_one_optimum(objective):
    """Both formulations of one grasp are polished to its optimum: the same forces to rounding, not only the same
    objective (the full formulation's answers were up to 4e-6 of the largest force off the optimum unpolished)."""
    doc = fingertip_grasp(7, wrench=[0.4, -0.3, -2.5, 0.02, -0.01, 0.0])
    a = analyze(grasp_of(doc))
    wrench = np.array(doc["wrench"])
    extra = {"max_normal_force": 12.0} if objective == "max_margin" else {}
    answers = [optimize(a, wrench, OptimizeOptions(objective=Objective(objective), formulation=formulation, **extra))
               for formulation in ("reduced", "full")]
    assert [s.info.formulation for s in answers] == ["reduced", "full"]
    reduced, full = answers
    np.testing.assert_allclose(full.f, reduced.f, rtol=0, atol=1e-9 * np.abs(reduced.f).max())


@pytest.mark.parametrize("formulation", ["reduced", "full"])
def test_formulations_agree(formulation):
    doc = fingertip_grasp(6, models=["line", "soft_finger", "plane", "point_friction", "soft_finger", "line"])
    a = analyze(grasp_of(doc))
    wrench = np.array(doc["wrench"])
    ref = optimize(a, wrench, OptimizeOptions(formulation="reduced"))
    other = optimize(a, wrench, OptimizeOptions(formulation=formulation))
    # the requested formulation answers, or its failure is on record and the other one answered (never silently)
    assert other.status is Status.OPTIMAL
    assert other.info.formulation == formulation or other.info.attempts[0].startswith(f"clarabel/{formulation}: solver_error")
    assert abs(other.objective_value - ref.objective_value) <= 1e-6 * ref.objective_value + 1e-12


@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
def test_pyramid_inside_exact_cone_and_not_better(name):
    doc = PAPER_GRASPS[name]()
    a, wrench = analyze(grasp_of(doc)), np.array(doc["wrench"])
    exact = optimize(a, wrench)
    for edges in (4, 8):
        pyramid = optimize(a, wrench, OptimizeOptions(friction_cone=FrictionCone.PYRAMID, pyramid_edges=edges))
        assert pyramid.status is Status.OPTIMAL
        assert pyramid.margins.min() >= -1e-7 * np.abs(pyramid.f).max()
        assert pyramid.objective_value >= exact.objective_value * (1 - 1e-6) - 1e-9


def test_pyramid_max_margin_is_below_exact():
    doc = PAPER_GRASPS["fig2_dexterous"]()
    a, wrench = analyze(grasp_of(doc)), np.array(doc["wrench"])
    exact = optimize(a, wrench, OptimizeOptions(objective=Objective.MAX_MARGIN, max_normal_force=5.0))
    pyramid = optimize(a, wrench, OptimizeOptions(objective=Objective.MAX_MARGIN, max_normal_force=5.0,
                                                  friction_cone=FrictionCone.PYRAMID))
    assert pyramid.status is Status.OPTIMAL
    assert pyramid.objective_value <= exact.objective_value * (1 + 1e-6)
    assert pyramid.objective_value > 0.5 * exact.objective_value  # an 8-edge pyramid loses little


@pytest.mark.parametrize("solver", ["clarabel", "cvxpy-clarabel", "ecos", "scs"])
def test_backends_agree(solver):
    doc = PAPER_GRASPS["fig3_intermediate"]()
    a, wrench = analyze(grasp_of(doc)), np.array(doc["wrench"])
    ref = optimize(a, wrench)
    other = optimize(a, wrench, OptimizeOptions(solver=solver))
    assert other.status is Status.OPTIMAL
    rtol = 1e-4 if solver == "scs" else 1e-6  # SCS is a first-order method
    assert abs(other.objective_value - ref.objective_value) <= rtol * ref.objective_value


def test_power_grasp_needs_no_torque():
    """Fig. 4: the palm and the passive subspace carry the load; min_torque finds tau ~ 0."""
    doc = PAPER_GRASPS["fig4_power"]()
    solution = optimize(analyze(grasp_of(doc)), np.array(doc["wrench"]))
    assert solution.status is Status.OPTIMAL
    assert np.linalg.norm(solution.tau) < 1e-4  # [N·m], against loads of ~5 N at 3 cm
    assert np.linalg.norm(solution.components.active) < 1e-12  # dim Gamma_p1 = 0


def test_friction_too_low_is_infeasible():
    doc = PAPER_GRASPS["fig2_dexterous"]()
    for c in doc["contacts"]:
        c["mu"] = 0.05
    a = analyze(grasp_of(doc))
    solution = optimize(a, np.array(doc["wrench"]), OptimizeOptions(max_normal_force=1.0))
    assert solution.status is Status.INFEASIBLE and solution.f is None
    status, _, _ = reference_solve(a.grasp, np.array(doc["wrench"]), max_normal=1.0)
    assert status == "infeasible"


def test_tight_torque_limits_are_infeasible():
    doc = PAPER_GRASPS["fig2_dexterous"]()
    a = analyze(grasp_of(doc))
    solution = optimize(a, np.array(doc["wrench"]), OptimizeOptions(torque_limits=(1e-4,) * 9))
    assert solution.status is Status.INFEASIBLE


def test_two_frictionless_contacts_cannot_hold_a_sideways_load():
    doc = {"contacts": [{"model": "point_frictionless", "position": [0.03, 0, 0], "normal": [-1, 0, 0]},
                        {"model": "point_frictionless", "position": [-0.03, 0, 0], "normal": [1, 0, 0]}],
           "wrench": [0, 1.5, 0, 0, 0, 0]}
    solution = optimize(analyze(grasp_of(doc)), np.array(doc["wrench"]))
    assert solution.status is Status.UNBALANCEABLE
    assert np.allclose(solution.problem.unbalanced_wrench, [0, 1.5, 0, 0, 0, 0], atol=1e-12)
    assert "1.5" in solution.message


def test_uncontrollable_internal_held_at_nominal():
    """Palm-only hard fingers: every internal force is uncontrollable; the nominal one is returned as given."""
    pts = [[0.03, 0.03, 0], [-0.03, 0.03, 0], [0.03, -0.03, 0], [-0.03, -0.03, 0.01]]
    doc = {"contacts": [{"model": "point_friction", "position": p, "normal": [0, 0, 1], "mu": 0.5} for p in pts],
           "wrench": [0, 0, -4.0, 0, 0, 0]}
    a = analyze(grasp_of(doc))
    h2 = a.dims["uncontrollable_internal"]
    wrench = np.array(doc["wrench"])
    # pick a nominal that keeps the forces in their cones: a fraction of the passive (load-carrying) force
    fp = a.particular_force(wrench)[0]
    coefficients = tuple(0.01 * a.bases["uncontrollable_internal"].T @ fp) if h2 else None
    solution = optimize(a, wrench, OptimizeOptions(uncontrollable_internal=coefficients))
    assert solution.status is Status.OPTIMAL
    expected = a.bases["uncontrollable_internal"] @ np.array(coefficients)
    assert np.allclose(solution.components.uncontrollable_internal, expected, atol=1e-9)


def test_option_errors_name_their_field():
    doc = PAPER_GRASPS["fig2_dexterous"]()
    a, wrench = analyze(grasp_of(doc)), np.array(doc["wrench"])
    with pytest.raises(InvalidOptionsError) as e:
        optimize(a, wrench, OptimizeOptions(objective=Objective.MAX_MARGIN))
    assert e.value.field == "options.objective"
    with pytest.raises(InvalidOptionsError) as e:
        optimize(a, wrench, OptimizeOptions(torque_limits=(1.0, 2.0)))
    assert e.value.field == "options.torque_limits"
    with pytest.raises(InvalidOptionsError) as e:
        optimize(a, wrench, OptimizeOptions(solver="osqp"))
    assert "pyramid" in e.value.message
    with pytest.raises(SolverNotFoundError) as e:
        optimize(a, wrench, OptimizeOptions(solver="nosuchsolver"))
    assert "clarabel" in e.value.available and "ecos" in e.value.available
    with pytest.raises(SolverNotFoundError) as e:
        optimize(a, wrench, OptimizeOptions(solver="nosuchsolver", friction_cone=FrictionCone.PYRAMID))
    assert "osqp" in e.value.available


def test_wrong_answers_are_never_returned(monkeypatch):
    """A backend whose answer leaves the friction cone is caught by verification: solver_error, no forces."""
    def bad_solve(self, problem, formulation=None, **settings):  # every attempt, careful or not, answers wrong
        f = problem.fixed.copy()
        f[1] += 100.0  # a large tangential force at the first contact
        return BackendResult(Status.OPTIMAL, f, SolverInfo(name="clarabel", formulation=formulation or "reduced"))

    monkeypatch.setattr(clarabel_.ClarabelBackend, "solve", bad_solve)
    doc = PAPER_GRASPS["fig2_dexterous"]()
    solution = optimize(analyze(grasp_of(doc)), np.array(doc["wrench"]))
    assert solution.status is Status.SOLVER_ERROR and solution.f is None
    assert "friction" in solution.message


@pytest.mark.parametrize("seed", range(200))
def test_line_margin_closed_form_matches_socp(seed):
    """The closed-form best-lifting margin of a line contact equals the small SOCP's."""
    from graspforce.solver.contacts import ContactModel, friction_set
    from graspforce.solver.grasp import ContactSlice
    from graspforce.solver.optimize.margins import _lifted_margin, line_margin

    rng = np.random.default_rng(seed)
    mu, length = float(rng.uniform(0.1, 1.5)), float(rng.uniform(0.005, 0.1))
    f = rng.normal(0, 1, 5) * [1, 0.5, 0.5, 0.01, 0.01]
    f[0] = abs(f[0]) * rng.uniform(0, 3)
    if seed % 4 == 0:
        f[1] = 0.0  # no tangential force along the line: both end points share nothing to split
    contact = ContactSlice("c", ContactModel.LINE, 0, 5, friction_set(ContactModel.LINE, mu, 0.0, length, (0.0, 0.0)))
    exact = _lifted_margin(contact, f, 1.0)
    assert line_margin(f, mu, 0.5 * length) == pytest.approx(exact, abs=1e-7 * max(1.0, abs(exact)))


def test_line_margins_of_a_stack_are_each_contacts_own():
    """The closed form runs elementwise over a stack of line contacts (one pass for a batch's, one for a grasp's):
    each margin is the one its contact gets alone, bit for bit, whatever its neighbours, NaN candidates included (no
    tangential force along the line, forces of every size)."""
    from graspforce.solver.optimize.margins import line_margin, line_margins

    rng = np.random.default_rng(5)
    count = 400
    F = rng.normal(0, 1, (count, 5)) * rng.choice([1e-3, 1.0, 1e3], (count, 1)) * [1, 0.5, 0.5, 0.01, 0.01]
    F[:, 0] = np.abs(F[:, 0]) * rng.uniform(0, 3, count)
    F[::4, 1] = 0.0
    mu, half = rng.uniform(0.1, 1.5, count), rng.uniform(0.0025, 0.05, count)
    together = line_margins(F, mu, half)
    alone = np.array([line_margin(F[i], mu[i], half[i]) for i in range(count)])
    np.testing.assert_array_equal(together, alone)
    assert np.isfinite(together).all()


def _indeterminate_doc():
    """Fig. 4 with a second palm contact: dim Gamma_h2 > 0, so the fh2 condition (and its metric) matters."""
    doc = PAPER_GRASPS["fig4_power"]()
    doc["contacts"].append({"name": "palm2", "model": "soft_finger", "position": [0.021213, -0.021213, 0.0],
                            "normal": [-1.0, 1.0, 0.0], "mu": 0.5, "torsion": 0.004})
    return doc


def _feasible_force(grasp, wrench):
    """A force that balances the wrench inside every friction set, with fh2 left free (independent cvxpy)."""
    status, _, f = reference_solve(grasp, wrench, objective="min_force", min_normal=0.5, hold_fh2=False)
    assert status == "optimal"
    return f


@pytest.mark.parametrize("formulation", ["reduced", "full"])
@pytest.mark.parametrize("stiff", [False, True])
def test_fh2_held_in_the_grasp_metric_matches_reference(formulation, stiff):
    from graspforce.solver.metric import Metric
    doc = _indeterminate_doc()
    grasp, wrench = grasp_of(doc), np.array(doc["wrench"])
    rng = np.random.default_rng(5)
    k = np.exp(rng.uniform(np.log(1e2), np.log(1e5), grasp.n)) if stiff else None
    analysis = analyze(grasp, metric=None if k is None else Metric.from_stiffness(k))
    h2 = analysis.dims["uncontrollable_internal"]
    assert h2 > 0
    # hold the preload of a known feasible force, as this metric measures it: the problem is then feasible
    fh2 = analysis.split(_feasible_force(grasp, wrench)).uncontrollable_internal
    nominal = analysis.bases["uncontrollable_internal"].T @ fh2
    options = OptimizeOptions(objective=Objective.MIN_FORCE, formulation=formulation, uncontrollable_internal=tuple(nominal))
    ours = optimize(analysis, wrench, options)
    status, value, f_ref = reference_solve(grasp, wrench, objective="min_force", fh2_nominal=fh2,
                                           compliance=None if k is None else 1.0 / k)
    assert ours.status.value == status == "optimal", ours.message
    assert abs(ours.objective_value - value) <= OBJECTIVE_RTOL * value
    # and the cvxpy backend, which states the fh2 condition on f directly
    cvx = optimize(analysis, wrench, OptimizeOptions(objective=Objective.MIN_FORCE, solver="cvxpy",
                                                     uncontrollable_internal=tuple(nominal)))
    assert abs(cvx.objective_value - value) <= 1e-5 * value
    np.testing.assert_allclose(ours.components.uncontrollable_internal, fh2, atol=1e-7 * np.abs(ours.f).max())


def test_stiffness_changes_the_optimum_of_an_indeterminate_grasp():
    """With Gamma_h2 != 0, the preload fh2 is a C-projection: another metric holds another part of f fixed."""
    doc = _indeterminate_doc()
    grasp, wrench = grasp_of(doc), np.array(doc["wrench"])
    f_star = _feasible_force(grasp, wrench)
    values = []
    for metric in (None, Metric.from_stiffness(np.linspace(1e5, 1e2, grasp.n))):
        analysis = analyze(grasp, metric=metric)
        nominal = analysis.bases["uncontrollable_internal"].T @ analysis.split(f_star).uncontrollable_internal
        solution = optimize(analysis, wrench, OptimizeOptions(objective=Objective.MIN_FORCE,
                                                              uncontrollable_internal=tuple(nominal)))
        assert solution.status is Status.OPTIMAL
        values.append(solution.objective_value)
    assert abs(values[0] - values[1]) > 1e-4 * values[0]


UNLOADED = [("max_margin", {"max_normal_force": 5.0}), ("min_force", {"min_normal_force": 0.5}),
            ("min_torque", {"min_normal_force": 0.5})]


@pytest.mark.parametrize("cone", ["exact", "pyramid"])
@pytest.mark.parametrize("objective,bounds", UNLOADED)
@pytest.mark.parametrize("name", sorted(PAPER_GRASPS) + ["fingertips"])
def test_an_unloaded_grasp_squeezed_is_optimal(name, objective, bounds, cone):
    """w = 0 with a squeeze (normal-force bounds): W f balances to ~1e-14 N, which is exact, not a relative error
    of a zero load (it was answered solver_error: the residual was divided by an absolute 1e-12)."""
    doc = PAPER_GRASPS[name]() if name in PAPER_GRASPS else fingertip_grasp(4)
    grasp, wrench = grasp_of(doc), np.zeros(6)
    options = OptimizeOptions(objective=Objective(objective), friction_cone=FrictionCone(cone), **bounds)
    if cone == "exact":
        ours = _compare(grasp, wrench, options)
    else:
        ours = optimize(analyze(grasp), wrench, options)
        assert ours.status is Status.OPTIMAL, ours.message
        _assert_honest(grasp, wrench, ours)
    assert np.abs(ours.f).max() >= 0.5 * (1 - 1e-9)  # a real squeeze (to the solver's tolerance), not zero


@pytest.mark.parametrize("seed", range(12))
def test_random_unloaded_hands_match_reference(seed):
    """w = 0 on random hands (palm contacts, prismatic joints, singular configurations): most optima are f = 0 up to
    the solver's precision, whose friction margins are noise of ~1e-13 N; relative to the size of that f they
    looked like violations, and 2 in 3 of these were answered solver_error."""
    doc = random_document(np.random.default_rng(seed))
    grasp = grasp_of(doc)
    for objective, bounds in (("min_force", {}), ("min_torque", {}), ("max_margin", {"max_normal_force": 10.0})):
        _compare(grasp, np.zeros(6), OptimizeOptions(objective=Objective(objective), **bounds))


@pytest.mark.parametrize("seed", range(4))
def test_widely_spread_contact_stiffness_matches_reference(seed):
    """Compliances from 1e-5 to 1e-2 m/N on line, plane and soft contacts (Gamma_h2 != 0): fh2 held in that metric."""
    rng = np.random.default_rng(seed)
    models = ["line", "line", "soft_finger", "plane", "plane", "plane"]
    doc = transform_document(fingertip_grasp(6, models=models), random_rotation(rng), rng.normal(0, 0.1, 3))
    grasp = grasp_of(doc)
    k = 10.0 ** rng.uniform(2, 5, size=grasp.n)
    analysis = analyze(grasp, metric=Metric.from_stiffness(k))
    assert analysis.dims["uncontrollable_internal"] > 0
    wrench = np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.02, 3)))
    for objective in ("min_force", "min_torque"):
        ours = optimize(analysis, wrench, OptimizeOptions(objective=Objective(objective)))
        status, value, _ = reference_solve(grasp, wrench, objective=objective, compliance=1.0 / k)
        assert ours.status.value == status == "optimal", ours.message
        assert abs(ours.objective_value - value) <= OBJECTIVE_RTOL * abs(value) + OBJECTIVE_ATOL, (ours.objective_value, value)


def _capped_grasp(rng):
    """A fingertip grasp of mixed models under a load of a few N (as a planner sends them)."""
    mix = ["point_frictionless", "point_friction", "soft_finger", "line", "plane"]
    k = int(rng.integers(2, 7))
    doc = fingertip_grasp(k, mu=float(rng.uniform(0.3, 1.2)), models=[mix[i] for i in rng.integers(0, 5, size=k)])
    doc = transform_document(doc, random_rotation(rng), rng.normal(0, 0.1, 3))
    return grasp_of(doc), np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.02, 3)))


def _capped_cases(seed, exponents):
    """(grasp, wrench, analysis, cap, objective, the optimum without the cap) for min_force and min_torque, with a cap
    of 10^exponents[0] to 10^exponents[1] N."""
    rng = np.random.default_rng(seed)
    grasp, wrench = _capped_grasp(rng)
    cap = float(10 ** rng.uniform(*exponents))
    analysis = analyze(grasp)
    for objective in (Objective.MIN_FORCE, Objective.MIN_TORQUE):
        yield grasp, wrench, analysis, cap, objective, optimize(analysis, wrench, OptimizeOptions(objective=objective))


@pytest.mark.parametrize("seed", range(16))
def test_a_normal_force_cap_well_above_the_load_keeps_the_optimum(seed):
    """A cap of 30 to 1000 N on a 2 N load, never reached: the optimum is the uncapped one. The cap used to size the
    conic form (F_ref), whose objective was then 1e-4 in its own units: optima 1e-4 above the true one passed the
    certificate (an absolute gap of 1e-8)."""
    for grasp, wrench, analysis, cap, objective, free in _capped_cases(1000 + seed, (1.5, 3.0)):
        ours = _compare(grasp, wrench, OptimizeOptions(objective=objective, max_normal_force=cap))
        if free.status is Status.OPTIMAL and np.max(free.f[grasp.friction.normal_rows]) < cap:
            assert ours.objective_value == pytest.approx(free.objective_value, rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("seed", range(8))
def test_a_loose_normal_force_cap_is_left_out_of_the_solve(seed):
    """Caps of 1e5 to 1e7 N on a few N: solved without the cap (exact when the answer stays below it), which used
    to be solver_error one time in three; infeasible without the cap is infeasible with it."""
    for _, wrench, analysis, cap, objective, free in _capped_cases(2000 + seed, (5.0, 7.0)):
        ours = optimize(analysis, wrench, OptimizeOptions(objective=objective, max_normal_force=cap))
        assert ours.status is free.status, ours.message
        assert ours.problem.options.max_normal_force == cap
        if ours.status in (Status.OPTIMAL, Status.INFEASIBLE):
            assert "left out of the solve" in ours.info.attempts[-1]
        if ours.status is Status.OPTIMAL:
            assert ours.objective_value == free.objective_value
            assert ours.residuals["bounds"] == 0.0 and "duality_gap" in ours.residuals


def test_a_binding_cap_above_the_loose_ratio_is_still_solved_with():
    """Leaving a loose cap out is only a first try. Three fingertips on a circle across a 1 N load along its axis,
    mu = 2e-4: friction alone holds it, with normal forces of 1,667 N. A 1,200 N cap is loose by ratio but binds
    (the answer without it exceeds it: solved with it, infeasible); a 2,000 N one does not."""
    doc = fingertip_grasp(3, mu=2e-4, wrench=[1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    for i, contact in enumerate(doc["contacts"]):
        angle = 2.0 * np.pi * i / 3
        contact["position"] = [0.0, 0.04 * np.cos(angle), 0.04 * np.sin(angle)]
        contact["normal"] = [0.0, -np.cos(angle), -np.sin(angle)]
    grasp, wrench = grasp_of(doc), np.array(doc["wrench"])
    free = optimize(analyze(grasp), wrench, OptimizeOptions(objective=Objective.MIN_FORCE))
    assert free.status is Status.OPTIMAL
    assert np.max(free.f[grasp.friction.normal_rows]) == pytest.approx(1 / (3 * 2e-4), rel=1e-6)
    for cap, status, left_out in ((1200.0, "infeasible", False), (2000.0, "optimal", True)):
        ours = _compare(grasp, wrench, OptimizeOptions(objective=Objective.MIN_FORCE, max_normal_force=cap))
        assert ours.status.value == status
        assert any("left out" in a for a in ours.info.attempts) == left_out


@pytest.mark.parametrize("solver", ["osqp", "clarabel", "highs"])
def test_a_failed_qp_backend_is_retried_on_the_same_pyramids(monkeypatch, solver):
    """The retry after a failed pyramid QP solves the same pyramids (Clarabel direct, the other formulation), never
    the exact cones, whose optimum can leave the requested pyramids."""
    from graspforce.solver.optimize import qpsolvers_

    def failing(self, problem, formulation=None):
        return BackendResult(Status.SOLVER_ERROR, None, SolverInfo(name=self.name, formulation="pyramid-reduced",
                                                                   message="not found"))

    doc = PAPER_GRASPS["fig3_intermediate"]()
    grasp, wrench = grasp_of(doc), np.array([2.0, 0.0, -1.0, 0.0, 0.0, 0.0])  # a sideways load: friction binds
    analysis = analyze(grasp)
    exact = optimize(analysis, wrench, OptimizeOptions(objective=Objective.MIN_FORCE))
    options = OptimizeOptions(objective=Objective.MIN_FORCE, friction_cone=FrictionCone.PYRAMID, solver=solver)
    reference = qpsolvers_.certified_pyramid(ForceProblem.build(analysis, wrench, options))
    monkeypatch.setattr(qpsolvers_.QpsolversBackend, "solve", failing)
    ours = optimize(analysis, wrench, options)
    assert ours.status is Status.OPTIMAL, ours.message
    assert ours.info.formulation == "pyramid-full"
    assert ours.objective_value == pytest.approx(float(reference.f @ reference.f), rel=1e-7)
    assert ours.objective_value > exact.objective_value * (1 + 1e-3)  # the pyramids' optimum, not the cones'


def test_auto_pyramids_are_clarabel_direct_in_one_certified_solve():
    """solver auto on pyramids: Clarabel on the pyramid QP, certified by its own KKT residuals, answered without a
    second solve; the optimum is the pyramids' (above the exact cones') and a QP backend's agrees with it."""
    doc = PAPER_GRASPS["fig3_intermediate"]()
    grasp, wrench = grasp_of(doc), np.array([2.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    analysis = analyze(grasp)
    exact = optimize(analysis, wrench, OptimizeOptions(objective=Objective.MIN_FORCE))
    ours = optimize(analysis, wrench, OptimizeOptions(objective="min_force", friction_cone="pyramid"))
    assert ours.status is Status.OPTIMAL and ours.info.name == "clarabel"
    assert ours.info.formulation.startswith("pyramid-") and len(ours.info.attempts) == 1
    assert ours.residuals["duality_gap"] <= 1e-7 and "objective_gap" not in ours.residuals
    osqp = optimize(analysis, wrench, OptimizeOptions(objective="min_force", friction_cone="pyramid", solver="osqp"))
    assert osqp.status is Status.OPTIMAL
    assert ours.objective_value == pytest.approx(osqp.objective_value, rel=1e-6)
    assert ours.objective_value > exact.objective_value * (1 + 1e-3)


def test_the_pyramid_reference_tries_the_other_formulation(monkeypatch):
    """A reduced pyramid form was seen to stop at a duality gap of 1e-6 (certificate failed) where the full one
    solves: the reference a QP answer is checked against, and the retry after a failed QP backend, then come from
    the other formulation, not from nowhere."""
    from graspforce.solver.optimize import qpsolvers_

    real = qpsolvers_._clarabel_pyramid
    seen = []

    def reduced_fails(problem, formulation, fine=False):
        seen.append(formulation)
        if formulation == "reduced":
            return BackendResult(Status.SOLVER_ERROR, None, SolverInfo(name="clarabel", formulation="pyramid-reduced"))
        return real(problem, formulation, fine)

    doc = PAPER_GRASPS["fig2_dexterous"]()
    problem = ForceProblem.build(analyze(grasp_of(doc)), np.array(doc["wrench"]),
                                 OptimizeOptions(friction_cone=FrictionCone.PYRAMID))
    monkeypatch.setattr(qpsolvers_, "_clarabel_pyramid", reduced_fails)
    assert qpsolvers_.certified_pyramid(problem).status is Status.OPTIMAL
    assert qpsolvers_.ClarabelPyramidBackend().solve(problem, "reduced").status is Status.OPTIMAL
    assert seen == ["reduced", "full", "reduced", "full"]


def test_pyramids_clarabel_cannot_answer_get_highs_second_opinion(monkeypatch):
    """Campaign seed 310477: six contacts on pyramids (three planes), a load of 4.7 N under a 3,162 N cap. Clarabel
    direct stops with NumericalError in the reduced form and InsufficientProgress in the full one, where HiGHS, SCS,
    ECOS and qpsolvers' Clarabel all reach 109.754976. Solver "auto" then takes HiGHS's answer, verified, and its
    forces meet the independent exact-cone statement (an inscribed pyramid lies inside its cone); without the second
    opinion the answer was solver_error."""
    import copy

    from graspforce.app.config import Settings
    from graspforce.app.services import run_item
    from graspforce.solver.optimize import solve
    from tests.campaign import draw
    from tests.reference_socp import violation_at

    doc, reference = draw(310477)
    answers = {}
    for solver in ("auto", "ecos", "scs"):
        item = copy.deepcopy(doc)
        item["options"]["solver"] = solver
        answers[solver] = run_item("optimize", item, Settings())["result"]
    auto = answers["auto"]
    assert auto["status"] == "optimal"
    first, last = auto["solver"]["attempts"][0], auto["solver"]["attempts"][-1]
    assert first.startswith("clarabel/pyramid-") and "solver_error" in first
    assert last == "highs/pyramid-full: optimal"
    for solver in ("ecos", "scs"):
        value = answers[solver]["objective_value"]
        assert answers[solver]["status"] == "optimal" and abs(auto["objective_value"] - value) <= 1e-6 * value
    grasp = grasp_of(doc)
    assert violation_at(grasp, np.array(doc["wrench"]), auto["contact_forces"], **reference) <= 1e-8

    monkeypatch.setattr(solve, "PYRAMID_SECOND_OPINION", "none")  # Clarabel again: both formulations fail twice
    assert run_item("optimize", copy.deepcopy(doc), Settings())["result"]["status"] == "solver_error"


def test_a_named_qp_backend_whose_clarabel_retry_fails_gets_the_highs_second_opinion(monkeypatch):
    """Campaign seed 362773: six contacts on pyramids (two lines, two planes), min_force under a 239,993 N cap, held by
    forces of about 2e5 N. ECOS and qpsolvers' Clarabel find no solution, and Clarabel direct, their retry, stops
    with InsufficientProgress; HiGHS answers, as it does for auto. Named backends get that second opinion too, and
    every backend then answers auto's optimum; without it they were solver_error."""
    import copy

    from graspforce.app.config import Settings
    from graspforce.app.services import run_item
    from graspforce.solver.optimize import solve
    from tests.campaign import draw

    doc, _ = draw(362773)

    def answer(solver):
        item = copy.deepcopy(doc)
        item["options"]["solver"] = solver
        return run_item("optimize", item, Settings())["result"]

    auto = answer("auto")
    assert auto["status"] == "optimal" and "highs/pyramid-full: optimal" in auto["solver"]["attempts"]
    for solver in ("ecos", "clarabel"):
        result = answer(solver)
        attempts = result["solver"]["attempts"]
        assert result["status"] == "optimal" and attempts[0].startswith(f"{solver}/pyramid-")
        assert "solver_error" in attempts[0] and "solver_error" in attempts[1]
        assert attempts[2] == "highs/pyramid-full: optimal"
        assert result["objective_value"] == auto["objective_value"]  # the same HiGHS solve of the same QP
    monkeypatch.setattr(solve, "PYRAMID_SECOND_OPINION", "none")
    assert answer("ecos")["status"] == "solver_error"


def test_the_pyramid_reference_regularizes_finely_where_both_formulations_stop_short(monkeypatch):
    """Where both formulations fail, the reference (and auto's first attempt) solves the first once more with the fine
    regularization, and only then; campaign seed 307057 (no load, forces of 9,000 N for a 0.17 N minimum normal force,
    a primal residual of 7e-7 in both formulations at the default regularization) is certified there, at HiGHS's
    optimum to 1e-9."""
    import copy

    from graspforce.app.config import Settings
    from graspforce.app.services import run_item
    from graspforce.solver.optimize import qpsolvers_
    from tests.campaign import draw

    real = qpsolvers_._clarabel_pyramid
    seen = []

    def quick_fails(problem, formulation, fine=False):
        seen.append((formulation, fine))
        if not fine:
            return BackendResult(Status.SOLVER_ERROR, None, SolverInfo(name="clarabel", formulation=formulation))
        return real(problem, formulation, fine)

    doc = PAPER_GRASPS["fig2_dexterous"]()
    problem = ForceProblem.build(analyze(grasp_of(doc)), np.array(doc["wrench"]),
                                 OptimizeOptions(friction_cone=FrictionCone.PYRAMID))
    expected = qpsolvers_.certified_pyramid(problem)
    monkeypatch.setattr(qpsolvers_, "_clarabel_pyramid", quick_fails)
    fine = qpsolvers_.certified_pyramid(problem)
    assert seen == [("reduced", False), ("full", False), ("reduced", True)]
    assert fine.status is Status.OPTIMAL
    np.testing.assert_allclose(fine.f, expected.f, rtol=0, atol=1e-9 * np.abs(expected.f).max())
    monkeypatch.undo()

    doc, _ = draw(307057)
    answers = {}
    for solver in ("auto", "highs"):
        item = copy.deepcopy(doc)
        item["options"]["solver"] = solver
        answers[solver] = run_item("optimize", item, Settings())["result"]
    auto, highs = answers["auto"], answers["highs"]
    assert auto["status"] == highs["status"] == "optimal"
    assert auto["solver"]["attempts"] == ["clarabel/pyramid-full (refined, fine regularization): optimal"]
    assert abs(auto["objective_value"] - highs["objective_value"]) <= 1e-9 * highs["objective_value"]


def test_a_time_limited_qp_backend_leaves_time_for_its_retry(monkeypatch):
    """OSQP, SCS, HiGHS and Clarabel (through qpsolvers) get QP_TIME_SHARE of the request's time limit, so that the
    retry can still run and nothing runs unbounded (HiGHS, without a limit, ran for minutes on one random grasp)."""
    import qpsolvers

    from graspforce.solver.optimize import qpsolvers_

    captured = {}
    real = qpsolvers.solve_problem

    def spy(problem, solver, **kwargs):
        captured[solver] = kwargs
        return real(problem, solver=solver, **kwargs)

    monkeypatch.setattr(qpsolvers, "solve_problem", spy)
    doc = PAPER_GRASPS["fig2_dexterous"]()
    analysis = analyze(grasp_of(doc))
    for solver in ("osqp", "scs", "highs", "clarabel"):
        optimize(analysis, np.array(doc["wrench"]),
                 OptimizeOptions(friction_cone=FrictionCone.PYRAMID, solver=solver, time_limit=0.8))
    for solver, option in (("osqp", "time_limit"), ("scs", "time_limit_secs"), ("highs", "time_limit"),
                           ("clarabel", "time_limit")):
        assert captured[solver][option] == pytest.approx(0.8 * qpsolvers_.QP_TIME_SHARE), solver

"""Grasp quality measures against hand-solvable grasps, independent statements (cvxpy programs, a plain scipy hull
of primitive wrenches written from the world geometry) and invariances."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import QhullError

from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from graspforce.solver.quality import QualityOptions, evaluate_quality
from graspforce.solver.quality.hull import hull_measures
from graspforce.solver.quality.primitives import primitive_wrenches
from tests.helpers import analysis_of, random_rotation, transform_document
from tests.random_grasps import random_document
from tests.reference_quality import (
    reference_closure_margin, reference_distance, reference_hull, reference_primitives, reference_task_resistance,
)

seeds = st.integers(min_value=0, max_value=2**32 - 1)
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _antipodal(model: str, mu: float) -> dict:
    extra = {"torsion": 0.005} if model == "soft_finger" else {}
    return {"contacts": [{"model": model, "position": [0.03, 0, 0], "normal": [-1, 0, 0], "mu": mu, **extra},
                         {"model": model, "position": [-0.03, 0, 0], "normal": [1, 0, 0], "mu": mu, **extra}]}


@pytest.mark.parametrize("mu", [0.05, 0.3, 1.0, 3.0])
def test_two_antipodal_soft_fingers_are_force_closure_for_every_mu(mu):
    report = evaluate_quality(analysis_of(_antipodal("soft_finger", mu)))
    assert report.force_closure and report.closure_margin == pytest.approx(0.5, abs=1e-7)
    assert report.hull.epsilon > 0


@pytest.mark.parametrize("mu", [0.05, 0.3, 1.0, 3.0])
def test_two_antipodal_hard_fingers_never_are(mu):
    """The rotation about the line through them is free: rank W = 5, a flat hull."""
    a = analysis_of(_antipodal("point_friction", mu))
    report = evaluate_quality(a)
    assert a.rank_W == 5 and not report.force_closure
    assert report.closure_margin == pytest.approx(0.5, abs=1e-7)  # a squeeze exists; closure fails on rank W
    assert report.hull.epsilon == 0.0 and report.hull.volume == 0.0 and "flat" in report.hull.message
    assert report.manipulability is None


def test_three_frictionless_contacts_never_are():
    doc = {"contacts": [{"model": "point_frictionless", "position": list(0.03 * u), "normal": list(-u)}
                        for u in np.eye(3)]}
    report = evaluate_quality(analysis_of(doc))
    assert not report.force_closure and report.hull.volume == 0.0
    # the primitives are -e1, -e2, -e3 (no moments: each normal passes through the origin); their flat hull's nearest
    # point to the origin is the centroid -(1, 1, 1) / 3, at 1 / sqrt(3)
    assert report.hull.epsilon == pytest.approx(-1 / np.sqrt(3), abs=1e-8)
    assert report.closure_margin is None  # W f = 0 forces every fn to 0: no unit total normal force


def test_one_plane_contact_is_a_flat_hull_at_unit_distance():
    """Every primitive of one contact has unit normal force along its normal: the hull lies on that hyperplane, flat,
    although its corners' moments make the primitives span all 6 dimensions from the origin. The point of the hull
    nearest the origin is the even mix of every edge at every corner, (n, (p - o) x n / rho) = (n, 0) for a contact
    centred on the line through the origin along n: epsilon is -1 and the volume 0."""
    doc = {"contacts": [{"model": "plane", "position": [0, 0, 0.05], "normal": [0, 0, -1], "mu": 0.6,
                         "half_extents": [0.01, 0.02], "direction": [1, 0, 0]}]}
    a = analysis_of(doc)
    G = primitive_wrenches(a.grasp, 0.05, 8)
    assert np.linalg.matrix_rank(G) == 6  # from the origin the primitives span 6 dimensions; centred, 5
    report = evaluate_quality(a, QualityOptions(cone_edges=8))
    assert report.hull.volume == 0.0 and "flat" in report.hull.message
    assert report.hull.epsilon == pytest.approx(-1.0, abs=1e-8)


@pytest.mark.parametrize("thickness", [1e-3, 1e-6, 1e-8])
def test_a_thin_hull_keeps_its_volume_and_epsilon(thickness):
    """A 6-D box [-1/2, 1/2]^5 x [-t/2, t/2] turned by a random rotation: volume t and epsilon t / 2, however thin
    (Qhull's joggle is relative to the widest coordinate: unscaled, it moved the facets of a 1e-6 box by 1e-5)."""
    rng = np.random.default_rng(7)
    corners = np.array(np.meshgrid(*[[-0.5, 0.5]] * 6, indexing="ij")).reshape(6, -1)
    corners[5] *= thickness
    rotation, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    hull = hull_measures(rotation @ corners)
    assert hull.volume == pytest.approx(thickness, rel=1e-7)  # the precision rule: the joggle leaves ~1e-8
    assert hull.epsilon == pytest.approx(thickness / 2, rel=1e-7)


def test_a_distance_program_that_cannot_finish_is_a_solver_failure_not_a_zero(monkeypatch):
    """epsilon 0 would say the origin is on the hull: a distance that was not found raises, after a finely regularized
    retry."""
    from graspforce.solver.conic import ConicResult
    from graspforce.solver.errors import SolverFailureError
    from graspforce.solver.quality import hull

    calls = []

    def stopped(form, time_limit, fine=False):
        calls.append(fine)
        return ConicResult("error", None, None, None, 0, 0.0, "MaxIterations")

    monkeypatch.setattr(hull, "solve_conic", stopped)
    G = np.vstack((-np.eye(3), np.zeros((3, 3))))  # three frictionless primitives: a flat hull away from the origin
    with pytest.raises(SolverFailureError, match="distance"):
        hull.hull_measures(G)
    assert calls == [False, True]


def test_a_resistance_program_clarabel_cannot_finish_gets_the_elastic_verdict(monkeypatch):
    """Campaign seed 3646: a nominal fh2 that no force within the normal-force budget carries. Clarabel ends two of
    the resistance programs with InsufficientProgress at both regularizations (its infeasibility tolerance is 1e-12);
    the elastic program at s = 0 needs a relaxation of 0.05, so those tasks are infeasible, as the independent cvxpy
    statement finds. Without the elastic program they were solver_error."""
    from graspforce.app.config import Settings
    from graspforce.app.services import run_item
    from graspforce.solver.quality import resistance
    from tests.quality_campaign import request

    doc, reference, grasp = request(3646)
    tasks = run_item("quality", doc, Settings())["result"]["quality"]["task_resistance"]
    for task in tasks:
        status, _, _ = reference_task_resistance(grasp, np.array(task["wrench"]), **reference)
        assert task["status"] == status.removesuffix("_inaccurate") == "infeasible"
    monkeypatch.setattr(resistance, "elastic_violation", lambda *args, **kwargs: None)
    tasks = run_item("quality", doc, Settings())["result"]["quality"]["task_resistance"]
    assert "solver_error" in [task["status"] for task in tasks]


def test_a_closure_program_that_cannot_finish_is_a_solver_failure_not_a_null(monkeypatch):
    """closure_margin null says no internal force has a unit total normal force: a program that stopped short (quick
    and finely regularized) raises instead; an infeasibility certificate is still null."""
    from graspforce.solver.conic import ConicResult
    from graspforce.solver.errors import SolverFailureError
    from graspforce.solver.quality import closure

    a = analysis_of(_antipodal("soft_finger", 0.5))
    calls = []

    def answered(kind):
        def solve(form, time_limit, fine=False):
            calls.append(fine)
            return ConicResult(kind, None, None, None, 0, 0.0, kind)
        return solve

    monkeypatch.setattr(closure, "solve_conic", answered("error"))
    with pytest.raises(SolverFailureError, match="closure"):
        closure.closure_margin(a)
    assert calls == [False, True]
    monkeypatch.setattr(closure, "solve_conic", answered("infeasible"))
    assert closure.closure_margin(a) == (None, None)


def test_internal_forces_without_normal_force_have_no_closure_margin_and_need_no_solve(monkeypatch):
    """Two frictionless contacts pushing along x and along y: W f = 0 forces both normal forces to 0, so no internal
    force has a unit total normal force (null), decided from N(W) without a conic solve. Campaign seed 7720 (two
    frictionless contacts) took Clarabel 200 iterations not to certify it at its 1e-12 infeasibility tolerance."""
    from graspforce.app.config import Settings
    from graspforce.app.services import run_item
    from graspforce.solver.quality import closure
    from tests.quality_campaign import request

    doc = {"contacts": [{"model": "point_frictionless", "position": [0.03, 0, 0], "normal": [-1, 0, 0]},
                        {"model": "point_frictionless", "position": [0, 0.03, 0], "normal": [0, -1, 0]}]}
    a = analysis_of(doc)
    monkeypatch.setattr(closure, "solve_conic", lambda *args, **kwargs: pytest.fail("a conic solve"))
    assert closure.closure_margin(a) == (None, None)
    monkeypatch.undo()
    campaign_doc, _, grasp = request(7720)
    assert reference_closure_margin(grasp) is None
    answer = run_item("quality", campaign_doc, Settings())
    assert answer["ok"] and answer["result"]["quality"]["closure_margin"] is None


def test_resistance_on_an_orthonormal_basis_where_the_metric_one_stopped_short():
    """Campaign seed 8297: six contacts (two lines, two soft fingers) with stiffness over three decades. On the
    metric's basis of the controllable internal forces Clarabel stopped short on two of the three tasks (AlmostSolved
    with a force 7.5e-7 N outside a cone, then NumericalError; InsufficientProgress); on the basis orthonormal in f,
    which spans the same program, every task meets the independent cvxpy statement to 1e-9."""
    from graspforce.app.config import Settings
    from graspforce.app.services import run_item
    from tests.quality_campaign import request

    doc, reference, grasp = request(8297)
    tasks = run_item("quality", doc, Settings())["result"]["quality"]["task_resistance"]
    assert len(tasks) == 3
    for task in tasks:
        status, scale, _ = reference_task_resistance(grasp, np.array(task["wrench"]), **reference)
        assert task["status"] == status == "optimal"
        assert task["max_scale"] == pytest.approx(scale, rel=1e-9)


def test_seven_frictionless_contacts_on_a_cube_are_form_closure():
    """Form closure needs at least seven frictionless contacts in 3-D; these seven on a cube's faces achieve it: the
    closure margin is positive and equals the independent cvxpy statement's, the hull contains the origin, and one
    contact fewer (six) is never closure."""
    from tests.reference_quality import reference_closure_margin

    pts = [([0.05, 0.021, 0.023], [-1, 0, 0]), ([-0.05, -0.023, -0.023], [1, 0, 0]),
           ([0.027, 0.05, 0.037], [0, -1, 0]), ([-0.024, -0.05, 0.003], [0, 1, 0]),
           ([0.023, 0.028, 0.05], [0, 0, -1]), ([-0.014, -0.003, -0.05], [0, 0, 1]),
           ([0.025, 0.041, -0.05], [0, 0, 1])]
    doc = {"contacts": [{"model": "point_frictionless", "position": p, "normal": n} for p, n in pts]}
    analysis = analysis_of(doc)
    report = evaluate_quality(analysis)
    assert analysis.rank_W == 6
    assert report.force_closure and report.closure_margin > 0.05
    assert report.closure_margin == pytest.approx(reference_closure_margin(analysis.grasp), rel=1e-6)
    assert report.hull.epsilon > 0
    six = {"contacts": doc["contacts"][:6]}
    assert not evaluate_quality(analysis_of(six)).force_closure


def test_box_squeezed_by_two_planes_is_force_closure():
    doc = {"contacts": [{"model": "plane", "position": [0.04, 0, 0], "normal": [-1, 0, 0], "direction": [0, 1, 0],
                         "mu": 0.4, "half_extents": [0.02, 0.015]},
                        {"model": "plane", "position": [-0.04, 0, 0], "normal": [1, 0, 0], "direction": [0, 1, 0],
                         "mu": 0.4, "half_extents": [0.02, 0.015]}]}
    report = evaluate_quality(analysis_of(doc))
    assert report.force_closure and report.closure_margin == pytest.approx(0.5, abs=1e-7)
    assert report.hull.epsilon > 0


def _three_fingers(mu: float) -> dict:
    contacts = []
    for angle in (0.0, 120.0, 240.0):
        u = np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle)), 0.0])
        contacts.append({"model": "point_friction", "position": list(0.05 * u), "normal": list(-u),
                         "direction": [0, 0, 1], "mu": mu})
    return {"contacts": contacts}


@pytest.mark.parametrize("mu", [0.2, 0.5, 1.0])
def test_symmetric_three_fingers_worked_by_hand(mu):
    """closure_margin: fn = 1/3 each with no tangential force keeps t = 1/3, and t <= min fn <= 1/3: exactly 1/3.
    epsilon with 4-edge pyramids and rho = R: every primitive wrench has force part n + mu (±t1 or ±t2), so the hull
    is symmetric under the grasp's 120-degree rotation; epsilon equals the plain hull's and the support function of
    the hull is >= epsilon in every direction, with equality at the nearest facet's normal."""
    a = analysis_of(_three_fingers(mu))
    report = evaluate_quality(a, QualityOptions(cone_edges=4))
    assert report.closure_margin == pytest.approx(1.0 / 3.0, abs=1e-8)
    assert report.force_closure and report.torque_scale == pytest.approx(0.05)
    points = reference_primitives(a.grasp, 0.05, 4)
    assert points.shape == (12, 6)
    eps, volume = reference_hull(points)
    assert report.hull.epsilon == pytest.approx(eps, rel=1e-9, abs=1e-12)
    assert report.hull.volume == pytest.approx(volume, rel=1e-9)
    rng = np.random.default_rng(0)
    u = rng.standard_normal((20000, 6))
    u /= np.linalg.norm(u, axis=1)[:, None]
    support = (u @ points.T).max(axis=1)
    assert support.min() >= report.hull.epsilon - 1e-12


def _grasp_with_every_model(seed):
    rng = np.random.default_rng(seed)
    mix = ["point_friction", "soft_finger", "line", "plane", "point_frictionless"]
    k = int(rng.integers(2, 6))
    models = [mix[int(i)] for i in rng.integers(0, 5, k)]
    doc = fingertip_grasp(k, mu=float(rng.uniform(0.2, 1.0)), models=models)
    return transform_document(doc, random_rotation(rng), rng.normal(0, 0.1, 3)), rng


@SETTINGS
@given(seeds)
def test_measures_match_independent_statements(seed):
    doc, rng = _grasp_with_every_model(seed)
    a = analysis_of(doc)
    d = np.concatenate((rng.normal(0, 1, 3), rng.normal(0, 0.02, 3)))
    report = evaluate_quality(a, QualityOptions(cone_edges=6, task_wrenches=(tuple(d),)))
    ref_margin = reference_closure_margin(a.grasp)
    if ref_margin is None:
        assert report.closure_margin is None
    else:
        assert report.closure_margin == pytest.approx(ref_margin, abs=1e-6)
    points = reference_primitives(a.grasp, report.torque_scale, 6)
    np.testing.assert_allclose(np.sort(primitive_wrenches(a.grasp, report.torque_scale, 6).T, axis=0),
                               np.sort(points, axis=0), atol=1e-12)
    if report.hull.volume > 0:
        try:
            eps, volume = reference_hull(points)
        except QhullError:  # Qhull's exact merging calls it flat: ours, joggled, must then be thin indeed
            assert report.hull.volume < 1e-9 and report.hull.epsilon < 1e-6
        else:
            assert report.hull.epsilon == pytest.approx(eps, abs=1e-9)
            assert report.hull.volume == pytest.approx(volume, rel=1e-7, abs=1e-10)
    status, scale, _ = reference_task_resistance(a.grasp, d)
    r = report.task_resistance[0]
    # unbalanceable: d has a part outside R(W), so only s = 0 balances it (the reference finds that s = 0)
    assert r.status == status or (r.status == "unbalanceable" and status == "optimal" and abs(scale) < 1e-7)
    if r.status == "optimal":
        assert r.max_scale == pytest.approx(max(scale, 0.0), rel=1e-5, abs=1e-8)


@SETTINGS
@given(seeds)
def test_singular_and_random_grasps_do_not_break_the_measures(seed):
    """Random hands, exactly singular ones included: every measure is a number or an explained null."""
    rng = np.random.default_rng(seed)
    a = analysis_of(random_document(rng))
    report = evaluate_quality(a, QualityOptions(task_wrenches=((0, 0, -1, 0, 0, 0),)))
    if a.rank_W < 6:  # a flat hull: epsilon is minus the origin's distance to it (0 when the hull holds the origin)
        assert report.hull.volume == 0.0 and not report.force_closure
        distance = reference_distance(reference_primitives(a.grasp, report.torque_scale, 8)) if a.grasp.n else 0.0
        assert -report.hull.epsilon == pytest.approx(distance if distance > 1e-7 else 0.0, rel=1e-6, abs=1e-7)
    ref = reference_closure_margin(a.grasp)
    assert (report.closure_margin is None) == (ref is None)
    if ref is not None:
        assert report.closure_margin == pytest.approx(ref, abs=1e-6)
    assert np.isfinite(report.min_singular_value) and 0.0 <= report.isotropy <= 1.0 + 1e-12


@SETTINGS
@given(seeds)
def test_rigid_motion_and_length_unit_invariance(seed):
    doc, rng = _grasp_with_every_model(seed)
    base = evaluate_quality(analysis_of(doc))
    moved = evaluate_quality(analysis_of(transform_document(doc, random_rotation(rng), rng.normal(0, 0.2, 3))))
    scaled = evaluate_quality(analysis_of(transform_document(doc, np.eye(3), np.zeros(3), scale=7.0)))
    for other in (moved, scaled):
        assert other.force_closure == base.force_closure
        assert other.hull.epsilon == pytest.approx(base.hull.epsilon, abs=1e-9)
        # joggled hulls: volumes agree to ~1e-10 absolute (wrenches are of order one), relative on thick hulls
        assert other.hull.volume == pytest.approx(base.hull.volume, rel=1e-7, abs=1e-10)
        assert other.closure_margin == pytest.approx(base.closure_margin, abs=1e-7)
        assert other.isotropy == pytest.approx(base.isotropy, rel=1e-7)
    assert scaled.torque_scale == pytest.approx(7.0 * base.torque_scale, rel=1e-12)
    assert moved.min_singular_value == pytest.approx(base.min_singular_value, rel=1e-9)


@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
def test_doubling_cone_edges_never_lowers_epsilon(name):
    a = analysis_of(PAPER_GRASPS[name]())
    previous = -np.inf
    for k in (3, 6, 12, 24):
        eps = evaluate_quality(a, QualityOptions(cone_edges=k)).hull.epsilon
        assert eps >= previous - 1e-12
        previous = eps


@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
def test_task_resistance_with_torque_limits_and_rechecked(name):
    from graspforce.solver.optimize.margins import friction_margins
    doc = PAPER_GRASPS[name]()
    a = analysis_of(doc)
    gravity = (0.0, 0.0, -1.0, 0.0, 0.0, 0.0)
    free = evaluate_quality(a, QualityOptions(task_wrenches=(gravity,))).task_resistance[0]
    limits = tuple([0.004] * a.grasp.z)
    limited = evaluate_quality(a, QualityOptions(task_wrenches=(gravity,), torque_limits=limits)).task_resistance[0]
    assert free.status == "optimal"
    assert limited.status in ("optimal", "infeasible")
    if limited.status == "optimal":
        assert limited.max_scale <= free.max_scale + 1e-9
        status, scale, _ = reference_task_resistance(a.grasp, gravity, torque_limits=limits)
        assert status == "optimal" and limited.max_scale == pytest.approx(scale, rel=1e-5)
    for r, lim in ((free, None), (limited, limits)):
        if r.status != "optimal":
            continue
        f, grasp = r.force, a.grasp
        np.testing.assert_allclose(grasp.W @ f + r.max_scale * np.array(gravity), 0, atol=1e-8)
        assert friction_margins(grasp, f).min() >= -1e-8
        assert f[grasp.friction.normal_rows].max() <= 1.0 + 1e-8
        np.testing.assert_allclose(a.split(f).uncontrollable_internal, 0.0, atol=1e-8)
        if lim is not None:
            assert np.all(np.abs(grasp.J_act.T @ f) <= np.array(lim) * (1 + 1e-7))
    status, scale, _ = reference_task_resistance(a.grasp, gravity)
    assert free.max_scale == pytest.approx(scale, rel=1e-6)


def test_fig2_gravity_resistance_by_hand():
    """Three fingertips with mu = 0.6 and fn <= 1 N each hold at most 3 x 0.6 = 1.8 N along gravity."""
    report = evaluate_quality(analysis_of(PAPER_GRASPS["fig2_dexterous"]()),
                              QualityOptions(task_wrenches=((0, 0, -1, 0, 0, 0),)))
    assert report.task_resistance[0].max_scale == pytest.approx(1.8, rel=1e-6)


def test_unbalanceable_and_zero_task_wrenches():
    a = analysis_of(_antipodal("point_friction", 0.5))
    report = evaluate_quality(a, QualityOptions(task_wrenches=((0, 0, 0, 1.0, 0, 0), (0, 0, 0, 0, 0, 0))))
    assert [r.status for r in report.task_resistance] == ["unbalanceable", "unbounded"]

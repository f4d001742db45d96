"""Property tests of the analysis over random hands, contact models and singular configurations."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from graspforce.solver import analyze
from graspforce.solver.metric import Metric
from tests.helpers import analysis_of, grasp_of, random_rotation, same_span, transform_document
from tests.random_grasps import random_document

seeds = st.integers(min_value=0, max_value=2**32 - 1)
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(seeds)
def test_dimension_identities(seed):
    a = analysis_of(random_document(np.random.default_rng(seed)))
    d = a.dims
    p1, p2, h1, h2 = d["active"], d["passive"], d["controllable_internal"], d["uncontrollable_internal"]
    n, m = a.n, a.m
    assert p1 + p2 == a.rank_W
    assert p1 + h1 == a.rank_J
    assert h1 + h2 == n - a.rank_W
    assert h2 + p2 == n - a.rank_J
    assert p1 + p2 + h1 + h2 == n
    # eq. 12 closed forms
    assert h2 == n - a.rank_A
    assert h1 == a.rank_A - 6 + a.indeterminacy
    assert p2 == a.rank_A - m + a.redundancy
    assert p1 == m + 6 - a.rank_A - a.redundancy - a.indeterminacy == a.connectivity - a.indeterminacy
    assert 0 <= a.connectivity <= 6 and a.mobility >= 0
    # the ranks are the counts of singular values of the scaled matrices above the analysis' one threshold
    assert a.rank_W == int(np.sum(np.linalg.svd(a.W_scaled, compute_uv=False) > a.threshold))


@SETTINGS
@given(seeds)
def test_bases_orthonormal_and_in_their_null_spaces(seed):
    a = analysis_of(random_document(np.random.default_rng(seed)))
    W, J = a.grasp.W, a.grasp.J
    scale = max(np.linalg.norm(W, 2), np.linalg.norm(J, 2) if J.size else 0.0, 1.0)
    for name, B in a.bases.items():
        k = B.shape[1]
        assert np.allclose(B.T @ B, np.eye(k), atol=1e-9), name
    tol = 1e-7 * scale
    assert np.linalg.norm(W @ a.bases["controllable_internal"]) < tol
    assert np.linalg.norm(W @ a.bases["uncontrollable_internal"]) < tol
    if J.size:
        assert np.linalg.norm(J.T @ a.bases["uncontrollable_internal"]) < tol
        assert np.linalg.norm(J.T @ a.bases["passive"]) < tol
    # the four together span R^n (independent subspaces)
    allb = np.hstack([a.bases[k] for k in ("active", "passive", "controllable_internal", "uncontrollable_internal")])
    assert allb.shape == (a.n, a.n)
    assert np.linalg.matrix_rank(allb, tol=1e-8) == a.n


@SETTINGS
@given(seeds)
def test_split_of_random_force(seed):
    rng = np.random.default_rng(seed)
    a = analysis_of(random_document(rng))
    f = rng.standard_normal(a.n)
    c = a.split(f)
    W, J = a.grasp.W, a.grasp.J
    scale = 1e-7 * max(1.0, np.linalg.norm(W, 2)) * max(1.0, np.linalg.norm(f))
    assert np.linalg.norm(c.active + c.passive + c.controllable_internal + c.uncontrollable_internal - f) < 1e-9 * max(1, np.linalg.norm(f))
    assert np.linalg.norm(W @ (c.controllable_internal + c.uncontrollable_internal)) < scale
    assert np.linalg.norm(W @ (c.active + c.passive) - W @ f) < scale
    if J.size:
        jscale = 1e-7 * max(1.0, np.linalg.norm(J, 2)) * max(1.0, np.linalg.norm(f))
        assert np.linalg.norm(J.T @ c.passive) < jscale
        assert np.linalg.norm(J.T @ c.uncontrollable_internal) < jscale
    # each component lies in its subspace
    for name, comp in c.as_dict().items():
        B = a.bases[name]
        assert np.linalg.norm(comp - B @ (B.T @ comp)) < 1e-8 * max(1.0, np.linalg.norm(f)), name


@SETTINGS
@given(seeds)
def test_invariant_under_rigid_motion_and_length_unit(seed):
    rng = np.random.default_rng(seed)
    doc = random_document(rng)
    R, t = random_rotation(rng), 0.1 * rng.standard_normal(3)
    base = analysis_of(doc)
    moved = analysis_of(transform_document(doc, R, t))
    mm = analysis_of(transform_document(doc, np.eye(3), np.zeros(3), scale=1000.0))
    for other in (moved, mm):
        assert (other.rank_W, other.rank_J, other.rank_A) == (base.rank_W, base.rank_J, base.rank_A)
        assert other.dims == base.dims and other.grasp_type == base.grasp_type
    # contact-frame components do not change under a rigid motion: the subspaces are the same sets
    for name in base.bases:
        assert same_span(base.bases[name], moved.bases[name], tol=1e-6), name
    # in millimetres moments are 1000x larger: the null spaces map by S = diag(1 force, 1000 moment) ...
    S = np.where(base.grasp.moment_mask, 1000.0, 1.0)
    null_w = ("controllable_internal", "uncontrollable_internal")
    null_jt = ("passive", "uncontrollable_internal")
    for names in (null_w, null_jt, ("uncontrollable_internal",)):
        span_si = np.hstack([S[:, None] * base.bases[k] for k in names])
        span_mm = np.hstack([mm.bases[k] for k in names])
        assert same_span(span_si, span_mm, tol=1e-6), names
    # ... and the complements are those of the SI Euclidean metric when the mm grasp is given that metric,
    # C = S^-2 (f_mm = S f, so f^T g = f_mm^T S^-2 g_mm)
    mm_si_metric = analyze(mm.grasp, metric=Metric(1.0 / S**2))
    for name in base.bases:
        assert same_span(S[:, None] * base.bases[name], mm_si_metric.bases[name], tol=1e-6), name


def test_rank_tolerance_is_honoured():
    """A configuration 1e-6 away from singular is singular for a loose tolerance and regular for a tight one."""
    from graspforce.schemas.examples import fig2_dexterous
    doc = fig2_dexterous()
    # make the index finger's third joint nearly coincide with its second (almost a repeated axis)
    fingers = doc["hand"]["fingers"]
    fingers[0]["joints"][2]["point"] = [p + 1e-8 for p in fingers[0]["joints"][1]["point"]]
    tight = analyze(grasp_of(doc), rank_tolerance=1e-12)
    loose = analyze(grasp_of(doc), rank_tolerance=1e-4)
    assert tight.rank_J == 9 and loose.rank_J == 8
    for a in (tight, loose):
        d = a.dims
        assert sum(d.values()) == a.n and d["active"] + d["controllable_internal"] == a.rank_J


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seeds)
def test_block_jacobian_path_matches_single_svd(seed):
    """Large grasps decompose J finger block by finger block: same ranks, same subspaces as one SVD."""
    import graspforce.solver.subspaces as sub

    doc = random_document(np.random.default_rng(seed), max_contacts=8)
    grasp = grasp_of(doc)
    single = analyze(grasp)
    saved = sub.BLOCK_SVD_MIN_ROWS
    sub.BLOCK_SVD_MIN_ROWS = 0
    try:
        blocked = analyze(grasp)
    finally:
        sub.BLOCK_SVD_MIN_ROWS = saved
    assert (blocked.rank_W, blocked.rank_J, blocked.rank_A) == (single.rank_W, single.rank_J, single.rank_A)
    for name in single.bases:
        assert same_span(single.bases[name], blocked.bases[name], tol=1e-6), name


@SETTINGS
@given(seeds)
def test_object_api_matches_request_path(seed):
    """Grasp.from_geometry on Contact/Finger objects builds the same W and J as the service's array path."""
    from graspforce.solver.contacts import make_contact
    from graspforce.solver.grasp import Grasp
    from graspforce.solver.hand_jacobian import Finger, make_joint

    doc = random_document(np.random.default_rng(seed))
    names = [f["name"] for f in doc["hand"]["fingers"]]
    fingers = [Finger(f["name"], tuple(make_joint(j["name"], j["type"], j["axis"], j.get("point")) for j in f["joints"]))
               for f in doc["hand"]["fingers"]]
    contacts = [make_contact(c["name"], c["model"], c["position"], c["normal"], c.get("direction"), mu=c.get("mu"),
                             torsion=c.get("torsion"), length=c.get("length"), half_extents=c.get("half_extents"),
                             finger=None if c.get("finger") is None else names.index(c["finger"]), link=c.get("link", 0))
                for c in doc["contacts"]]
    direct = Grasp.from_geometry(contacts, fingers, np.asarray(doc["object"]["origin"]))
    served = grasp_of(doc)
    np.testing.assert_allclose(direct.W, served.W, atol=1e-14)
    np.testing.assert_allclose(direct.J, served.J, atol=1e-14)
    assert abs(direct.length_scale - served.length_scale) <= 1e-12 * served.length_scale

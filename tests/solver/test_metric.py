"""The metric of the complements: the paper's Euclidean definition by default, the compliance metric with stiffness.

Independent truth: a plain-numpy statement of DESIGN.md's definitions (SVD null spaces, Euclidean or C-weighted
complements, the oblique split by solving [B_p1 B_p2 B_h1 B_h2] c = f), origin independence, rigid motions.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from graspforce.solver import analyze
from graspforce.solver.metric import Metric
from tests.helpers import analysis_of, grasp_of, random_rotation, same_span, transform_document
from tests.random_grasps import MODELS, random_document

seeds = st.integers(min_value=0, max_value=2**32 - 1)
SETTINGS = settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
NAMES = ("active", "passive", "controllable_internal", "uncontrollable_internal")


def _null(M: np.ndarray, dim: int) -> np.ndarray:
    """Orthonormal basis of the ``dim``-dimensional (numerical) null space of M: its last right singular vectors."""
    n = M.shape[1]
    if dim == 0:
        return np.zeros((n, 0))
    _, _, vt = np.linalg.svd(M, full_matrices=True)
    return vt[n - dim:].T


def _c_complement(big: np.ndarray, small: np.ndarray, C: np.ndarray, dim: int) -> np.ndarray:
    """{x in span(big) : small^T C x = 0}, of dimension ``dim``."""
    if dim == 0:
        return np.zeros((big.shape[0], 0))
    coefficients = _null(small.T @ (C[:, None] * big), dim) if small.shape[1] else np.eye(big.shape[1])
    return big @ coefficients


def reference_subspaces(W: np.ndarray, J: np.ndarray, dims: dict[str, int], C: np.ndarray | None = None) -> dict:
    """DESIGN.md's definitions in plain numpy, for the dimensions the analysis found."""
    n = W.shape[1]
    C = np.ones(n) if C is None else C
    h1, h2, p1, p2 = (dims[k] for k in ("controllable_internal", "uncontrollable_internal", "active", "passive"))
    null_w = _null(W, h1 + h2)
    null_jt = _null(J.T, p2 + h2) if J.size else np.eye(n)
    gamma_h2 = _null(np.vstack((W, J.T)), h2)
    gamma_h1 = _c_complement(null_w, gamma_h2, C, h1)
    gamma_p2 = _c_complement(null_jt, gamma_h2, C, p2)
    both = np.hstack((null_w, null_jt))
    gamma_p1 = _null(both.T * C[None, :], p1)  # C-orthogonal to N(W) + N(J^T)
    return {"active": gamma_p1, "passive": gamma_p2, "controllable_internal": gamma_h1, "uncontrollable_internal": gamma_h2}


def reference_split(bases: dict, f: np.ndarray) -> dict:
    B = np.hstack([bases[k] for k in NAMES])
    c = np.linalg.solve(B, f)
    out, start = {}, 0
    for k in NAMES:
        d = bases[k].shape[1]
        out[k] = bases[k] @ c[start:start + d]
        start += d
    return out


def _check_against_reference(a, C=None, rng=None):
    ref = reference_subspaces(a.grasp.W, a.grasp.J, a.dims, C)
    for name in NAMES:
        assert same_span(a.bases[name], ref[name], tol=1e-6), name
    rng = rng or np.random.default_rng(1)
    f = rng.standard_normal(a.n)
    split = a.split(f).as_dict()
    expected = reference_split(ref, f)
    for name in NAMES:
        np.testing.assert_allclose(split[name], expected[name], atol=1e-7 * max(1.0, np.linalg.norm(f)), err_msg=name)


@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
def test_paper_grasps_follow_the_euclidean_definition(name):
    a = analysis_of(PAPER_GRASPS[name]())
    assert a.metric.kind == "euclidean"
    _check_against_reference(a)


@SETTINGS
@given(seeds)
def test_random_grasps_follow_the_euclidean_definition(seed):
    """Random hands with soft, line and plane contacts (moments in f), regular and exactly singular."""
    rng = np.random.default_rng(seed)
    a = analysis_of(random_document(rng, models=("soft_finger", "line", "plane", "point_friction")))
    _check_against_reference(a, rng=rng)


@SETTINGS
@given(seeds)
def test_random_grasps_follow_the_compliance_definition(seed):
    rng = np.random.default_rng(seed)
    grasp = grasp_of(random_document(rng))
    stiffness = np.exp(rng.uniform(np.log(1e2), np.log(1e5), grasp.n))
    a = analyze(grasp, metric=Metric.from_stiffness(stiffness))
    assert a.metric.kind == "compliance"
    _check_against_reference(a, C=1.0 / stiffness, rng=rng)


def _moved_origin(doc: dict, origin: np.ndarray) -> dict:
    """The same scene with wrenches taken about ``origin`` (the wrench re-expressed about the new point)."""
    moved = copy.deepcopy(doc)
    old = np.asarray(doc.get("object", {}).get("origin", [0.0, 0.0, 0.0]), dtype=float)
    moved.setdefault("object", {})["origin"] = list(origin)
    w = np.asarray(doc.get("wrench", [0.0] * 6), dtype=float)
    moved["wrench"] = list(np.concatenate((w[:3], w[3:] + np.cross(old - origin, w[:3]))))
    return moved


@pytest.mark.parametrize("model", MODELS)
def test_origin_does_not_change_subspaces_or_split(model):
    """object.origin is only the point about which wrenches are taken: no subspace and no split may depend on it."""
    rng = np.random.default_rng(7)
    doc = fingertip_grasp(4, models=[model] * 4)
    a = analysis_of(doc)
    f = rng.standard_normal(a.n)
    for origin in ([0.3, -0.2, 0.5], [-2.0, 1.0, 0.1], [1e-3, 0.0, 0.0]):
        b = analysis_of(_moved_origin(doc, np.asarray(origin)))
        assert b.dims == a.dims
        for name in NAMES:
            assert same_span(a.bases[name], b.bases[name], tol=1e-8), (name, origin)
        sa, sb = a.split(f).as_dict(), b.split(f).as_dict()
        for name in NAMES:
            np.testing.assert_allclose(sb[name], sa[name], atol=1e-9, err_msg=f"{name} {origin}")


@SETTINGS
@given(seeds)
def test_origin_independence_on_random_grasps(seed):
    rng = np.random.default_rng(seed)
    doc = random_document(rng)
    a = analysis_of(doc)
    b = analysis_of(_moved_origin(doc, rng.standard_normal(3)))
    assert b.dims == a.dims
    for name in NAMES:
        assert same_span(a.bases[name], b.bases[name], tol=1e-6), name


def test_fig3_origin_independence_and_optimum():
    """The grasp of the issue: Fig. 3 analyzed about [0.3, -0.2, 0.5] has the same subspaces, split and optimum."""
    from graspforce.solver.optimize import optimize
    doc = PAPER_GRASPS["fig3_intermediate"]()
    moved = _moved_origin(doc, np.array([0.3, -0.2, 0.5]))
    a, b = analysis_of(doc), analysis_of(moved)
    sa, sb = optimize(a, doc["wrench"]), optimize(b, moved["wrench"])
    assert sa.status.value == sb.status.value == "optimal"
    # the same problem: equal optima to the interior-point tolerance (the min-torque objective is flat along the
    # line contacts' friction boundary, so the forces agree less tightly than the objective)
    assert abs(sb.objective_value - sa.objective_value) <= 1e-6 * sa.objective_value
    np.testing.assert_allclose(sb.f, sa.f, atol=1e-4 * np.abs(sa.f).max())
    np.testing.assert_allclose(sb.tau, sa.tau, atol=1e-4 * np.abs(sa.tau).max())


@SETTINGS
@given(seeds)
def test_rigid_motion_rotates_subspaces_exactly(seed):
    """Contact-frame components do not change under a rigid motion of the whole scene: the same sets, also with
    stiffness (the compliance metric is per component)."""
    rng = np.random.default_rng(seed)
    doc = random_document(rng)
    grasp = grasp_of(doc)
    k = np.exp(rng.uniform(0.0, 8.0, grasp.n))
    moved = grasp_of(transform_document(doc, random_rotation(rng), rng.standard_normal(3)))
    for metric in (None, Metric.from_stiffness(k)):
        a, b = analyze(grasp, metric=metric), analyze(moved, metric=metric)
        assert a.dims == b.dims
        for name in NAMES:
            assert same_span(a.bases[name], b.bases[name], tol=1e-6), name


@SETTINGS
@given(seeds)
def test_uncontrollable_internal_is_c_orthogonal_to_the_rest(seed):
    rng = np.random.default_rng(seed)
    grasp = grasp_of(random_document(rng))
    stiffness = np.exp(rng.uniform(0.0, 10.0, grasp.n))
    a = analyze(grasp, metric=Metric.from_stiffness(stiffness))
    C = 1.0 / stiffness
    h2 = a.bases["uncontrollable_internal"]
    for name in ("active", "passive", "controllable_internal"):
        B = a.bases[name]
        if B.shape[1] and h2.shape[1]:
            gram = h2.T @ (C[:, None] * B)
            scale = np.sqrt(np.abs(np.diag(h2.T @ (C[:, None] * h2))).max() * np.abs(np.diag(B.T @ (C[:, None] * B))).max())
            assert np.abs(gram).max() <= 1e-8 * scale, name
    # and the active forces are C-orthogonal to every internal and every passive force
    p1 = a.bases["active"]
    for name in ("passive", "controllable_internal", "uncontrollable_internal"):
        B = a.bases[name]
        if p1.shape[1] and B.shape[1]:
            assert np.abs(p1.T @ (C[:, None] * B)).max() <= 1e-8 * C.max(), name


@SETTINGS
@given(seeds)
def test_uniform_stiffness_gives_the_default_subspaces(seed):
    rng = np.random.default_rng(seed)
    grasp = grasp_of(random_document(rng))
    default = analyze(grasp)
    uniform = analyze(grasp, metric=Metric.from_stiffness(np.full(grasp.n, float(rng.uniform(1.0, 1e6)))))
    assert uniform.dims == default.dims
    for name in NAMES:
        assert same_span(default.bases[name], uniform.bases[name], tol=1e-7), name
    f = rng.standard_normal(grasp.n)
    for name, v in uniform.split(f).as_dict().items():
        np.testing.assert_allclose(v, default.split(f).as_dict()[name], atol=1e-8 * np.linalg.norm(f))


def _statically_indeterminate_grasp() -> dict:
    """Fig. 4 with a second palm contact: dim Gamma_h2 > 0, so Gamma_h1 and Gamma_p2 are true complements."""
    doc = PAPER_GRASPS["fig4_power"]()
    doc["contacts"].append({"name": "palm2", "model": "point_friction", "position": [0.021213, -0.021213, 0.0],
                            "normal": [-1.0, 1.0, 0.0], "mu": 0.5})
    return doc


def test_stiffness_changes_the_complements_but_not_the_null_spaces():
    """A non-uniform stiffness is a different metric: the complements move, N(W), N(J^T), Gamma_h2 do not."""
    grasp = grasp_of(_statically_indeterminate_grasp())
    k = np.linspace(1e2, 1e4, grasp.n)
    a, b = analyze(grasp), analyze(grasp, metric=Metric.from_stiffness(k))
    assert a.dims == b.dims and a.dims["uncontrollable_internal"] > 0
    for names in (("controllable_internal", "uncontrollable_internal"), ("passive", "uncontrollable_internal"),
                  ("uncontrollable_internal",)):
        assert same_span(np.hstack([a.bases[x] for x in names]), np.hstack([b.bases[x] for x in names]), tol=1e-7)
    assert not same_span(a.bases["controllable_internal"], b.bases["controllable_internal"], tol=1e-3)
    assert not same_span(a.bases["passive"], b.bases["passive"], tol=1e-3)
    _check_against_reference(b, C=1.0 / k)

"""The fast request path against plain statements of the same definitions.

Frames on Python floats against a vectorized numpy statement; the shared grasp structure against fresh builds;
world contact forces from W's columns against each contact's own axes; the vectorized KKT cone residual against
a per-cone loop; the flat-walk CSC conversion against scipy.sparse; the grouped null space of J~ against one SVD per
finger block.
"""

from __future__ import annotations

import copy
import subprocess
import sys
import warnings

import numpy as np
import pytest

from graspforce.schemas.documents import solution_document
from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from graspforce.solver import analyze
from graspforce.solver.components import component_labels
from graspforce.solver import finger_blocks as blocks_module
from graspforce.solver.contacts import MIN_VECTOR_NORM, ContactModel, contact_frames
from graspforce.solver.errors import InvalidGraspError
from graspforce.solver.optimize import optimize
from graspforce.solver.conic import certificate
from graspforce.solver.optimize.problem import ForceProblem, Objective, OptimizeOptions
from graspforce.solver.optimize.standard_form import build_conic_form
from graspforce.solver.structure import contact_structure
from tests.helpers import assert_close, grasp_of

MODELS = ["point_frictionless", "point_friction", "soft_finger", "line", "plane"]


def _bitwise_equal(a: np.ndarray, b: np.ndarray) -> bool:
    """Same shape, same values, same signs of zero (NaN never occurs in these arrays)."""
    return a.shape == b.shape and np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


def numpy_frames(normals: np.ndarray, directions: np.ndarray, has_direction: np.ndarray) -> np.ndarray:
    """The frame definition written with numpy over all contacts: n = normal/|normal|, t1 = the direction (or the
    world axis least aligned with n) projected on the tangent plane and normalized, t2 = n x t1."""
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    d = directions.copy()
    weakest = np.argmin(np.abs(n), axis=1)
    for i in np.flatnonzero(~has_direction):
        d[i] = 0.0
        d[i, weakest[i]] = 1.0
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    p = d - np.sum(d * n, axis=1, keepdims=True) * n
    t1 = p / np.linalg.norm(p, axis=1, keepdims=True)
    return np.stack((n, t1, np.cross(n, t1)), axis=1)


def test_frames_match_the_vectorized_definition():
    rng = np.random.default_rng(3)
    for _ in range(50):
        k = int(rng.integers(1, 40))
        normals = rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-3, 3, size=(k, 1))
        directions = rng.normal(size=(k, 3))
        has = rng.random(k) < 0.5
        frames = contact_frames(normals, directions, has)
        assert_close(frames, numpy_frames(normals, directions, has), rtol=1e-13, atol=1e-13)
        assert_close(np.einsum("kij,klj->kil", frames, frames), np.broadcast_to(np.eye(3), (k, 3, 3)), atol=1e-13)
        assert np.all(np.linalg.det(frames) > 0.999999)


def test_frames_default_axis_and_errors_name_the_contact():
    # n along z: x is the first least-aligned axis, so t1 = x and t2 = z x x = y
    frame = contact_frames(np.array([[0.0, 0.0, 2.0]]), np.zeros((1, 3)), np.array([False]))[0]
    assert_close(frame, [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=0)
    with pytest.raises(InvalidGraspError) as bad_normal:
        contact_frames(np.array([[1.0, 0, 0], [0, 0, MIN_VECTOR_NORM / 10]]), np.zeros((2, 3)), np.zeros(2, bool))
    assert bad_normal.value.field == "contacts[1].normal"
    with pytest.raises(InvalidGraspError) as parallel:
        contact_frames(np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.array([[0, 1.0, 0], [0, 3.0, 0]]), np.ones(2, bool))
    assert parallel.value.field == "contacts[1].direction"
    with pytest.raises(InvalidGraspError) as nan_normal:  # every normal is checked before any direction
        contact_frames(np.array([[1.0, 0, 0], [np.nan, 0, 0]]), np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.ones(2, bool))
    assert nan_normal.value.field == "contacts[1].normal"


def _mixed(k: int, seed: int, mu: float = 0.8) -> dict:
    rng = np.random.default_rng(seed)
    return fingertip_grasp(k, mu=mu, models=[MODELS[i] for i in rng.integers(0, 5, size=k)],
                           wrench=list(rng.normal(size=6) * [1, 1, 1, 0.01, 0.01, 0.01]))


def test_structure_is_shared_read_only_and_keyed_by_every_parameter():
    a, b = grasp_of(_mixed(6, 1)), grasp_of(_mixed(6, 1))
    assert a.structure is b.structure  # the second grasp of a structure builds nothing
    for array in (a.moment_mask, a.friction.soc_rows, a.friction.soc_scale, a.structure.component_contact):
        with pytest.raises(ValueError):
            array[...] = 0
    other_mu = grasp_of(_mixed(6, 1, mu=0.3))
    assert other_mu.structure is not a.structure
    assert not np.allclose(other_mu.friction.soc_scale, a.friction.soc_scale)


def test_answers_do_not_depend_on_what_the_cache_holds():
    """Solve a grasp after others of other structures (cached), then again with every cache cleared."""
    docs = [_mixed(k, seed) for k, seed in ((4, 2), (5, 3), (4, 2))] + [PAPER_GRASPS["fig4_power"]()]
    warm = [optimize(analyze(grasp_of(d)), np.array(d["wrench"])) for d in docs]
    for doc, solution in zip(docs, warm):
        contact_structure.cache_clear()
        cold = optimize(analyze(grasp_of(doc)), np.array(doc["wrench"]))
        assert cold.status is solution.status
        assert np.array_equal(cold.f, solution.f)


@pytest.mark.parametrize("seed", range(6))
def test_world_forces_match_each_contacts_axes(seed):
    doc = _mixed(5, 10 + seed)
    doc["wrench"] = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
    analysis = analyze(grasp_of(doc))
    solution = optimize(analysis, np.array(doc["wrench"]))
    f = np.random.default_rng(seed).normal(size=analysis.n)  # any force: the document maps it the same way
    solution.f = f
    solution.margins = np.zeros(len(analysis.grasp.contact_slices))
    document = solution_document(analysis, solution, include_bases=False, warnings=[])
    for c, s, entry in zip(analysis.grasp.contacts, analysis.grasp.contact_slices, document["contacts"]):
        forces, moments = c.component_axes()
        k = forces.shape[0]
        assert_close(entry["force_world"], forces.T @ f[s.start:s.start + k], rtol=1e-12, atol=1e-14)
        expected_moment = moments.T @ f[s.start + k:s.stop] if moments.size else np.zeros(3)
        assert_close(entry["moment_world"], expected_moment, rtol=1e-12, atol=1e-14)
        assert_close(entry["force"], f[s.start:s.stop], atol=0)
        assert entry["frame"] == {"n": c.normal.tolist(), "t1": c.t1.tolist(), "t2": c.t2.tolist()}


def loop_cone_residual(form, s: np.ndarray, z: np.ndarray) -> float:
    """The cone part of the certificate, one cone at a time."""
    worst, start = 0.0, 0
    for kind, dim in form.cones:
        zs, ss = z[start:start + dim], s[start:start + dim]
        if kind == "nonneg":
            worst = max(worst, -zs.min(), -ss.min())
        elif kind == "soc":
            worst = max(worst, np.linalg.norm(zs[1:]) - zs[0], np.linalg.norm(ss[1:]) - ss[0])
        else:
            worst = max(worst, np.abs(ss).max())
        start += dim
    return worst / max(1.0, np.abs(z).max(), np.abs(s).max())


@pytest.mark.parametrize("formulation", ["reduced", "full"])
def test_certificate_cone_residual_matches_a_per_cone_loop(formulation):
    doc = _mixed(4, 21)
    analysis = analyze(grasp_of(doc))
    options = OptimizeOptions(min_normal_force=0.1, max_normal_force=30.0)
    form = build_conic_form(ForceProblem.build(analysis, np.array(doc["wrench"]), options), formulation)
    rng = np.random.default_rng(5)
    rows = form.b.size
    for _ in range(20):
        x, s, z = rng.normal(size=form.q.size), rng.normal(size=rows), rng.normal(size=rows)
        residuals, _ = certificate(form, x, s, z)
        assert residuals["cone_residual"] == pytest.approx(loop_cone_residual(form, s, z), rel=1e-12, abs=1e-15)
        dense = form.A.to_scipy().toarray()
        primal = np.abs(dense @ x + s - form.b).max() / max(1.0, np.abs(form.b).max(), np.abs(dense @ x).max())
        assert residuals["primal_residual"] == pytest.approx(primal, rel=1e-9)


def test_the_fast_path_keeps_a_copy_safe_grasp():
    """Grasps built from the cached structure do not share mutable state: changing one's W changes no other."""
    doc = copy.deepcopy(PAPER_GRASPS["fig2_dexterous"]())
    a, b = grasp_of(doc), grasp_of(doc)
    a.W[0, 0] += 1.0
    assert a.W[0, 0] != b.W[0, 0]


def _components_by_search(J: np.ndarray) -> set[tuple[tuple[int, ...], tuple[int, ...]]]:
    """Connected components of J's bipartite row/column graph by a plain breadth-first search (rows with no
    non-zero entry belong to no block)."""
    n, m = J.shape
    unseen_cols = set(range(m))
    out = set()
    while unseen_cols:
        frontier_cols, rows, cols = {unseen_cols.pop()}, set(), set()
        while frontier_cols:
            cols |= frontier_cols
            new_rows = {r for c in frontier_cols for r in range(n) if J[r, c] != 0} - rows
            rows |= new_rows
            frontier_cols = {c for r in new_rows for c in range(m) if J[r, c] != 0} - cols
        unseen_cols -= cols
        out.add((tuple(sorted(rows)), tuple(sorted(cols))))
    return out


def test_component_labels_number_components_as_scipy_does():
    """The union-find that finds J's blocks numbers components as scipy.sparse.csgraph does (in the order of their
    lowest node), so the blocks, and with them Z_J's columns, come in the order they did with scipy's search."""
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    rng = np.random.default_rng(11)
    for trial in range(300):
        n, m = int(rng.integers(1, 40)), int(rng.integers(1, 40))
        rows, cols = np.nonzero(rng.random((n, m)) < rng.uniform(0.0, 0.3))
        graph = sparse.coo_matrix((np.ones(rows.size), (rows, n + cols)), shape=(n + m, n + m))
        count, expected = connected_components(graph, directed=False)
        got = component_labels(n + m, rows, n + cols)
        assert got.tolist() == expected.tolist() and int(got.max()) + 1 == count


def test_the_request_path_does_not_import_scipy_for_large_grasps():
    """Blocks of a 20-fingertip grasp are found without scipy (its import costs a worker 0.2 s)."""
    code = ("import sys, orjson; from graspforce.schemas.examples import fingertip_grasp; "
            "from graspforce.app.datasets import AnswerShape, run_chunk; "
            "lines = [orjson.dumps(fingertip_grasp(20))] * 3; "
            "out = run_chunk('optimize', 0, lines, False, AnswerShape(include_bases=False)); "
            "print('scipy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_the_gram_of_j_block_by_block_is_j_j_transposed_and_a_stacks_is_each_matrixs_own():
    """finger_blocks.gram against numpy's product J @ J.T on random block patterns (free rows, fingers without
    contacts, blocks of many joints: sums of more than eight terms), and a stack's blocks taken together matrix by
    matrix, bit for bit."""
    rng = np.random.default_rng(12)
    for trial in range(60):
        n, m = int(rng.integers(1, 40)), int(rng.integers(1, 40))
        pattern = rng.random((n, m)) < rng.uniform(0.02, 0.4)
        stack = rng.normal(size=(3, n, m)) * pattern
        layout = blocks_module.jacobian_blocks(stack[0])
        stacked = np.zeros((3, n, n))
        for (r, _), _, rows, cols in layout.groups:  # the blocks of the whole stack at once, as form_stack takes them
            if r:
                stacked[:, rows[:, :, None], rows[:, None, :]] = blocks_module.gram_blocks(
                    stack[:, rows[:, :, None], cols[:, None, :]])
        for J, together in zip(stack, stacked, strict=True):
            G = blocks_module.gram(J, layout)
            assert np.allclose(G, J @ J.T, rtol=1e-14, atol=1e-14 * max(np.abs(J).max(), 1.0) ** 2)
            assert np.array_equal(G, G.T) and np.array_equal(together, G)
            assert not np.any(G[~(pattern.astype(int) @ pattern.T.astype(int) > 0)])  # rows sharing no joint: 0


def test_jacobian_blocks_are_the_patterns_components_and_cached_per_pattern():
    rng = np.random.default_rng(4)
    for trial in range(20):
        n, m = int(rng.integers(1, 30)), int(rng.integers(1, 30))
        J = rng.normal(size=(n, m)) * (rng.random((n, m)) < rng.uniform(0.02, 0.3))
        blocks_module._blocks_of_pattern.cache_clear()
        layout = blocks_module.jacobian_blocks(J)
        blocks = layout.blocks
        assert {(tuple(r.tolist()), tuple(c.tolist())) for r, c in blocks} == _components_by_search(J)
        assert all(not r.flags.writeable and not c.flags.writeable for r, c in blocks)
        assert layout.free_rows.tolist() == [r for r in range(n) if not J[r].any()]
        for (r, c), indices, rows, cols in layout.groups:  # each group: its blocks' own index arrays
            assert rows.shape == (len(indices), r) and cols.shape == (len(indices), c)
            for k, i in enumerate(indices):
                assert np.array_equal(rows[k], blocks[i][0]) and np.array_equal(cols[k], blocks[i][1])
        assert sorted(i for group in layout.groups for i in group[1]) == list(range(len(blocks)))
        scaled = J * rng.uniform(0.5, 2.0, size=(n, m))  # same pattern, other values: the cached layout
        assert blocks_module.jacobian_blocks(scaled) is layout
        if J.any():  # another pattern of the same shape: its own layout
            other = J.copy()
            other[np.argwhere(J != 0)[0][0], :] = 0.0
            assert blocks_module.jacobian_blocks(other) is not layout


def _per_cone_corner_rows(grasp):
    """The corner cones of the lifted contacts stated one cone at a time, as -(s * G) x with G the selection of
    that cone's variables (the statement the one-block version must reproduce, signed zeros included)."""
    from graspforce.solver.conic import friction_rows

    def add(rows, layout, g0, margin_column, min_margin):
        g = g0
        for index in layout.lifted:
            for cone in grasp.contact_slices[index].friction.cones:
                G = np.zeros((cone.dim, rows.nx))
                G[:, g:g + cone.dim] = np.eye(cone.dim)
                scale = cone.soc_scale()
                A, b, c = -(scale[:, None] * G), scale * np.zeros(cone.dim), cone.margin_scale()
                if margin_column is not None:
                    A[0, margin_column] += c
                elif min_margin > 0.0:
                    b[0] -= c * min_margin
                rows.add("soc", A, b, [("friction", index)] + [None] * (cone.dim - 1),
                         np.concatenate(([c], np.zeros(cone.dim - 1))))
                g += cone.dim

    return friction_rows, add


@pytest.mark.parametrize("seed", [3, 8, 13])
def test_corner_cones_in_one_block_are_the_per_cone_rows(monkeypatch, seed):
    rng = np.random.default_rng(seed)
    doc = fingertip_grasp(4, models=[["line", "plane", "point_friction", "soft_finger"][i] for i in rng.permutation(4)],
                          wrench=[0.1, -0.2, -1.0, 0.01, 0.0, 0.02])
    grasp = grasp_of(doc)
    analysis = analyze(grasp)
    assert grasp.friction.lifted
    module, reference = _per_cone_corner_rows(grasp)
    for options in (OptimizeOptions(), OptimizeOptions(min_friction_margin=0.05),
                    OptimizeOptions(objective=Objective.MAX_MARGIN, max_normal_force=20.0)):
        problem = ForceProblem.build(analysis, np.array(doc["wrench"]), options)
        for formulation in ("reduced", "full"):
            for labelled in (False, True):
                new = build_conic_form(problem, formulation, labelled=labelled)
                with monkeypatch.context() as patch:
                    patch.setattr(module, "_add_corner_cones", reference)
                    old = build_conic_form(problem, formulation, labelled=labelled)
                assert new.cones == old.cones and new.row_labels == old.row_labels
                assert _bitwise_equal(new.b, old.b)
                assert _bitwise_equal(new.A.to_scipy().toarray(), old.A.to_scipy().toarray())
                if formulation == "reduced":
                    assert _bitwise_equal(new.A_dense, old.A_dense)
                if labelled:
                    assert _bitwise_equal(new.relax_coef, old.relax_coef)


def _per_cone_rows(rows, grasp, G, g_offset, *, margin_column=None, min_margin=0.0, pyramid_edges=None):
    """add_cone_rows's exact cones stated one cone at a time over g = G x + g_offset (the statement its two blocks must
    reproduce): a one-row cone -G_c x <= g_c - m0, a round cone -(s * G_c) x + s_c = s * g_c with c m0 or c t on its
    first row."""
    assert pyramid_edges is None
    offset = 0
    for index, s in enumerate(grasp.contact_slices):
        for cone in s.friction.cones:
            Gc, hc = G[offset:offset + cone.dim], g_offset[offset:offset + cone.dim]
            offset += cone.dim
            if cone.dim == 1:
                A = -Gc.copy()
                if margin_column is not None:
                    A[:, margin_column] += 1.0
                rows.add("nonneg", A, hc - (0.0 if margin_column is not None else min_margin), [("friction", index)],
                         np.ones(1))
                continue
            scale, c = cone.soc_scale(), cone.margin_scale()
            A, b = -(scale[:, None] * Gc), scale * hc
            if margin_column is not None:
                A[0, margin_column] += c
            elif min_margin > 0.0:
                b[0] -= c * min_margin
            rows.add_socs(A, b, (cone.dim,), [("friction", index)] + [None] * (cone.dim - 1),
                          np.concatenate(([c], np.zeros(cone.dim - 1))))


@pytest.mark.parametrize("seed", [2, 5, 11])
def test_cone_rows_in_two_blocks_are_the_per_cone_rows(monkeypatch, seed):
    from graspforce.solver.optimize import standard_form

    rng = np.random.default_rng(seed)
    models = ["line", "plane", "point_friction", "soft_finger", "point_frictionless", "soft_rolling"]
    # a lifted contact (the reduced form then states the cones on g) and a one-row cone, then any models
    chosen = ["line", "point_frictionless"] + [models[i] for i in rng.integers(0, len(models), 5)]
    doc = fingertip_grasp(7, models=list(rng.permutation(chosen)), wrench=[0.1, -0.2, -1.0, 0.01, 0.0, 0.02])
    grasp = grasp_of(doc)
    analysis = analyze(grasp)
    for options in (OptimizeOptions(), OptimizeOptions(min_friction_margin=0.05),
                    OptimizeOptions(objective=Objective.MAX_MARGIN, max_normal_force=20.0)):
        problem = ForceProblem.build(analysis, np.array(doc["wrench"]), options)
        for labelled in (False, True):
            new = build_conic_form(problem, "reduced", labelled=labelled)
            with monkeypatch.context() as patch:
                patch.setattr(standard_form, "add_cone_rows", _per_cone_rows)
                old = build_conic_form(problem, "reduced", labelled=labelled)
            assert new.cones == old.cones and new.row_labels == old.row_labels
            assert _bitwise_equal(new.b, old.b) and _bitwise_equal(new.A_dense, old.A_dense)
            if labelled:
                assert _bitwise_equal(new.relax_coef, old.relax_coef)


def test_a_certificate_with_a_nan_dual_or_slack_fails():
    """NaN compares false with everything: a NaN residual must fail the certificate, not pass it."""
    doc = PAPER_GRASPS["fig2_dexterous"]()
    analysis = analyze(grasp_of(doc))
    form = build_conic_form(ForceProblem.build(analysis, np.array(doc["wrench"]), OptimizeOptions()))
    from graspforce.solver.conic import solve_conic as solve_conic_result

    result = solve_conic_result(form, 1.0)
    _, failure = certificate(form, result.x, result.s, result.z)
    assert failure == ""
    for name in ("s", "z"):
        vectors = {"s": result.s.copy(), "z": result.z.copy()}
        vectors[name][0] = np.nan
        _, failure = certificate(form, result.x, vectors["s"], vectors["z"])
        assert failure, name


@pytest.mark.parametrize("entry", [1e160, 1e300, np.inf, -np.inf])
@pytest.mark.parametrize("name", ["s", "z"])
def test_a_certificate_with_a_diverged_dual_or_slack_fails_without_overflow(name, entry):
    """An unfinished solve can return duals of 1e160 and more: squaring them overflowed (a RuntimeWarning, which the
    test configuration makes an error and a server logs); such an iterate fails the certificate, quietly."""
    doc = PAPER_GRASPS["fig3_intermediate"]()
    analysis = analyze(grasp_of(doc))
    form = build_conic_form(ForceProblem.build(analysis, np.array(doc["wrench"]), OptimizeOptions()))
    from graspforce.solver.conic import solve_conic as solve_conic_result

    result = solve_conic_result(form, 1.0)
    vectors = {"s": result.s.copy(), "z": result.z.copy()}
    vectors[name][-1] = entry
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        residuals, failure = certificate(form, result.x, vectors["s"], vectors["z"])
    assert "diverged" in failure and residuals["cone_residual"] == np.inf


@pytest.mark.parametrize("shape", [(156, 150), (150, 150), (9, 3), (1, 7), (7, 1), (0, 4), (4, 0)])
def test_dense_to_csc_is_scipys_csc_of_the_non_zeros(shape):
    """The flat-walk CSC against scipy.sparse's own conversion, whole matrix and upper triangle (Clarabel's P)."""
    from scipy import sparse

    from graspforce.solver.conic.csc import dense_to_csc

    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    M = rng.normal(size=shape) * (rng.random(shape) < 0.2)
    M[rng.random(shape) < 0.05] = -0.0  # a negative zero is a zero: not stored
    for upper in (False, True):
        expected = sparse.csc_matrix(np.triu(M) if upper else M)
        expected.eliminate_zeros()
        expected.sort_indices()
        got = dense_to_csc(M, upper_triangle=upper)
        assert got.shape == shape
        assert np.array_equal(got.indptr, expected.indptr) and got.indptr.dtype == np.int64
        assert np.array_equal(got.indices, expected.indices) and got.indices.dtype == np.int64
        assert _bitwise_equal(got.data, expected.data) and got.data.dtype == float
        assert_close(got.to_scipy().toarray(), np.triu(M) if upper else M, rtol=0, atol=0)


def _block_null_space_reference(J: np.ndarray, layout, threshold: float) -> np.ndarray:
    """Z_J block after block, one SVD each, as the definition reads: each block's left singular vectors past its
    rank on its rows, blocks in order, then a unit column per free row."""
    columns = []
    n = J.shape[0]
    for rows, cols in layout.blocks:
        U, s, _ = np.linalg.svd(J[np.ix_(rows, cols)], full_matrices=True) if cols.size else (np.eye(rows.size), np.zeros(0), None)
        k = int(np.count_nonzero(s > threshold))
        for j in range(k, rows.size):
            column = np.zeros(n)
            column[rows] = U[:, j]
            columns.append(column)
    for row in layout.free_rows:
        column = np.zeros(n)
        column[row] = 1.0
        columns.append(column)
    return np.array(columns).T.reshape(n, len(columns))


@pytest.mark.parametrize("seed", range(6))
def test_block_null_space_is_the_per_block_definition(seed):
    """The grouped null space of J~ (one assignment per group of equal-rank blocks) against one SVD per block, bit
    for bit: blocks of one shape with different ranks (a singular finger among regular ones), rows with more rows
    than columns, free rows (palm contacts), and the blocks' order kept."""
    import graspforce.solver.subspaces as sub

    rng = np.random.default_rng(seed)
    shapes = [(3, 3)] * 4 + [(6, 3)] * 2 + [(4, 2)] + [(3, 4)] * 2
    rng.shuffle(shapes)
    n = sum(r for r, _ in shapes) + 3  # three free rows
    m = sum(c for _, c in shapes)
    J = np.zeros((n, m))
    row_order, col_order = rng.permutation(n), rng.permutation(m)
    r0 = c0 = 0
    for b, (r, c) in enumerate(shapes):
        block = rng.normal(size=(r, c))
        if b % 3 == 0:  # a rank drop inside a group of one shape
            block[:, -1] = block[:, 0] * 2.0
        J[np.ix_(row_order[r0:r0 + r], col_order[c0:c0 + c])] = block
        r0, c0 = r0 + r, c0 + c
    layout = blocks_module.jacobian_blocks(J)
    threshold = 1e-9 * float(np.abs(J).max())
    got, rank = sub._block_null_space(n, sub._block_svds(J, layout), layout.free_rows, threshold)
    expected = _block_null_space_reference(J, layout, threshold)
    assert rank == n - expected.shape[1]
    assert got.shape == expected.shape and _bitwise_equal(got, expected)
    assert np.linalg.norm(J.T @ got) < 1e-12 * np.linalg.norm(J)


def test_normal_check_loop_is_the_vectorized_pass_to_the_last_bit(monkeypatch):
    """The distances and inward components behind normal_points_away, per contact on floats and in one numpy pass."""
    import graspforce.solver.checks as checks

    rng = np.random.default_rng(23)
    for _ in range(200):
        k = int(rng.integers(1, 30))
        positions = rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-3, 1, size=(k, 1))
        frames = contact_frames(rng.normal(size=(k, 3)), rng.normal(size=(k, 3)), rng.random(k) < 0.5)
        origin = rng.normal(size=3) * 0.05
        origin_on_a_contact = rng.random() < 0.2
        if origin_on_a_contact:
            origin = positions[0].copy()
        out = []
        for limit in (10**6, 0):
            monkeypatch.setattr(checks, "LOOP_MAX_CONTACTS", limit)
            out.append(checks._distances_and_inward(origin, positions, frames))
        loop, vectorized = (np.array(v, dtype=float) for v in out)
        assert _bitwise_equal(loop, vectorized)

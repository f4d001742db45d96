"""The compiled KKT kernels (conic._kkt): the Newton steps of the polish against numpy's statement of the same steps
written here (the arrow matrices as dense products, LAPACK's LU), for the compiled LU and for the wide forms' path
(the kernel's systems solved by LAPACK), and the certificate's residuals against a plain statement of the KKT
conditions written here, on answers at the optimum and on points moved off it, outside their cones and diverged."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pytest

from bench.datasets import dataset
from bench.targets import service_forms
from graspforce.schemas.examples import fingertip_grasp
from graspforce.solver.conic import _kkt, certificate, polish, solve_conic
from graspforce.solver.conic.certificate import GAP_FLOOR, certificate_many
from graspforce.solver.conic.polish import certified_answers
from graspforce.solver.linalg import contiguous_stack, solve_squares_unguarded
from tests.solver.test_polish import KINDS, _solved

OBJECTIVES = ("min_torque", "min_force", "max_margin")


@dataclass(frozen=True, eq=False)
class _Arrows:
    """The cones' arrow matrices as entries Arw(v)[rows[k], cols[k]] = v[sources[k]], and the zero cones' rows."""

    rows: np.ndarray
    cols: np.ndarray
    sources: np.ndarray
    zero: np.ndarray


@lru_cache(maxsize=256)
def _arrows(cones: tuple[tuple[str, int], ...]) -> _Arrows:
    entries, zero = [], []
    start = 0
    for kind, dim in cones:
        if kind == "zero":
            zero.extend(range(start, start + dim))
        elif kind == "nonneg" or dim == 1:
            entries.extend((row, row, row) for row in range(start, start + dim))
        else:  # head row (v0, v1'); tail row j: v_j against the head, v0 on the diagonal
            entries.extend((start, k, k) for k in range(start, start + dim))
            for j in range(start + 1, start + dim):
                entries.extend(((j, start, j), (j, j, start)))
        start += dim
    rows, cols, sources = (np.array(v, dtype=np.intp).reshape(-1) for v in zip(*entries)) if entries else \
        (np.zeros(0, np.intp),) * 3
    return _Arrows(rows, cols, sources, np.array(zero, dtype=np.intp))




@dataclass(frozen=True, eq=False)
class _Plan:
    """Where a step writes into the flattened K (n + m, n + m) and the flattened arrow matrix C (m, m) of z, for a
    form of n variables and m rows: Arw(z)'s entries in C (C holds the identity on zero-cone rows), Arw(s)'s in K's
    lower right block with the damping they carry (polish.DUAL_DAMPING on the diagonal), the diagonal entries of that
    block without arrow entries (zero-cone rows, damped once), and the x block's diagonal (the free directions')."""

    arrow_in_C: np.ndarray
    arrow_in_K: np.ndarray
    arrow_damping: np.ndarray  # polish.DUAL_DAMPING on the entries on K's diagonal, else 0
    damped_once: np.ndarray
    zero_identity: np.ndarray
    x_diagonal: np.ndarray


@lru_cache(maxsize=256)
def _plan(arrows: _Arrows, n: int, m: int) -> _Plan:
    size = n + m
    return _Plan(arrow_in_C=arrows.rows * m + arrows.cols,
                 arrow_in_K=(n + arrows.rows) * size + n + arrows.cols,
                 arrow_damping=np.where(arrows.rows == arrows.cols, polish.DUAL_DAMPING, 0.0),
                 damped_once=(n + arrows.zero) * (size + 1),
                 zero_identity=arrows.zero * (m + 1),
                 x_diagonal=np.arange(n) * (size + 1))



def _numpy_polished(forms, results, steps):
    """conic.polish._polished in numpy's own operations: K assembled from the arrow matrices as dense products
    (Arw(z) A a matmul), solved by LAPACK's gesv."""
    first = forms[0]
    count, (m, n) = len(forms), first.A_dense.shape
    free_damping = polish.FREE_DIRECTION_DAMPING if first.free_directions or not first.quadratic else 0.0
    arrows = _arrows(tuple(first.cones))
    plan, sources, zero = _plan(arrows, n, m), arrows.sources, arrows.zero
    A = contiguous_stack([f.A_dense for f in forms])
    minus_A = -A
    # vectors as (count, rows, 1) columns: the products are matmuls of the stack without reshapes around them
    q, b = contiguous_stack([f.q for f in forms])[:, :, None], contiguous_stack([f.b for f in forms])[:, :, None]
    V = contiguous_stack([np.concatenate((r.x, r.z)) for r in results])[:, :, None]  # (x, z)
    P = contiguous_stack([f.P_dense for f in forms])
    K = np.zeros((count, n + m, n + m))
    AT = A.transpose(0, 2, 1)
    K[:, :n, :n], K[:, :n, n:] = P, AT
    flat_K = K.reshape(count, -1)
    if free_damping:  # P singular along directions only inactive cones see
        flat_K[:, plan.x_diagonal] += free_damping
    flat_K[:, plan.damped_once] = polish.DUAL_DAMPING
    arrow_z = np.zeros((count, m, m))  # Arw(z), and the identity on zero-cone rows: C A is then -K's lower left
    flat_C = arrow_z.reshape(count, -1)
    flat_C[:, plan.zero_identity] = 1.0
    # a diverging step (NaN where a system is singular) fails its certificate
    with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):
        for _ in range(steps):
            X, Z = V[:, :n], V[:, n:]
            S = b - np.matmul(A, X)
            flat_C[:, plan.arrow_in_C] = Z[:, sources, 0]
            np.matmul(arrow_z, minus_A, out=K[:, n:, :n])  # -Arw(z) A; on zero-cone rows -A (s_r = 0)
            flat_K[:, plan.arrow_in_K] = S[:, sources, 0] + plan.arrow_damping  # Arw(s) + d I
            # the dual residual, and s o z = Arw(z) s (s_r itself on zero-cone rows, where C is the identity)
            residual = np.concatenate((np.matmul(P, X) + np.matmul(AT, Z) + q, np.matmul(arrow_z, S)), axis=1)
            V = V - solve_squares_unguarded(K, residual)
        X, Z = V[:, :n, 0], V[:, n:, 0]
        S = (b - np.matmul(A, V[:, :n]))[:, :, 0]
        S[:, zero] = 0.0
    return polish._answers(results, X, S, Z)


def _plain_residuals(form, x, s, z) -> dict[str, float]:
    """The certificate's four residuals, from the KKT conditions of min 1/2 x'Px + q'x s.t. Ax + s = b, s in K, each
    relative to the sizes of the terms it sums (conic.certificate's statement, in numpy's own words)."""
    A, P, q, b = form.A.to_scipy().toarray(), form.P_dense, form.q, form.b
    Ax, Px, ATz = A @ x, P @ x, A.T @ z
    primal = np.abs(Ax + s - b).max() / max(1.0, np.abs(b).max(), np.abs(Ax).max())
    dual = np.abs(Px + q + ATz).max() / max(1.0, np.abs(q).max(), np.abs(Px).max(), np.abs(ATz).max())
    p, d = 0.5 * x @ Px + q @ x, -0.5 * x @ Px - b @ z
    gap = abs(p - d) / max(GAP_FLOOR, abs(p), abs(d))
    outside, row = [0.0], 0
    for kind, dim in form.cones:
        for v in (z[row:row + dim], s[row:row + dim]):
            if kind == "zero":
                outside.append(np.abs(s[row:row + dim]).max())
            elif kind == "nonneg" or dim == 1:
                outside.append(-v.min())
            else:
                outside.append(np.linalg.norm(v[1:]) - v[0])
        row += dim
    cone = max(outside) / max(1.0, np.abs(np.concatenate((z, s))).max())
    return {"primal_residual": primal, "dual_residual": dual, "duality_gap": gap, "cone_residual": cone}


#: The compiled kernel's LU (forms up to polish.COMPILED_MAX_WIDTH wide), and the wide forms' paths (every form,
#: with the width set to 0): the system by blocks where its pattern has them (polish.block_plan), and the kernel's
#: systems solved whole by LAPACK (blocks switched off).
PATHS = {"compiled_lu": None, "blocks": 0, "systems_and_lapack": 0}


def _with_path(monkeypatch, path: str) -> None:
    if PATHS[path] is not None:
        monkeypatch.setattr(polish, "COMPILED_MAX_WIDTH", PATHS[path])
    if path == "systems_and_lapack":
        monkeypatch.setattr(polish, "BLOCK_MAX_WIDTH", 0)


def _fingertips_full(objective: str = "min_torque"):
    """20-fingertip grasps: full forms 126 wide (beyond COMPILED_MAX_WIDTH)."""
    docs = [json.loads(line) for line in dataset(lambda: fingertip_grasp(20), 6, seed=9)]
    for doc in docs:
        doc["options"] = {"objective": objective, **({"max_normal_force": 30.0} if objective == "max_margin" else {})}
    forms = service_forms([json.dumps(doc).encode() for doc in docs])
    assert forms[0].formulation == "full" and sum(forms[0].A_dense.shape) > polish.COMPILED_MAX_WIDTH
    return forms, [solve_conic(form, 10.0) for form in forms]


#: Every objective, on the reduced kinds and on the full forms.
CASES = [(kind, objective) for kind in sorted(KINDS) + ["fingertips_full"] for objective in OBJECTIVES]


@pytest.mark.parametrize("path", sorted(PATHS))
@pytest.mark.parametrize(("kind", "objective"), CASES)
def test_the_polish_reaches_numpys_optimum(kind, objective, path, monkeypatch):
    forms, results = _fingertips_full(objective) if kind == "fingertips_full" else _solved(kind, objective)
    _with_path(monkeypatch, path)
    compiled = certified_answers(forms, results)
    monkeypatch.setattr(polish, "_polished", _numpy_polished)
    stacked = certified_answers(forms, results)
    polished = 0
    for form, (mine, (_, failure)), (theirs, (_, their_failure)) in zip(forms, compiled, stacked):
        assert failure == their_failure
        assert mine.message == theirs.message
        if not mine.message.endswith(", polished"):
            continue
        polished += 1
        if form.quadratic:  # strictly convex in the forces f = F x: the forces are unique (x is not along the
            # lifted line-contact variables, which f does not see)
            f, their_f = form.force_map @ mine.x, form.force_map @ theirs.x
            np.testing.assert_allclose(f, their_f, rtol=0, atol=1e-12 * max(1.0, np.abs(their_f).max()))
            if not form.free_directions:  # and so are x and its multipliers
                np.testing.assert_allclose(mine.x, theirs.x, rtol=0, atol=1e-12 * max(1.0, np.abs(theirs.x).max()))
                np.testing.assert_allclose(mine.z, theirs.z, rtol=0, atol=1e-12 * max(1.0, np.abs(theirs.z).max()))
        else:  # max_margin's best margin: the margin is unique, the point that holds it is not
            assert form.q @ mine.x == pytest.approx(form.q @ theirs.x, rel=1e-12, abs=1e-14)
    assert polished >= len(forms) // 2


@pytest.mark.parametrize("path", sorted(PATHS))
@pytest.mark.parametrize("kind", ["fig2", "fingertips_full"])
def test_one_step_is_numpys_step(kind, path, monkeypatch):
    """Far from the optimum, where a step's bits show any difference in the system: one step from Clarabel's answer
    moved by 1e-3 (forms without lifted variables, whose damped directions would amplify rounding)."""
    forms, results = _solved(kind) if kind == "fig2" else _fingertips_full()
    rng = np.random.default_rng(3)
    moved = [type(r)(r.kind, r.x + 1e-3 * rng.standard_normal(r.x.size), r.s, r.z * (1 + 1e-3 * rng.random(r.z.size)),
                     r.iterations, r.solve_time, r.message) for r in results]
    _with_path(monkeypatch, path)
    for mine, theirs, start in zip(polish._polished(forms, moved, 1), _numpy_polished(forms, moved, 1), moved):
        assert np.abs(mine.x - start.x).max() > 1e-6  # the step moved
        np.testing.assert_allclose(mine.x, theirs.x, rtol=0, atol=1e-11)
        np.testing.assert_allclose(mine.z, theirs.z, rtol=0, atol=1e-11)
        np.testing.assert_allclose(mine.s, theirs.s, rtol=0, atol=1e-11)


def _points(forms, results, rng):
    """(x, s, z) at Clarabel's answers, moved off them, pushed outside their cones, and with s off A x."""
    for form, r in zip(forms, results):
        yield r.x, r.s, r.z
        yield r.x + 1e-4 * rng.standard_normal(r.x.size), r.s, r.z
        yield r.x, r.s - 0.1 * np.abs(rng.standard_normal(r.s.size)), r.z - 0.2 * np.abs(rng.standard_normal(r.z.size))
        yield r.x, r.s + 1e-3 * rng.standard_normal(r.s.size), -r.z


@pytest.mark.parametrize("kind", ["fig2", "fig3_lines", "mixed_fingertips", "fingertips_full"])
def test_compiled_certificate_is_the_kkt_conditions(kind):
    rng = np.random.default_rng(7)
    if kind == "fingertips_full":  # the full formulation with a zero cone (the equilibrium rows)
        forms = service_forms([json.dumps(fingertip_grasp(8)).encode()] * 2)
        results = [solve_conic(form, 10.0) for form in forms]
    else:
        forms, results = _solved(kind)
    assert all(form.A_dense is not None for form in forms)
    checked = 0
    for form, result in zip(forms, results):
        for x, s, z in _points([form], [result], rng):
            residuals, failure = certificate(form, x, s, z)
            plain = _plain_residuals(form, x, s, z)
            for name, value in plain.items():
                assert residuals[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name
            assert bool(failure) == (max(plain.values()) > 1e-7)
            checked += 1
    assert checked >= 8
    # a stack gives each form's own residuals, bit for bit
    points = [next(_points([f], [r], rng)) for f, r in zip(forms, results)]
    together = certificate_many(forms, *map(list, zip(*points)))
    assert together == [certificate(f, *p) for f, p in zip(forms, points)]


def test_a_nan_or_a_diverged_answer_fails_its_certificate():
    forms, results = _solved("fig2")
    form, r = forms[0], results[0]
    nan_z = r.z.copy()
    nan_z[1] = np.nan
    residuals, failure = certificate(form, r.x, r.s, nan_z)
    assert failure and not residuals["dual_residual"] <= 1e-7
    residuals, failure = certificate(form, r.x, r.s * 1e200, r.z)
    assert failure.startswith("the dual or slack diverged") and residuals["primal_residual"] == np.inf


def _ball_program():
    """min 1/2 ||x||^2 - 2 x1 over the unit disc, as s = b - A x = (1, x1, x2) in a second-order cone: the
    unconstrained optimum (2, 0) lies outside, so the optimum is x = (1, 0) on the boundary, with s = (1, 1, 0) and,
    from P x + q + A'z = 0 and s o z = 0, the multiplier z = (1, -1, 0)."""
    A = np.array([[0.0, 0.0], [-1.0, 0.0], [0.0, -1.0]])
    P, q, b = np.eye(2), np.array([-2.0, 0.0]), np.array([1.0, 0.0, 0.0])
    cones = tuple(np.array(v, dtype=np.int32) for v in ([_kkt.KIND_SOC], [0], [3]))
    return A, P, q, b, cones


def test_newton_steps_reach_a_hand_solved_optimum():
    A, P, q, b, cones = _ball_program()
    X, Z = np.array([[0.97, 0.02]]), np.array([[0.95, -0.9, 0.03]])
    x, s, z = _kkt.newton_steps(A[None], P[None], q[None], b[None], X, Z, *cones, 8, 0.0, polish.DUAL_DAMPING)
    np.testing.assert_allclose(x[0], [1.0, 0.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(z[0], [1.0, -1.0, 0.0], rtol=0, atol=1e-8)  # the damping moves z by about its size
    np.testing.assert_allclose(s[0], [1.0, 1.0, 0.0], rtol=0, atol=1e-12)
    # its residuals vanish there; off the disc by 0.1 the cone residual is 0.1 over the largest entry of (z, s)
    exact = [np.array([[1.0, 0.0]]), np.array([[1.0, 1.0, 0.0]]), np.array([[1.0, -1.0, 0.0]])]
    terms = _kkt.certificate_terms(A[None], P[None], q[None], b[None], *exact, *cones, GAP_FLOOR)
    assert terms[0].tolist() == [1.0, 0.0, 0.0, 0.0, 0.0]
    outside = [np.array([[1.1, 0.0]]), np.array([[1.0, 1.1, 0.0]]), np.array([[1.0, -1.0, 0.0]])]
    peak, primal, dual, gap, cone = _kkt.certificate_terms(A[None], P[None], q[None], b[None], *outside, *cones,
                                                           GAP_FLOOR)[0]
    assert peak == 1.1 and primal == 0.0 and cone == pytest.approx(0.1, rel=1e-12)
    assert dual == pytest.approx(0.1 / 2.0, rel=1e-12)  # P x + q + A'z = (0.1, 0) over max(1, |q|, |Px|, |A'z|)


def test_an_empty_stack_and_a_singular_system():
    A, P, q, b, cones = _ball_program()
    x, s, z = _kkt.newton_steps(np.zeros((0, 3, 2)), np.zeros((0, 2, 2)), np.zeros((0, 2)), np.zeros((0, 3)),
                                np.zeros((0, 2)), np.zeros((0, 3)), *cones, 2, 0.0, polish.DUAL_DAMPING)
    assert x.shape == (0, 2) and s.shape == (0, 3) and z.shape == (0, 3)
    # A = 0, P = 0, z = 0 and no damping: the system is zero, singular, and the step NaN throughout
    x, s, z = _kkt.newton_steps(np.zeros((1, 3, 2)), np.zeros((1, 2, 2)), q[None], b[None], np.zeros((1, 2)),
                                np.zeros((1, 3)), *cones, 1, 0.0, 0.0)
    assert np.isnan(x).all() and np.isnan(s).all() and np.isnan(z).all()


def test_the_block_plan_of_fingertips_is_a_block_per_contact_and_the_equalities():
    """20 fingertips' full form (min_torque): each contact's three forces and three cone rows are a block (J is block
    diagonal by finger, a cone reads its own contact's forces), and the six equilibrium rows the border; every place
    of the Newton system is in exactly one of them."""
    forms, _ = _fingertips_full()
    A = np.array([f.A_dense for f in forms])
    P = np.array([f.P_dense for f in forms])
    m, n = A.shape[1:]
    block_ptr, block_index, border = polish.block_plan(np.any(A != 0, axis=0), np.any(P != 0, axis=0),
                                                       tuple(forms[0].cones))
    assert np.diff(block_ptr).tolist() == [6] * 20 and border.tolist() == [n + row for row in range(6)]
    assert sorted(block_index.tolist() + border.tolist()) == list(range(n + m))
    for k in range(20):  # forces 3k..3k+2 and the rows of cone k (after the 6 equalities)
        assert sorted(block_index[block_ptr[k]:block_ptr[k + 1]].tolist()) == \
            [3 * k, 3 * k + 1, 3 * k + 2] + [n + 6 + 3 * k + i for i in range(3)]


def test_a_step_whose_blocks_do_not_all_pass_is_solved_whole():
    """With every block refused (a pivot floor above any pivot), each step is the whole system's, solved by the
    compiled LU: newton_steps' answer to the last bit."""
    forms, results = _fingertips_full()
    A, P = contiguous_stack([f.A_dense for f in forms]), contiguous_stack([f.P_dense for f in forms])
    q, b = contiguous_stack([f.q for f in forms]), contiguous_stack([f.b for f in forms])
    X, Z = contiguous_stack([r.x for r in results]), contiguous_stack([r.z for r in results])
    cones = polish.cone_plan(tuple(forms[0].cones))
    plan = polish.block_plan(np.any(A != 0, axis=0), np.any(P != 0, axis=0), tuple(forms[0].cones))
    whole = _kkt.newton_steps(A, P, q, b, X, Z, *cones, 2, 0.0, polish.DUAL_DAMPING)
    refused = _kkt.newton_steps_by_blocks(A, P, q, b, X, Z, *cones, 2, 0.0, polish.DUAL_DAMPING, *plan, 2.0)
    blocks = _kkt.newton_steps_by_blocks(A, P, q, b, X, Z, *cones, 2, 0.0, polish.DUAL_DAMPING, *plan,
                                         polish.BLOCK_PIVOT_RTOL)
    for mine, theirs, by_blocks in zip(refused, whole, blocks):
        assert np.array_equal(mine, theirs)
        np.testing.assert_allclose(by_blocks, theirs, rtol=0, atol=1e-12 * max(1.0, np.abs(theirs).max()))


def _wide_requests(count: int = 24) -> list[dict]:
    """Wide full forms of every kind the polish takes by blocks: 8-20 fingertips of point, soft and frictionless
    contacts, each objective, normal-force bounds, torque limits and pyramids."""
    rng = np.random.default_rng(17)
    docs = []
    for trial in range(count):
        k = int(rng.integers(8, 21))
        models = [str(rng.choice(["point_friction", "soft_finger", "point_frictionless"])) for _ in range(k)]
        doc = fingertip_grasp(k, models=models)
        doc["wrench"] = list(np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.02, 3))))
        options = {"objective": ("min_torque", "min_force", "max_margin")[trial % 3]}
        if options["objective"] == "max_margin" or trial % 4 == 1:
            options["max_normal_force"] = float(rng.uniform(5, 50))
        if trial % 5 == 2:
            options["min_normal_force"] = 0.5
        if trial % 4 == 3:
            options["torque_limits"] = [1.0] * (3 * k)
        if trial % 6 == 5:
            options["friction_cone"] = "pyramid"
        doc["options"] = options
        docs.append(doc)
    return docs


def test_wide_answers_by_blocks_are_the_whole_systems(monkeypatch):
    """Answers of wide forms through the service, by blocks and with the blocks switched off: the same statuses and
    certificates, forces to rounding (the polish converges to the same KKT point either way)."""
    from graspforce.app.config import Settings
    from graspforce.app.services import run_items

    docs = _wide_requests()
    honest, calls = _kkt.newton_steps_by_blocks, []

    def counted(A, *args):
        calls.append(A.shape[0])
        return honest(A, *args)

    monkeypatch.setattr(polish._kkt, "newton_steps_by_blocks", counted)
    by_blocks = run_items("optimize", docs, Settings())
    assert sum(calls) >= len(docs) // 2  # most of them went by blocks
    monkeypatch.setattr(polish, "BLOCK_MAX_WIDTH", 0)
    whole = run_items("optimize", docs, Settings())
    optimal = 0
    for mine, theirs in zip(by_blocks, whole):
        assert mine["ok"] and theirs["ok"]
        a, b = mine["result"], theirs["result"]
        assert a["status"] == b["status"] and a["solver"]["attempts"] == b["solver"]["attempts"]
        if a["contact_forces"] is not None:
            optimal += 1
            f, g = np.asarray(a["contact_forces"]), np.asarray(b["contact_forces"])
            np.testing.assert_allclose(f, g, rtol=0, atol=1e-12 * np.abs(g).max())
    assert optimal >= len(docs) - 2


def test_a_wide_form_is_polished_by_its_own_blocks_in_a_stack_as_alone():
    """A form whose exact zeros split one of its blocks (a variable no cone row reads and P does not couple), in a
    stack of forms without them: its plan is its own pattern's, and every form's step has the bits it has alone
    (identical requests give identical answers, single or batch)."""
    import dataclasses

    forms, results = _fingertips_full()
    A, P = forms[2].A_dense.copy(), forms[2].P_dense.copy()
    cone_rows = [6, 7, 8]  # contact 0's cone, after the six equilibrium rows
    A[cone_rows, 0] = 0.0
    P[0, 1:], P[1:, 0] = 0.0, 0.0
    forms[2] = dataclasses.replace(forms[2], A_dense=A, P_dense=P)
    plans = [polish.block_plan(f.A_dense != 0, f.P_dense != 0, tuple(f.cones)) for f in forms[1:3]]
    assert np.diff(plans[0][0]).tolist() == [6] * 20 and len(np.diff(plans[1][0])) == 21  # split
    assert polish.block_plan(forms[2].A_dense != 0, forms[2].P_dense != 0, tuple(forms[2].cones)) is plans[1]
    together = polish._polished(forms, results, 1)
    for i in range(len(forms)):
        alone, = polish._polished([forms[i]], [results[i]], 1)
        for mine, theirs in ((alone.x, together[i].x), (alone.s, together[i].s), (alone.z, together[i].z)):
            assert np.array_equal(mine, theirs), i

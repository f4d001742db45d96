"""The compiled KKT kernels (conic._kkt): the Newton steps of the polish against numpy's statement of the same steps
(the stacked LAPACK path that wider forms take), and the certificate's residuals against a plain statement of the
KKT conditions written here, on answers at the optimum and on points moved off it, outside their cones and
diverged."""

from __future__ import annotations

import json

import numpy as np
import pytest

from bench.targets import service_forms
from graspforce.solver.conic import certificate, polish
from graspforce.solver.conic.certificate import GAP_FLOOR, certificate_many
from graspforce.solver.conic.polish import certified_answers
from tests.solver.test_polish import KINDS, _lines, _solved

OBJECTIVES = ("min_torque", "min_force", "max_margin")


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


@pytest.mark.parametrize("objective", OBJECTIVES)
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_compiled_newton_steps_reach_numpys_optimum(kind, objective, monkeypatch):
    forms, results = _solved(kind, objective)
    compiled = certified_answers(forms, results)
    monkeypatch.setattr(polish, "COMPILED_MAX_WIDTH", 0)  # every form by numpy's stacked LAPACK steps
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


def test_one_compiled_step_is_numpys_step():
    """Far from the optimum, where a step's bits show any difference in the system: one step from Clarabel's answer
    moved by 1e-3 (Fig. 2's forms: no lifted variables, whose damped directions would amplify rounding)."""
    forms, results = _solved("fig2")
    rng = np.random.default_rng(3)
    moved = [type(r)(r.kind, r.x + 1e-3 * rng.standard_normal(r.x.size), r.s, r.z * (1 + 1e-3 * rng.random(r.z.size)),
                     r.iterations, r.solve_time, r.message) for r in results]
    compiled = polish._polished(forms, moved, 1)
    polish_width, polish.COMPILED_MAX_WIDTH = polish.COMPILED_MAX_WIDTH, 0
    try:
        stacked = polish._polished(forms, moved, 1)
    finally:
        polish.COMPILED_MAX_WIDTH = polish_width
    for mine, theirs, start in zip(compiled, stacked, moved):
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
        from graspforce.schemas.examples import fingertip_grasp
        forms = service_forms([json.dumps(fingertip_grasp(8)).encode()] * 2)
        from graspforce.solver.conic import solve_conic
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

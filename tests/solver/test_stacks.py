"""Grasps analyzed together are analyzed exactly as one at a time: analyze_many against analyze, bit for bit.

analyze_many scales and decomposes grasps of one shape in stacks (numpy's LAPACK gufuncs on (b, r, c) arrays); every
array of every Analysis must be the one analyze gives the grasp alone, whatever else is in the stack, in any order.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from graspforce.schemas.examples import fig2_compliant, fig2_dexterous, fig3_intermediate, fig4_power, fingertip_grasp
from graspforce.schemas.requests import OptimizeRequest
from graspforce.schemas.to_solver import grasp_spec
from graspforce.solver import subspaces
from graspforce.solver.grasp_spec import build_grasp, metric_of
from graspforce.solver.subspaces import SUBSPACE_NAMES, analyze, analyze_many
from tests.helpers import random_rotation, transform_document

MODELS = ["point_frictionless", "point_friction", "soft_finger", "soft_rolling", "line", "plane"]


def _grasps(seed: int):
    """Grasps of a few shapes, each under rigid motions and loads: stacks of Fig. 2, Fig. 3 (J rank-deficient: a
    passive and an uncontrollable part), Fig. 4, a compliant metric, five fingertips of mixed models, and 20
    fingertips (n = 60: decomposed finger by finger, never stacked)."""
    rng = np.random.default_rng(seed)
    makers = [fig2_dexterous] * 6 + [fig3_intermediate] * 3 + [fig4_power] * 2 + [fig2_compliant] * 2
    makers += [lambda: fingertip_grasp(5, models=list(rng.choice(MODELS, 5)))] * 3 + [lambda: fingertip_grasp(20)] * 2
    out = []
    for make in makers:
        doc = transform_document(make(), random_rotation(rng), rng.normal(0, 0.1, 3))
        spec = grasp_spec(OptimizeRequest.model_validate_json(json.dumps(doc)))
        out.append((build_grasp(spec), metric_of(spec)))
    order = rng.permutation(len(out))
    return [out[i] for i in order]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b) and np.array_equal(np.signbit(a),
                                                                                                 np.signbit(b))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_stack_analyzes_each_grasp_as_alone(seed):
    pairs = _grasps(seed)
    grasps, metrics = [g for g, _ in pairs], [m for _, m in pairs]
    together = analyze_many(grasps, 1e-9, metrics)
    assert len(together) == len(grasps)
    for grasp, metric, stacked in zip(grasps, metrics, together):
        alone = analyze(grasp, 1e-9, metric)
        assert stacked.grasp is grasp
        assert (stacked.rank_W, stacked.rank_J, stacked.rank_A) == (alone.rank_W, alone.rank_J, alone.rank_A)
        assert stacked.threshold == alone.threshold and stacked.metric.kind == alone.metric.kind
        for name in ("W_scaled", "range_W_left", "range_W_right", "singular_W", "metric_sqrt", "to_metric"):
            assert _same(getattr(stacked, name), getattr(alone, name)), name
        for name in SUBSPACE_NAMES:
            assert _same(stacked.metric_bases[name], alone.metric_bases[name]), name
            assert _same(stacked.bases[name], alone.bases[name]), name


def test_stacks_are_used_and_cut_to_their_size(monkeypatch):
    pairs = [p for p in _grasps(4) if p[0].n == 9 and p[0].z == 9]  # the Fig. 2 grasps: one shape
    calls = []
    original = subspaces._stacked_heads

    def spy(grasps, rank_tolerance):
        calls.append(len(grasps))
        return original(grasps, rank_tolerance)

    monkeypatch.setattr(subspaces, "_stacked_heads", spy)
    monkeypatch.setattr(subspaces, "STACK_SIZE", 4)
    analyze_many([g for g, _ in pairs], 1e-9, [m for _, m in pairs])
    assert len(pairs) >= 6 and calls == [4] * (len(pairs) // 4) + ([len(pairs) % 4] if len(pairs) % 4 else [])


def test_a_grasp_whose_stacked_svd_fails_is_decomposed_alone(monkeypatch):
    pairs = [p for p in _grasps(5) if p[0].n == 9 and p[0].z == 9]
    grasps = [g for g, _ in pairs]
    original = subspaces.svd_stack

    def failing(a):  # gesdd's non-convergence on the second matrix: NaN factors, as numpy's gufunc leaves them
        U, s, Vt = (x.copy() for x in original(a))
        U[1], s[1], Vt[1] = np.nan, np.nan, np.nan
        return U, s, Vt

    monkeypatch.setattr(subspaces, "svd_stack", failing)
    together = analyze_many(grasps, 1e-9)
    for grasp, stacked in zip(grasps, together):
        assert _same(stacked.metric_bases["controllable_internal"], analyze(grasp).metric_bases["controllable_internal"])

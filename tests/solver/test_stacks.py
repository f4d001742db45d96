"""Grasps analyzed together are analyzed exactly as one at a time: analyze_many against analyze, bit for bit; and
grasps assembled together are assembled exactly as one at a time: build_grasps against build_grasp.

analyze_many scales and decomposes grasps of one shape in stacks (numpy's LAPACK gufuncs on (b, r, c) arrays); every
array of every Analysis must be the one analyze gives the grasp alone, whatever else is in the stack, in any order.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from graspforce.schemas.examples import fig2_compliant, fig2_dexterous, fig3_intermediate, fig4_power, fingertip_grasp
from graspforce.schemas.requests import OptimizeRequest
from graspforce.schemas.to_solver import grasp_spec
from graspforce.solver import subspaces
from graspforce.solver.errors import InvalidGraspError
from graspforce.solver.grasp_spec import build_grasp, build_grasps, metric_of
from graspforce.solver.linalg import layout_key
from graspforce.solver.subspaces import SUBSPACE_NAMES, analyze, analyze_many
from tests.helpers import random_rotation, transform_document

MODELS = ["point_frictionless", "point_friction", "soft_finger", "soft_rolling", "line", "plane"]


def _grasps(seed: int):
    """Grasps of a few shapes, each under rigid motions and loads: stacks of Fig. 2, Fig. 3 (J rank-deficient: a
    passive and an uncontrollable part), Fig. 4, a compliant metric, five fingertips of mixed models, and 20
    fingertips (n = 60: decomposed finger by finger, grasps of one pattern of J in one stack): hard fingers; mixed
    models (blocks of two shapes, soft fingers' with a null direction each); a finger whose last two joints coincide
    (a block that loses rank); and contacts on the palm and on a finger's first link (free rows, a 3x1 block)."""
    rng = np.random.default_rng(seed)
    makers = [fig2_dexterous] * 6 + [fig3_intermediate] * 3 + [fig4_power] * 2 + [fig2_compliant] * 2
    makers += [lambda: fingertip_grasp(5, models=list(rng.choice(MODELS, 5)))] * 3 + [lambda: fingertip_grasp(20)] * 3
    mixed = ["point_friction", "soft_finger", "point_frictionless", "soft_rolling"] * 5
    makers += [lambda: fingertip_grasp(20, models=mixed)] * 3
    makers += [lambda: _coinciding_joints(fingertip_grasp(20), 4)] * 3
    makers += [lambda: _on_the_palm(_on_link(fingertip_grasp(20), 7, 1), 2, 11)] * 3
    makers += [lambda: _on_the_palm(fingertip_grasp(20), 2, 11)] * 2  # every block keeps its rank: free rows only
    # 50 frictionless contacts on a sphere, every normal through its centre: W~ of rank 3; and fingers ten times as long,
    # whose J~ outgrows W~ (the largest singular value, which sizes the rank threshold, is J~'s)
    makers += [lambda: fingertip_grasp(50, models=["point_frictionless"] * 50)] * 2
    makers += [lambda: _long_fingers(fingertip_grasp(20), 10.0)] * 2
    # one shape (n = 7), two structures: the moment component sits in another column
    makers += [lambda: fingertip_grasp(2, models=["soft_finger", "point_friction"]),
               lambda: fingertip_grasp(2, models=["point_friction", "soft_finger"])]
    # point contacts on the palm (no moments: f' = f): passive forces, and between two palm contacts an
    # uncontrollable internal one
    makers += [lambda: _on_the_palm(fig2_dexterous(), 1)] * 3 + [lambda: _on_the_palm(fig2_dexterous(), 1, 2)] * 3
    makers += [lambda: _on_the_palm(fig2_compliant(), 1, 2)] * 2  # and under a compliant metric
    out = []
    for make in makers:
        doc = transform_document(make(), random_rotation(rng), rng.normal(0, 0.1, 3))
        spec = grasp_spec(OptimizeRequest.model_validate_json(json.dumps(doc)))
        out.append((build_grasp(spec), metric_of(spec)))
    order = rng.permutation(len(out))
    return [out[i] for i in order]


def _on_the_palm(doc: dict, *indices: int) -> dict:
    """The grasp with contacts ``indices`` on the palm (touching no finger)."""
    for index in indices:
        doc["contacts"][index].pop("finger", None)
        doc["contacts"][index].pop("link", None)
    return doc


def _stiff(doc: dict) -> dict:
    """The grasp with contact stiffness of four magnitudes (a compliance metric far from the Euclidean one)."""
    for i, contact in enumerate(doc["contacts"]):
        contact["stiffness"] = [2000.0 * 10.0 ** (i % 4), 1000.0, 1000.0]
    return doc


def _coinciding_joints(doc: dict, finger: int) -> dict:
    """The grasp with finger ``finger``'s last joint moved onto its second (one axis, one point: J loses a rank)."""
    joints = doc["hand"]["fingers"][finger]["joints"]
    joints[2]["axis"], joints[2]["point"] = list(joints[1]["axis"]), list(joints[1]["point"])
    return doc


def _long_fingers(doc: dict, factor: float) -> dict:
    """The grasp with every joint ``factor`` times as far from its finger's contact (the same axes)."""
    for finger, contact in zip(doc["hand"]["fingers"], doc["contacts"]):
        for joint in finger["joints"]:
            joint["point"] = [c + factor * (p - c) for p, c in zip(joint["point"], contact["position"])]
    return doc


def _on_link(doc: dict, index: int, link: int) -> dict:
    """The grasp with contact ``index`` on link ``link`` of its finger (moved by the joints before it only)."""
    doc["contacts"][index]["link"] = link
    return doc


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b) and np.array_equal(np.signbit(a),
                                                                                                 np.signbit(b))


def _same_layout(a: np.ndarray, b: np.ndarray) -> bool:
    """BLAS reads both alike: the same layout_key, and the same last stride (numpy's dot of a strided vector sums in
    another order than BLAS's of a contiguous one, and layout_key calls every vector "copy", as matmul takes them)."""
    return layout_key(a) == layout_key(b) and a.strides[-1] == b.strides[-1]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_stack_analyzes_each_grasp_as_alone(seed):
    pairs = _grasps(seed)
    grasps, metrics = [g for g, _ in pairs], [m for _, m in pairs]
    together = analyze_many(grasps, 1e-9, metrics)
    assert len(together) == len(grasps)
    for grasp, metric, stacked in zip(grasps, metrics, together):
        alone = analyze(replace(grasp), 1e-9, metric)  # a fresh grasp: none of the stack's cached values
        assert stacked.grasp is grasp
        for got, want in zip(grasp.scalings, alone.grasp.scalings, strict=True):
            assert _same(got, want)
        assert (stacked.rank_W, stacked.rank_J, stacked.rank_A) == (alone.rank_W, alone.rank_J, alone.rank_A)
        assert stacked.threshold == alone.threshold and stacked.metric.kind == alone.metric.kind
        # the same values, laid out alike (what a later stacked product multiplies depends on the layout)
        for name in ("W_scaled", "range_W_left", "range_W_right", "singular_W", "metric_sqrt", "to_metric"):
            assert _same(getattr(stacked, name), getattr(alone, name)), name
            assert _same_layout(getattr(stacked, name), getattr(alone, name)), name
        for name in SUBSPACE_NAMES:
            assert _same(stacked.metric_bases[name], alone.metric_bases[name]), name
            assert _same(stacked.bases[name], alone.bases[name]), name
            assert layout_key(stacked.metric_bases[name]) == layout_key(alone.metric_bases[name]), name
            assert layout_key(stacked.bases[name]) == layout_key(alone.bases[name]), name
        for name in ("_basis_p", "_particular_map"):  # formed by a stacked tail, or on first use as alone
            assert _same(getattr(stacked, name), getattr(alone, name)), name
            assert _same_layout(getattr(stacked, name), getattr(alone, name)), name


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


def test_tails_are_stacked_for_euclidean_and_scaled_decompositions(monkeypatch):
    """The stacks of test_a_stack_analyzes_each_grasp_as_alone do take the stacked tail: Fig. 2's decomposition,
    where f' = f, and the scaled ones of moment components (Fig. 3) and of a compliant metric."""
    kinds = []
    original = subspaces._stacked_tails

    def spy(grasps, metrics, rank_tolerance, heads):
        kinds.append(subspaces._metric_is_identity(metrics[0], grasps[0]))
        return original(grasps, metrics, rank_tolerance, heads)

    monkeypatch.setattr(subspaces, "_stacked_tails", spy)
    pairs = _grasps(1)
    together = analyze_many([g for g, _ in pairs], 1e-9, [m for _, m in pairs])
    assert True in kinds and False in kinds
    # and both kinds of stack with an uncontrollable internal subspace (two contacts on the palm)
    assert any(a.dims["uncontrollable_internal"] and a.metric_is_identity for a in together)
    assert any(a.dims["uncontrollable_internal"] and not a.metric_is_identity for a in together)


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


def test_grasps_of_one_pattern_of_j_take_their_finger_blocks_in_one_stack(monkeypatch):
    """The 20-fingertip grasps of _grasps: one stack per pattern of J, each with its blocks' SVDs in one call; Z_J
    at once where no block loses rank, from the blocks' null directions where one does (soft fingers, coinciding
    joints); and a grasp whose stacked block SVD fails decomposed alone, as analyze decomposes it."""
    stacks, null_spaces = [], []
    original_heads, original_null = subspaces._stacked_block_heads, subspaces._block_null_space

    def heads_spy(grasps, rank_tolerance):
        stacks.append(len(grasps))
        return original_heads(grasps, rank_tolerance)

    def null_spy(n, groups, free_rows, threshold):
        null_spaces.append(n)
        return original_null(n, groups, free_rows, threshold)

    monkeypatch.setattr(subspaces, "_stacked_block_heads", heads_spy)
    monkeypatch.setattr(subspaces, "_block_null_space", null_spy)
    pairs = [p for p in _grasps(6) if p[0].n >= subspaces.BLOCK_SVD_MIN_ROWS]
    together = analyze_many([g for g, _ in pairs], 1e-9, [m for _, m in pairs])
    assert sorted(stacks) == [2, 2, 3, 3, 8]  # the coinciding joints change no entry of J to zero: the hard fingers' stack
    # nine lose rank in a block (soft fingers, coinciding joints, the 3x1 block of a first-link contact) and form Z_J
    # from their blocks; the hard fingers' and the palm's (free rows) at once
    assert len(null_spaces) == 9
    assert any(a.rank_J < a.n for a in together) and any(a.rank_J == a.n for a in together)
    assert any(a.rank_W == 3 for a in together)
    assert any(a.threshold > 1e-9 * a.singular_W[0] * 1.5 for a in together)  # sized by J~'s largest singular value

    original_svd = subspaces.svd_stack

    def failing(a):  # the block SVDs (the second call of a stack) fail on their second matrix
        U, s, Vt = (x.copy() for x in original_svd(a))
        if a.shape[-2:] != (6, a.shape[-1]):
            U[1], s[1], Vt[1] = np.nan, np.nan, np.nan
        return U, s, Vt

    monkeypatch.setattr(subspaces, "svd_stack", failing)
    grasps = [g for g, _ in pairs if g.structure is pairs[0][0].structure]
    for grasp, stacked in zip(grasps, analyze_many(grasps, 1e-9)):
        alone = analyze(replace(grasp), 1e-9)
        assert stacked.rank_J == alone.rank_J
        assert _same(stacked.metric_bases["controllable_internal"], alone.metric_bases["controllable_internal"])


def test_a_block_stack_of_grasps_whose_patterns_differ_takes_each_alone():
    """_stacked_block_heads is handed grasps of one J pattern; grasps whose scaled J~ differ in pattern anyway (an
    entry scaled to zero) take _head each, not the first grasp's blocks."""
    plain = build_grasp(grasp_spec(OptimizeRequest.model_validate(fingertip_grasp(20))))
    on_link = build_grasp(grasp_spec(OptimizeRequest.model_validate(_on_link(fingertip_grasp(20), 7, 1))))
    for stacked, grasp in zip(subspaces._stacked_block_heads([plain, on_link], 1e-9), (plain, on_link)):
        alone = subspaces._head(replace(grasp), 1e-9)
        assert stacked.r_j == alone.r_j and _same(stacked.null_jt, alone.null_jt)


# --- assembly: grasps of one joint-chain structure built together (solver.grasp_stack) ---------------------------
GRASP_ARRAYS = ("W", "J", "frames", "positions", "origin", "prismatic", "J_act")


def _chain_specs(seed: int):
    """Specs of a few structures, several grasps each under rigid motions: Fig. 2 (no contact directions), Fig. 3
    (line contacts: moment columns), fingertips of mixed models (directions given), Fig. 2 with a prismatic joint
    and with a palm contact; shuffled."""
    rng = np.random.default_rng(seed)
    mixed = list(rng.choice(MODELS, 4))

    def prismatic():
        doc = fig2_dexterous()
        doc["hand"]["fingers"][0]["joints"][0]["type"] = "prismatic"
        return doc

    def palm():
        doc = fig2_dexterous()
        doc["contacts"][1].pop("finger", None)
        doc["contacts"][1].pop("link", None)
        return doc

    makers = [fig2_dexterous] * 5 + [fig3_intermediate] * 3 + [lambda: fingertip_grasp(4, models=mixed)] * 3
    makers += [prismatic] * 3 + [palm] * 2 + [lambda: fingertip_grasp(21)] * 2
    # frictionless fingertips pushing at the centre: every lever arm is round-off, so the length is the fallback
    makers += [lambda: fingertip_grasp(3, models=["point_frictionless"] * 3)] * 2
    docs = [transform_document(make(), random_rotation(rng), rng.normal(0, 0.1, 3)) for make in makers]
    specs = [grasp_spec(OptimizeRequest.model_validate_json(json.dumps(doc))) for doc in docs]
    return [specs[i] for i in rng.permutation(len(specs))]


def _assert_same_grasp(stacked, alone):
    for name in GRASP_ARRAYS:
        assert _same(np.asarray(getattr(stacked, name)), np.asarray(getattr(alone, name))), name
    assert stacked.length_scale == alone.length_scale
    assert stacked.structure is alone.structure
    for name in ("joint_names", "contact_parameters", "contact_fingers", "contact_links", "warnings"):
        assert getattr(stacked, name) == getattr(alone, name), name


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_stack_assembles_each_grasp_as_alone(seed, monkeypatch):
    from graspforce.solver import grasp_stack

    sizes = []
    original = grasp_stack._stacked
    monkeypatch.setattr(grasp_stack, "_stacked", lambda first, arrays: sizes.append(len(arrays.origins)) or
                        original(first, arrays))
    specs = _chain_specs(seed)
    together = build_grasps(specs)
    assert sorted(sizes) == [2, 2, 2, 3, 3, 3, 5]  # every structure with two grasps or more was stacked
    for spec, stacked in zip(specs, together):
        _assert_same_grasp(stacked, build_grasp(spec))
    centred = [g for g in together if g.n == 3]
    assert len(centred) == 2 and all(g.length_scale > 1e3 * np.abs(g.W[3:]).max() for g in centred)  # the fallback


def _with_contact(doc, index, **changes):
    doc["contacts"][index].update(changes)
    return doc


@pytest.mark.parametrize("bad", [
    lambda d: _with_contact(d, 1, normal=[1e-200, 0.0, 0.0]),
    lambda d: _with_contact(d, 2, direction=d["contacts"][2]["normal"]),
    lambda d: d["hand"]["fingers"][1]["joints"][2].update(axis=[1e-200, 0.0, 0.0]) or d,
    "overflow",
    "joint overflow",
])
def test_a_bad_grasp_in_a_stack_gets_its_own_error_and_the_others_their_grasps(bad):
    rng = np.random.default_rng(7)
    docs = [transform_document(fingertip_grasp(3), random_rotation(rng), rng.normal(0, 0.1, 3)) for _ in range(5)]
    if not isinstance(bad, str):
        docs[2] = bad(docs[2])
    specs = [grasp_spec(OptimizeRequest.model_validate_json(json.dumps(doc))) for doc in docs]
    if bad == "overflow":  # beyond what a request may hold (the request model bounds positions): W overflows
        contacts = specs[2].contacts
        specs[2] = replace(specs[2], contacts=(contacts[0]._replace(position=(1.5e308, -1.5e308, 1.5e308)),
                                               *contacts[1:]))
    if bad == "joint overflow":  # W finite, the joint's twist and with it J not (J's bound is taken from its factors)
        fingers = specs[2].hand.fingers
        joints = fingers[0].joints
        far = joints[0]._replace(point=(1.5e308, -1.5e308, 1.5e308))
        specs[2] = replace(specs[2], hand=replace(specs[2].hand, fingers=(fingers[0]._replace(joints=(far, *joints[1:])),
                                                                        *fingers[1:])))
    with np.errstate(over="ignore", invalid="ignore"):  # the overflow is refused by the finite check, not a warning
        together = build_grasps(specs)
        with pytest.raises(InvalidGraspError) as alone:
            build_grasp(specs[2])
    assert isinstance(together[2], InvalidGraspError)
    assert (together[2].field, together[2].message) == (alone.value.field, alone.value.message)
    for index in (0, 1, 3, 4):
        _assert_same_grasp(together[index], build_grasp(specs[index]))


@pytest.mark.parametrize("change", [
    lambda d: _with_contact(d, 1, link=7),  # beyond the finger's joints
    lambda d: _with_contact(d, 0, finger="sixth"),  # no such finger
    lambda d: d["hand"]["fingers"][2]["joints"][1].pop("point") and d,  # a revolute joint without its point
    lambda d: _with_contact(d, 2, model="line", length=0.01),  # a line contact without a direction
])
def test_a_structure_that_fails_its_checks_gives_every_grasp_its_own_error(change):
    """The checks of a structure run once, on its first spec: when they fail, each spec is built alone and gets
    the error it gets alone; the grasps of other structures in the same batch are still stacked."""
    rng = np.random.default_rng(3)
    docs = [transform_document(fig2_dexterous(), random_rotation(rng), rng.normal(0, 0.1, 3)) for _ in range(7)]
    docs = [change(doc) if i % 2 else doc for i, doc in enumerate(docs)]
    specs = [grasp_spec(OptimizeRequest.model_validate_json(json.dumps(doc))) for doc in docs]
    together = build_grasps(specs)
    for index, (spec, built) in enumerate(zip(specs, together)):
        if index % 2:
            with pytest.raises(InvalidGraspError) as alone:
                build_grasp(spec)
            assert isinstance(built, InvalidGraspError)
            assert (built.field, built.message) == (alone.value.field, alone.value.message)
        else:
            _assert_same_grasp(built, build_grasp(spec))


def _contact_changed(spec, index, **changes):
    contacts = list(spec.contacts)
    contacts[index] = contacts[index]._replace(**changes)
    return replace(spec, contacts=tuple(contacts))


@pytest.mark.parametrize("change", [
    lambda s: _contact_changed(s, 0, position=(0.1, 0.2)),  # a library caller's malformed vectors
    lambda s: _contact_changed(s, 1, normal=(0.0, 0.0, 1.0, 0.0)),
    # a short vector and a long one: as many numbers in all as well-formed ones
    lambda s: _contact_changed(_contact_changed(s, 0, position=(0.1, 0.2)), 1, position=(0.1, 0.2, 0.3, 0.4)),
    lambda s: _contact_changed(s, 0, position=("a", "b", "c")),
    lambda s: _contact_changed(s, 2, position=(float("nan"), 0.0, 0.0)),
    lambda s: _contact_changed(s, 2, normal=(float("inf"), 0.0, 1.0)),
    lambda s: replace(s, origin=(0.0, 0.0)),
    lambda s: _contact_changed(s, 0, position=np.array([0.01, 0.02, 0.03])),  # and well-formed ones of other types
    lambda s: _contact_changed(s, 0, position=(1, 2, 3)),
])
def test_specs_a_library_caller_builds_get_in_a_batch_what_they_get_alone(change):
    """The solver's API takes plain specs, not validated requests: whatever is in them, a spec among others of its
    structure gets the grasp, or the exception (class and message), that it gets alone."""
    rng = np.random.default_rng(5)
    docs = [transform_document(fig2_dexterous(), random_rotation(rng), rng.normal(0, 0.1, 3)) for _ in range(5)]
    specs = [grasp_spec(OptimizeRequest.model_validate_json(json.dumps(doc))) for doc in docs]
    specs[1], specs[3] = change(specs[1]), change(specs[3])
    with np.errstate(over="ignore", invalid="ignore"):
        together = build_grasps(specs)
    for spec, built in zip(specs, together):
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                alone = build_grasp(spec)
        except Exception as exc:  # noqa: BLE001 - compared with the batch's
            assert isinstance(built, type(exc)) and str(built) == str(exc)
        else:
            _assert_same_grasp(built, alone)


# --- the batch lane of optimize: certificates and verifications of a stack (solver.optimize.batch) ----------------
def _same_value(a, b) -> bool:
    """Equal to the last bit, signed zeros and NaN included, through dicts, tuples and Components."""
    if isinstance(a, dict):
        return list(a) == list(b) and all(_same_value(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return _same(a, b) or (a.shape == b.shape and np.array_equal(a, b, equal_nan=True))
    if hasattr(a, "as_dict"):
        return _same_value(a.as_dict(), b.as_dict())
    if isinstance(a, float):
        return (a == b and np.signbit(a) == np.signbit(b)) or (a != a and b != b)
    return a == b


def _problems(seed: int):
    """Optimization problems of several shapes (every contact model, a compliant metric, 20 fingertips: the full
    formulation, column-major bases), with their forms and Clarabel's answers, shuffled."""
    from graspforce.app.config import Settings
    from graspforce.app.services import analyses_of, parse_request, prepare_many, to_options, wrench_of
    from graspforce.solver.conic import solve_conic
    from graspforce.solver.optimize.problem import ForceProblem
    from graspforce.solver.optimize.standard_form import build_conic_form

    rng = np.random.default_rng(seed)
    makers = [fig2_dexterous] * 4 + [fig3_intermediate] * 3 + [fig4_power] * 2 + [fig2_compliant] * 2
    makers += [lambda: fingertip_grasp(5, models=list(rng.choice(MODELS, 5)))] * 3
    # Fig. 4 under every objective, two of each: eight joints, whose mean squared lever numpy sums pairwise
    makers += [fig4_power] * 6
    # the full formulation under every objective, two of each: 20 fingertips, with soft fingers and frictionless
    # contacts among them, and with two contacts on the palm (an uncontrollable internal force: Gamma_h2's rows)
    mixed = ["point_friction", "soft_finger", "point_frictionless", "soft_rolling"] * 5
    makers += [lambda: fingertip_grasp(20)] * 6 + [lambda: fingertip_grasp(20, models=mixed)] * 6
    makers += [lambda: _on_the_palm(fingertip_grasp(20), 2, 11)] * 6
    makers += [lambda: _on_the_palm(_stiff(fingertip_grasp(20)), 2, 11)] * 6  # Gamma_h2's rows in a compliant metric
    docs = []
    for k, make in enumerate(makers):
        doc = transform_document(make(), random_rotation(rng), rng.normal(0, 0.1, 3))
        doc["options"] = {"objective": ["min_torque", "min_force", "max_margin"][k % 3],
                          **({"max_normal_force": 30.0} if k % 3 == 2 else {})}
        docs.append(json.dumps(doc))
    requests = [parse_request("optimize", d) for d in docs]
    analyses = analyses_of(prepare_many(requests, Settings()))
    problems = [ForceProblem.build(a, wrench_of(r, a), to_options(r, 1.0)) for a, r in zip(analyses, requests)]
    forms = [build_conic_form(p) for p in problems]
    answers = [solve_conic(f, 1.0) for f in forms]
    order = rng.permutation(len(problems))
    return [(problems[i], forms[i], answers[i]) for i in order if answers[i].x is not None], rng


@pytest.mark.parametrize("seed", [1, 2])
def test_stacked_certificates_are_each_forms_own(seed):
    from graspforce.solver.conic.certificate import certificate, certificate_many

    items, rng = _problems(seed)
    vectors = [(a.x, a.s, a.z) for _, _, a in items]
    # and answers that fail: perturbed, diverged, NaN
    vectors += [(a.x * (1 + 1e-3 * rng.normal(size=a.x.size)), a.s, a.z) for _, _, a in items[:6]]
    vectors += [(a.x, a.s, a.z * 1e160) for _, _, a in items[6:8]]
    vectors += [(a.x, np.where(np.arange(a.s.size) == 1, np.nan, a.s), a.z) for _, _, a in items[8:10]]
    forms = [f for _, f, _ in items] + [f for _, f, _ in items[:6]] + [f for _, f, _ in items[6:10]]
    with np.errstate(invalid="ignore", over="ignore"):
        together = certificate_many(forms, *map(list, zip(*vectors)))
        alone = [certificate(form, *v) for form, v in zip(forms, vectors)]
    assert any(failure for _, failure in alone) and any(not failure for _, failure in alone)
    for stacked, single in zip(together, alone):
        assert _same_value(stacked, single)


@pytest.mark.parametrize("seed", [1, 2])
def test_stacked_verifications_are_each_answers_own(seed):
    from graspforce.solver.optimize.verify import verify, verify_many

    items, rng = _problems(seed)
    forces = [f.force_map @ a.x + f.force_offset for _, f, a in items]
    forces = [f * (1 + (1e-5 if k % 4 == 0 else 0.0) * rng.normal(size=f.size)) for k, f in enumerate(forces)]
    problems = [p for p, _, _ in items]
    together = verify_many(problems, forces)
    verdicts = []
    for problem, f, (tau, verdict) in zip(problems, forces, together):
        tau_alone = problem.analysis.grasp.J_act.T @ f
        alone = verify(problem, f, tau_alone)
        assert _same(tau, tau_alone)
        assert _same_value(verdict, alone)
        verdicts.append(alone[0])
    assert any(verdicts) and not all(verdicts)  # passing and failing answers both compared


def test_a_batch_of_optimizations_is_each_optimization_alone(monkeypatch):
    from graspforce.solver.optimize import batch, optimize

    items, _ = _problems(3)
    requests = [(p.analysis, p.wrench, p.options) for p, _, _ in items]
    requests += [(p.analysis, p.wrench, replace(p.options, max_normal_force=1e5)) for p, _, _ in items[:3]]  # loose
    requests += [(p.analysis, p.wrench, replace(p.options, min_normal_force=1e3)) for p, _, _ in items[3:5]]  # infeasible
    lane = []
    original = batch._verify
    monkeypatch.setattr(batch, "_verify", lambda optimal: lane.append(len(optimal)) or original(optimal))
    together = batch.optimize_many(requests)
    assert lane and lane[0] >= len(items) - 3  # the lane took the common case
    for (analysis, wrench, options), stacked in zip(requests, together):
        alone = optimize(analysis, wrench, options)
        assert stacked.status is alone.status and stacked.message == alone.message
        for name in ("f", "tau", "joint_torques", "margins", "objective_value", "residuals", "blocking"):
            assert _same_value(getattr(stacked, name), getattr(alone, name)), name
        assert stacked.info.attempts == alone.info.attempts and stacked.info.iterations == alone.info.iterations


FORM_ARRAYS = ("P_dense", "q", "b", "A_dense", "force_map", "force_offset")


def _option_variants(problems):
    """The problems again under every row a reduced form can have: bounds, torque limits, a minimum margin."""
    out = list(problems)
    for p in problems:
        z = p.analysis.grasp.z
        for extra in ({"min_normal_force": 0.3}, {"max_normal_force": 40.0}, {"torque_limits": (5.0,) * z},
                      {"min_friction_margin": 0.01}, {"min_normal_force": 0.2, "max_normal_force": 50.0,
                                                      "torque_limits": (8.0,) * z}):
            out.append(replace(p, options=replace(p.options, **extra)))
    return out


def test_stacked_forms_are_each_problems_own(monkeypatch):
    from graspforce.solver.optimize import form_stack
    from graspforce.solver.optimize.standard_form import build_conic_form

    items = _problems(4)[0] + _problems(5)[0]
    problems = _option_variants([p for p, _, _ in items])
    built = []
    original = form_stack._stacked_forms

    def spy(group):
        forms = original(group)  # a failure here would send the group to the single builder unseen
        built.append(len(forms))
        lifted.append(bool(group[0].analysis.grasp.friction.lifted))
        full.append((forms[0].formulation == "full", group[0].analysis.dims["uncontrollable_internal"] > 0))
        return forms

    lifted, full = [], []
    monkeypatch.setattr(form_stack, "_stacked_forms", spy)
    together = form_stack.build_conic_forms(problems)
    keys = [form_stack._stack_key(p) for p in problems]
    expected = sum(count for key in set(keys) - {None} if (count := keys.count(key)) >= 2)
    assert sum(built) == expected >= 40  # every group of two or more was stacked
    assert any(lifted) and not all(lifted)  # the lifted form of line contacts (Fig. 3) among them
    assert (True, False) in full and (True, True) in full  # full forms, with Gamma_h2's rows and without
    assert any(p.analysis.grasp.n >= 60 and not p.analysis.metric_is_identity and p.analysis.dims["uncontrollable_internal"]
               for p in problems)  # and with them in a compliant metric
    for problem, stacked in zip(problems, together):
        alone = build_conic_form(problem)
        for name in FORM_ARRAYS:
            if getattr(alone, name) is None:  # A_dense of a full form
                assert getattr(stacked, name) is None
                continue
            assert _same(getattr(stacked, name), getattr(alone, name)), name
            assert _same_layout(getattr(stacked, name), getattr(alone, name)), name
        for name in ("data", "indices", "indptr"):
            assert _same(getattr(stacked.P, name), getattr(alone.P, name)) and _same(getattr(stacked.A, name),
                                                                                    getattr(alone.A, name)), name
        assert (stacked.cones, stacked.well_scaled, stacked.variable_scale, stacked.margin_index, stacked.formulation,
                stacked.free_directions, stacked.quadratic) \
            == (alone.cones, alone.well_scaled, alone.variable_scale, alone.margin_index, alone.formulation,
                alone.free_directions, alone.quadratic)
        assert stacked.structure_key == alone.structure_key


@pytest.mark.parametrize("one_pattern", [True, False])
def test_stacked_torque_grams_are_each_forms_own(one_pattern):
    """form_stack._place_torque_grams against standard_form's statement, P[:n, :n] = (2 / scale) gram(J), then times
    F_ref^2, for J's of one non-zero pattern (taken block group by block group) and of several (each alone)."""
    from graspforce.solver.finger_blocks import gram, jacobian_blocks
    from graspforce.solver.optimize.form_stack import _place_torque_grams

    rng = np.random.default_rng(9)
    n, m = 30, 24
    pattern = rng.random((n, m)) < 0.15
    J = [rng.normal(size=(n, m)) * pattern for _ in range(4)]
    if not one_pattern:
        J[2] = J[2] * (rng.random((n, m)) < 0.7)
    two_over, F_refs = rng.uniform(0.5, 3.0, 4), rng.uniform(0.1, 10.0, 4)
    P = np.zeros((4, n, n))
    _place_torque_grams(P, J, two_over, F_refs * F_refs)
    for Pi, Ji, c, F_ref in zip(P, J, two_over.tolist(), F_refs.tolist()):
        alone = np.zeros((n, n))
        alone[:n, :n] = c * gram(Ji, jacobian_blocks(Ji))
        assert _same(Pi, alone * (F_ref * F_ref))


@pytest.mark.parametrize("upper_triangle", [False, True])
def test_stacked_csc_arrays_are_each_matrixs_own(upper_triangle):
    """form_stack._stacked_csc against conic.csc.dense_to_csc matrix by matrix: stacks of one pattern (a walk shared)
    and of several (signed zeros among the entries: -0.0 is a zero too)."""
    from graspforce.solver.conic.csc import dense_to_csc
    from graspforce.solver.optimize.form_stack import _stacked_csc

    rng = np.random.default_rng(8)
    for trial in range(40):
        count, rows, cols = int(rng.integers(1, 6)), int(rng.integers(1, 9)), int(rng.integers(1, 9))
        pattern = rng.random((rows, cols)) < 0.5
        M = rng.normal(size=(count, rows, cols)) * pattern
        if trial % 2:  # other patterns: entries dropped and signed zeros
            M[rng.random(M.shape) < 0.2] = 0.0
            M[rng.random(M.shape) < 0.1] = -0.0
        for got, matrix in zip(_stacked_csc(np.ascontiguousarray(M), upper_triangle), M, strict=True):
            want = dense_to_csc(matrix, upper_triangle=upper_triangle)
            assert got.shape == want.shape
            for name in ("indptr", "indices", "data"):
                assert _same(getattr(got, name), getattr(want, name)), name


def test_problems_built_together_are_each_built_alone():
    from graspforce.solver.errors import InvalidOptionsError
    from graspforce.solver.optimize.problem import ForceProblem

    items = _problems(6)[0] + _problems(7)[0]
    rng = np.random.default_rng(8)
    requests = [(p.analysis, p.wrench, p.options) for p, _, _ in items]
    # wrenches grasps of rank W < 6 cannot balance (a part outside R(W)), and options a grasp refuses
    from graspforce.solver.optimize import OptimizeOptions
    from graspforce.solver.subspaces import analyze

    for _ in range(3):
        doc = transform_document(fingertip_grasp(2, models=["point_frictionless"] * 2), random_rotation(rng),
                                 rng.normal(0, 0.1, 3))
        grasp = build_grasp(grasp_spec(OptimizeRequest.model_validate_json(json.dumps(doc))))
        requests.append((analyze(grasp), rng.normal(0, 5, 6), OptimizeOptions()))
    requests += [(p.analysis, rng.normal(0, 5, 6), p.options) for p, _, _ in items[:8]]
    requests += [(items[0][0].analysis, np.ones(5), items[0][0].options),
                 (items[1][0].analysis, items[1][0].wrench, replace(items[1][0].options, torque_limits=(1.0,)))]
    together = ForceProblem.build_many(requests)
    assert sum(1 for p in together if not isinstance(p, Exception) and not p.balanceable) == 3
    for (analysis, wrench, options), stacked in zip(requests, together):
        try:
            alone = ForceProblem.build(analysis, wrench, options)
        except InvalidOptionsError as exc:
            assert isinstance(stacked, InvalidOptionsError) and (stacked.field, stacked.message) == (exc.field,
                                                                                                  exc.message)
            continue
        for name in ("fp", "fixed", "fh2_nominal", "unbalanced_wrench", "B", "wrench"):
            assert _same(getattr(stacked, name), getattr(alone, name)), name
        assert stacked.unbalanced_relative == alone.unbalanced_relative


# --- answer parts formed together (solver.checks *_many, schemas.documents.contact_worlds_many) -------------------
def test_stacked_warnings_and_world_forces_are_each_answers_own():
    """Warnings and the contacts' world forces of a batch's answers, formed in stacks of one structure, are the
    single answer's: grasps with flipped normals and indeterminate ones among them, and friction-limited optima."""
    from graspforce.schemas.documents import contact_force_documents, contact_worlds_many, frame_documents
    from graspforce.solver.checks import (analysis_warnings, analysis_warnings_many, solution_warnings,
                                          solution_warnings_many)
    from graspforce.solver.optimize import OptimizeOptions, batch

    rng = np.random.default_rng(11)
    pairs = _grasps(2)
    for k in range(6):  # Fig. 2 with one or two normals flipped, and three contacts in a line (rank W < 6)
        doc = fig2_dexterous()
        for index in range(1 + k % 2):
            doc["contacts"][index]["normal"] = [-x for x in doc["contacts"][index]["normal"]]
        if k >= 4:
            for contact in doc["contacts"]:
                contact["position"] = [contact["position"][0], 0.0, 0.0]
        doc = transform_document(doc, random_rotation(rng), rng.normal(0, 0.1, 3))
        spec = grasp_spec(OptimizeRequest.model_validate_json(json.dumps(doc)))
        pairs.append((build_grasp(spec), metric_of(spec)))
    analyses = analyze_many([g for g, _ in pairs], 1e-9, [m for _, m in pairs])
    together = analysis_warnings_many(analyses)
    codes = set()
    for analysis, stacked in zip(analyses, together):
        assert stacked == analysis_warnings(analysis)
        codes.update(w["code"] for w in stacked)
    assert {"normal_points_away", "indeterminate_grasp"} <= codes

    solutions = [s for s in batch.optimize_many([(a, rng.normal(0, 2, 6) * [1, 1, 1, 0.01, 0.01, 0.01],
                                                  OptimizeOptions()) for a in analyses if a.rank_W == 6])
                 if not isinstance(s, Exception)]
    # and margins about the limit (0 to 3 times FRICTION_LIMIT_RTOL x the largest normal force), so that which
    # contacts are flagged depends on the threshold itself
    for k, s in enumerate(solutions[:12]):
        if s.f is not None:
            peak = np.abs(s.f[s.problem.analysis.grasp.friction.normal_rows]).max()
            solutions[k] = replace(s, margins=1e-3 * peak * rng.uniform(0, 3, s.margins.size))
    together = solution_warnings_many(solutions)
    assert any(together) and sum(s.f is not None for s in solutions) > 10
    for solution, stacked in zip(solutions, together):
        assert stacked == solution_warnings(solution)
    optimal = [s for s in solutions if s.f is not None]
    by_structure: dict[int, list] = {}
    for s in optimal:
        by_structure.setdefault(id(s.problem.analysis.grasp.structure), []).append(s)
    stacked_groups = [group for group in by_structure.values() if len(group) > 1]
    assert stacked_groups
    moments_checked = []
    for group in stacked_groups:
        worlds = contact_worlds_many([s.problem.analysis.grasp for s in group], np.array([s.f for s in group]))
        for s, world in zip(group, worlds):
            grasp = s.problem.analysis.grasp
            alone = contact_force_documents(grasp, s.f, s.margins, frame_documents(grasp))  # the single answer's
            assert _same_value(world, [(c["force_world"], c["moment_world"]) for c in alone])
            if grasp.frames is not None:  # and they are the contact's force and moment turned into the world frame
                moments = np.zeros(grasp.n, dtype=bool)
                moments[grasp.structure.moment_columns] = True
                for (_, _, start, stop, _), (force, moment) in zip(grasp.structure.contact_rows, world):
                    columns = np.arange(start, stop)
                    assert np.allclose(force, grasp.W[:3, columns] @ s.f[columns], rtol=1e-12, atol=1e-12)
                    torsion = columns[moments[columns]]
                    assert np.allclose(moment, grasp.W[3:, torsion] @ s.f[torsion], rtol=1e-12, atol=1e-12)
                    moments_checked.append(torsion.size)
    assert max(moments_checked) > 0  # contacts with moment components (soft fingers, lines) among them

"""The polish (conic.polish): Newton's method on the KKT equations from Clarabel's answer. The answer it gives is the
optimum to rounding, so two statements of one grasp (contacts reversed, the grasp moved by a rigid motion with
another object origin) give the same forces to 1e-10 of the largest where Clarabel's own answers differ by up to
2e-6; a stack polishes each form as alone, bit for bit; and a polished point that fails its certificate leaves
Clarabel's answer."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

import graspforce
from bench.datasets import dataset
from bench.targets import service_forms
from graspforce.schemas.examples import fig2_dexterous, fig3_intermediate, fingertip_grasp
from graspforce.solver.conic import certificate, polish, solve_conic
from graspforce.solver.conic.polish import POLISHED_RTOL, certified_answers, polishable
from tests.solver.test_uniqueness import moved_elsewhere

KINDS = {"fig2": fig2_dexterous, "fig3_lines": fig3_intermediate,
         "mixed_fingertips": lambda: fingertip_grasp(4, models=["soft_finger", "point_friction", "line", "plane"])}
#: Forces of equivalent statements agree to this, relative to the largest force. Clarabel's answers alone miss it on
#: about one Fig. 2-like grasp in 300 (up to 2e-6): these lines include such grasps. max_margin's two stages are both
#: polished: the best margin (whose x is not unique, but whose margin is) and the least-squares force that holds it.
#: A lifted contact's step is damped along the directions f does not see, which leaves the last digits: the forces
#: agree to 2e-11 on these lines (2e-6 unpolished; max_margin 6.5e-7).
UNIQUE_RTOL = {"min_torque": 1e-10, "min_force": 1e-10, "max_margin": 1e-10}
LINES = 60


def _lines(kind: str, objective: str, cone: str = "exact") -> list[dict]:
    docs = [json.loads(line) for line in dataset(KINDS[kind], LINES, seed=5)]
    for doc in docs:
        doc["options"] = {"objective": objective, "friction_cone": cone,
                          **({"max_normal_force": 30.0} if objective == "max_margin" else {})}
        # every contact names its t1, which a rigid motion carries along (a default t1 comes from the world axes)
        for contact, slice_ in zip(doc["contacts"], graspforce.analyze(doc)["contact_slices"]):
            contact["direction"] = slice_["frame"]["t1"]
    return docs


def _forces(answer: dict) -> dict[str, np.ndarray]:
    return {c["name"]: np.array(c["force"]) for c in answer["contacts"]}


@pytest.mark.parametrize("cone", ["exact", "pyramid"])
@pytest.mark.parametrize("objective", ["min_torque", "min_force", "max_margin"])
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_equivalent_statements_of_random_grasps_give_the_same_forces(kind, objective, cone):
    compared = 0
    for doc in _lines(kind, objective, cone):
        base = graspforce.optimize(doc)
        if base["status"] != "optimal":
            continue
        reference = _forces(base)
        scale = max(np.abs(f).max() for f in reference.values())
        reversed_ = copy.deepcopy(doc)
        reversed_["contacts"] = reversed_["contacts"][::-1]
        for variant in (reversed_, moved_elsewhere(doc, 11)):
            answer = graspforce.optimize(variant)
            assert answer["status"] == "optimal", answer["message"]
            for name, force in _forces(answer).items():
                np.testing.assert_allclose(force, reference[name], rtol=0, atol=UNIQUE_RTOL[objective] * scale,
                                           err_msg=f"{kind} {objective} {cone} {name}")
        compared += 1
    assert compared >= LINES // 2


def _solved(kind: str, objective: str = "min_torque"):
    forms = service_forms([json.dumps(doc).encode() for doc in _lines(kind, objective)])
    results = [solve_conic(form, 10.0) for form in forms]
    return forms, results


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_a_stack_polishes_each_form_as_alone_bit_for_bit(kind):
    forms, results = _solved(kind)
    together = certified_answers(forms, results)
    for form, result, (answer, certified) in zip(forms, results, together):
        alone, alone_certified = certified_answers([form], [result])[0]
        for name in ("x", "s", "z"):
            np.testing.assert_array_equal(getattr(answer, name), getattr(alone, name))
        assert certified == alone_certified


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_polished_answers_are_optima_to_rounding_near_clarabels(kind):
    forms, results = _solved(kind)
    polished = 0
    for form, result, (answer, (residuals, failure)) in zip(forms, results, certified_answers(forms, results)):
        assert not failure
        if answer is result:
            continue
        polished += 1
        assert polishable(form, result) and answer.message.endswith("polished")
        assert max(residuals.values()) <= POLISHED_RTOL
        # its own certificate, recomputed: s in K, z in K*, the residuals at rounding
        assert max(certificate(form, answer.x, answer.s, answer.z)[0].values()) <= POLISHED_RTOL
        # Clarabel stopped within its tolerance of this point: the polish corrects the last digits only
        np.testing.assert_allclose(form.force_map @ answer.x, form.force_map @ result.x, rtol=0, atol=1e-4)
    assert polished >= 0.95 * len(forms)  # every one of these lines is, in fact (the undamped step misses some)


def test_a_polished_point_that_fails_its_certificate_leaves_clarabels_answer(monkeypatch):
    forms, results = _solved("fig2")
    honest = polish._polished

    def off_the_cones(forms_, results_, steps):  # a step that lands outside the second-order cones
        return [type(r)(r.kind, r.x, -r.s, r.z, r.iterations, r.solve_time, r.message)
                for r in honest(forms_, results_, steps)]

    monkeypatch.setattr(polish, "_polished", off_the_cones)
    for form, result, (answer, (residuals, failure)) in zip(forms, results, certified_answers(forms, results)):
        assert answer is result and not failure
        assert residuals == certificate(form, result.x, result.s, result.z)[0]


def test_later_rounds_polish_each_form_as_alone_bit_for_bit(monkeypatch):
    """The lines whose answers take the polish's later rounds (tests/data/stopped_short.jsonl), stacked with
    others: each answer the one its form gets alone, bit for bit, whichever forms share a round."""
    from tests.solver.test_stopped_short import LINES as SHORT

    docs = [json.loads(line) for line in SHORT[:9]] + _lines("mixed_fingertips", "min_torque")[:20]
    forms = service_forms([json.dumps(doc).encode() for doc in docs])
    results = [solve_conic(form, 10.0) for form in forms]
    honest, rounds = polish._polished, []

    def counted(forms_, results_, steps):  # a later round starts from polished points
        rounds.append(sum(r.message.endswith(", polished") for r in results_))
        return honest(forms_, results_, steps)

    monkeypatch.setattr(polish, "_polished", counted)
    together = certified_answers(forms, results)
    assert sum(rounds) >= 5  # forms that took a later round
    for form, result, (answer, certified) in zip(forms, results, together):
        alone, alone_certified = certified_answers([form], [result])[0]
        for name in ("x", "s", "z"):
            np.testing.assert_array_equal(getattr(answer, name), getattr(alone, name))
        assert certified == alone_certified

"""Warnings a planner can trust: judged from the grasp's own geometry, not from where the origin was put; no
friction-limit warning on a contact that carries nothing; far-from-link scaled to the hand model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import graspforce
import graspforce.solver
from graspforce.schemas.examples import RADIUS, fig2_dexterous, fig4_power
from graspforce.solver.checks import FRICTION_LIMIT_RTOL

DATA = Path(__file__).resolve().parents[1] / "data"


def codes(doc, code):
    return [w for w in doc["warnings"] if w["code"] == code]


def test_moving_the_origin_raises_no_normal_warning_and_changes_no_force():
    doc = fig2_dexterous()
    base = graspforce.optimize(doc)
    for origin in ([0.5, 0.5, 0.5], [0.0, 0.2, 0.0], [-1.0, 0.0, 3.0]):
        moved = fig2_dexterous()
        moved["object"]["origin"] = origin
        # the same load about the new origin: m' = m + (o - o') x f
        force = np.array(doc["wrench"][:3])
        moment = np.array(doc["wrench"][3:]) + np.cross(np.array(doc["object"]["origin"]) - origin, force)
        moved["wrench"] = force.tolist() + moment.tolist()
        answer = graspforce.optimize(moved)
        assert not codes(answer, "normal_points_away"), origin
        np.testing.assert_allclose(answer["contact_forces"], base["contact_forces"], rtol=1e-6, atol=1e-9)


def test_every_flipped_normal_of_fig2_is_named():
    doc = fig2_dexterous()
    for contact in doc["contacts"]:
        contact["normal"] = [-x for x in contact["normal"]]
        # the contacts lie on a sphere of radius R about the origin, the centroid of three at 120 degrees is its
        # centre: a flipped (outward) normal has (c - p) . n = -R
        p, n = np.array(contact["position"]), np.array(contact["normal"])
        assert (np.zeros(3) - p) @ n == pytest.approx(-RADIUS)
    answer = graspforce.analyze(doc)
    (warning,) = codes(answer, "normal_points_away")
    assert warning["contacts"] == [0, 1, 2]
    assert "internal grasp" in warning["message"]
    assert not codes(graspforce.analyze(fig2_dexterous()), "normal_points_away")


def test_one_flipped_normal_is_named_alone():
    doc = fig2_dexterous()
    doc["contacts"][1]["normal"] = [-x for x in doc["contacts"][1]["normal"]]
    (warning,) = codes(graspforce.analyze(doc), "normal_points_away")
    assert warning["contacts"] == [1]


def test_contacts_on_one_face_are_not_flagged():
    """Coplanar contacts with normals across the plane: (c - p) . n is zero up to rounding, never flagged."""
    doc = {"hand": {"fingers": []}, "contacts": [
        {"model": "point_friction", "mu": 0.5, "position": [x, y, 0.0], "normal": [0, 0, 1]}
        for x, y in ((0.1, 0.0), (0.0, 0.1), (-0.1, -0.1), (0.3, 0.7))], "wrench": [0, 0, -1, 0, 0, 0]}
    assert not codes(graspforce.analyze(doc), "normal_points_away")


def test_unloaded_contacts_are_not_at_their_friction_limit():
    answer = graspforce.optimize(fig4_power())
    assert answer["status"] == "optimal"
    normals = np.array([c["force"][0] for c in answer["contacts"]])
    # the fingertips carry nothing at the optimum: some micronewtons of solver noise against the palm's 4.9 N
    unloaded = {i for i, c in enumerate(answer["contacts"]) if np.abs(c["force"]).max() <= 1e-5 * normals.max()}
    assert unloaded == {0, 1, 2}
    assert all(answer["contacts"][i]["friction_margin"] < FRICTION_LIMIT_RTOL * normals.max() for i in unloaded)
    flagged = {i for w in codes(answer, "at_friction_limit") for i in w["contacts"]}
    assert not flagged & unloaded
    # a flagged contact carries load and sits at its limit
    for i in flagged:
        assert normals[i] > FRICTION_LIMIT_RTOL * normals.max()
        assert answer["contacts"][i]["friction_margin"] < FRICTION_LIMIT_RTOL * normals.max()
    # Fig. 2 at min torque: every contact is loaded and at its limit, every contact is named
    fig2 = graspforce.optimize(fig2_dexterous())
    assert codes(fig2, "at_friction_limit")[0]["contacts"] == [0, 1, 2]


def _tip_request(kind: str, position: list[float]) -> dict:
    text = (DATA / ("three_finger.xml" if kind == "mjcf" else "three_finger.urdf")).read_text()
    return {"hand": {kind: text}, "contacts": [{"model": "point_friction", "mu": 0.5, "link": "index_link3",
                                                 "position": position, "normal": [0, -1, 0]}],
            "wrench": [0, 1, 0, 0, 0, 0]}


@pytest.mark.parametrize("kind", ["mjcf", "urdf"])
def test_a_contact_given_in_link_coordinates_is_flagged(kind):
    # at q = 0 index_link3's frame is at (0, 0.11, -0.06) + (0, -0.04, 0.04) = (0, 0.07, -0.02); its phalanx is
    # |(0, -0.04, 0.04)| = 0.0566 m long, the longest of the model after a joint
    link_origin = np.array([0.0, 0.07, -0.02])
    tip = [0.0, 0.03, 0.0]  # on the fingertip, 4.5 cm from the link frame
    assert not codes(graspforce.analyze(_tip_request(kind, tip)), "contact_far_from_link")
    in_link_coordinates = (np.array(tip) - link_origin).tolist()  # (0, -0.04, 0.02): 11.7 cm from the frame
    (warning,) = codes(graspforce.analyze(_tip_request(kind, in_link_coordinates)), "contact_far_from_link")
    assert warning["contacts"] == [0]
    assert "0.117 m" in warning["message"] and "0.0566 m" in warning["message"]


def test_quality_shares_one_time_budget_across_its_programs(monkeypatch):
    """Each cone program of a quality report gets what the ones before it left, not the whole limit again."""
    import graspforce.solver.quality as quality_module
    from graspforce.solver.optimize.problem import MIN_SOLVE_BUDGET
    from graspforce.solver.quality import QualityOptions, evaluate_quality
    from tests.helpers import grasp_of

    class Clock:  # 0.15 s pass at every reading: the budget of 1 s is spent after a few programs
        now = 0.0

        @classmethod
        def perf_counter(cls):
            cls.now += 0.15
            return cls.now

    given = []
    real = quality_module.task_resistance

    def recorded(*args, time_limit, **kwargs):
        given.append(time_limit)
        return real(*args, time_limit=time_limit, **kwargs)

    monkeypatch.setattr(quality_module, "time", Clock)
    monkeypatch.setattr(quality_module, "task_resistance", recorded)
    analysis = graspforce.solver.analyze(grasp_of(fig2_dexterous()))
    evaluate_quality(analysis, QualityOptions(task_wrenches=((0, 0, -1, 0, 0, 0),) * 8, time_limit=1.0))
    assert len(given) == 8
    assert all(t < 1.0 for t in given)
    assert given == sorted(given, reverse=True) and given[-1] == MIN_SOLVE_BUDGET

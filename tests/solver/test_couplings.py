"""Couplings and synergies: URDF mimic joints, explicit hand.couplings, and SynGrasp-style synergy matrices.

Independent truths: the same hand written three ways (mimic URDF, joint chains with an explicit S, raw matrices
with W and J S) must be the same mechanism; a parallel gripper driven by one actuator is worked by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from graspforce.solver import analyze
from graspforce.solver.optimize import OptimizeOptions, optimize
from tests.helpers import grasp_of, same_span

pin = pytest.importorskip("pinocchio")

# a two-jaw gripper with a mimic follower, joints written out of alphabetical order on purpose
MIMIC_URDF = """<?xml version="1.0"?>
<robot name="gripper">
  <link name="hand"/><link name="zjaw"/><link name="ajaw"/><link name="zjaw_pad"/>
  <joint name="z_finger" type="prismatic"><parent link="hand"/><child link="zjaw"/>
    <origin xyz="0 0 0.05"/><axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="20" velocity="0.2"/></joint>
  <joint name="pad_mount" type="fixed"><parent link="zjaw"/><child link="zjaw_pad"/><origin xyz="0 0 0.01"/></joint>
  <joint name="a_finger" type="prismatic"><parent link="hand"/><child link="ajaw"/>
    <origin xyz="0 0 0.05"/><axis xyz="-1 0 0"/><limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
    <mimic joint="z_finger" multiplier="1" offset="0"/></joint>
</robot>
"""


def _pads(link_left="zjaw_pad", link_right="ajaw", **extra):
    return [{"name": "left", "model": "point_friction", "mu": 0.5, "position": [-0.03, 0, 0.06], "normal": [1, 0, 0],
             "direction": [0, 1, 0], "link": link_left, **extra},
            {"name": "right", "model": "point_friction", "mu": 0.5, "position": [0.03, 0, 0.06], "normal": [-1, 0, 0],
             "direction": [0, 1, 0], "link": link_right, **extra}]


def _chain_gripper(couplings=None):
    doc = {"hand": {"fingers": [
        {"name": "z", "joints": [{"name": "z_finger", "type": "prismatic", "axis": [1, 0, 0]}]},
        {"name": "a", "joints": [{"name": "a_finger", "type": "prismatic", "axis": [-1, 0, 0]}]}]},
        "contacts": [dict(c, finger=f) for c, f in zip(_pads(), ("z", "a"))], "wrench": [0, 0, -1.0, 0, 0, 0]}
    for c in doc["contacts"]:
        c.pop("link")
    if couplings is not None:
        doc["hand"]["couplings"] = couplings
    return doc


def test_urdf_columns_follow_the_file_and_mimic_becomes_s():
    doc = {"hand": {"urdf": MIMIC_URDF}, "joint_positions": {"z_finger": 0.01}, "contacts": _pads(),
           "wrench": [0, 0, -1.0, 0, 0, 0]}
    grasp = grasp_of(doc)
    assert grasp.joint_names == ("z_finger", "a_finger")  # file order, not Pinocchio's (alphabetical) one
    assert grasp.couplings.actuator_names == ("z_finger",) and grasp.couplings.source == "urdf mimic"
    np.testing.assert_allclose(grasp.couplings.S, [[1.0], [1.0]])
    assert not grasp.warnings  # a_finger follows z_finger (0.01, inside its limits)


def test_mimic_urdf_equals_joint_chains_with_explicit_s():
    model = grasp_of({"hand": {"urdf": MIMIC_URDF}, "contacts": _pads(), "wrench": [0, 0, -1.0, 0, 0, 0]})
    chain = grasp_of(_chain_gripper({"actuators": ["z_finger"], "S": [[1.0], [1.0]]}))
    np.testing.assert_allclose(model.W, chain.W, atol=1e-14)
    np.testing.assert_allclose(model.J, chain.J, atol=1e-14)
    np.testing.assert_allclose(model.J_act, chain.J_act, atol=1e-14)
    a, b = analyze(model), analyze(chain)
    assert a.dims == b.dims and a.connectivity == b.connectivity == 1
    for name in a.bases:
        assert same_span(a.bases[name], b.bases[name])
    wrench = np.array([0, 0, -1.0, 0, 0, 0])
    sa, sb = optimize(a, wrench), optimize(b, wrench)
    np.testing.assert_allclose(sa.tau, sb.tau, rtol=1e-7)
    np.testing.assert_allclose(sa.tau, [2.0], rtol=1e-6)  # fn = 1 N per jaw at mu = 0.5 for a 1 N load


def test_couplings_none_treats_joints_independently():
    doc = {"hand": {"urdf": MIMIC_URDF}, "contacts": _pads(), "options": {"couplings": "none"}}
    grasp = grasp_of(doc)
    assert grasp.couplings is None and grasp.z == 2
    assert analyze(grasp).connectivity == 2


def test_torque_limits_are_per_actuator():
    from graspforce.solver.errors import InvalidOptionsError
    a = analyze(grasp_of(_chain_gripper({"actuators": ["drive"], "S": [[1.0], [1.0]]})))
    wrench = np.array([0, 0, -1.0, 0, 0, 0])
    with pytest.raises(InvalidOptionsError) as e:
        optimize(a, wrench, OptimizeOptions(torque_limits=(5.0, 5.0)))
    assert "one per actuator" in e.value.message
    assert optimize(a, wrench, OptimizeOptions(torque_limits=(1.9,))).status.value == "infeasible"  # needs 2 N
    assert optimize(a, wrench, OptimizeOptions(torque_limits=(2.1,))).status.value == "optimal"


def _synergy_hand():
    """A SynGrasp-style example: three 3R fingers on a sphere driven by two synergies (a closing and a spreading
    postural synergy), the columns of S written joint by joint."""
    from graspforce.schemas.examples import fig2_dexterous
    doc = fig2_dexterous()
    S = np.zeros((9, 2))
    S[[1, 2, 4, 5, 7, 8], 0] = [1.0, 0.8, 1.0, 0.8, 1.2, 0.6]  # flexion synergy
    S[[0, 3, 6], 1] = [1.0, -1.0, 0.5]  # spread synergy
    return doc, S


def test_synergies_through_couplings_equal_raw_matrices_with_js():
    doc, S = _synergy_hand()
    doc["hand"]["couplings"] = {"actuators": ["close", "spread"], "S": S.tolist()}
    coupled = grasp_of(doc)
    raw_doc = {"matrices": {"W": coupled.W.tolist(), "J": (coupled.J @ S).tolist()},
               "contacts": [{"model": c["model"], "mu": c["mu"]} for c in doc["contacts"]], "wrench": doc["wrench"]}
    raw = grasp_of(raw_doc)
    a, b = analyze(coupled), analyze(raw)
    assert (a.rank_J, a.rank_A, a.connectivity, a.dims) == (b.rank_J, b.rank_A, b.connectivity, b.dims)
    assert a.m == 2 and coupled.m == 9
    for name in a.bases:
        assert same_span(a.bases[name], b.bases[name])
    wrench = np.array(doc["wrench"])
    sa, sb = optimize(a, wrench), optimize(b, wrench)
    assert sa.status.value == sb.status.value
    if sa.status.value == "optimal":
        np.testing.assert_allclose(sa.tau, sb.tau, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(sa.tau, S.T @ (coupled.J.T @ sa.f), atol=1e-12)


def test_synergy_stiffness_adds_to_the_compliance():
    """SynGrasp's SGgraspStiffness with synergies: Keq = (Kc^-1 + J Kq^-1 J^T + J S Kz^-1 S^T J^T)^-1."""
    from graspforce.solver.compliance import solve_compliance
    from graspforce.solver.metric import Metric
    doc, S = _synergy_hand()
    kz = np.array([4.0, 9.0])
    doc["hand"]["couplings"] = {"actuators": ["close", "spread"], "S": S.tolist(), "stiffness": kz.tolist()}
    grasp = grasp_of(doc)
    kc = np.full(grasp.n, 1500.0)
    kq = np.linspace(2.0, 6.0, grasp.m)
    sol = solve_compliance(analyze(grasp, metric=Metric.from_stiffness(kc)), np.zeros(6), 1.0 / kq)
    J = grasp.J
    Keq = np.linalg.inv(np.diag(1 / kc) + J @ np.diag(1 / kq) @ J.T + J @ S @ np.diag(1 / kz) @ S.T @ J.T)
    np.testing.assert_allclose(sol.grasp_stiffness, grasp.W @ Keq @ grasp.W.T, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("couplings,field,text", [
    ({"actuators": ["a"], "S": [[1.0]]}, "hand.couplings.S", "2 rows"),
    ({"actuators": ["a", "b"], "S": [[1.0, 0.0], [1.0, 0.0]]}, "hand.couplings.S", "moves no joint"),
    ({"actuators": ["a"], "S": [[1.0], [1.0]], "stiffness": [1.0, 2.0]}, "hand.couplings.stiffness", "z = 1"),
])
def test_bad_couplings_name_the_field(couplings, field, text):
    from graspforce.solver.errors import InvalidGraspError
    with pytest.raises(InvalidGraspError) as e:
        grasp_of(_chain_gripper(couplings))
    assert e.value.field == field and text in e.value.message

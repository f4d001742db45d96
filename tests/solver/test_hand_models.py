"""Hand models (URDF, MJCF) through Pinocchio: same grasp as the joint-chain form, J against finite differences of
Pinocchio's own forward kinematics, and clear errors for bad models."""

import copy
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from graspforce.schemas.examples import fig2_dexterous  # noqa: E402
from graspforce.solver import analyze  # noqa: E402
from graspforce.solver.errors import InvalidGraspError  # noqa: E402
from graspforce.solver.hand_models import load_hand_model  # noqa: E402
from graspforce.solver.optimize import optimize  # noqa: E402
from tests.helpers import grasp_of, random_rotation, rotation_log, same_span  # noqa: E402

DATA = Path(__file__).parent.parent / "data"
URDF = (DATA / "three_finger.urdf").read_text()
MJCF = (DATA / "three_finger.xml").read_text()


def model_document(kind: str, text: str) -> dict:
    doc = fig2_dexterous()
    doc["hand"] = {kind: text}
    for c in doc["contacts"]:
        c["link"] = f"{c.pop('finger')}_link3"
    return doc


@pytest.mark.parametrize("kind,text", [("urdf", URDF), ("mjcf", MJCF)])
def test_model_equals_joint_chain_form(kind, text):
    chain_doc = fig2_dexterous()
    chain, model = grasp_of(chain_doc), grasp_of(model_document(kind, text))
    np.testing.assert_allclose(model.W, chain.W, atol=1e-14)
    np.testing.assert_allclose(model.J, chain.J, atol=1e-12)
    assert model.joint_names == chain.joint_names
    a, b = analyze(chain), analyze(model)
    assert a.dims == b.dims and a.grasp_type == b.grasp_type
    for name in a.bases:
        assert same_span(a.bases[name], b.bases[name])
    wrench = np.array(chain_doc["wrench"])
    assert optimize(b, wrench).objective_value == pytest.approx(optimize(a, wrench).objective_value, rel=1e-7)


MIXED_URDF = """<?xml version="1.0"?>
<robot name="mixed">
  <link name="base"/>
  <link name="l1"/><link name="l2"/><link name="l3"/><link name="tip"/>
  <joint name="spin" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0.01 0.02 0.03" rpy="0.3 -0.2 0.5"/><axis xyz="0 0.6 0.8"/></joint>
  <joint name="slide" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.05 0 0.01" rpy="0 0.4 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="bend" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.04 0" rpy="-0.7 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="glued" type="fixed"><parent link="l3"/><child link="tip"/>
    <origin xyz="0.03 0.01 0" rpy="0.2 0.2 0.2"/></joint>
</robot>
"""



@pytest.mark.parametrize("seed", range(5))
def test_jacobian_matches_pinocchio_finite_differences(seed):
    rng = np.random.default_rng(seed)
    hand = load_hand_model("urdf", MIXED_URDF)
    positions = {"spin": float(rng.uniform(-3, 3)), "slide": float(rng.uniform(-0.5, 0.5)), "bend": float(rng.uniform(-2, 2))}
    R_base, p_base = random_rotation(rng), rng.normal(0, 0.1, 3)
    x, y, z = (R_base[2, 1] - R_base[1, 2]), (R_base[0, 2] - R_base[2, 0]), (R_base[1, 0] - R_base[0, 1])
    w = np.sqrt(max(1e-16, 1 + np.trace(R_base))) / 2
    quaternion = [x / (4 * w), y / (4 * w), z / (4 * w), w]
    links = ["tip", "l2", "l1", "base"]
    models = ["soft_finger", "point_friction", "line", "point_frictionless"]
    contacts = []
    model, data = hand.model, hand.model.createData()

    def world_placement(q, link):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        M = data.oMf[model.getFrameId(link)]
        return R_base @ M.rotation, R_base @ M.translation + p_base

    q0 = hand.configuration(positions)
    for link, kind in zip(links, models):
        R, t = world_placement(q0, link)
        contact = {"model": kind, "position": list(t + R @ rng.normal(0, 0.02, 3)), "normal": list(rng.normal(size=3)),
                   "direction": list(rng.normal(size=3)), "mu": 0.5, "link": link}
        contact.update({"soft_finger": {"torsion": 0.01}, "line": {"length": 0.02}}.get(kind, {}))
        if kind == "point_frictionless":
            contact.pop("mu")
        contacts.append(contact)
    doc = {"hand": {"urdf": MIXED_URDF}, "joint_positions": positions, "contacts": contacts,
           "base_pose": {"position": list(p_base), "quaternion": quaternion}, "object": {"origin": [0.01, -0.02, 0.0]}}
    grasp = grasp_of(doc)
    assert grasp.joint_names == ("spin", "slide", "bend") and list(grasp.prismatic) == [False, True, False]
    h = 1e-6
    J_fd = np.zeros_like(grasp.J)
    for col, name in enumerate(grasp.joint_names):
        plus, minus = dict(positions), dict(positions)
        plus[name] += h
        minus[name] -= h
        qp, qm = hand.configuration(plus), hand.configuration(minus)
        for c, s, link in zip(grasp.contacts, grasp.contact_slices, links):
            R0, t0 = world_placement(q0, link)
            local = R0.T @ (c.position - t0)  # the contact point is fixed on its link
            Rp, tp = world_placement(qp, link)
            Rm, tm = world_placement(qm, link)
            velocity = ((tp + Rp @ local) - (tm + Rm @ local)) / (2 * h)
            omega = rotation_log(Rp @ Rm.T) / (2 * h)
            forces, moments = c.component_axes()
            J_fd[s.start:s.start + len(forces), col] = forces @ velocity
            J_fd[s.start + len(forces):s.stop, col] = moments @ omega
    np.testing.assert_allclose(grasp.J, J_fd, atol=1e-7)
    assert np.all(grasp.J[-1] == 0)  # the base link does not move


@pytest.mark.parametrize("kind,text,field", [
    ("urdf", "<robot name='x'><link name='a'>", "hand.urdf"),
    ("urdf", "<nope/>", "hand.urdf"),
    ("mjcf", "<mujoco><include file='/etc/passwd'/><worldbody/></mujoco>", "hand.mjcf"),
    ("urdf", "<!DOCTYPE r [<!ENTITY e SYSTEM 'file:///etc/passwd'>]><robot name='r'><link name='a'>&e;</link></robot>", "hand.urdf"),
])
def test_bad_models(kind, text, field):
    with pytest.raises(InvalidGraspError) as e:
        load_hand_model(kind, text)
    assert e.value.field == field


def test_unknown_link_and_joint_name_their_field():
    doc = model_document("urdf", URDF)
    doc["contacts"][1]["link"] = "pinky_link3"
    with pytest.raises(InvalidGraspError) as e:
        grasp_of(doc)
    assert e.value.field == "contacts[1].link" and "pinky_link3" in e.value.message
    doc = model_document("urdf", URDF)
    doc["joint_positions"] = {"index_abd": 0.1, "wrist": 0.3}
    with pytest.raises(InvalidGraspError) as e:
        grasp_of(doc)
    assert e.value.field == "joint_positions.wrist"


def test_parsed_models_are_cached():
    assert load_hand_model("urdf", URDF) is load_hand_model("urdf", copy.copy(URDF))

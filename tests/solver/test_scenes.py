"""Grasps from MuJoCo scenes, against MuJoCo itself: the contacts, W and J against a plain statement from
data.contact and mj_jac (both geom orders), and MuJoCo's physics as the referee: the returned torques hold the
object, the wrong ones drop it, and the settled contact forces satisfy graspforce's equilibrium."""

from __future__ import annotations

import base64
import copy
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import graspforce
from graspforce.schemas.scene_examples import SCENE_EXAMPLES, jaw_box, three_finger_ball
from tests.helpers import grasp_of
from tests.reference_socp import reference_solve

mujoco = pytest.importorskip("mujoco")


def compiled(request: dict):
    model = mujoco.MjModel.from_xml_string(request["scene"]["mjcf"])
    return model, mujoco.MjData(model)


def object_bodies(model, body: int) -> set[int]:
    inside = {body}
    for b in range(body + 1, model.nbody):
        if model.body_parentid[b] in inside:
            inside.add(b)
    return inside


def mujoco_statement(request: dict, qpos=None):
    """W (6, n), J (n, m) and the contact list written from MuJoCo's calls alone: every contact between the object
    and something else, its normal turned into the object, t2 = n x t1, J rows from mj_jac at the contact point."""
    model, data = compiled(request)
    if qpos is not None:
        data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    obj = model.body(request["scene"]["object"]).id
    inside = object_bodies(model, obj)
    origin = np.array(data.subtree_com[obj])
    answer = graspforce.analyze(request if qpos is None else with_qpos(request, qpos))
    dofs = [model.jnt_dofadr[model.joint(name).id] for name in answer["joint_names"]]
    rows, columns, contacts = [], [], []
    for i in range(data.ncon):
        c = data.contact[i]
        first = model.geom_bodyid[c.geom1] in inside
        if first == (model.geom_bodyid[c.geom2] in inside):
            continue
        frame = c.frame.reshape(3, 3)
        n = -frame[0] if first else frame[0]
        t1 = frame[1]
        t2 = np.cross(n, t1)
        other = model.geom_bodyid[c.geom2 if first else c.geom1]
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jac(model, data, jacp, jacr, c.pos, other)
        forces = [n, t1, t2][:min(c.dim, 3)]
        moments = {1: [], 3: [], 4: [n], 6: [n, t1, t2]}[c.dim]
        for a in forces:
            rows.append(a @ jacp[:, dofs])
            columns.append(np.r_[a, np.cross(c.pos - origin, a)])
        for e in moments:
            rows.append(e @ jacr[:, dofs])
            columns.append(np.r_[np.zeros(3), e])
        contacts.append({"index": i, "first": first, "normal": n, "frame": np.array([n, t1, t2]), "dim": int(c.dim)})
    return np.array(columns).T, np.array(rows), contacts, answer


def with_qpos(request: dict, qpos) -> dict:
    out = copy.deepcopy(request)
    out["scene"]["qpos"] = [float(x) for x in qpos]
    return out


def object_first(request: dict) -> dict:
    """The same scene with the object's body written first: its geom gets the lower id, so MuJoCo makes it geom1."""
    root = ET.fromstring(request["scene"]["mjcf"])
    world = root.find("worldbody")
    body = next(b for b in world.findall("body") if b.get("name") == request["scene"]["object"])
    world.remove(body)
    world.insert(0, body)
    out = copy.deepcopy(request)
    out["scene"]["mjcf"] = ET.tostring(root, encoding="unicode")
    return out


@pytest.mark.parametrize("name", sorted(SCENE_EXAMPLES))
@pytest.mark.parametrize("order", ["as written", "object first"])
def test_contacts_W_and_J_are_mujocos(name, order):
    request = SCENE_EXAMPLES[name]()
    if order == "object first":
        request = object_first(request)
    W, J, contacts, answer = mujoco_statement(request)
    assert contacts, "the example touches"
    np.testing.assert_allclose(answer["matrices"]["W"], W, atol=1e-12)
    np.testing.assert_allclose(answer["matrices"]["J"], J, atol=1e-12)
    for c, slice_, reported in zip(contacts, answer["contact_slices"], answer["scene"]["contacts"]):
        np.testing.assert_allclose(slice_["frame"]["n"], c["normal"], atol=1e-12)
        assert reported["condim"] == c["dim"]


def test_the_examples_have_the_object_as_geom1_and_as_geom2():
    """MuJoCo orders a contact's geoms by type and id: across the examples and both orders, the object is geom1
    (its normal negated) in some contacts and geom2 in others, so both branches of the rule are checked above."""
    seen = set()
    for make in SCENE_EXAMPLES.values():
        for request in (make(), object_first(make())):
            seen |= {c["first"] for c in mujoco_statement(request)[2]}
    assert seen == {True, False}


def test_scene_defaults_are_the_objects_centre_of_mass_and_weight():
    request = jaw_box()
    model, data = compiled(request)
    mujoco.mj_forward(model, data)
    box = model.body("box").id
    answer = graspforce.optimize(request)
    np.testing.assert_allclose(answer["scene"]["origin"], data.subtree_com[box], atol=1e-15)
    assert answer["scene"]["mass"] == pytest.approx(model.body_subtreemass[box])
    # the optimum is the one of the box's weight as an explicit wrench
    explicit = copy.deepcopy(request)
    explicit["wrench"] = [0.0, 0.0, -9.81 * 0.1, 0.0, 0.0, 0.0]
    assert graspforce.optimize(explicit)["objective_value"] == pytest.approx(answer["objective_value"], rel=1e-12)
    # and the cvxpy statement of the same grasp agrees
    status, value, _ = reference_solve(grasp_of_scene(request), np.array(explicit["wrench"]), objective="min_force",
                                       min_margin=0.1)
    assert status == "optimal" and answer["objective_value"] == pytest.approx(value, rel=1e-6)


def grasp_of_scene(request: dict):
    from graspforce.schemas.to_solver import to_grasp
    from graspforce.schemas.requests import OptimizeRequest

    return to_grasp(OptimizeRequest.model_validate(request))


def test_the_reported_contacts_resend_as_a_model_hand_request():
    """scene.contacts[].contact is the contact as a request gives it: the hand alone (hand.mjcf) with those
    contacts is the same grasp (W, J) as the scene."""
    request = jaw_box()
    answer = graspforce.analyze(request)
    root = ET.fromstring(request["scene"]["mjcf"])
    world = root.find("worldbody")
    world.remove(next(b for b in world.findall("body") if b.get("name") == "box"))
    resent = {"hand": {"mjcf": ET.tostring(root, encoding="unicode")}, "object": {"origin": answer["scene"]["origin"]},
              "contacts": [c["contact"] for c in answer["scene"]["contacts"]]}
    again = graspforce.analyze(resent)
    np.testing.assert_allclose(again["matrices"]["W"], answer["matrices"]["W"], atol=1e-12)
    np.testing.assert_allclose(again["matrices"]["J"], answer["matrices"]["J"], atol=1e-12)


# --- MuJoCo's physics as the referee -------------------------------------------------------------------------------

def simulate(request: dict, torques: dict[str, float], seconds: float = 1.0):
    """The object's displacement [m] and rotation [rad] after ``seconds`` with ``torques`` applied to the hand's
    joints, the hand's own weight compensated (gravcomp) and the object free under gravity; and the final state."""
    model, data = compiled(request)
    obj = model.body(request["scene"]["object"]).id
    inside = object_bodies(model, obj)
    for b in range(1, model.nbody):
        if b not in inside:
            model.body_gravcomp[b] = 1.0
    mujoco.mj_forward(model, data)
    start, turn = data.xpos[obj].copy(), data.xquat[obj].copy()
    for name, tau in torques.items():
        data.qfrc_applied[model.jnt_dofadr[model.joint(name).id]] = tau
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
    rotation = np.zeros(3)
    mujoco.mju_subQuat(rotation, data.xquat[obj], turn)
    return float(np.linalg.norm(data.xpos[obj] - start)), float(np.linalg.norm(rotation)), model, data


HELD = {"jaw_box": jaw_box, "three_finger_ball": three_finger_ball}


@pytest.mark.parametrize("name", sorted(HELD))
def test_the_returned_torques_hold_the_object_and_wrong_ones_drop_it(name):
    request = HELD[name]()
    answer = graspforce.optimize(request)
    assert answer["status"] == "optimal"
    torques = dict(zip(answer["joint_names"], answer["joint_torques"]))
    moved, turned, _, _ = simulate(request, torques)
    assert moved < 1e-3 and turned < 1e-2, (moved, turned)
    negated, _, _, _ = simulate(request, {k: -v for k, v in torques.items()})
    assert negated > 1e-2, negated  # the hand lets go: the object falls
    # at the friction limit (no margin), half the torques cannot hold the weight: it slips
    limit = copy.deepcopy(request)
    limit["options"]["min_friction_margin"] = 0.0
    at_limit = graspforce.optimize(limit)
    halved, _, _, _ = simulate(request, {k: 0.5 * v for k, v in zip(at_limit["joint_names"], at_limit["joint_torques"])})
    assert halved > 1e-2, halved


#: MuJoCo's contacts are soft: after settling, the object still moves by less than a micrometre a step, and its
#: residual acceleration leaves W f + w and J^T f - tau at about 1e-4 of the weight; 1e-3 is the bound stated here.
SETTLED_RTOL = 1e-3


@pytest.mark.parametrize("name", sorted(HELD))
def test_mujocos_settled_contact_forces_satisfy_graspforces_equilibrium(name):
    request = HELD[name]()
    answer = graspforce.optimize(request)
    torques = dict(zip(answer["joint_names"], answer["joint_torques"]))
    _, _, model, data = simulate(request, torques, seconds=1.0)
    W, J, contacts, settled = mujoco_statement(request, qpos=data.qpos.copy())
    # MuJoCo's contact forces (on geom2, in its contact frame) as forces on the object, in graspforce's frames
    f = []
    for c in contacts:
        result = np.zeros(6)
        mujoco.mj_contactForce(model, data, c["index"], result)
        mj_frame = data.contact[c["index"]].frame.reshape(3, 3)
        sign = -1.0 if c["first"] else 1.0  # geom1 is the object: the force on it is minus MuJoCo's
        force, moment = sign * (mj_frame.T @ result[:3]), sign * (mj_frame.T @ result[3:])
        ours = c["frame"]
        f.extend((ours @ force)[:min(c["dim"], 3)])
        f.extend({1: [], 3: [], 4: (ours @ moment)[:1], 6: ours @ moment}[c["dim"]])
    f = np.array(f)
    weight = np.array(settled["scene"]["mass"] * np.asarray(model.opt.gravity))
    w = np.r_[weight, np.zeros(3)]  # about the centre of mass, the scene's origin
    scale = np.linalg.norm(weight)
    assert np.linalg.norm(W @ f + w) <= SETTLED_RTOL * scale
    tau = np.array([torques[name] for name in settled["joint_names"]])
    lever = max(np.abs(J).max(), 1e-12)
    assert np.abs(J.T @ f - tau).max() <= SETTLED_RTOL * scale * lever


# --- the request: locked joints, names, refusals -------------------------------------------------------------------

def test_locked_joints_leave_their_columns_out():
    request = three_finger_ball()
    full = graspforce.analyze(request)
    request["locked_joints"] = ["f0_hinge", "f2_hinge"]
    locked = graspforce.analyze(request)
    keep = [i for i, n in enumerate(full["joint_names"]) if n not in ("f0_hinge", "f2_hinge")]
    assert locked["joint_names"] == [full["joint_names"][i] for i in keep]
    np.testing.assert_allclose(locked["matrices"]["J"], np.array(full["matrices"]["J"])[:, keep], atol=0)
    assert locked["scene"]["locked_joints"] == ["f0_hinge", "f2_hinge"]
    request["locked_joints"] = ["f9_hinge"]
    with pytest.raises(graspforce.RequestError) as caught:
        graspforce.analyze(request)
    assert caught.value.errors[0]["field"] == "locked_joints.f9_hinge"


def test_locked_joints_of_a_model_hand():
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "data" / "three_finger.xml").read_text()
    doc = {"hand": {"mjcf": text}, "contacts": [{"model": "point_friction", "mu": 0.5, "link": "index_link3",
                                                 "position": [0.0, 0.03, 0.0], "normal": [0, -1, 0]}]}
    full = graspforce.analyze(doc)
    doc["locked_joints"] = ["index_abd"]
    locked = graspforce.analyze(doc)
    assert "index_abd" not in locked["joint_names"] and locked["m"] == full["m"] - 1
    j = full["joint_names"].index("index_abd")
    np.testing.assert_allclose(locked["matrices"]["J"], np.delete(np.array(full["matrices"]["J"]), j, axis=1), atol=0)


def test_an_unnamed_free_joint_is_named_by_its_body():
    doc = {"hand": {"mjcf": "<mujoco><worldbody><body name='box'><freejoint/><geom size='0.1'/></body></worldbody>"
                            "</mujoco>"},
           "contacts": [{"model": "point_friction", "mu": 0.5, "link": "box", "position": [0, 0, 0],
                         "normal": [0, 0, 1]}]}
    with pytest.raises(graspforce.RequestError) as caught:
        graspforce.analyze(doc)
    assert "the free joint of body 'box'" in caught.value.errors[0]["message"]


def refusal(request: dict) -> dict:
    with pytest.raises(graspforce.RequestError) as caught:
        graspforce.analyze(request)
    assert caught.value.status == 422
    return caught.value.errors[0]


def test_scene_refusals_name_the_field():
    request = jaw_box()
    unknown = copy.deepcopy(request)
    unknown["scene"]["object"] = "cup"
    error = refusal(unknown)
    assert error["field"] == "scene.object" and "'cup'" in error["message"] and "box" in error["message"]
    apart = copy.deepcopy(request)
    apart["joint_positions"] = {"left_slide": -0.01, "right_slide": -0.01}  # both pads 1 cm back
    error = refusal(apart)
    assert error["field"] == "scene.object" and "touches nothing" in error["message"]
    assert "0.0099 m apart" in error["message"] and "box" in error["message"]  # the closest pair, 9.9 mm apart
    wrong = copy.deepcopy(request)
    wrong["scene"]["qpos"] = [0.0] * 3
    assert refusal(wrong)["field"] == "scene.qpos"
    missing = copy.deepcopy(request)
    missing["scene"]["mjcf"] = missing["scene"]["mjcf"].replace(
        "<worldbody>", "<asset><mesh name='m' file='palm.stl'/></asset><worldbody>")
    error = refusal(missing)
    assert error["field"] == "scene.assets" and "palm.stl" in error["message"]
    bad = copy.deepcopy(missing)
    bad["scene"]["assets"] = {"palm.stl": "not base64!"}
    assert refusal(bad)["field"] == "scene.assets.palm.stl"
    included = copy.deepcopy(request)
    included["scene"]["mjcf"] = included["scene"]["mjcf"].replace("<worldbody>", "<include file='x.xml'/><worldbody>")
    assert refusal(included)["field"] == "scene.mjcf"
    both = copy.deepcopy(request)
    both["contacts"] = [{"model": "point_friction", "mu": 0.5, "position": [0, 0, 0], "normal": [0, 0, 1]}]
    assert refusal(both)["field"] == "contacts"
    big = copy.deepcopy(request)
    big["scene"]["assets"] = {"big.bin": base64.b64encode(b"\0" * 2048).decode()}
    with pytest.raises(graspforce.RequestError) as caught:
        graspforce.analyze(big, limits=graspforce.RequestLimits(max_asset_bytes=1024))
    assert caught.value.errors[0]["field"] == "scene.assets"


def test_a_scene_with_no_hand_joints_is_answered_as_a_palm_grasp():
    """A box on a table and nothing else: every contact is palm-like, J has no columns, the table carries it."""
    mjcf = SCENE_EXAMPLES["finger_on_table"]()["scene"]["mjcf"]
    root = ET.fromstring(mjcf)
    world = root.find("worldbody")
    world.remove(next(b for b in world.findall("body") if b.get("name") == "finger"))
    answer = graspforce.optimize({"scene": {"mjcf": ET.tostring(root, encoding="unicode"), "object": "box"}})
    assert answer["m"] == 0 and answer["status"] == "optimal" and answer["grasp_type"] == "power"
    assert all(c["body"] == "world" for c in answer["scene"]["contacts"])


def test_soft_rolling_contacts_match_the_independent_statement():
    """MuJoCo's condim-6 pad: soft_rolling contacts; the optimum against the cvxpy statement of that cone."""
    request = SCENE_EXAMPLES["rolling_pad"]()
    answer = graspforce.optimize(request)
    assert {c["condim"] for c in answer["scene"]["contacts"]} == {6}
    assert {s["model"] for s in answer["contact_slices"]} == {"soft_rolling"}
    weight = np.array([0.0, 0.0, -9.81 * 0.05, 0.0, 0.0, 0.0])  # the 50 g ball, about its centre
    status, value, _ = reference_solve(grasp_of_scene(request), weight, objective="min_force", min_normal=0.5)
    assert status == "optimal" and answer["objective_value"] == pytest.approx(value, rel=1e-6)


def test_soft_rolling_as_a_plain_contact_model():
    doc = {"hand": {"fingers": [{"name": "f", "joints": [{"name": "s", "type": "prismatic", "axis": [0, 0, -1]}]}]},
           "contacts": [{"model": "soft_rolling", "mu": 0.8, "torsion": 0.01, "rolling": 0.002, "finger": "f",
                         "position": [0, 0, 0.02], "normal": [0, 0, -1]},
                        {"model": "soft_rolling", "mu": 0.8, "torsion": 0.01, "rolling": 0.002,
                         "position": [0, 0, -0.02], "normal": [0, 0, 1]}],
           "wrench": [0.1, 0.0, -0.5, 0.0, 0.001, 0.0001], "options": {"objective": "min_force",
                                                                     "min_normal_force": 0.2}}
    answer = graspforce.optimize(doc)
    status, value, _ = reference_solve(grasp_of(doc), np.array(doc["wrench"]), objective="min_force", min_normal=0.2)
    assert answer["status"] == status == "optimal"
    assert answer["objective_value"] == pytest.approx(value, rel=1e-6)
    for cone in ("pyramid",):
        doc["options"]["friction_cone"] = cone
        pyramid = graspforce.optimize(doc)
        assert pyramid["status"] == "optimal" and pyramid["objective_value"] >= value * (1 - 1e-6)
    quality = graspforce.quality({k: v for k, v in doc.items() if k != "options"})
    assert quality["quality"]["closure_margin"] is not None


def test_mutated_scenes_are_answered_or_refused_cleanly():
    """Hundreds of mutated example scenes (numbers made extreme, elements duplicated or cut, types, condims,
    replicate bombs, friction changed): each is answered or refused with a 422, never anything else, and none
    crashes the process (the compile runs apart, bounded in count, time and memory)."""
    import random
    import re

    rng = random.Random(20261217)

    def mutate(text: str) -> str:
        for _ in range(rng.randint(1, 3)):
            kind = rng.randrange(6)
            if kind == 0:
                numbers = list(re.finditer(r"-?\d+\.?\d*(e-?\d+)?", text))
                if numbers:
                    m = rng.choice(numbers)
                    text = text[:m.start()] + rng.choice(["0", "-1", "1e9", "1e-12", "nan", "inf", "3"]) + text[m.end():]
            elif kind == 1:
                i = rng.randrange(len(text))
                text = text[:i] + text[i + rng.randint(1, 20):]
            elif kind == 2:
                tags = list(re.finditer(r"<(body|geom|joint)[^>]*/?>", text))
                if tags:
                    m = rng.choice(tags)
                    text = text[:m.end()] + m.group(0) + text[m.end():]
            elif kind == 3:
                text = re.sub(r'type="\w+"', lambda m: 'type="%s"' % rng.choice(
                    ["hinge", "slide", "ball", "free", "box", "sphere", "mesh", "plane", "capsule", "cylinder"]),
                    text, count=rng.randint(1, 3))
            elif kind == 4:
                text = text.replace('condim="', 'condim="%d' % rng.choice([0, 1, 2, 5, 7]), 1)
            else:
                i = text.find("<worldbody>") + len("<worldbody>")
                count = rng.choice([2, 50, 3000, 10 ** 6])
                text = text[:i] + f'<replicate count="{count}"><geom size=".01"/></replicate>' + text[i:]
        return text

    outcomes = {"answered": 0, "refused": 0}
    for _ in range(300):
        request = SCENE_EXAMPLES[rng.choice(sorted(SCENE_EXAMPLES))]()
        request["scene"]["mjcf"] = mutate(request["scene"]["mjcf"])
        try:
            graspforce.optimize(request)
            outcomes["answered"] += 1
        except graspforce.RequestError as exc:
            assert exc.status == 422, exc.problem
            assert exc.errors[0]["field"].startswith(("scene", "$")), exc.errors
            outcomes["refused"] += 1
    assert outcomes["answered"] > 20 and outcomes["refused"] > 100, outcomes


def test_a_hand_body_without_a_name_is_still_moved_by_its_joint():
    """The contact's link is the other geom's body by id: an unnamed finger body gives the same J as a named one."""
    request = jaw_box()
    named = graspforce.analyze(request)
    unnamed = copy.deepcopy(request)
    unnamed["scene"]["mjcf"] = unnamed["scene"]["mjcf"].replace('<body name="left" ', "<body ")
    answer = graspforce.analyze(unnamed)
    assert {c["body"] for c in answer["scene"]["contacts"]} == {"body2", "right"}
    np.testing.assert_allclose(answer["matrices"]["J"], named["matrices"]["J"], atol=0)

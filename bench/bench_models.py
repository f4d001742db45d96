"""A URDF hand request beside the same grasp in joint-chain form (in-process, the model already parsed), and a
MuJoCo scene request beside the same grasp sent as an MJCF hand with the contacts the scene reports.

All: validate the request, build the grasp, analyze and optimize. Target: URDF at most 2x the chain form.
Run: make bench-models  (or: python -m bench.bench_models)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from bench.timing import fmt_us, median_seconds
from graspforce.schemas.to_solver import to_grasp, to_options
from graspforce.schemas.examples import fig2_dexterous
from graspforce.schemas.requests import GraspRequest
from graspforce.solver import analyze
from graspforce.solver.optimize import optimize

DATA = Path(__file__).parent.parent / "tests" / "data"


def serve(body: bytes) -> float:
    request = GraspRequest.model_validate_json(body)
    solution = optimize(analyze(to_grasp(request)), np.array(request.wrench), to_options(request, 1.0))
    return solution.objective_value


def main() -> None:
    chain = fig2_dexterous()
    results = {"joint chains": json.dumps(chain).encode()}
    for kind, name in (("urdf", "three_finger.urdf"), ("mjcf", "three_finger.xml")):
        doc = fig2_dexterous()
        doc["hand"] = {kind: (DATA / name).read_text()}
        for c in doc["contacts"]:
            c["link"] = f"{c.pop('finger')}_link3"
        results[kind] = json.dumps(doc).encode()
    base = None
    for label, body in results.items():
        value = serve(body)  # the first call parses and caches the model
        seconds = median_seconds(lambda: serve(body), min_time=0.5)
        base = base or seconds
        print(f"Fig. 2 hand as {label:12s}: {fmt_us(seconds)} per request ({seconds / base:.2f}x the chain form), "
              f"objective {value:.9g}")
    # a model seen for the first time: parsed (URDF) or compiled (MJCF) before it is cached
    from graspforce.solver import hand_models
    for kind, name in (("urdf", "three_finger.urdf"), ("mjcf", "three_finger.xml")):
        text = (DATA / name).read_text()

        def cold():
            hand_models._cache.clear()
            hand_models.load_hand_model(kind, text)
        print(f"first request with a new {kind} model: {fmt_us(median_seconds(cold, min_time=0.5))} to parse it")
    scenes()


def scenes() -> None:
    """The jaw-gripper scene: per request (compiled scene cached; set qpos, mj_forward, read the contacts) and at
    first sight (compiled apart, under bounds), against the same grasp as hand.mjcf + contacts."""
    import xml.etree.ElementTree as ET

    from graspforce.app.limits import RequestLimits
    from graspforce.app.services import run_json
    from graspforce.schemas.scene_examples import jaw_box
    from graspforce.solver.hand_models import scene as scene_module

    limits = RequestLimits()
    request = jaw_box()
    answer = run_json("optimize", json.dumps(request), limits)
    root = ET.fromstring(request["scene"]["mjcf"])
    world = root.find("worldbody")
    world.remove(next(b for b in world.findall("body") if b.get("name") == "box"))
    as_hand = {"hand": {"mjcf": ET.tostring(root, encoding="unicode")}, "object": {"origin": answer["scene"]["origin"]},
               "contacts": [c["contact"] for c in answer["scene"]["contacts"]],
               "wrench": [0.0, 0.0, -9.81 * answer["scene"]["mass"], 0.0, 0.0, 0.0], "options": request["options"]}
    bodies = {"scene": json.dumps(request), "hand.mjcf + contacts": json.dumps(as_hand),
              "joint chains + contacts": json.dumps(_as_joint_chains(request, answer))}
    values = {label: run_json("optimize", body, limits)["objective_value"] for label, body in bodies.items()}
    seconds = {label: median_seconds(lambda: run_json("optimize", body, limits), min_time=0.5)
               for label, body in bodies.items()}
    scene = seconds["scene"]
    print(f"jaw-gripper scene: {fmt_us(scene)} per request; the same grasp as hand.mjcf + contacts "
          f"{fmt_us(seconds['hand.mjcf + contacts'])} ({scene / seconds['hand.mjcf + contacts']:.2f}x), as joint chains "
          f"+ contacts {fmt_us(seconds['joint chains + contacts'])} ({scene / seconds['joint chains + contacts']:.2f}x); "
          f"objectives {', '.join(f'{v:.9g}' for v in values.values())}")

    def cold():
        scene_module._cache.clear()
        run_json("optimize", bodies["scene"], limits)
    print(f"first request with a new scene: {fmt_us(median_seconds(cold, min_time=0.5))} (compiled apart, then "
          "cached by content hash)")


def _as_joint_chains(request: dict, answer: dict) -> dict:
    """The scene's grasp as joint chains + contacts: each hand joint (one per finger body in the jaw gripper) read off
    MuJoCo at the scene's configuration (world axis and anchor), each contact on the finger of its body."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(request["scene"]["mjcf"])
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    fingers, finger_of_body = [], {}
    for name in answer["scene"]["hand_joints"]:
        joint = model.joint(name)
        body = model.body(int(joint.bodyid[0])).name
        kind = "prismatic" if int(joint.type[0]) == mujoco.mjtJoint.mjJNT_SLIDE else "revolute"
        spec = {"name": name, "type": kind, "axis": data.xaxis[joint.id].tolist()}
        if kind == "revolute":
            spec["point"] = data.xanchor[joint.id].tolist()
        finger_of_body[body] = body
        fingers.append({"name": body, "joints": [spec]})
    contacts = []
    for item in answer["scene"]["contacts"]:
        contact = dict(item["contact"])
        body = contact.pop("link", None)
        contact["finger"] = finger_of_body.get(body)
        if contact["finger"] is not None:
            contact["link"] = 1
        contacts.append(contact)
    return {"object": {"origin": answer["scene"]["origin"]}, "hand": {"fingers": fingers}, "contacts": contacts,
            "wrench": [0.0, 0.0, -9.81 * answer["scene"]["mass"], 0.0, 0.0, 0.0], "options": request["options"]}


if __name__ == "__main__":
    main()

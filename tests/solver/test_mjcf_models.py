"""MJCF hands through MuJoCo's compiler: J against MuJoCo's own mj_jac on the model as written (geoms, meshes and
all), for the structures real hand files use, and couplings from equality constraints.

The reference compiles the ORIGINAL model string (the service strips assets and geoms first), places contact points
with MuJoCo's forward kinematics, and reads J rows off mj_jac: d . jacp for a force component along d, e . jacr for a
moment about e. Torques are checked as J_ref^T f.
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from graspforce.solver import analyze  # noqa: E402
from graspforce.solver.errors import InvalidGraspError  # noqa: E402
from graspforce.solver.optimize import optimize  # noqa: E402
from tests.helpers import grasp_of, random_rotation  # noqa: E402


def _quat_xyzw(R: np.ndarray) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R.reshape(-1))  # [w, x, y, z]
    return [q[1], q[2], q[3], q[0]]


def reference_jacobian(xml: str, joint_positions: dict, contacts: list[dict], R_base=np.eye(3), p_base=np.zeros(3)):
    """(J_ref (n, m), contact documents with world positions) from MuJoCo on the unmodified model."""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    for name, value in joint_positions.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = value
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    docs = []
    rng = np.random.default_rng(3)
    for contact in contacts:
        body = model.body(contact["link"]).id
        local = np.asarray(contact.pop("local"), dtype=float)
        p_model = data.xpos[body] + data.xmat[body].reshape(3, 3) @ local
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jac(model, data, jacp, jacr, p_model, body)
        contact["position"] = list(R_base @ p_model + p_base)
        contact.setdefault("normal", list(rng.normal(size=3)))
        contact.setdefault("direction", list(rng.normal(size=3)))
        docs.append((contact, R_base @ jacp, R_base @ jacr))
    return docs


def _rows(grasp, docs):
    J = np.zeros((grasp.n, grasp.m))
    for (c, s, (_, jacp, jacr)) in zip(grasp.contacts, grasp.contact_slices, docs):
        forces, moments = c.component_axes()
        J[s.start:s.start + len(forces)] = forces @ jacp
        J[s.start + len(forces):s.stop] = moments @ jacr
    return J


def _check(xml, joint_positions, contacts, *, R_base=np.eye(3), p_base=np.zeros(3), origin=(0.0, 0.0, 0.0)):
    docs = reference_jacobian(xml, joint_positions, contacts, R_base, p_base)
    request = {"hand": {"mjcf": xml}, "joint_positions": joint_positions, "contacts": [d[0] for d in docs],
               "object": {"origin": list(origin)},
               "base_pose": {"position": list(p_base), "quaternion": _quat_xyzw(R_base)}}
    grasp = grasp_of(request)
    J_ref = _rows(grasp, docs)
    scale = max(1.0, np.abs(J_ref).max())
    np.testing.assert_allclose(grasp.J, J_ref, atol=1e-9 * scale, rtol=1e-9)
    f = np.random.default_rng(0).normal(size=grasp.n)
    np.testing.assert_allclose(grasp.J.T @ f, J_ref.T @ f, atol=1e-9 * scale * np.abs(f).sum())
    return grasp


# (1) the first top-level body has no joint but its own pos / quat (a palm placed in the world)
PLACED_PALM = """<mujoco><worldbody>
  <body name="palm" pos="0.1 -0.05 0.2" quat="0.9 0.1 -0.3 0.2"><geom size="0.02" mass="0.1"/>
    <body name="link1" pos="0 0.03 0.02"><joint name="j1" axis="0 1 0"/><geom size="0.01" mass="0.01"/>
      <body name="link2" pos="0.04 0 0"><joint name="j2" axis="0 0 1" pos="0.005 0 0"/><geom size="0.01" mass="0.01"/></body>
    </body></body></worldbody></mujoco>"""

# (2) several top-level bodies, each a finger of its own
SEVERAL_ROOTS = """<mujoco><worldbody>
  <body name="thumb_base" pos="0 0.05 0"><joint name="t1" axis="1 0 0"/><geom size="0.01" mass="0.01"/>
    <body name="thumb_tip" pos="0 0.04 0"><joint name="t2" axis="0 0 1"/><geom size="0.01" mass="0.01"/></body></body>
  <body name="index_base" pos="0.03 -0.02 0" euler="0 0 30"><joint name="i1" axis="0 1 0"/><geom size="0.01" mass="0.01"/>
    <body name="index_tip" pos="0.05 0 0"><joint name="i2" type="slide" axis="1 0 0"/><geom size="0.01" mass="0.01"/></body></body>
  </worldbody></mujoco>"""

# (3) a joint pos (and axis, range) inherited from a default class through childclass
DEFAULT_JOINT_POS = """<mujoco><default><default class="finger"><joint pos="0 0 0.0075" axis="1 0 0" range="-0.5 0.9"/>
    <geom type="capsule" size="0.005 0.01" mass="0.01"/></default></default>
  <worldbody><body name="base" pos="0 0 0.05"><geom size="0.02" mass="0.1"/>
    <body name="driver" childclass="finger" pos="0.02 0 0"><joint name="drive"/><geom/>
      <body name="follower" pos="0 0.03 0.02"><joint name="follow"/><geom/></body></body></body></worldbody></mujoco>"""


@pytest.mark.parametrize("xml,positions,links", [
    (PLACED_PALM, {"j1": 0.4, "j2": -0.7}, ["link2", "link1", "palm"]),
    (SEVERAL_ROOTS, {"t1": 0.3, "t2": 0.2, "i1": -0.4, "i2": 0.01}, ["thumb_tip", "index_tip", "index_base"]),
    (DEFAULT_JOINT_POS, {"drive": 0.4, "follow": 0.3}, ["follower", "driver"]),
], ids=["placed_palm", "several_top_level_bodies", "joint_pos_from_default"])
def test_each_reader_defect_is_right(xml, positions, links):
    models = ["point_friction", "soft_finger", "point_frictionless"]
    contacts = []
    for k, link in enumerate(links):
        c = {"model": models[k % 3], "link": link, "local": [0.004, -0.003, 0.006]}
        if c["model"] != "point_frictionless":
            c["mu"] = 0.5
        if c["model"] == "soft_finger":
            c["torsion"] = 0.005
        contacts.append(c)
    grasp = _check(xml, positions, contacts)
    assert len(grasp.joint_names) == len(positions)


def _menagerie_style_hand() -> str:
    """A four-finger hand written the way Menagerie's hand files are: a mesh asset and mesh geoms, nested default
    classes with childclass, joint pos/axis/range from defaults, a palm placed with quat, fingers with euler,
    axisangle and xyaxes frames, a separate top-level thumb body, sites, a fixed tendon, actuators and a sensor."""
    fingers = []
    frames = ['euler="0 0 10"', 'axisangle="0 0 1 -0.2"', 'xyaxes="1 0.1 0 -0.1 1 0"']
    for k, frame in enumerate(frames):
        y = -0.03 + 0.03 * k
        fingers.append(f"""
      <body name="f{k}_base" pos="0.09 {y} 0" {frame} childclass="hand">
        <joint name="f{k}_j0" class="abduction"/><geom mesh="link" class="visual"/>
        <body name="f{k}_prox" pos="0 0 0.0164"><joint name="f{k}_j1"/><geom class="collision"/>
          <body name="f{k}_mid" pos="0 0 0.054"><joint name="f{k}_j2"/><geom class="collision"/>
            <body name="f{k}_dist" pos="0 0 0.0384"><joint name="f{k}_j3"/><geom class="collision"/>
              <site name="f{k}_tip" pos="0 0 0.02"/></body></body></body></body>""")
    return f"""<mujoco model="menagerie_style">
  <compiler angle="radian" meshdir="assets" autolimits="true"/>
  <option integrator="implicitfast"/>
  <default>
    <default class="hand">
      <joint axis="0 1 0" pos="0 0 0.004" range="-0.3 1.6" damping="0.1"/>
      <default class="abduction"><joint axis="1 0 0" range="-0.47 0.47"/></default>
      <default class="visual"><geom type="mesh" contype="0" conaffinity="0" material="black"/></default>
      <default class="collision"><geom type="capsule" size="0.01 0.015" mass="0.02"/></default>
    </default>
  </default>
  <asset><material name="black" rgba="0.1 0.1 0.1 1"/><mesh name="link" file="link.stl"/></asset>
  <worldbody>
    <light pos="0 0 1"/>
    <body name="palm" pos="0 0 0.1" quat="0 1 0 1">
      <geom mesh="link" class="visual"/><geom type="box" size="0.01 0.05 0.05" mass="0.4"/>{''.join(fingers)}
    </body>
    <body name="thumb_base" pos="-0.02 0.05 0.08" quat="0.7 0.1 0.7 0" childclass="hand">
      <joint name="th_j0" class="abduction" pos="0.01 0 0"/><geom class="collision"/>
      <body name="th_prox" pos="0 0 0.03"><joint name="th_j1"/><geom class="collision"/>
        <body name="th_dist" pos="0 0 0.04"><joint name="th_j2" axis="0 0 1"/><geom class="collision"/></body></body>
    </body>
  </worldbody>
  <tendon><fixed name="f0_couple"><joint joint="f0_j2" coef="1"/><joint joint="f0_j3" coef="1"/></fixed></tendon>
  <actuator><position name="a_f0" joint="f0_j1" kp="1"/><position name="a_tendon" tendon="f0_couple" kp="1"/></actuator>
  <sensor><jointpos joint="th_j1"/></sensor>
</mujoco>"""


@pytest.mark.parametrize("seed", range(4))
def test_menagerie_style_hand_matches_mujoco(seed):
    xml = _menagerie_style_hand()
    # the reference compiles it as written, mesh included: give MuJoCo the mesh in-memory
    reference_xml = xml.replace(' meshdir="assets"', "").replace('file="link.stl"',
                                                                'vertex="0 0 0  0.01 0 0  0 0.01 0  0 0 0.01"')
    rng = np.random.default_rng(seed)
    names = [f"f{k}_j{j}" for k in range(3) for j in range(4)] + ["th_j0", "th_j1", "th_j2"]
    positions = {name: float(rng.uniform(-0.3, 0.9)) for name in names}
    links = ["f0_dist", "f1_dist", "f2_mid", "th_dist", "palm"]
    models = ["point_friction", "soft_finger", "line", "point_friction", "plane"]
    contacts = []
    for link, kind in zip(links, models):
        c = {"model": kind, "link": link, "local": list(rng.normal(0, 0.01, 3)), "mu": 0.6}
        c.update({"soft_finger": {"torsion": 0.004}, "line": {"length": 0.02}, "plane": {"half_extents": [0.02, 0.01]}}
                 .get(kind, {}))
        contacts.append(c)
    R, p = random_rotation(rng), rng.normal(0, 0.2, 3)
    docs = reference_jacobian(reference_xml, positions, [dict(c) for c in contacts], R, p)
    request = {"hand": {"mjcf": xml}, "joint_positions": positions, "contacts": [d[0] for d in docs],
               "object": {"origin": list(rng.normal(0, 0.05, 3))}, "base_pose": {"position": list(p), "rotation": R.tolist()}}
    grasp = grasp_of(request)
    assert grasp.joint_names == tuple(names)  # the file's order
    J_ref = _rows(grasp, docs)
    np.testing.assert_allclose(grasp.J, J_ref, atol=1e-9 * np.abs(J_ref).max())
    # the same grasp with the quaternion form of the base pose
    request["base_pose"] = {"position": list(p), "quaternion": _quat_xyzw(R)}
    np.testing.assert_allclose(grasp_of(request).J, J_ref, atol=1e-9 * np.abs(J_ref).max())
    # joint positions outside their range (from the default classes) warn, they are not refused
    expected = {n for n, q in positions.items() if not (-0.47 <= q <= 0.47 if n.endswith("_j0") else -0.3 <= q <= 1.6)}
    assert {w["joint"] for w in grasp.warnings if w["code"] == "joint_outside_limits"} == expected


def test_out_of_range_joint_and_far_contact_warn():
    xml = DEFAULT_JOINT_POS
    doc = {"hand": {"mjcf": xml}, "joint_positions": {"drive": 5.0},
           "contacts": [{"model": "point_friction", "mu": 0.5, "link": "follower", "position": [1.0, 0.0, 0.0],
                         "normal": [0, 0, 1]}]}
    grasp = grasp_of(doc)
    codes = {w["code"] for w in grasp.warnings}
    assert {"joint_outside_limits", "contact_far_from_link"} <= codes
    # MJCF angles are degrees unless the compiler says radian: the range is [-0.5, 0.9] degrees
    assert any("drive" in w["message"] and "[-0.00872665, 0.015708]" in w["message"] for w in grasp.warnings)


GRIPPER_EQUALITY = """<mujoco><worldbody>
  <body name="base"><geom size="0.02" mass="0.1"/>
    <body name="left"><joint name="left_slide" type="slide" axis="1 0 0"/><geom size="0.01" mass="0.01"/></body>
    <body name="right"><joint name="right_slide" type="slide" axis="-1 0 0"/><geom size="0.01" mass="0.01"/></body>
  </body></worldbody>
  <equality><joint joint1="right_slide" joint2="left_slide" polycoef="0 1 0 0 0"/></equality></mujoco>"""


def _jaw_contacts(link_kind="link"):
    return [{"name": "left_pad", "model": "point_friction", "mu": 0.5, "position": [-0.03, 0, 0], "normal": [1, 0, 0],
             "direction": [0, 1, 0], link_kind: "left"},
            {"name": "right_pad", "model": "point_friction", "mu": 0.5, "position": [0.03, 0, 0], "normal": [-1, 0, 0],
             "direction": [0, 1, 0], link_kind: "right"}]


def test_joint_equality_couples_the_jaws_as_one_actuator():
    """One actuator drives both jaws (worked by hand): without the coupling the x-load is active (Nc = 2); with it the
    linkage carries the x-load passively (Nc = 1), the squeeze stays controllable, and holding 1 N against gravity at
    mu 0.5 takes fn = 1 N per jaw, i.e. an actuator force sigma = 2 N."""
    doc = {"hand": {"mjcf": GRIPPER_EQUALITY}, "joint_positions": {"left_slide": 0.0, "right_slide": 0.0},
           "contacts": _jaw_contacts(), "wrench": [0, 0, -1.0, 0, 0, 0]}
    coupled = grasp_of(doc)
    assert coupled.couplings is not None and coupled.couplings.actuator_names == ("left_slide",)
    np.testing.assert_allclose(coupled.couplings.S, [[1.0], [1.0]], atol=1e-12)
    a = analyze(coupled)
    assert (a.m, a.connectivity, a.grasp_type.value) == (1, 1, "intermediate")
    assert a.dims == {"active": 0, "passive": 5, "controllable_internal": 1, "uncontrollable_internal": 0}
    squeeze = a.bases["controllable_internal"][:, 0]
    np.testing.assert_allclose(np.abs(squeeze), np.array([1, 0, 0, 1, 0, 0]) / np.sqrt(2), atol=1e-12)
    solution = optimize(a, np.array(doc["wrench"]))
    np.testing.assert_allclose(solution.tau, [2.0], rtol=1e-6)
    np.testing.assert_allclose(solution.f[[0, 3]], [1.0, 1.0], rtol=1e-6)
    free = analyze(grasp_of({**doc, "options": {"couplings": "none"}}))
    assert (free.m, free.connectivity) == (2, 2) and free.dims["active"] == 1


def test_four_bar_linkage_from_connect_constraints():
    """A planar four-bar finger closed by a connect constraint: S spans the motions that keep the loop closed, and a
    step along S keeps MuJoCo's own constraint residual second-order small."""
    xml = """<mujoco><compiler angle="radian"/><worldbody>
      <body name="ground"><geom size="0.01" mass="0.1"/>
        <body name="crank"><joint name="crank" axis="0 0 1"/><geom size="0.005" mass="0.01"/>
          <body name="coupler" pos="0.02 0 0"><joint name="coupler" axis="0 0 1"/><geom size="0.005" mass="0.01"/></body></body>
        <body name="rocker" pos="0.05 0 0"><joint name="rocker" axis="0 0 1"/><geom size="0.005" mass="0.01"/></body>
      </body></worldbody>
      <equality><connect body1="coupler" body2="rocker" anchor="0.05 0.03 0"/></equality></mujoco>"""
    # a closed configuration: crank at 0.9 rad; coupler and rocker solved so that the loop closes
    from scipy.optimize import fsolve
    crank = 0.9
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)

    def residual(x):
        data.qpos[:] = [crank, x[0], x[1]]
        mujoco.mj_forward(model, data)
        return data.efc_pos[:2]  # the planar part of the connect constraint
    x = fsolve(residual, [0.0, 0.0], xtol=1e-14)
    positions = {"crank": crank, "coupler": float(x[0]), "rocker": float(x[1])}
    doc = {"hand": {"mjcf": xml}, "joint_positions": positions,
           "contacts": [{"model": "point_friction", "mu": 0.5, "link": "coupler", "position": [0.04, 0.03, 0.0],
                         "normal": [0, -1, 0]}]}
    grasp = grasp_of(doc)
    S = grasp.couplings.S
    assert S.shape == (3, 1)
    q0 = np.array([positions[n] for n in grasp.joint_names])
    h = 1e-5
    for sign in (1, -1):
        data.qpos[:] = q0 + sign * h * S[:, 0] / np.abs(S[:, 0]).max()
        mujoco.mj_forward(model, data)
        assert np.abs(data.efc_pos[:3]).max() < 1e-7  # O(h^2) with h = 1e-5; a wrong S leaves O(h) = 1e-5
    assert not [w for w in grasp.warnings if w["code"] == "equality_violated"]


@pytest.mark.parametrize("xml,field,text", [
    ("<mujoco><worldbody><body name='b'><joint type='free'/><geom size='0.1'/></body></worldbody></mujoco>", "hand.mjcf", "free"),
    ("<mujoco><asset><model name='x' file='hand.xml'/></asset><worldbody/></mujoco>", "hand.mjcf", "another model"),
    ("<mujoco><worldbody><body name='b'><joint name='j' axis='0 0 0'/></body></worldbody></mujoco>", "hand.mjcf", "compiled"),
])
def test_bad_mjcf_models_name_the_field(xml, field, text):
    from graspforce.solver.hand_models import load_hand_model
    with pytest.raises(InvalidGraspError) as e:
        load_hand_model("mjcf", xml)
    assert e.value.field == field and text in e.value.message

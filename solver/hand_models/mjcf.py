"""MJCF hands through MuJoCo's own compiler, one backend of solver.hand_models.

The model means what MuJoCo makes of it: ``<default>`` classes and ``childclass``, several top-level bodies, joint
``pos``/``axis`` from defaults, every orientation form (quat, euler with the compiler's angle and eulerseq,
axisangle, xyaxes, zaxis), ``<frame>`` and ``<replicate>``. Before compiling, what kinematics do not need and what
could refer to files is dropped: assets, every geom (so no mesh is ever loaded), contact pairs, sensors, actuators,
keyframes, plugins, flexes and skins; bodies left massless compile with tiny bound masses.

Joints: hinge (revolute) and slide (prismatic) give one column each, in the model's order (the file's tree order);
free and ball joints are rejected. Joint axes and anchors come from ``mj_kinematics``. Equality constraints (joint,
tendon, connect, weld) become couplings: their constraint Jacobian from ``mj_forward``, linearized at the
configuration, defines S = N(J_eq) written in independent joints (the followers of joint equalities are dependent).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from ..linalg import cross3
from ..couplings import from_constraints
from ..errors import InvalidGraspError
from . import Kinematics, joint_limit_warnings, link_length
from .compile import compile_mjcf
from .xml import parse_checked

#: Top-level sections and elements dropped before compiling (none of them changes the kinematic tree).
DROPPED_ELEMENTS = {"asset", "contact", "sensor", "actuator", "keyframe", "deformable", "extension", "custom",
                    "visual", "geom", "flexcomp", "composite", "skin", "plugin", "instance"}
#: Attributes that name assets or files.
DROPPED_ATTRIBUTES = ("file", "meshdir", "texturedir", "assetdir", "material", "mesh", "hfield", "texture",
                      "content_type", "plugin")
#: Bodies without geoms have no mass; kinematics do not care, the compiler does.
BOUND_MASS, BOUND_INERTIA = "1e-6", "1e-12"
#: An equality constraint violated by more than this [m or rad] at the given configuration gets a warning.
EQUALITY_RESIDUAL_WARNING = 1e-6


def kinematic_xml(root: ET.Element) -> str:
    """The MJCF reduced to its kinematic tree (see the module docstring)."""
    for element in root.iter():
        if element.tag in ("attach", "model"):
            raise InvalidGraspError(f"<{element.tag}> refers to another model file; send one self-contained model",
                                    field="hand.mjcf")
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag in DROPPED_ELEMENTS:
                parent.remove(child)
            elif parent.tag == "equality" and child.tag == "flex":
                parent.remove(child)
        for attribute in DROPPED_ATTRIBUTES:
            parent.attrib.pop(attribute, None)
    compiler = root.find("compiler")
    if compiler is None:
        compiler = ET.Element("compiler")
        root.insert(0, compiler)
    compiler.set("boundmass", BOUND_MASS)
    compiler.set("boundinertia", BOUND_INERTIA)
    return ET.tostring(root, encoding="unicode")


def joint_description(model, j: int) -> str:
    """A joint the way the model names it: its name, or for an unnamed one 'the free joint of body 'box''."""
    name = model.joint(j).name
    if name:
        return repr(name)
    kind = ("free", "ball", "slide", "hinge")[int(model.jnt_type[j])]
    body = model.body(int(model.jnt_bodyid[j])).name or f"body{int(model.jnt_bodyid[j])}"
    return f"the {kind} joint of body {body!r}"


def column_name(model, j: int) -> str:
    """The name a joint's column carries: its own, or '<body>:<kind><k>' (k-th of its kind on that body)."""
    name = model.joint(j).name
    if name:
        return name
    body = int(model.jnt_bodyid[j])
    kind = int(model.jnt_type[j])
    k = sum(1 for i in range(j) if int(model.jnt_bodyid[i]) == body and int(model.jnt_type[i]) == kind)
    return f"{model.body(body).name or f'body{body}'}:{('free', 'ball', 'slide', 'hinge')[kind]}{k}"


def geom_name(model, g: int) -> str:
    return model.geom(g).name or f"geom{g}"


def ancestor_sets(model) -> list[set[int]]:
    """Per body b: the bodies on the path from b to the world, b included (the world excluded)."""
    parents = np.asarray(model.body_parentid)
    out = []
    for b in range(model.nbody):
        chain, node = set(), b
        while node != 0:
            chain.add(node)
            node = int(parents[node])
        out.append(chain)
    return out


def phalanx_length(model) -> float:
    """The model's link length [m] (hand_models.link_length): bodies after a joint are the phalanges."""
    parents = np.asarray(model.body_parentid)
    moved = np.zeros(model.nbody, dtype=bool)  # moved[b]: a joint on b or on one of its ancestors
    for b in range(1, model.nbody):
        moved[b] = bool(model.body_jntnum[b]) or moved[int(parents[b])]
    bodies = np.arange(1, model.nbody)
    return link_length(np.asarray(model.body_pos)[bodies], moved[parents[bodies]])


def joint_twists_at(data, joints, prismatic: np.ndarray, origin: np.ndarray, rotation: np.ndarray | None = None,
                    position: np.ndarray | None = None) -> np.ndarray:
    """T (6, len(joints)): the twists [v_o; omega] of MuJoCo joints at ``data``'s configuration (mj_kinematics
    done), referred to ``origin``; with ``rotation`` and ``position`` the model's root is placed in the world first."""
    axes = np.asarray(data.xaxis, dtype=float)[joints]
    anchors = np.asarray(data.xanchor, dtype=float)[joints]
    if rotation is not None:
        axes, anchors = axes @ rotation.T, anchors @ rotation.T + position
    twists = np.zeros((6, len(axes)))
    revolute = ~prismatic
    twists[:3, revolute] = cross3(axes[revolute], origin - anchors[revolute]).T
    twists[3:, revolute] = axes[revolute].T
    twists[:3, prismatic] = axes[prismatic].T
    return twists


def equality_rows(model, data):
    """The equality constraints at ``data``'s configuration: (their Jacobian rows (r, nv), the equality of each row,
    its residual |pos|), or None when the model has none (mj_forward run here, with a dense Jacobian)."""
    import mujoco

    if model.neq == 0:
        return None
    model.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
    mujoco.mj_forward(model, data)
    nefc, nv = int(data.nefc), model.nv
    if nefc == 0:
        return None
    rows = np.flatnonzero(np.asarray(data.efc_type[:nefc]) == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY))
    if rows.size == 0:
        return None
    J = np.asarray(data.efc_J[:nefc * nv], dtype=float).reshape(nefc, nv)
    return J[rows], np.asarray(data.efc_id[:nefc])[rows], np.abs(np.asarray(data.efc_pos[:nefc])[rows])


def joint_equality_followers(model, names: dict[int, str]) -> tuple[str, ...]:
    """The joints that joint equalities make followers (eq_obj1id), by the column names given for them."""
    import mujoco

    return tuple(names[int(model.eq_obj1id[e])] for e in range(model.neq)
                 if int(model.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT) and int(model.eq_obj1id[e]) in names)


class MjcfHand:
    """A compiled MjModel and its joint and body tables. Thread-safe: MjData is created per call."""

    kind = "mjcf"

    def __init__(self, model) -> None:
        import mujoco

        self._mujoco = mujoco
        self.model = model
        hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
        names = []
        for j in range(model.njnt):
            if int(model.jnt_type[j]) not in (hinge, slide):
                kind = "free" if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE) else "ball"
                what = joint_description(model, j)
                raise InvalidGraspError(f"{what if what.startswith('the ') else 'joint ' + what} is a {kind} joint; "
                                        "only one-DOF joints (hinge, slide) are supported (send the hand without a "
                                        "floating base, or send a scene)", field="hand.mjcf")
            names.append(column_name(model, j))
        self.joint_names = tuple(names)
        self.prismatic = np.array([int(model.jnt_type[j]) == slide for j in range(model.njnt)], dtype=bool)
        self.joint_index = {name: j for j, name in enumerate(names)}
        self.links = {model.body(b).name: b for b in range(model.nbody) if model.body(b).name}
        self.links.setdefault("world", 0)
        self.joint_body = np.asarray(model.jnt_bodyid)
        self.ancestors = ancestor_sets(model)
        self.link_length = phalanx_length(model)
        limited = np.asarray(model.jnt_limited, dtype=bool)
        ranges = np.asarray(model.jnt_range, dtype=float).reshape(-1, 2)
        self.lower = np.where(limited, ranges[:, 0], math.nan)
        self.upper = np.where(limited, ranges[:, 1], math.nan)
        self.followers = joint_equality_followers(model, dict(enumerate(self.joint_names)))
        self.equality_names = tuple(model.equality(e).name or f"equality {e}" for e in range(model.neq))

    @classmethod
    def from_string(cls, text: str) -> "MjcfHand":
        import mujoco

        xml = kinematic_xml(parse_checked("mjcf", text))
        return cls(compile_mjcf(xml, field="hand.mjcf"))

    def data(self, joint_positions: dict[str, float]):
        """MjData at the configuration: qpos0 (the model's reference) with the named joints set [rad or m]."""
        mujoco = self._mujoco
        data = mujoco.MjData(self.model)
        data.qpos[:] = self.model.qpos0
        adr = self.model.jnt_qposadr
        for name, value in joint_positions.items():
            j = self.joint_index.get(name)
            if j is None:
                raise InvalidGraspError(f"the model has no movable joint {name!r} (joints: {', '.join(self.joint_names[:12])}"
                                        f"{', ...' if len(self.joint_names) > 12 else ''})", field=f"joint_positions.{name}")
            data.qpos[adr[j]] = value
        return data

    def kinematics(self, joint_positions: dict[str, float], base_position: np.ndarray, base_rotation: np.ndarray,
                   links: list[str], origin: np.ndarray) -> Kinematics:
        mujoco, model = self._mujoco, self.model
        data = self.data(joint_positions)
        mujoco.mj_kinematics(model, data)
        m = model.njnt
        twists = joint_twists_at(data, np.arange(m), self.prismatic, origin, base_rotation, base_position)
        moves = np.zeros((len(links), m), dtype=bool)
        link_origins = np.zeros((len(links), 3))
        for c, link in enumerate(links):
            body = self.links.get(link)
            if body is None:
                known = sorted(self.links)
                raise InvalidGraspError(f"the model has no body {link!r} (bodies: {', '.join(known[:12])}"
                                        f"{', ...' if len(known) > 12 else ''})", field=f"contacts[{c}].link")
            chain = self.ancestors[body]
            moves[c] = [int(b) in chain for b in self.joint_body]
            link_origins[c] = base_rotation @ data.xpos[body] + base_position
        values = np.array([data.qpos[model.jnt_qposadr[j]] for j in range(m)], dtype=float)
        warnings = joint_limit_warnings(self.joint_names, values, self.lower, self.upper)
        couplings, residual_warnings = self._couplings(data)
        return Kinematics(twists=twists, moves=moves, joint_names=self.joint_names, prismatic=self.prismatic,
                          couplings=couplings, link_origins=link_origins, link_length=self.link_length, warnings=tuple(warnings + residual_warnings))

    def _couplings(self, data):
        """S from the equality constraints' Jacobian at the configuration (None without equalities)."""
        model = self.model
        found = equality_rows(model, data)
        if found is None:
            return None, []
        J, ids, residual = found
        J_eq = J[:, np.asarray(model.jnt_dofadr)]
        warnings = []
        for e in sorted(set(int(i) for i in ids[residual > EQUALITY_RESIDUAL_WARNING])):
            worst = float(residual[ids == e].max())
            warnings.append({"code": "equality_violated", "message": f"the configuration violates the model's "
                             f"{self.equality_names[e]!r} constraint by {worst:.3g} (m or rad); its coupling is "
                             "linearized there"})
        return from_constraints(J_eq, list(self.joint_names), self.followers), warnings

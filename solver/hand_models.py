"""Hand models from URDF or MJCF strings through Pinocchio (optional extra: pip install graspforce[models]).

    model = load_hand_model("urdf", xml)            # parsed once per content hash (bounded cache)
    kin = model.kinematics(joint_positions, base_pose, links, origin)
    kin.twists (6, m), kin.moves (k, m), kin.joint_names, kin.prismatic

m is the model's number of velocity DOF (nv). Fixed joints are merged into their parent link (they add no column);
continuous joints take an angle [rad]; mimic (coupled) joints are parsed as independent joints, one column each
(their coupling is a control-level constraint the analysis does not assume); joints with more than one DOF
(floating, planar, spherical) are rejected. Joint positions not given default to the model's neutral configuration.

No file-system or network access from a model string: the XML is checked before Pinocchio sees it (no DOCTYPE or
entities, no MJCF <include>; MJCF <asset> elements, and so mesh references, are dropped), and Pinocchio builds the
kinematic model only, never geometry.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import threading
import xml.etree.ElementTree as ET
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .contacts import cross3
from .errors import InvalidGraspError

#: Parsed models kept in memory, by content hash.
MODEL_CACHE_SIZE = 16
_cache: OrderedDict[tuple[str, str], "HandModel"] = OrderedDict()
_cache_lock = threading.Lock()


def available() -> bool:
    try:
        import pinocchio  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class Kinematics:
    twists: np.ndarray  # (6, m) joint twists referred to the object origin, world frame
    moves: np.ndarray  # (k, m) joint j moves contact c's link
    joint_names: tuple[str, ...]
    prismatic: np.ndarray  # (m,) bool


class HandModel:
    """A parsed Pinocchio model and what the analysis needs from it. Thread-safe (Data is created per call)."""

    def __init__(self, kind: str, model) -> None:
        import pinocchio as pin

        self.kind = kind
        self.model = model
        self._pin = pin
        self.joint_ids = []  # model joint index per velocity column, in idx_v order
        names, prismatic = [], []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            if joint.nv != 1:
                raise InvalidGraspError(f"joint {model.names[jid]!r} has {joint.nv} DOF; only one-DOF joints are "
                                        "supported (revolute, continuous, prismatic)", field=f"hand.{kind}")
            self.joint_ids.append(jid)
            names.append(model.names[jid])
            prismatic.append("Prismatic" in joint.shortname() or joint.shortname().startswith("JointModelP"))
        order = np.argsort([model.joints[j].idx_v for j in self.joint_ids])
        self.joint_ids = [self.joint_ids[i] for i in order]
        self.joint_names = tuple(names[i] for i in order)
        self.prismatic = np.array([prismatic[i] for i in order], dtype=bool)
        self.column_of_joint = {jid: col for col, jid in enumerate(self.joint_ids)}
        self.links = {f.name: f.parentJoint for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT)}
        self.joint_index = {name: jid for jid, name in zip(self.joint_ids, self.joint_names)}

    def configuration(self, joint_positions: dict[str, float]) -> np.ndarray:
        q = self._pin.neutral(self.model)
        for name, value in joint_positions.items():
            jid = self.joint_index.get(name)
            if jid is None:
                raise InvalidGraspError(f"the model has no actuated joint {name!r} (joints: {', '.join(self.joint_names[:12])}"
                                        f"{', ...' if len(self.joint_names) > 12 else ''})", field=f"joint_positions.{name}")
            joint = self.model.joints[jid]
            if joint.nq == 1:
                q[joint.idx_q] = value
            else:  # continuous joint: (cos, sin)
                q[joint.idx_q:joint.idx_q + 2] = (math.cos(value), math.sin(value))
        return q

    def kinematics(self, joint_positions: dict[str, float], base_position: np.ndarray, base_rotation: np.ndarray,
                   links: list[str], origin: np.ndarray) -> Kinematics:
        """Joint twists (world frame, referred to ``origin``) and which joints move each named link."""
        pin = self._pin
        q = self.configuration(joint_positions)
        data = self.model.createData()
        pin.computeJointJacobians(self.model, data, q)
        m = len(self.joint_ids)
        # a joint's column of the WORLD Jacobian of any link it supports is its twist at the world origin
        twists_model = np.zeros((6, m))
        leaf_seen = set()
        for jid in range(self.model.njoints - 1, 0, -1):
            if jid in leaf_seen:
                continue
            J = pin.getJointJacobian(self.model, data, jid, pin.ReferenceFrame.WORLD)
            for ancestor in self.model.supports[jid]:
                if ancestor in self.column_of_joint:
                    col = self.column_of_joint[ancestor]
                    twists_model[:, col] = J[:, self.model.joints[ancestor].idx_v]
                    leaf_seen.add(ancestor)
        # model root placed in the world by (R, p): omega' = R omega, v'_0 = R v_0 + p x omega'
        omega = base_rotation @ twists_model[3:]
        v0 = base_rotation @ twists_model[:3] + cross3(base_position[None, :], omega.T).T
        twists = np.vstack((v0 + cross3(omega.T, np.broadcast_to(origin, (m, 3))).T, omega))
        moves = np.zeros((len(links), m), dtype=bool)
        for c, link in enumerate(links):
            if link not in self.links:
                known = sorted(self.links)
                raise InvalidGraspError(f"the model has no link {link!r} (links: {', '.join(known[:12])}"
                                        f"{', ...' if len(known) > 12 else ''})", field=f"contacts[{c}].link")
            for ancestor in self.model.supports[self.links[link]]:
                if ancestor in self.column_of_joint:
                    moves[c, self.column_of_joint[ancestor]] = True
        return Kinematics(twists=twists, moves=moves, joint_names=self.joint_names, prismatic=self.prismatic)


def _checked_xml(kind: str, text: str) -> str:
    """Reject XML that could reach outside the string; drop MJCF assets. Returns the XML to parse."""
    field = f"hand.{kind}"
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise InvalidGraspError("DOCTYPE and entity declarations are not allowed in a model string", field=field)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InvalidGraspError(f"malformed XML: {exc}", field=field) from exc
    if kind == "urdf":
        if root.tag != "robot":
            raise InvalidGraspError(f"a URDF's root element is <robot>, not <{root.tag}>", field=field)
        if any(el.tag.endswith("include") for el in root.iter()):
            raise InvalidGraspError("includes of other files are not allowed (send one self-contained model)", field=field)
        return text
    if root.tag != "mujoco":
        raise InvalidGraspError(f"an MJCF's root element is <mujoco>, not <{root.tag}>", field=field)
    if any(el.tag == "include" for el in root.iter()):
        raise InvalidGraspError("<include> of other files is not allowed (send one self-contained model)", field=field)
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag == "asset":
                parent.remove(child)
        for attribute in ("file", "meshdir", "texturedir", "assetdir"):
            parent.attrib.pop(attribute, None)
    return ET.tostring(root, encoding="unicode")


def load_hand_model(kind: str, text: str) -> HandModel:
    """Parse a URDF or MJCF string (cached by content hash); InvalidGraspError names ``hand.urdf``/``hand.mjcf``."""
    if kind not in ("urdf", "mjcf"):
        raise InvalidGraspError("model kind must be urdf or mjcf", field="hand")
    key = (kind, hashlib.sha256(text.encode()).hexdigest())
    with _cache_lock:
        if key in _cache:
            _cache.move_to_end(key)
            return _cache[key]
    if not available():
        raise InvalidGraspError("hand models need the optional extra: pip install 'graspforce[models]' (Pinocchio)",
                                field=f"hand.{kind}")
    import pinocchio as pin

    xml = _checked_xml(kind, text)
    try:
        if kind == "urdf":
            model = pin.buildModelFromXML(xml)
        else:
            with tempfile.TemporaryDirectory(prefix="graspforce-mjcf-") as tmp:
                path = os.path.join(tmp, "model.xml")
                with open(path, "w") as f:
                    f.write(xml)
                model = pin.buildModelFromMJCF(path)
    except (RuntimeError, ValueError, IndexError) as exc:
        raise InvalidGraspError(f"the model could not be built: {str(exc).strip()[:300]}", field=f"hand.{kind}") from exc
    hand = HandModel(kind, model)
    with _cache_lock:
        _cache[key] = hand
        while len(_cache) > MODEL_CACHE_SIZE:
            _cache.popitem(last=False)
    return hand

"""URDF hands through Pinocchio (urdfdom's reading of the file), one backend of solver.hand_models.

Fixed joints are merged into their parent link (they add no column); continuous joints take an angle [rad];
joints with more than one DOF (floating, planar) are rejected. Columns follow the file's order of movable
``<joint>`` elements (Pinocchio orders joints by its own tree walk; the answer uses the file's). ``<mimic>`` joints
(q = multiplier q_master + offset) become couplings: S has one column per joint that mimics no other.
Joint positions not given default to the model's neutral configuration (0, or angle 0 for continuous joints).
"""

from __future__ import annotations

import math

import numpy as np

from ..linalg import cross3
from ..couplings import from_mimic
from ..errors import InvalidGraspError
from . import Kinematics, joint_limit_warnings, link_length
from .xml import parse_checked


def _float(text: str | None, default: float) -> float:
    try:
        return float(text) if text is not None else default
    except ValueError:
        return default


class UrdfHand:
    """A parsed Pinocchio model and what the analysis needs from it. Thread-safe (Data is created per call)."""

    kind = "urdf"

    def __init__(self, model, file_order: list[str], mimic: dict[str, tuple[str, float, float]],
                 limits: dict[str, tuple[float, float]]) -> None:
        import pinocchio as pin

        self.model = model
        self._pin = pin
        by_name = {}
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            if joint.nv != 1:
                raise InvalidGraspError(f"joint {model.names[jid]!r} has {joint.nv} DOF; only one-DOF joints are "
                                        "supported (revolute, continuous, prismatic)", field="hand.urdf")
            by_name[model.names[jid]] = jid
        order = [name for name in file_order if name in by_name] + sorted(set(by_name) - set(file_order))
        self.joint_ids = [by_name[name] for name in order]
        self.joint_names = tuple(order)
        self.prismatic = np.array(["Prismatic" in model.joints[j].shortname() or model.joints[j].shortname().startswith("JointModelP")
                                   for j in self.joint_ids], dtype=bool)
        self.column_of_joint = {jid: col for col, jid in enumerate(self.joint_ids)}
        self.links = {f.name: f.parentJoint for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT)}
        self.frame_ids = {f.name: i for i, f in enumerate(model.frames) if f.type in (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT)}
        self.joint_index = dict(by_name)
        # link lengths: each joint's placement in its parent joint's frame; phalanges are the joints after a joint
        joints = range(1, model.njoints)
        self.link_length = link_length(np.array([model.jointPlacements[j].translation for j in joints]).reshape(-1, 3),
                                       np.array([model.parents[j] > 0 for j in joints], dtype=bool))
        self.mimic = mimic
        self.couplings = from_mimic(self.joint_names, {k: (v[0], v[1]) for k, v in mimic.items()})
        self.lower = np.array([limits.get(n, (math.nan, math.nan))[0] for n in self.joint_names])
        self.upper = np.array([limits.get(n, (math.nan, math.nan))[1] for n in self.joint_names])

    @classmethod
    def from_string(cls, text: str) -> "UrdfHand":
        import pinocchio as pin

        root = parse_checked("urdf", text)
        file_order, mimic, limits = [], {}, {}
        for joint in root.iter("joint"):
            name, kind = joint.get("name"), joint.get("type")
            if name is None or kind == "fixed":
                continue
            file_order.append(name)
            m = joint.find("mimic")
            if m is not None and m.get("joint"):
                mimic[name] = (m.get("joint"), _float(m.get("multiplier"), 1.0), _float(m.get("offset"), 0.0))
            lim = joint.find("limit")
            if kind in ("revolute", "prismatic") and lim is not None:
                limits[name] = (_float(lim.get("lower"), math.nan), _float(lim.get("upper"), math.nan))
        try:
            model = pin.buildModelFromXML(text)
        except (RuntimeError, ValueError, IndexError) as exc:
            raise InvalidGraspError(f"the model could not be built: {str(exc).strip()[:300]}", field="hand.urdf") from exc
        return cls(model, file_order, mimic, limits)

    def positions(self, joint_positions: dict[str, float]) -> dict[str, float]:
        """The given positions with every mimic joint not given set from its master (q = multiplier q_master + offset)."""
        out = dict(joint_positions)
        for _ in range(len(self.mimic)):
            pending = {name: spec for name, spec in self.mimic.items() if name not in joint_positions}
            for name, (master, multiplier, offset) in pending.items():
                out[name] = multiplier * out.get(master, 0.0) + offset
        return out

    def configuration(self, joint_positions: dict[str, float]) -> np.ndarray:
        q = self._pin.neutral(self.model)
        for name, value in joint_positions.items():
            jid = self.joint_index.get(name)
            if jid is None:
                raise InvalidGraspError(f"the model has no movable joint {name!r} (joints: {', '.join(self.joint_names[:12])}"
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
        for name in joint_positions:  # a name error speaks of the request, before mimic values are filled in
            if name not in self.joint_index:
                self.configuration({name: 0.0})
        joint_positions = self.positions(joint_positions)
        q = self.configuration(joint_positions)
        data = self.model.createData()
        pin.computeJointJacobians(self.model, data, q)
        pin.updateFramePlacements(self.model, data)
        m = len(self.joint_ids)
        # a joint's column of the WORLD Jacobian of any link it supports is its twist at the world origin
        twists_model = np.zeros((6, m))
        for col, jid in enumerate(self.joint_ids):
            # (6, nv); Pinocchio hands a one-DOF model's back as a (6,) vector
            J = np.asarray(pin.getJointJacobian(self.model, data, jid, pin.ReferenceFrame.WORLD)).reshape(6, -1)
            twists_model[:, col] = J[:, self.model.joints[jid].idx_v]
        # model root placed in the world by (R, p): omega' = R omega, v'_0 = R v_0 + p x omega'
        omega = base_rotation @ twists_model[3:]
        v0 = base_rotation @ twists_model[:3] + cross3(base_position[None, :], omega.T).T
        twists = np.vstack((v0 + cross3(omega.T, np.broadcast_to(origin, (m, 3))).T, omega))
        moves = np.zeros((len(links), m), dtype=bool)
        link_origins = np.zeros((len(links), 3))
        for c, link in enumerate(links):
            if link not in self.links:
                known = sorted(self.links)
                raise InvalidGraspError(f"the model has no link {link!r} (links: {', '.join(known[:12])}"
                                        f"{', ...' if len(known) > 12 else ''})", field=f"contacts[{c}].link")
            for ancestor in self.model.supports[self.links[link]]:
                if ancestor in self.column_of_joint:
                    moves[c, self.column_of_joint[ancestor]] = True
            link_origins[c] = base_rotation @ data.oMf[self.frame_ids[link]].translation + base_position
        values = np.array([float(joint_positions.get(name, 0.0)) for name in self.joint_names])
        warnings = joint_limit_warnings(self.joint_names, values, self.lower, self.upper)
        return Kinematics(twists=twists, moves=moves, joint_names=self.joint_names, prismatic=self.prismatic,
                          couplings=self.couplings, link_origins=link_origins, link_length=self.link_length, warnings=tuple(warnings))

"""The hand Jacobian J (n, m): joint velocities -> finger velocities along the contact constraint directions.

For a force component along d at contact point p: J[r, j] = d . v_j with v_j = a_j x (p - o_j) for a revolute
joint (unit axis a_j through point o_j) and v_j = a_j for a prismatic one; for a moment component about e:
J[r, j] = e . omega_j with omega_j = a_j (revolute) or 0 (prismatic). Only joints 1..k of the touching finger move
link k; palm contacts have zero rows. Units: [m/rad] or [-] (force rows), [-] or [1/m]·0 (moment rows).

Computed as J_i = G_i^T T_i: G_i is the contact's wrench basis about the object origin o and T_i (6, m) the
twist Jacobian of the touching link referred to o, column [a_j x (o - o_j); a_j] (revolute) or [a_j; 0]
(prismatic). This is the same as the definition above, since d . (v_o + omega x (p - o)) = [d; (p - o) x d] . [v_o; omega].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

import numpy as np

from .contacts import Contact, cross3, normalize
from .errors import InvalidGraspError


class JointType(str, Enum):
    REVOLUTE = "revolute"
    PRISMATIC = "prismatic"


@dataclass(frozen=True)
class Joint:
    """A one-DOF joint at the current configuration, world frame: unit ``axis`` (3,), ``point`` (3,) [m] on it."""

    name: str
    type: JointType
    axis: np.ndarray
    point: np.ndarray


@dataclass(frozen=True)
class Finger:
    """A serial chain of joints from the palm outward; link k is moved by joints 1..k."""

    name: str
    joints: tuple[Joint, ...]


def link_twist_jacobian(joints: Sequence[Joint], origin: np.ndarray) -> np.ndarray:
    """T: (6, len(joints)) twists [v_o; omega] of the last link per unit joint rate, referred to ``origin``."""
    twist = np.zeros((6, len(joints)))
    for j, joint in enumerate(joints):
        if joint.type is JointType.REVOLUTE:
            twist[:3, j] = cross3(joint.axis, origin - joint.point)
            twist[3:, j] = joint.axis
        else:
            twist[:3, j] = joint.axis
    return twist


def hand_jacobian(contacts: Sequence[Contact], fingers: Sequence[Finger], W: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """J: (n, m) rows in contact order, columns finger by finger, each finger's joints in order.

    ``W`` is the grasp matrix of the same contacts (its blocks are the G_i reused here).
    """
    offsets = np.cumsum([0] + [len(f.joints) for f in fingers])
    m = int(offsets[-1])
    n = W.shape[1]
    J = np.zeros((n, m))
    twists = [link_twist_jacobian(f.joints, origin) for f in fingers]
    row = 0
    for contact in contacts:
        size = contact.size
        if contact.finger is not None:
            start = int(offsets[contact.finger])
            k = contact.link
            J[row:row + size, start:start + k] = W[:, row:row + size].T @ twists[contact.finger][:, :k]
        row += size
    return J


def make_joint(name: str, type: JointType | str, axis, point=None, *, field: str = "joint") -> Joint:
    """Build a validated :class:`Joint`: unit axis, and a point on it (required for revolute joints)."""
    kind = JointType(type)
    a = normalize(axis, field=f"{field}.axis")
    if point is None:
        if kind is JointType.REVOLUTE:
            raise InvalidGraspError("is required for a revolute joint", field=f"{field}.point")
        q = np.zeros(3)
    else:
        q = np.asarray(point, dtype=float)
        if q.shape != (3,) or not math.isfinite(float(q @ q)):
            raise InvalidGraspError("must be a finite 3-vector", field=f"{field}.point")
    return Joint(name=name, type=kind, axis=a, point=q)

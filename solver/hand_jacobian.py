"""The hand Jacobian J (n, m): joint velocities -> finger velocities along the contact constraint directions.

For a force component along d at contact point p: J[r, j] = d . v_j with v_j = a_j x (p - o_j) for a revolute
joint (unit axis a_j through point o_j) and v_j = a_j for a prismatic one; for a moment component about e:
J[r, j] = e . omega_j with omega_j = a_j (revolute) or 0 (prismatic). Only joints 1..k of the touching finger move
link k; palm contacts have zero rows. Units: [m/rad] or [-] (force rows), [-] or 0 (moment rows).

Computed as J = (W^T T) ⊙ moves: T (6, m) holds each joint's twist referred to the object origin o,
[a_j x (o - o_j); a_j] (revolute) or [a_j; 0] (prismatic), and moves[r, j] says whether joint j moves the link of
component r's contact. This is the definition above, since d . (v_o + omega x (p - o)) = [d; (p - o) x d] . [v_o; omega].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from . import _grasp_kernels
from .contacts import normalize
from .choices import as_choice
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

    def __post_init__(self) -> None:
        object.__setattr__(self, "type", as_choice(self.type, JointType, "hand.fingers[].joints[].type"))


@dataclass(frozen=True)
class Finger:
    """A serial chain of joints from the palm outward; link k is moved by joints 1..k."""

    name: str
    joints: tuple[Joint, ...]


def joint_twists(axes: np.ndarray, points: np.ndarray, prismatic: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """T: (6, m) twists [v_o; omega] per unit joint rate, referred to ``origin``; axes (m, 3) unit, points (m, 3).

    Revolute: [a x (o - q); a] for axis a through point q; prismatic: [a; 0]. Written by the compiled loop
    (solver._grasp_kernels) that also writes a stack's (solver.grasp_stack), so the same T to the last bit."""
    axes = np.ascontiguousarray(axes, dtype=float).reshape(-1, 3)
    T = np.empty((6, axes.shape[0]))
    _grasp_kernels.joint_twists(axes, np.ascontiguousarray(points, dtype=float).reshape(-1, 3),
                                np.ascontiguousarray(prismatic, dtype=bool).view(np.uint8),
                                np.ascontiguousarray(origin, dtype=float), T)
    return T


def hand_jacobian(W: np.ndarray, component_contact: np.ndarray, twists: np.ndarray, moves: np.ndarray) -> np.ndarray:
    """J: (n, m) = (W^T T) ⊙ moves[component_contact]; rows in contact order, columns in joint order.

    twists: (6, m) joint twists referred to the object origin; moves: (k, m) which joints move each contact's link.
    """
    return (W.T @ twists) * moves[component_contact]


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

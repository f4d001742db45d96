"""Hand models from model strings: URDF through Pinocchio, MJCF through MuJoCo's own compiler (extra: graspforce[models]).

    model = load_hand_model("mjcf", xml)              # compiled once per content hash (bounded cache)
    kin = model.kinematics(joint_positions, base_position, base_rotation, links, origin)
    kin.twists (6, m), kin.moves (k, m), kin.joint_names, kin.prismatic, kin.couplings, kin.warnings

m is the number of one-DOF joints (revolute, continuous, prismatic / MJCF hinge, slide), in the model file's order.
Each backend (one file each: ``urdf``, ``mjcf``) evaluates its model at the configuration and returns the same
:class:`Kinematics` record, from which the grasp is assembled exactly as for joint chains (J = (W^T T) ⊙ moves).
Couplings come with the model: URDF ``<mimic>`` joints and MJCF equality constraints (joint, tendon, connect and
weld, linearized at the configuration) give a synergy matrix S (solver.couplings).

No file-system or network access from a model string: the XML is checked before a parser sees it (no DOCTYPE or
entities, no includes); MJCF assets, geoms and everything that refers to them are dropped (kinematics need none).
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import numpy as np

from ..couplings import Couplings
from ..errors import InvalidGraspError

#: Parsed models kept in memory, by content hash.
MODEL_CACHE_SIZE = 16
#: A contact farther from the origin of its link's frame than this many times the model's link length gets a
#: warning (a wrong link name, or a position given in the link's coordinates instead of the world's).
CONTACT_LINK_DISTANCE_FACTOR = 1.5

KINDS = ("urdf", "mjcf")


class ContentCache:
    """Parsed or compiled models by content hash, the least recently used dropped beyond ``size``; thread-safe (the
    service answers from a thread pool)."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._items: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key):
        """The cached value for ``key`` (now the most recently used), or None."""
        with self._lock:
            value = self._items.get(key)
            if value is not None:
                self._items.move_to_end(key)
            return value

    def put(self, key, value) -> None:
        with self._lock:
            self._items[key] = value
            while len(self._items) > self.size:
                self._items.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._items.clear()


_cache = ContentCache(MODEL_CACHE_SIZE)


@dataclass(frozen=True)
class Kinematics:
    """A hand model evaluated at one configuration, in the world frame (base pose applied).

    twists: (6, m) joint twists [v_o; omega] per unit joint rate, referred to the object origin; moves: (k, m) joint j
    moves contact c's link; joint_names (m,) in file order; prismatic (m,) bool; couplings: the model's own S or None;
    link_origins: (k, 3) [m] world position of each contact's link frame; link_length [m]: the model's longest link
    (see :func:`link_length`); warnings: dicts (code, message, ...).
    """

    twists: np.ndarray
    moves: np.ndarray
    joint_names: tuple[str, ...]
    prismatic: np.ndarray
    couplings: Couplings | None = None
    link_origins: np.ndarray | None = None
    link_length: float = 0.0
    warnings: tuple[dict, ...] = field(default=())


def available(kind: str) -> bool:
    try:
        if kind == "urdf":
            import pinocchio  # noqa: F401
        else:
            import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def load_hand_model(kind: str, text: str):
    """Parse a URDF or MJCF string (cached by content hash); InvalidGraspError names ``hand.urdf``/``hand.mjcf``."""
    if kind not in KINDS:
        raise InvalidGraspError("model kind must be urdf or mjcf", field="hand")
    key = (kind, hashlib.sha256(text.encode()).hexdigest())
    cached = _cache.get(key)
    if cached is not None:
        return cached
    if not available(kind):
        library = "Pinocchio" if kind == "urdf" else "MuJoCo"
        raise InvalidGraspError(f"hand models need the optional extra: pip install 'graspforce[models]' ({library})",
                                field=f"hand.{kind}")
    if kind == "urdf":
        from .urdf import UrdfHand as Backend
    else:
        from .mjcf import MjcfHand as Backend
    hand = Backend.from_string(text)
    _cache.put(key, hand)
    return hand


def link_length(offsets: np.ndarray, after_joint: np.ndarray) -> float:
    """The model's link length [m]: the longest offset between a link frame and its parent's among links whose
    parent is itself moved by a joint (a finger's phalanges: not the palm's mounting offsets), or the longest offset
    of all when no such link exists. ``offsets`` (k, 3) [m] per link from its parent; ``after_joint`` (k,) bool."""
    lengths = np.linalg.norm(np.asarray(offsets, dtype=float).reshape(-1, 3), axis=1)
    chosen = lengths[np.asarray(after_joint, dtype=bool)]
    if chosen.size == 0 or not chosen.max() > 0:
        chosen = lengths
    return float(chosen.max()) if chosen.size else 0.0


def link_distance_warnings(positions: np.ndarray, link_origins: np.ndarray, links: list[str],
                           link_length_m: float) -> list[dict]:
    """Warnings for contacts farther than CONTACT_LINK_DISTANCE_FACTOR x the model's link length from their link's
    frame origin (no warning when the model has no length to compare with)."""
    if not link_length_m > 0:
        return []
    limit = CONTACT_LINK_DISTANCE_FACTOR * link_length_m
    distances = np.linalg.norm(positions - link_origins, axis=1)
    far = np.flatnonzero(distances > limit)
    return [{"code": "contact_far_from_link", "contacts": [int(c)],
             "message": f"contacts[{c}] is {distances[c]:.3g} m from the frame of its link {links[c]!r}, more than "
                        f"{CONTACT_LINK_DISTANCE_FACTOR:g} x the model's longest link ({link_length_m:.3g} m): check "
                        "the link name, the base pose, and that the position is in world coordinates"} for c in far]


def lock_joints(kin: Kinematics, locked, field: str = "locked_joints") -> Kinematics:
    """``kin`` with the joints named in ``locked`` held fixed: their columns leave the twists, the moves mask and the
    joint names. With couplings, an actuator that drives a locked joint is held too (its column of S leaves with it),
    and S keeps the rows of the joints left."""
    if not locked:
        return kin
    index = {name: j for j, name in enumerate(kin.joint_names)}
    for name in locked:
        if name not in index:
            shown = ", ".join(kin.joint_names[:12]) + (", ..." if len(kin.joint_names) > 12 else "")
            raise InvalidGraspError(f"names no joint of the hand (joints: {shown or 'none'})", field=f"{field}.{name}")
    keep = np.array([name not in set(locked) for name in kin.joint_names], dtype=bool)
    couplings = kin.couplings
    if couplings is not None:
        free_actuators = ~np.any(couplings.S[~keep] != 0.0, axis=0)
        S = couplings.S[keep][:, free_actuators]
        stiffness = None if couplings.stiffness is None else couplings.stiffness[free_actuators]
        names = tuple(n for n, free in zip(couplings.actuator_names, free_actuators) if free)
        couplings = Couplings(S, names, stiffness, couplings.source) if names else None
    return replace(kin, twists=kin.twists[:, keep], moves=kin.moves[:, keep],
                   joint_names=tuple(n for n, k in zip(kin.joint_names, keep) if k), prismatic=kin.prismatic[keep],
                   couplings=couplings)


def joint_limit_warnings(names, values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> list[dict]:
    """Warnings for joint positions outside the model's limits (NaN bounds: no limit)."""
    out = []
    for name, q, lo, hi in zip(names, values, lower, upper):
        if (np.isfinite(lo) and q < lo - 1e-12) or (np.isfinite(hi) and q > hi + 1e-12):
            out.append({"code": "joint_outside_limits", "joint": name,
                        "message": f"joint {name!r} is at {q:.6g}, outside the model's range [{lo:.6g}, {hi:.6g}]"})
    return out


__all__ = ["CONTACT_LINK_DISTANCE_FACTOR", "Kinematics", "available", "load_hand_model"]

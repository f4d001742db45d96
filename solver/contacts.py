"""Contact models: contact frames, wrench bases and friction sets.

Every contact constrains ``size`` components of the contact force, ordered normal-first and expressed
in the contact frame (n, t1, t2): n points INTO the object, t1 is the given ``direction`` projected on the
tangent plane, t2 = n x t1 (right-handed).

| model              | size | components                 | friction set                                       |
|--------------------|------|----------------------------|----------------------------------------------------|
| point_frictionless | 1    | fn                         | fn >= 0                                            |
| point_friction     | 3    | fn, ft1, ft2               | ||(ft1, ft2)|| <= mu fn                            |
| soft_finger        | 4    | fn, ft1, ft2, mn           | ||(ft1/mu, ft2/mu, mn/gamma)|| <= fn                |
| soft_rolling       | 6    | fn, ft1, ft2, mn, mt1, mt2 | ||(ft1/mu, ft2/mu, mn/gamma, mt1/rho, mt2/rho)|| <= fn |
| line               | 5    | fn, ft1, ft2, mn, mb       | sum of two hard fingers at p +- (L/2) t1           |
| plane              | 6    | fn, ft1, ft2, mn, mt1, mt2 | sum of four hard fingers at p +- a t1 +- b t2      |

Each component is either a force along a unit direction d through the contact point p, or a moment about
a unit axis e. Its column of the grasp matrix (about the object origin o) is [d; (p - o) x d] or [0; e].

Friction sets are written uniformly as ``f_i = L_i g_i`` with ``g_i`` in a product of *elementary cones*
(one per hard-finger end point or corner, or the soft-finger or frictionless set itself); ``L_i`` is the
identity except for line and plane contacts, whose lifting is exact by convexity.

soft_rolling is MuJoCo's condim-6 elliptic cone (gamma its spin, rho its rolling friction length, both [m]). A
contact's parameters are (mu, torsion, length, half_extents) everywhere; ``length`` is the one length a model takes
besides its torsion: the line's length L, or soft_rolling's rolling length rho.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from functools import lru_cache

import numpy as np

from . import _grasp_kernels
from .choices import as_choice
from .errors import InvalidGraspError

#: A direction is "parallel" to the normal below this sine of the angle between them.
PARALLEL_SINE_TOLERANCE = 1e-9
#: Normals, directions and axes shorter than this are "zero" (they only set a direction, any unit will do).
MIN_VECTOR_NORM = 1e-150
#: Physically meaningful ranges of contact parameters: mu [-], torsion, length and half extents [m]
#: (a 5e-324 m line is not a line; such values would only produce overflow downstream).
MU_RANGE = (1e-9, 1e6)
LENGTH_RANGE = (1e-9, 1e6)


class ContactModel(str, Enum):
    """Contact model names, as they appear in requests."""

    POINT_FRICTIONLESS = "point_frictionless"
    POINT_FRICTION = "point_friction"
    SOFT_FINGER = "soft_finger"
    LINE = "line"
    PLANE = "plane"
    SOFT_ROLLING = "soft_rolling"

    @property
    def size(self) -> int:
        """Number of constrained components (columns of W, rows of J)."""
        return _SIZES[self]


_SIZES = {
    ContactModel.POINT_FRICTIONLESS: 1,
    ContactModel.POINT_FRICTION: 3,
    ContactModel.SOFT_FINGER: 4,
    ContactModel.LINE: 5,
    ContactModel.PLANE: 6,
    ContactModel.SOFT_ROLLING: 6,
}


class ConeKind(str, Enum):
    """Kinds of elementary friction cones."""

    NONNEGATIVE = "nonnegative"  # g0 >= 0
    HARD = "hard"  # ||(g1, g2)|| <= mu g0
    SOFT = "soft"  # ||(g1/mu, g2/mu, g3/gamma)|| <= g0
    ROLLING = "rolling"  # ||(g1/mu, g2/mu, g3/gamma, g4/rho, g5/rho)|| <= g0


@dataclass(frozen=True)
class ElementaryCone:
    """One elementary friction cone acting on ``dim`` consecutive lifted variables.

    kind: NONNEGATIVE (dim 1), HARD (dim 3: gn, gt1, gt2), SOFT (dim 4: gn, gt1, gt2, gm), ROLLING (dim 6: gn, gt1,
    gt2, gm, gr1, gr2). mu: Coulomb friction coefficient [-]; gamma: torsional friction length [m] (SOFT, ROLLING);
    rho: rolling friction length [m] (ROLLING).
    """

    kind: ConeKind
    mu: float = 0.0
    gamma: float = 0.0
    rho: float = 0.0

    @property
    def dim(self) -> int:
        return {ConeKind.NONNEGATIVE: 1, ConeKind.HARD: 3, ConeKind.SOFT: 4, ConeKind.ROLLING: 6}[self.kind]

    def soc_scale(self) -> np.ndarray:
        """Row scaling s such that (s * g) lies in the standard second-order cone {x0 >= ||x[1:]||}.

        HARD: (mu, 1, 1); SOFT: (mu, 1, 1, mu/gamma); ROLLING: (mu, 1, 1, mu/gamma, mu/rho, mu/rho). Undefined for
        NONNEGATIVE.
        """
        if self.kind is ConeKind.HARD:
            return np.array([self.mu, 1.0, 1.0])
        if self.kind is ConeKind.SOFT:
            return np.array([self.mu, 1.0, 1.0, self.mu / self.gamma])
        if self.kind is ConeKind.ROLLING:
            return np.array([self.mu, 1.0, 1.0, self.mu / self.gamma, self.mu / self.rho, self.mu / self.rho])
        raise ValueError("a nonnegative cone has no second-order scaling")

    def margin_scale(self) -> float:
        """Factor c in margin = (x0 - ||x[1:]||) / c for the scaled SOC vector x = soc_scale() * g.

        For a hard finger c = sqrt(1 + mu^2), which makes the margin the Euclidean distance [N] from the
        force to the cone's surface; the soft finger uses the same factor in its scaled coordinates.
        """
        if self.kind is ConeKind.NONNEGATIVE:
            return 1.0
        return math.sqrt(1.0 + self.mu * self.mu)


@dataclass(frozen=True)
class FrictionSet:
    """Friction set of one contact: f_i = lifting @ g, g in the product of ``cones`` (in order).

    lifting: (size, sum of cone dims). Identity for point and soft contacts.
    """

    lifting: np.ndarray
    cones: tuple[ElementaryCone, ...]

    def __post_init__(self) -> None:
        self.lifting.setflags(write=False)  # shared through friction_set's cache

    @property
    def lifted_dim(self) -> int:
        return int(self.lifting.shape[1])

    @property
    def is_lifted(self) -> bool:
        """True when the friction set needs extra variables (line and plane contacts)."""
        return len(self.cones) > 1


@dataclass(frozen=True)
class Contact:
    """One contact between the hand (or palm) and the object, in the world frame.

    position: p (3,) [m]; normal: n (3,) unit, into the object; t1, t2: unit tangents (t2 = n x t1).
    finger: index of the finger whose link touches, or None for the palm; link: k, moved by joints 1..k.
    mu [-], torsion gamma [m], length L [m] (line), half_extents (a, b) [m] (plane).
    """

    name: str
    model: ContactModel
    position: np.ndarray
    normal: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    mu: float = 0.0
    torsion: float = 0.0
    length: float = 0.0
    half_extents: tuple[float, float] = (0.0, 0.0)
    finger: int | None = None
    link: int = 0
    friction: FrictionSet = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", as_choice(self.model, ContactModel, "contacts[].model"))
        object.__setattr__(self, "friction", friction_set(self.model, self.mu, self.torsion, self.length, self.half_extents))

    @property
    def size(self) -> int:
        return self.model.size

    def component_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Axes of the components: (force_axes (k, 3), moment_axes (size - k, 3)), world frame.

        Force components come first (fn, ft1, ft2 or just fn); moments follow:
        soft_finger: mn about n; line: mn about n, mb about t2; plane: mn, mt1, mt2 about n, t1, t2.
        """
        n, t1, t2 = self.normal, self.t1, self.t2
        if self.model is ContactModel.POINT_FRICTIONLESS:
            return n[None, :], np.zeros((0, 3))
        forces = np.stack((n, t1, t2))
        moments = {
            ContactModel.POINT_FRICTION: np.zeros((0, 3)),
            ContactModel.SOFT_FINGER: n[None, :],
            ContactModel.LINE: np.stack((n, t2)),
            ContactModel.PLANE: np.stack((n, t1, t2)),
            ContactModel.SOFT_ROLLING: np.stack((n, t1, t2)),
        }[self.model]
        return forces, moments


def normalize(vector: np.ndarray, *, field: str) -> np.ndarray:
    """Unit vector along ``vector`` (3,); raises InvalidGraspError naming ``field`` if it is ~zero or not finite."""
    v = np.asarray(vector, dtype=float)
    if v.shape != (3,):
        raise InvalidGraspError("must be a finite 3-vector", field=field)
    norm = math.sqrt(float(v @ v))
    if not math.isfinite(norm):
        raise InvalidGraspError("must be a finite 3-vector", field=field)
    if norm < MIN_VECTOR_NORM:
        raise InvalidGraspError("must be a non-zero vector", field=field)
    return v / norm


@lru_cache(maxsize=4096)
def friction_set(model: ContactModel, mu: float, torsion: float, length: float, half_extents: tuple[float, float]) -> FrictionSet:
    """The friction set of a contact model as a lifting matrix and elementary cones.

    Line (length L): hard fingers at p + s t1, s = +-L/2, forces (gn, g1, g2) in (n, t1, t2). Their
    moment about p is s t1 x (gn n + g1 t1 + g2 t2) = s (g2 n - gn t2), so
        fn = gn+ + gn-,  ft1 = g1+ + g1-,  ft2 = g2+ + g2-,  mn = s (g2+ - g2-),  mb = -s (gn+ - gn-).
    Plane (a, b): corners r = sa a t1 + sb b t2; r x F = n (sa a g2 - sb b g1) + t1 (sb b gn) - t2 (sa a gn).
    """
    if model is ContactModel.POINT_FRICTIONLESS:
        return FrictionSet(np.eye(1), (ElementaryCone(ConeKind.NONNEGATIVE),))
    if model is ContactModel.POINT_FRICTION:
        return FrictionSet(np.eye(3), (ElementaryCone(ConeKind.HARD, mu=mu),))
    if model is ContactModel.SOFT_FINGER:
        return FrictionSet(np.eye(4), (ElementaryCone(ConeKind.SOFT, mu=mu, gamma=torsion),))
    if model is ContactModel.SOFT_ROLLING:  # ``length`` is the rolling length rho
        return FrictionSet(np.eye(6), (ElementaryCone(ConeKind.ROLLING, mu=mu, gamma=torsion, rho=length),))
    hard = ElementaryCone(ConeKind.HARD, mu=mu)
    if model is ContactModel.LINE:
        s = 0.5 * length
        blocks = []
        for sign in (1.0, -1.0):
            # columns: gn, g1, g2 of one end point; rows: fn, ft1, ft2, mn, mb
            blocks.append(np.array([
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
                [0.0, 0.0, sign * s],
                [-sign * s, 0.0, 0.0],
            ]))
        return FrictionSet(np.hstack(blocks), (hard, hard))
    if model is ContactModel.PLANE:
        a, b = half_extents
        blocks = []
        for sa in (1.0, -1.0):
            for sb in (1.0, -1.0):
                # rows: fn, ft1, ft2, mn, mt1, mt2
                blocks.append(np.array([
                    [1.0, 0.0, 0.0],
                    [0.0, 1.0, 0.0],
                    [0.0, 0.0, 1.0],
                    [0.0, -sb * b, sa * a],
                    [sb * b, 0.0, 0.0],
                    [-sa * a, 0.0, 0.0],
                ]))
        return FrictionSet(np.hstack(blocks), (hard,) * 4)
    raise InvalidGraspError(f"unknown contact model {model!r}", field="model")


def validate_parameters(model: ContactModel, mu: float | None, torsion: float | None, length: float | None,
                        half_extents: tuple[float, float] | None, *, field: str) -> tuple[float, float, float, tuple[float, float]]:
    """Check that ``model`` has the parameters it needs; returns (mu, torsion, length, half_extents)."""

    def positive(value: float | None, name: str, bounds: tuple[float, float] = LENGTH_RANGE) -> float:
        if value is None:
            raise InvalidGraspError(f"is required for a {model.value} contact", field=f"{field}.{name}")
        if not math.isfinite(value) or not bounds[0] <= value <= bounds[1]:
            raise InvalidGraspError(f"must be a number in [{bounds[0]:g}, {bounds[1]:g}]", field=f"{field}.{name}")
        return float(value)

    mu_v = positive(mu, "mu", MU_RANGE) if model is not ContactModel.POINT_FRICTIONLESS else 0.0
    torsion_v = positive(torsion, "torsion") if model in (ContactModel.SOFT_FINGER, ContactModel.SOFT_ROLLING) else 0.0
    if model is ContactModel.LINE:
        length_v = positive(length, "length")
    elif model is ContactModel.SOFT_ROLLING:  # the rolling length rho, given as ``rolling``
        length_v = positive(length, "rolling")
    else:
        length_v = 0.0
    extents: tuple[float, float] = (0.0, 0.0)
    if model is ContactModel.PLANE:
        if half_extents is None or len(half_extents) != 2:
            raise InvalidGraspError("is required for a plane contact: [a, b]", field=f"{field}.half_extents")
        extents = (positive(half_extents[0], "half_extents[0]"), positive(half_extents[1], "half_extents[1]"))
    return mu_v, torsion_v, length_v, extents


def make_contact(name: str, model: ContactModel | str, position, normal, direction=None, *, mu: float | None = None,
                 torsion: float | None = None, length: float | None = None, half_extents=None,
                 finger: int | None = None, link: int = 0, field: str = "contact") -> Contact:
    """Build a validated :class:`Contact` from raw values (normal of any non-zero length, into the object)."""
    model = ContactModel(model)
    p = np.asarray(position, dtype=float)
    if p.shape != (3,) or not math.isfinite(float(p @ p)):
        raise InvalidGraspError("must be a finite 3-vector", field=f"{field}.position")
    n = normalize(normal, field=f"{field}.normal")
    has_direction = direction is not None
    d = normalize(direction, field=f"{field}.direction") if has_direction else np.zeros(3)
    try:
        frame = contact_frames(n[None, :], d[None, :], np.array([has_direction]))[0]
    except InvalidGraspError as exc:  # name the contact's own field, not "contacts[0]"
        raise InvalidGraspError(exc.message, field=f"{field}.direction") from exc
    t1, t2 = frame[1], frame[2]
    extents = None if half_extents is None else tuple(float(x) for x in half_extents)
    mu_v, torsion_v, length_v, extents_v = validate_parameters(model, mu, torsion, length, extents, field=field)
    return Contact(name=name, model=model, position=p, normal=n, t1=t1, t2=t2, mu=mu_v, torsion=torsion_v,
                   length=length_v, half_extents=extents_v, finger=finger, link=link)


def contact_frames(normals: np.ndarray, directions: np.ndarray, has_direction: np.ndarray, *,
                   field: str = "contacts") -> np.ndarray:
    """Frames (k, 3, 3), rows n, t1, t2, for all contacts at once.

    normals (k, 3) any non-zero length, into the object; directions (k, 3), used where ``has_direction``;
    elsewhere t1 comes from the world axis least aligned with n (deterministic). Errors name
    ``{field}[i].normal`` or ``{field}[i].direction`` (every normal is checked before any direction).

    A frame is a few dozen flops: the compiled loop (solver._grasp_kernels) writes them in under a microsecond for a
    fingertip grasp, where numpy's per-call cost on 3-vectors (~2 us a call, some thirty calls) made 15 us. A stack
    of grasps (solver.grasp_stack) takes the same loop over all its contacts.
    """
    normals = np.ascontiguousarray(normals, dtype=float).reshape(-1, 3)
    frames = np.empty((normals.shape[0], 3, 3))
    code, index = _grasp_kernels.contact_frames(
        normals, np.ascontiguousarray(directions, dtype=float).reshape(-1, 3),
        np.ascontiguousarray(has_direction, dtype=bool).view(np.uint8), frames, MIN_VECTOR_NORM,
        PARALLEL_SINE_TOLERANCE)
    if code == _grasp_kernels.FRAMES_BAD_NORMAL:
        raise InvalidGraspError("must be a non-zero finite vector", field=f"{field}[{index}].normal")
    if code == _grasp_kernels.FRAMES_BAD_DIRECTION:
        raise InvalidGraspError("must be a non-zero finite vector", field=f"{field}[{index}].direction")
    if code == _grasp_kernels.FRAMES_PARALLEL:
        raise InvalidGraspError("must not be parallel to the contact normal", field=f"{field}[{index}].direction")
    return frames

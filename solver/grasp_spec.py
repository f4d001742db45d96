"""A grasp as plain values (a :class:`GraspSpec`: names, numbers and lists, as a request document holds them),
and its validated :class:`~graspforce.solver.grasp.Grasp`.

    spec = GraspSpec(contacts=(ContactSpec(model="point_friction", position=..., normal=..., mu=0.5,
                                           finger="index", link=3), ...),
                     hand=HandSpec(fingers=(FingerSpec("index", (JointSpec("abd", "revolute", axis, point), ...)),)))
    grasp = build_grasp(spec)          # joint chains, a URDF/MJCF model (hand.urdf / hand.mjcf) or raw matrices
    metric = metric_of(spec)           # Euclidean, or the compliance metric from every contact's stiffness

The request documents (graspforce.schemas) hand a request to the solver once, as a spec; everything that can be
wrong with a grasp beyond its JSON types (unknown fingers and links, missing points, parameters out of range, model
files, couplings) is found here, and each error names the request field (``contacts[2].link``). Field names follow
the request document's, so a message reads the same from the library as from HTTP. Contacts, joints and fingers are
named tuples: a request builds dozens of them, and a tuple is the cheapest record Python makes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import chain
from typing import NamedTuple

import numpy as np

from .contacts import ContactModel, validate_parameters
from .couplings import Couplings
from .couplings import from_matrix as couplings_from_matrix
from .errors import InvalidGraspError
from .grasp import Grasp
from .grasp_stack import ASSEMBLY_STACK_SIZE, ChainArrays, ChainGeometry, assemble_stack
from .scene_limits import SceneLimits
from .metric import Metric

Vector = Sequence[float]


class ContactSpec(NamedTuple):
    """One contact: ``model`` a ContactModel value; position, normal, direction (3,) [m, unit, unit] world frame; mu,
    torsion [m], length [m] (line), rolling [m] (soft_rolling), half_extents (2,) [m]; finger (joint chains) and link
    (k >= 1, or a model's link name);
    stiffness (size,) [N/m, N·m/rad] per component; name None for the default ``c<index>``."""

    model: str = "point_friction"
    position: Vector | None = None
    normal: Vector | None = None
    direction: Vector | None = None
    mu: float | None = None
    torsion: float | None = None
    length: float | None = None
    half_extents: Vector | None = None
    finger: str | None = None
    link: int | str | None = None
    stiffness: Vector | None = None
    name: str | None = None
    rolling: float | None = None

    @property
    def model_length(self) -> float | None:
        """The length a Contact's parameters carry: the rolling length for soft_rolling, else the line's length."""
        return self.rolling if self.model == "soft_rolling" else self.length


class JointSpec(NamedTuple):
    """A one-DOF joint of a chain: ``type`` "revolute" or "prismatic", unit ``axis`` (3,), ``point`` (3,) [m] on the
    axis (revolute joints)."""

    name: str
    type: str
    axis: Vector
    point: Vector | None = None


class FingerSpec(NamedTuple):
    name: str
    joints: tuple[JointSpec, ...] = ()


@dataclass(frozen=True)
class CouplingsSpec:
    """qdot = S zdot: S (m, z) as rows, one name per actuator, optional synergy stiffness (z,)."""

    S: Sequence[Vector]
    actuators: Sequence[str]
    stiffness: Vector | None = None


@dataclass(frozen=True)
class HandSpec:
    """Joint chains (``fingers``), or a model string (``urdf`` or ``mjcf``); ``couplings`` for either."""

    fingers: tuple[FingerSpec, ...] = ()
    urdf: str | None = None
    mjcf: str | None = None
    couplings: CouplingsSpec | None = None


@dataclass(frozen=True)
class BasePoseSpec:
    """Where a model hand's root sits in the world: position (3,) [m]; quaternion [x, y, z, w] or rotation 3 x 3."""

    position: Vector = (0.0, 0.0, 0.0)
    quaternion: Vector | None = None
    rotation: Sequence[Vector] | None = None


@dataclass(frozen=True)
class MatricesSpec:
    """Raw W (6, n) and J (n, m), as rows."""

    W: Sequence[Vector]
    J: Sequence[Vector]


@dataclass(frozen=True)
class SceneSpec:
    """A MuJoCo scene holding the hand, the object and anything else: ``mjcf`` with the files it names in ``assets``
    (name -> bytes), the grasped body ``object``, the configuration (``qpos``, model.nq values, or a ``keyframe``
    name; the model's reference otherwise) and ``margin`` [m]: contacts up to this distance are taken."""

    mjcf: str
    object: str
    assets: Mapping[str, bytes] = field(default_factory=dict)
    qpos: Vector | None = None
    keyframe: str | None = None
    margin: float = 0.0


@dataclass(frozen=True)
class GraspSpec:
    """A whole grasp: the contacts, the hand, the object's origin [m] (the reference point of wrenches), a model
    hand's joint positions [rad or m] and base pose, or raw matrices; ``couplings_mode`` "model" or "none"
    (every joint independent); ``joint_stiffness`` joint name -> [N·m/rad or N/m]."""

    contacts: tuple[ContactSpec, ...]
    hand: HandSpec = field(default_factory=HandSpec)
    origin: Vector | None = None  # None: [0, 0, 0], or a scene object's centre of mass
    joint_positions: Mapping[str, float] | None = None
    base_pose: BasePoseSpec | None = None
    matrices: MatricesSpec | None = None
    couplings_mode: str = "model"
    joint_stiffness: Mapping[str, float] | None = None
    locked_joints: tuple[str, ...] = ()
    scene: SceneSpec | None = None


def contact_names(spec: GraspSpec) -> list[str]:
    return [c.name if c.name is not None else f"c{i}" for i, c in enumerate(spec.contacts)]


def _origin(spec: GraspSpec) -> np.ndarray:
    return np.zeros(3) if spec.origin is None else np.asarray(spec.origin, dtype=float)


def build_grasp(spec: GraspSpec, scene_limits: SceneLimits | None = None) -> Grasp:
    """The :class:`Grasp` of a spec, validated: joint chains, a hand model (URDF, MJCF), a MuJoCo scene or raw
    matrices, with couplings and the grasp's own warnings; an error names the request field it concerns."""
    if spec.scene is not None:
        return _grasp_from_scene(spec, scene_limits)
    if not spec.contacts:
        raise InvalidGraspError("must hold at least one contact (or give a scene, whose contacts MuJoCo finds)",
                                field="contacts")
    if spec.locked_joints and spec.hand.urdf is None and spec.hand.mjcf is None:
        raise InvalidGraspError("applies to model hands (hand.urdf or hand.mjcf) and scenes; a joint chain's joints "
                                "are the request's own", field="locked_joints")
    names = _checked_names(spec)
    if spec.matrices is not None:
        grasp = _grasp_from_matrices(spec, names)
    elif spec.hand.urdf is not None or spec.hand.mjcf is not None:
        return _grasp_from_model(spec, names)
    else:
        grasp = _grasp_from_chains(spec, names)
    return grasp.with_couplings(_requested_couplings(spec, grasp, None))


def build_grasps(specs: Sequence[GraspSpec], scene_limits: SceneLimits | None = None) -> list[Grasp | Exception]:
    """:func:`build_grasp` of each spec, or the exception it raises: joint-chain grasps of one structure are
    assembled together (solver.grasp_stack), each bit for bit the grasp built alone.

    Specs of one structure (:func:`_chain_structure`: everything the checks of a joint-chain grasp read but its
    numbers) are checked once, on the first of them, and their numbers read into stacked arrays in one pass; a
    structure the first spec fails, or a stack with a bad number in it, is built spec by spec, so each spec gets its
    own error."""
    if len(specs) == 1:  # one grasp: its own builder, without a stack's bookkeeping
        try:
            return [build_grasp(specs[0], scene_limits)]
        except Exception as exc:  # noqa: BLE001 - handed to the caller
            return [exc]
    out: list[Grasp | Exception | None] = [None] * len(specs)
    structures: dict[tuple, list[int]] = {}
    for index, spec in enumerate(specs):
        try:
            if _is_chain_grasp(spec):
                structures.setdefault(_chain_structure(spec), []).append(index)
            else:
                out[index] = build_grasp(spec, scene_limits)
        except Exception as exc:  # noqa: BLE001 - handed to the caller, item by item
            out[index] = exc
    for members in structures.values():
        for first in range(0, len(members), ASSEMBLY_STACK_SIZE):
            chunk = members[first:first + ASSEMBLY_STACK_SIZE]
            if len(chunk) >= 2:
                for index, grasp in zip(chunk, _assembled_structure([specs[i] for i in chunk])):
                    out[index] = grasp
    for index, spec in enumerate(specs):
        if out[index] is None:  # alone: a structure of one, or a grasp its stack could not build
            try:
                out[index] = build_grasp(spec, scene_limits)
            except Exception as exc:  # noqa: BLE001
                out[index] = exc
    return out


def _chain_structure(spec: GraspSpec) -> tuple:
    """What the checks and the structure of a joint-chain grasp read, all but its numbers: the fingers' names and
    joints (names, kinds, whether a point is given), each contact's name, model, parameters, finger and link, which
    vectors it gives, and which model-hand fields are given."""
    # lists into tuple(): a generator expression costs about twice as much an item (20 fingertips: 54 us a spec)
    return (spec.joint_positions is None, spec.base_pose is None, spec.origin is None,
            tuple([(f.name, tuple([(j.name, j.type, j.point is None) for j in f.joints])) for f in spec.hand.fingers]),
            tuple([(c.name, c.model, c.position is None, c.normal is None, c.direction is None, c.mu, c.torsion,
                    c.length, c.rolling, None if c.half_extents is None else tuple(c.half_extents), c.finger,
                    type(c.link), c.link) for c in spec.contacts]))


def _assembled_structure(specs: Sequence[GraspSpec]) -> list[Grasp | Exception | None]:
    """build_grasp of specs of one _chain_structure (the first one's checks are everyone's), assembled in one stack;
    None where a grasp is to be built alone (all of them when the structure fails its checks or the stack a number)."""
    try:
        template, warnings = _chain_geometry(specs[0], _checked_names(specs[0]))
        if not len(template.joint_names):
            return [None] * len(specs)
        grasps = assemble_stack(template, _chain_arrays(specs, template))
    except Exception:  # noqa: BLE001 - each spec is built alone, with its own error
        return [None] * len(specs)
    out: list[Grasp | Exception | None] = []
    for spec, grasp in zip(specs, grasps):
        if grasp is None:
            out.append(None)
            continue
        try:
            grasp = grasp.with_warnings(warnings)
            out.append(grasp.with_couplings(_requested_couplings(spec, grasp, None)))
        except Exception as exc:  # noqa: BLE001
            out.append(exc)
    return out


def _chain_arrays(specs: Sequence[GraspSpec], template: ChainGeometry) -> ChainArrays:
    """The numbers of specs of the template's structure, each array read in one conversion of a flat run of floats
    (the float64 values that reading them spec by spec gives; a nested list costs numpy twice as much to read)."""
    count = len(specs)
    contacts = [c for spec in specs for c in spec.contacts]
    joints = [j for spec in specs for f in spec.hand.fingers for j in f.joints]
    k, m = len(contacts) // count, len(joints) // count
    return ChainArrays(
        origins=_triples([_ORIGIN if spec.origin is None else spec.origin for spec in specs], (count, 3)),
        positions=_triples([c.position for c in contacts], (count, k, 3)),
        normals=_triples([c.normal for c in contacts], (count, k, 3)),
        directions=_triples([_NO_DIRECTION if c.direction is None else c.direction for c in contacts], (count, k, 3)),
        joint_axes=_triples([j.axis for j in joints], (count, m, 3)),
        joint_points=_triples([_ORIGIN if j.point is None else j.point for j in joints], (count, m, 3)))


#: Where an absent origin or joint point is.
_ORIGIN = (0.0, 0.0, 0.0)


def _triples(vectors: list, shape: tuple[int, ...]) -> np.ndarray:
    """3-vectors as one float64 array of ``shape``; ValueError unless each has three entries (a flat run would
    otherwise shift a short one's neighbours into it: the stack is then left, and each grasp is built alone)."""
    if set(map(len, vectors)) != {3}:
        raise ValueError("a vector without three entries")
    return np.fromiter(chain.from_iterable(vectors), dtype=float, count=3 * len(vectors)).reshape(shape)


def _is_chain_grasp(spec: GraspSpec) -> bool:
    """A grasp of joint chains (no scene, no raw matrices, no hand model), with contacts: build_grasp's checks
    before _grasp_from_chains find nothing else to refuse but the names."""
    return (spec.scene is None and bool(spec.contacts) and not spec.locked_joints and spec.matrices is None
            and spec.hand.urdf is None and spec.hand.mjcf is None)


def _checked_names(spec: GraspSpec) -> list[str]:
    names = contact_names(spec)
    if len(set(names)) != len(names):
        raise InvalidGraspError("contact names must be unique (defaults are 'c<index>')", field="contacts")
    return names


def _requested_couplings(spec: GraspSpec, grasp: Grasp, model_couplings: Couplings | None) -> Couplings | None:
    """hand.couplings when given, else the model's own; none at all with options.couplings = "none"."""
    if spec.couplings_mode == "none":
        return None
    given = spec.hand.couplings
    if given is None:
        return model_couplings
    return couplings_from_matrix(given.S, given.actuators, grasp.m, given.stiffness)


def _grasp_from_chains(spec: GraspSpec, names: list[str]) -> Grasp:
    geometry, warnings = _chain_geometry(spec, names)
    return geometry.grasp().with_warnings(warnings)


def _chain_geometry(spec: GraspSpec, names: list[str]) -> tuple[ChainGeometry, list[dict]]:
    """A joint-chain grasp's arrays, validated, and its warnings (palm contacts)."""
    if spec.joint_positions is not None or spec.base_pose is not None:
        field = "joint_positions" if spec.joint_positions is not None else "base_pose"
        raise InvalidGraspError("applies to model hands (hand.urdf or hand.mjcf) only", field=field)
    fingers = spec.hand.fingers
    for fi, finger in enumerate(fingers):
        for ji, joint in enumerate(finger.joints):
            if joint.type == "revolute" and joint.point is None:
                raise InvalidGraspError("is required for a revolute joint (a point on its axis) [m]",
                                        field=f"hand.fingers[{fi}].joints[{ji}].point")
    finger_index = {f.name: i for i, f in enumerate(fingers)}
    finger_sizes = [len(f.joints) for f in fingers]
    joints = [j for f in fingers for j in f.joints]
    positions, normals, directions, has_direction, models, parameters = _contact_geometry(spec)
    contact_finger, contact_link = [], []
    for i, c in enumerate(spec.contacts):
        field = f"contacts[{i}]"
        finger, link = -1, 0
        if c.finger is not None:
            if c.finger not in finger_index:
                raise InvalidGraspError(f"names no finger of the hand ({', '.join(finger_index) or 'none'})",
                                        field=f"{field}.finger")
            finger = finger_index[c.finger]
            count = finger_sizes[finger]
            if count == 0:
                raise InvalidGraspError("that finger has no joints: put the contact on the palm (finger null)",
                                        field=f"{field}.finger")
            if isinstance(c.link, str):
                raise InvalidGraspError("link names apply to model hands; a joint chain's link is a number",
                                        field=f"{field}.link")
            link = count if c.link is None else c.link
            if link > count:
                raise InvalidGraspError(f"must be between 1 and {count} (the joints of finger {c.finger!r})",
                                        field=f"{field}.link")
        elif c.link is not None:
            raise InvalidGraspError("a palm contact (no finger) has no link", field=f"{field}.link")
        contact_finger.append(finger)
        contact_link.append(link)
    palm = [i for i, c in enumerate(spec.contacts) if c.finger is None]
    warnings = []
    if fingers and palm:
        listed = ", ".join(f"contacts[{i}]" for i in palm[:8])
        warnings.append({"code": "palm_contact", "contacts": palm,
                         "message": f"{listed} name{'s' if len(palm) == 1 else ''} no finger: "
                                    f"{'it is a palm contact' if len(palm) == 1 else 'they are palm contacts'} "
                                    "(no joint moves it); give 'finger' (and 'link') if a finger touches there"})
    geometry = ChainGeometry(
        origin=_origin(spec), names=names, models=models, positions=positions,
        normals=normals, directions=directions, has_direction=has_direction, parameters=parameters,
        contact_finger=contact_finger, contact_link=contact_link,
        joint_axes=np.array([j.axis for j in joints], dtype=float).reshape(-1, 3),
        joint_points=np.array([j.point if j.point is not None else (0.0, 0.0, 0.0) for j in joints],
                              dtype=float).reshape(-1, 3),
        prismatic=np.array([j.type == "prismatic" for j in joints], dtype=bool),
        joint_names=[j.name for j in joints], finger_sizes=finger_sizes)
    return geometry, warnings


_MODELS = {model.value: model for model in ContactModel}
_NO_DIRECTION = (0.0, 0.0, 0.0)


def _contact_geometry(spec: GraspSpec):
    """Positions, normals, directions (k, 3), has_direction (k,), models and parameters of geometric contacts."""
    k = len(spec.contacts)
    positions, normals, directions, has_direction, models, parameters = [], [], [], [], [], []
    for i, c in enumerate(spec.contacts):
        if c.position is None or c.normal is None:
            raise InvalidGraspError("a geometric contact needs 'position' and 'normal' (or give 'matrices')",
                                    field=f"contacts[{i}]")
        model = _MODELS[c.model]
        if model in (ContactModel.LINE, ContactModel.PLANE) and c.direction is None:
            raise InvalidGraspError(f"is required for a {c.model} contact", field=f"contacts[{i}].direction")
        positions.append(c.position)
        normals.append(c.normal)
        directions.append(_NO_DIRECTION if c.direction is None else c.direction)
        has_direction.append(c.direction is not None)
        models.append(model)
        extents = None if c.half_extents is None else tuple(c.half_extents)
        try:
            parameters.append(_checked_parameters(model, c.mu, c.torsion, c.model_length, extents))
        except InvalidGraspError:  # the same check again, to name this contact's field
            validate_parameters(model, c.mu, c.torsion, c.model_length, extents, field=f"contacts[{i}]")
            raise
    # one conversion per array (the same float64 values as filling them row by row)
    return (np.array(positions, dtype=float).reshape(k, 3), np.array(normals, dtype=float).reshape(k, 3),
            np.array(directions, dtype=float).reshape(k, 3), np.array(has_direction, dtype=bool), models, parameters)


@lru_cache(maxsize=4096)
def _checked_parameters(model: ContactModel, mu, torsion, length, extents):
    """validate_parameters, once per distinct parameter set (a hand's contacts share a few)."""
    return validate_parameters(model, mu, torsion, length, extents, field="contacts")


#: A base_pose.rotation is accepted when R^T R = I and det R = 1 within this tolerance.
ROTATION_TOLERANCE = 1e-6


def _base_rotation(pose) -> np.ndarray:
    if pose is None or (pose.quaternion is None and pose.rotation is None):
        return np.eye(3)
    if pose.rotation is not None:
        R = np.asarray(pose.rotation, dtype=float)
        if (np.abs(R.T @ R - np.eye(3)).max() > ROTATION_TOLERANCE or abs(np.linalg.det(R) - 1.0) > ROTATION_TOLERANCE):
            raise InvalidGraspError(f"must be a rotation matrix (orthonormal rows, determinant +1, within "
                                    f"{ROTATION_TOLERANCE:g})", field="base_pose.rotation")
        return R
    return _quaternion_matrix(pose.quaternion)


def _quaternion_matrix(q: list[float]) -> np.ndarray:
    """[x, y, z, w] (scalar last) -> 3 x 3 rotation."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _grasp_from_model(spec: GraspSpec, names: list[str]) -> Grasp:
    # the hand-model machinery loads with the first model hand (joint chains, most of a dataset, never need it)
    from .hand_models import link_distance_warnings, load_hand_model, lock_joints

    kind = "urdf" if spec.hand.urdf is not None else "mjcf"
    links = []
    for i, c in enumerate(spec.contacts):
        if c.finger is not None:
            raise InvalidGraspError("model hands name the touching link in 'link'; 'finger' is for joint chains",
                                    field=f"contacts[{i}].finger")
        if not isinstance(c.link, str):
            raise InvalidGraspError("must name a link of the hand model", field=f"contacts[{i}].link")
        links.append(c.link)
    hand = load_hand_model(kind, spec.hand.urdf if kind == "urdf" else spec.hand.mjcf)
    pose = spec.base_pose
    origin = _origin(spec)
    kin = hand.kinematics(spec.joint_positions or {},
                          np.zeros(3) if pose is None else np.asarray(pose.position, dtype=float),
                          _base_rotation(pose), links, origin)
    kin = lock_joints(kin, spec.locked_joints)
    positions, normals, directions, has_direction, models, parameters = _contact_geometry(spec)
    grasp = Grasp.from_kinematics(origin=origin, names=names, models=models, positions=positions, normals=normals,
                                  directions=directions, has_direction=has_direction, parameters=parameters,
                                  twists=kin.twists, moves=kin.moves, prismatic=kin.prismatic,
                                  joint_names=kin.joint_names)
    warnings = list(kin.warnings)
    if kin.link_origins is not None:
        warnings += link_distance_warnings(positions, kin.link_origins, links, kin.link_length)
    return grasp.with_couplings(_requested_couplings(spec, grasp, kin.couplings)).with_warnings(warnings)


def _grasp_from_scene(spec: GraspSpec, limits: SceneLimits | None) -> Grasp:
    """The grasp MuJoCo's collision detection finds in a scene (solver.hand_models.scene)."""
    for given, name in ((spec.contacts, "contacts"), (spec.hand.fingers or spec.hand.urdf or spec.hand.mjcf, "hand"),
                        (spec.matrices, "matrices"), (spec.base_pose, "base_pose")):
        if given:
            raise InvalidGraspError("a scene brings its own hand and contacts: send a scene or these, not both",
                                    field=name)
    from .hand_models import available
    from .hand_models.scene import load_scene

    if not available("mjcf"):
        raise InvalidGraspError("scenes need the optional extra: pip install 'graspforce[models]' (MuJoCo)",
                                field="scene")
    limits = limits or SceneLimits()
    scene = spec.scene
    found = load_scene(scene.mjcf, scene.assets, limits).evaluate(
        scene.object, qpos=scene.qpos, keyframe=scene.keyframe, joint_positions=spec.joint_positions,
        margin=scene.margin, locked_joints=spec.locked_joints, origin=spec.origin, max_contacts=limits.max_contacts)
    contacts = found.contacts
    k = len(contacts)
    parameters = []
    for i, c in enumerate(contacts):
        try:
            parameters.append(validate_parameters(c.model, c.mu, c.torsion, c.rolling, None,
                                                  field=f"scene contact {c.name!r}"))
        except InvalidGraspError as exc:
            raise InvalidGraspError(f"MuJoCo's contact {c.name!r} (condim {c.condim}, friction {c.mu:g}, "
                                    f"{c.torsion:g}, {c.rolling:g}): {exc.message.replace('is required', 'is zero')} "
                                    "for graspforce's friction set; give its geoms friction", field="scene.mjcf") from exc
    grasp = Grasp.from_kinematics(
        origin=found.origin, names=[c.name for c in contacts], models=[c.model for c in contacts],
        positions=np.array([c.position for c in contacts], dtype=float).reshape(k, 3),
        normals=np.array([c.normal for c in contacts], dtype=float).reshape(k, 3),
        directions=np.array([c.t1 for c in contacts], dtype=float).reshape(k, 3),
        has_direction=np.ones(k, dtype=bool), parameters=parameters, twists=found.twists, moves=found.moves,
        prismatic=found.prismatic, joint_names=found.joint_names)
    couplings = None if spec.couplings_mode == "none" else found.couplings
    if spec.hand.couplings is not None and spec.couplings_mode != "none":
        couplings = couplings_from_matrix(spec.hand.couplings.S, spec.hand.couplings.actuators, grasp.m,
                                          spec.hand.couplings.stiffness)
    return grasp.with_couplings(couplings).with_warnings(list(found.warnings)).with_scene(found)


def _grasp_from_matrices(spec: GraspSpec, names: list[str]) -> Grasp:
    models = []
    for i, c in enumerate(spec.contacts):
        field = f"contacts[{i}]"
        if c.position is not None or c.normal is not None or c.finger is not None:
            raise InvalidGraspError("with 'matrices', contacts give only 'model' and its parameters", field=field)
        model = ContactModel(c.model)
        mu, torsion, length, extents = validate_parameters(model, c.mu, c.torsion, c.model_length,
                                                           None if c.half_extents is None else tuple(c.half_extents),
                                                           field=field)
        models.append((names[i], model, mu, torsion, length, extents))
    W = np.asarray(spec.matrices.W, dtype=float)
    J = np.asarray(spec.matrices.J, dtype=float).reshape(W.shape[1], -1)
    return Grasp.from_matrices(W, J, models)


_COMPONENTS = {"point_frictionless": "fn", "point_friction": "fn, ft1, ft2", "soft_finger": "fn, ft1, ft2, mn",
               "soft_rolling": "fn, ft1, ft2, mn, mt1, mt2",
               "line": "fn, ft1, ft2, mn, mb", "plane": "fn, ft1, ft2, mn, mt1, mt2"}


def metric_of(spec: GraspSpec) -> Metric:
    """The metric of the complements: Euclidean, or C = K^-1 from every contact's ``stiffness``."""
    given = [i for i, c in enumerate(spec.contacts) if c.stiffness is not None]
    if not given:
        if spec.joint_stiffness is not None:
            raise InvalidGraspError("the compliance model needs contacts[].stiffness on every contact as well",
                                    field="joint_stiffness")
        return Metric.euclidean()
    values = []
    for i, c in enumerate(spec.contacts):
        field = f"contacts[{i}].stiffness"
        if c.stiffness is None:
            raise InvalidGraspError(f"is required on every contact once one contact has it (contacts[{given[0]}] "
                                    "does): the compliance metric needs all of K", field=field)
        size = ContactModel(c.model).size
        if len(c.stiffness) != size:
            raise InvalidGraspError(f"a {c.model} contact has {size} component{'s' if size > 1 else ''} "
                                    f"({_COMPONENTS[c.model]}): give {size} value{'s' if size > 1 else ''}, "
                                    f"not {len(c.stiffness)}", field=field)
        values.extend(c.stiffness)
    return Metric.from_stiffness(np.asarray(values, dtype=float))


def joint_compliance(spec: GraspSpec, grasp: Grasp) -> np.ndarray | None:
    """Kq^-1 as its diagonal (m,) [rad/(N·m) or m/N]; rigid (0) for joints ``joint_stiffness`` does not name."""
    if spec.joint_stiffness is None:
        return None
    index = {name: j for j, name in enumerate(grasp.joint_names)}
    compliance = np.zeros(grasp.m)
    for name, k in spec.joint_stiffness.items():
        if name not in index:
            shown = ", ".join(grasp.joint_names[:12]) + (", ..." if grasp.m > 12 else "")
            raise InvalidGraspError(f"names no joint of the hand (joints: {shown or 'none'})",
                                    field=f"joint_stiffness.{name}")
        compliance[index[name]] = 1.0 / k
    return compliance

"""A second reading of the request models for batches and datasets: msgspec Structs that accept a subset of what the
request models (schemas/requests.py) accept, and read it to the same values, four to six times faster.

What the reader accepts is the common request of a grasp dataset: a joint-chain hand, geometric contacts (with their
stiffness), the object's origin, the wrench, the joint stiffness, the options, and /v1/analyze's contact_forces.
Everything else (model hands, scenes, raw matrices, couplings, joint positions, locked joints, a base pose,
options.quality) is an unknown field
to it. :func:`read_request` gives None for anything it does not accept, for whatever reason (an unknown field, a
type, a bound, a check of the request models' validators, malformed JSON), and the caller then validates the body
with the request model: so every error is the request model's own, path and message, and the reader only has to be
right about what it accepts. For that:

- every bound, length and literal is the request model's (the shared constants of schemas/bounds.py); the solver's
  pattern is anchored with \\Z (Python's $ also matches before a final newline, the request model's does not), and
  names are tested apart (_passes_checks);
- the request models' validators are run again on the Structs (:func:`_passes_checks`), as the same predicates;
- numbers: msgspec and the request model's parser both round a JSON number to the nearest float, an integer in a
  float field included (-0 reads as 0.0, as int -> float does), and both keep the last of repeated keys;
- ``model_fields_set``, which the service reads for ``object`` (whether object.origin was given) and
  ``options.include_bases``, is kept for those fields: they default to UNSET and are read through properties.

tests/api/test_request_reader.py reads the hostile-input catalogue, the examples and thousands of mutated requests
both ways: whatever the reader accepts, the request model accepts with the same values.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec
from msgspec import UNSET, Meta, Struct, UnsetType, field

from .bounds import (
    LENGTH_RANGE, MAX_CONTACTS, MAX_COORDINATE, MAX_DIRECTION_ENTRY, MAX_FINGERS, MAX_FORCE, MAX_JOINTS_PER_FINGER,
    MAX_MATRIX_COLUMNS, MAX_MOMENT, MAX_NAME_LENGTH, STIFFNESS_RANGE,
)

Coordinate = Annotated[float, Meta(ge=-MAX_COORDINATE, le=MAX_COORDINATE)]
DirectionEntry = Annotated[float, Meta(ge=-MAX_DIRECTION_ENTRY, le=MAX_DIRECTION_ENTRY)]
Length = Annotated[float, Meta(ge=LENGTH_RANGE[0], le=LENGTH_RANGE[1])]
ForceValue = Annotated[float, Meta(ge=-MAX_FORCE, le=MAX_FORCE)]
MomentValue = Annotated[float, Meta(ge=-MAX_MOMENT, le=MAX_MOMENT)]
Stiffness = Annotated[float, Meta(ge=STIFFNESS_RANGE[0], le=STIFFNESS_RANGE[1])]
Vector3 = Annotated[list[Coordinate], Meta(min_length=3, max_length=3)]
Direction3 = Annotated[list[DirectionEntry], Meta(min_length=3, max_length=3)]
Wrench = Annotated[list[MomentValue], Meta(min_length=6, max_length=6)]
#: The request models' names, but for their pattern (no control character), which _passes_checks tests: as a pattern
#: of msgspec's, Python's re on each name cost more than reading the rest of the request.
Name = Annotated[str, Meta(min_length=1, max_length=MAX_NAME_LENGTH)]
NonNegativeForce = Annotated[float, Meta(ge=0, le=MAX_FORCE)]
PositiveForce = Annotated[float, Meta(gt=0, le=MAX_FORCE)]
PositiveMoment = Annotated[float, Meta(gt=0, le=MAX_MOMENT)]
Friction = Annotated[float, Meta(gt=0, le=1e3)]
ContactModelName = Literal["point_frictionless", "point_friction", "soft_finger", "line", "plane", "soft_rolling"]
MAX_JOINTS = MAX_FINGERS * MAX_JOINTS_PER_FINGER


class _Read(Struct, forbid_unknown_fields=True, frozen=True):
    """A request model's object as read here: unknown fields refused, as the request models refuse them."""


class ObjectRead(_Read):
    origin: Vector3 = field(default_factory=lambda: [0.0, 0.0, 0.0])


class JointRead(_Read):
    name: Name
    type: Literal["revolute", "prismatic"]
    axis: Direction3
    point: Vector3 | None = None


class FingerRead(_Read):
    name: Name
    joints: Annotated[list[JointRead], Meta(max_length=MAX_JOINTS_PER_FINGER)] = []


class HandRead(_Read):
    fingers: Annotated[list[FingerRead], Meta(max_length=MAX_FINGERS)] = []
    # the model forms and couplings are the request model's to read
    urdf = None
    mjcf = None
    couplings = None


class ContactRead(_Read):
    model: ContactModelName
    name: Name | None = None
    position: Vector3 | None = None
    normal: Direction3 | None = None
    direction: Direction3 | None = None
    mu: Friction | None = None
    torsion: Length | None = None
    rolling: Length | None = None
    length: Length | None = None
    half_extents: Annotated[list[Length], Meta(min_length=2, max_length=2)] | None = None
    stiffness: Annotated[list[Stiffness], Meta(min_length=1, max_length=6)] | None = None
    finger: Name | None = None
    link: Annotated[int, Meta(ge=1)] | Name | None = None


class OptionsRead(_Read):
    objective: Literal["min_torque", "min_force", "max_margin"] = "min_torque"
    friction_cone: Literal["exact", "pyramid"] = "exact"
    pyramid_edges: Annotated[int, Meta(ge=3, le=64)] = 8
    min_normal_force: NonNegativeForce = 0.0
    max_normal_force: PositiveForce | None = None
    min_friction_margin: NonNegativeForce = 0.0
    torque_limits: Annotated[list[PositiveMoment], Meta(max_length=MAX_JOINTS)] | None = None
    uncontrollable_internal: Annotated[list[ForceValue], Meta(max_length=MAX_MATRIX_COLUMNS)] | None = None
    rank_tolerance: Annotated[float, Meta(gt=0, lt=1)] = 1e-9
    solver: Annotated[str, Meta(min_length=1, max_length=32, pattern=r"^[A-Za-z0-9_.:-]+\Z")] = "auto"
    include_bases_given: bool | UnsetType = field(default=UNSET, name="include_bases")
    couplings: Literal["model", "none"] = "model"
    quality = None  # /v1/quality's options.quality is the request model's to read

    @property
    def include_bases(self) -> bool:
        return True if self.include_bases_given is UNSET else self.include_bases_given

    @property
    def model_fields_set(self) -> frozenset[str]:
        """The fields given, among those the service asks about (include_bases)."""
        return frozenset() if self.include_bases_given is UNSET else frozenset(("include_bases",))


_DEFAULT_OBJECT = ObjectRead()


class GraspRead(_Read):
    """The fields of every operation's request (the request model's GraspRequest), as far as read here."""

    object_given: ObjectRead | UnsetType = field(default=UNSET, name="object")
    hand: HandRead = field(default_factory=HandRead)
    contacts: Annotated[list[ContactRead], Meta(max_length=MAX_CONTACTS)] = []
    wrench_given: Wrench | UnsetType = field(default=UNSET, name="wrench")
    options: OptionsRead = field(default_factory=OptionsRead)
    joint_stiffness: Annotated[dict[Name, Stiffness], Meta(max_length=MAX_JOINTS)] | None = None
    # the request model's to read
    scene = None
    locked_joints = None
    matrices = None
    joint_positions = None
    base_pose = None
    contact_forces = None  # a field of /v1/analyze only (AnalyzeRead)

    @property
    def object(self) -> ObjectRead:
        return _DEFAULT_OBJECT if self.object_given is UNSET else self.object_given

    @property
    def wrench(self) -> list[float]:
        return [0.0] * 6 if self.wrench_given is UNSET else self.wrench_given

    @property
    def model_fields_set(self) -> frozenset[str]:
        """The fields given, among those the service asks about (object, wrench)."""
        return frozenset(name for name, value in (("object", self.object_given), ("wrench", self.wrench_given))
                         if value is not UNSET)


class AnalyzeRead(GraspRead):
    contact_forces: Annotated[list[MomentValue], Meta(max_length=MAX_MATRIX_COLUMNS)] | None = None


READS: dict[str, type[GraspRead]] = {"analyze": AnalyzeRead, "optimize": GraspRead, "quality": GraspRead}
_DECODERS = {operation: msgspec.json.Decoder(read) for operation, read in READS.items()}


def read_request(operation: str, body: bytes | str | dict) -> GraspRead | None:
    """The request in ``body`` (JSON text, or a batch item already parsed) read as the operation's request model would
    read it, or None where this reader does not accept it (the request model then reads it, and gives its own
    errors)."""
    try:
        if isinstance(body, (bytes, str)):
            request = _DECODERS[operation].decode(body)
        else:
            request = msgspec.convert(body, READS[operation])
    except (msgspec.MsgspecError, ValueError, TypeError):  # ValueError: text that is not UTF-8, among others
        return None
    return request if _passes_checks(request) else None


def _passes_checks(request: GraspRead) -> bool:
    """The request models' validators and name pattern on a read request (schemas/requests.py: names without control
    characters; nonzero axes, normals and directions; unique finger, joint and contact names; the wrench's force
    rows; max_normal_force >= min_normal_force). A name is tested with str.isprintable, which refuses the pattern's
    control characters and some more (those requests go to the request model, which decides)."""
    fingers = request.hand.fingers
    joints = [joint for finger in fingers for joint in finger.joints]
    contacts = request.contacts
    names = [finger.name for finger in fingers]
    if len(set(names)) != len(names):
        return False
    joint_names = [joint.name for joint in joints]
    if len(set(joint_names)) != len(joint_names) or not all([any(joint.axis) for joint in joints]):
        return False
    contact_names = [contact.name for contact in contacts if contact.name is not None]
    if len(set(contact_names)) != len(contact_names):
        return False
    for contact in contacts:
        if (contact.normal is not None and not any(contact.normal)) or \
                (contact.direction is not None and not any(contact.direction)):
            return False
        if contact.finger is not None:
            names.append(contact.finger)
        if contact.link.__class__ is str:
            names.append(contact.link)
    names += joint_names
    names += contact_names
    if request.joint_stiffness is not None:
        names += request.joint_stiffness
    if not "".join(names).isprintable():
        return False
    if request.wrench_given is not UNSET and any(abs(x) > MAX_FORCE for x in request.wrench_given[:3]):
        return False
    options = request.options
    return options.max_normal_force is None or options.max_normal_force >= options.min_normal_force

"""Request models of the HTTP contract (API.md). Units are SI; frames are the world frame."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, Field, field_validator, model_validator

from .common import (
    MAX_CONTACTS, MAX_FINGERS, MAX_FORCE, MAX_JOINT_POSITION, MAX_JOINTS_PER_FINGER, MAX_MATRIX_COLUMNS, MAX_MOMENT,
    Direction3, ForceValue, Length, MatrixEntry, MomentValue, Name, StrictModel, Stiffness, Vector3,
    Wrench,
)

NonNegativeForce = Annotated[float, Field(ge=0, le=MAX_FORCE, allow_inf_nan=False)]
PositiveForce = Annotated[float, Field(gt=0, le=MAX_FORCE, allow_inf_nan=False)]
PositiveMoment = Annotated[float, Field(gt=0, le=MAX_MOMENT, allow_inf_nan=False)]
Friction = Annotated[float, Field(gt=0, le=1e3, allow_inf_nan=False)]
JointPosition = Annotated[float, Field(ge=-MAX_JOINT_POSITION, le=MAX_JOINT_POSITION, allow_inf_nan=False)]


def _force_rows(w: list[float]) -> list[float]:
    """The force part of a wrench is bounded more tightly than its moment part."""
    if any(abs(x) > MAX_FORCE for x in w[:3]):
        raise ValueError(f"the force entries [fx, fy, fz] must be within +-{MAX_FORCE:g} N (the supported range)")
    return w

ContactModelName = Literal["point_frictionless", "point_friction", "soft_finger", "line", "plane", "soft_rolling"]


def _nonzero(v: list[float] | None) -> list[float] | None:
    if v is not None and not any(v):  # finite floats (NaN is refused before): falsy exactly when == 0.0
        raise ValueError("must be a non-zero vector")
    return v


class ObjectSpec(StrictModel):
    origin: Vector3 = Field(default=[0.0, 0.0, 0.0], description="Point [m] about which wrenches are taken.")


class JointSpec(StrictModel):
    name: Name
    type: Literal["revolute", "prismatic"] = Field(description="One-DOF joint kind.")
    axis: Direction3 = Field(description="Joint axis (world frame, any non-zero length).")
    point: Vector3 | None = Field(default=None, description="A point [m] on a revolute joint's axis (required for "
                                                              "revolute joints).")

    _axis_nonzero = field_validator("axis")(_nonzero)


class FingerSpec(StrictModel):
    name: Name
    joints: list[JointSpec] = Field(default_factory=list, max_length=MAX_JOINTS_PER_FINGER,
                                    description="Joints from the palm outward, at the current configuration.")


MAX_MODEL_CHARS = 1_000_000


class CouplingsSpec(StrictModel):
    """qdot = S zdot: z actuators (or synergies) drive the hand's m joints (SynGrasp's synergy matrix)."""

    actuators: list[Name] = Field(min_length=1, max_length=MAX_FINGERS * MAX_JOINTS_PER_FINGER,
                                  description="Actuator (synergy) names, one per column of S.")
    S: list[Annotated[list[MatrixEntry], Field(max_length=MAX_FINGERS * MAX_JOINTS_PER_FINGER)]] = Field(
        max_length=MAX_FINGERS * MAX_JOINTS_PER_FINGER,
        description="m x z matrix: row i is joint i (in the answer's joint_names order), column k actuator k; "
                    "[rad or m of the joint per unit of the actuator].")
    stiffness: list[Stiffness] | None = Field(
        default=None, max_length=MAX_FINGERS * MAX_JOINTS_PER_FINGER,
        description="Synergy stiffness Kz, one value > 0 per actuator: adds J S Kz^-1 S^T J^T to the compliance.")

    @field_validator("actuators")
    @classmethod
    def _unique_actuators(cls, names: list[str]) -> list[str]:
        _require_unique(names, "actuator")
        return names


class HandSpec(StrictModel):
    """The hand: joint chains (``fingers``), or a model string (``urdf`` or ``mjcf``, needs graspforce[models])."""

    fingers: list[FingerSpec] = Field(default_factory=list, max_length=MAX_FINGERS)
    urdf: str | None = Field(default=None, min_length=1, max_length=MAX_MODEL_CHARS,
                             description="URDF of the hand as a string; contacts name its links")
    mjcf: str | None = Field(default=None, min_length=1, max_length=MAX_MODEL_CHARS,
                             description="MJCF of the hand as a string, as MuJoCo compiles it; contacts name its bodies")
    couplings: CouplingsSpec | None = Field(
        default=None, description="Coupled or underactuated joints (any hand form): qdot = S zdot. Model hands bring "
                                  "their own (URDF mimic, MJCF equality constraints) unless this is given.")

    @model_validator(mode="after")
    def _one_form(self) -> "HandSpec":
        if self.urdf is not None and self.mjcf is not None:
            raise ValueError("give either urdf or mjcf, not both")
        if (self.urdf is not None or self.mjcf is not None) and self.fingers:
            raise ValueError("give either fingers (joint chains) or a model (urdf/mjcf), not both")
        return self

    @field_validator("fingers")
    @classmethod
    def _unique_names(cls, fingers: list[FingerSpec]) -> list[FingerSpec]:
        _require_unique([f.name for f in fingers], "finger")
        _require_unique([j.name for f in fingers for j in f.joints], "joint")
        return fingers


class ContactSpec(StrictModel):
    name: Name | None = Field(default=None, description="Unique name; default 'c<index>'.")
    model: ContactModelName
    position: Vector3 | None = Field(default=None, description="Contact point p [m] (geometric form).")
    normal: Direction3 | None = Field(default=None, description="Contact normal n, INTO the object, any non-zero "
                                      "length (world frame).")
    direction: Direction3 | None = Field(default=None, description="Tangent t1 (projected on the tangent plane); "
                                         "required for line (the line's direction) and plane.")
    mu: Friction | None = Field(default=None, description="Coulomb friction coefficient [-], in (0, 1e3].")
    torsion: Length | None = Field(default=None, description="Torsional friction length gamma [m] (soft_finger, "
                                   "soft_rolling), in [1e-6, 1e3] m.")
    rolling: Length | None = Field(default=None, description="Rolling friction length rho [m] (soft_rolling), in "
                                   "[1e-6, 1e3] m.")
    length: Length | None = Field(default=None, description="Line contact length L [m], in [1e-6, 1e3] m.")
    half_extents: Annotated[list[Length], Field(min_length=2, max_length=2)] | None = Field(
        default=None, description="Plane contact half extents [a, b] [m] along t1 and t2, each in [1e-6, 1e3] m.")
    stiffness: Annotated[list[Stiffness], Field(min_length=1, max_length=6)] | None = Field(
        default=None, description="Contact stiffness, one value > 0 per component of the contact, normal first "
                                  "[N/m for forces, N·m/rad for moments], each in [1e-6, 1e12] (point_frictionless 1, point_friction 3, "
                                  "soft_finger 4, line 5, plane 6, soft_rolling 6). Give it on every contact or on none: with it the "
                                  "complements use the compliance metric C = K^-1 and the answer carries `compliance`.")
    finger: Name | None = Field(default=None, description="Finger name; absent or null = the palm.")
    link: Annotated[int, Field(ge=1)] | Name | None = Field(
        default=None, description="Joint chains: link k, moved by the finger's joints 1..k (default the distal link). "
                                  "Model hands (urdf/mjcf): the name of the touching link.")

    _normal_nonzero = field_validator("normal", "direction")(_nonzero)


class MatricesSpec(StrictModel):
    W: list[list[MatrixEntry]] = Field(min_length=6, max_length=6, description="Grasp matrix, 6 rows of n, in SI "
                                       "units (entries within +-1e6).")
    J: list[Annotated[list[MatrixEntry], Field(max_length=MAX_FINGERS * MAX_JOINTS_PER_FINGER)]] = Field(
        max_length=MAX_MATRIX_COLUMNS, description="Hand Jacobian, n rows of m, in SI units (entries within +-1e6).")

    @model_validator(mode="after")
    def _rectangular(self) -> "MatricesSpec":
        n = len(self.W[0])
        if n == 0 or n > MAX_MATRIX_COLUMNS:
            raise ValueError(f"W must have between 1 and {MAX_MATRIX_COLUMNS} columns")
        if any(len(row) != n for row in self.W):
            raise ValueError("W must be rectangular (every row with n entries)")
        if len(self.J) != n:
            raise ValueError(f"J must have n = {n} rows (the columns of W)")
        m = len(self.J[0]) if self.J else 0
        if any(len(row) != m for row in self.J):
            raise ValueError("J must be rectangular (every row with m entries)")
        return self


class QualitySpec(StrictModel):
    """options.quality of /v1/quality (every field optional)."""

    torque_scale: Annotated[float, Field(ge=1e-6, le=1e6, allow_inf_nan=False)] | None = Field(
        default=None, description="rho [m], in [1e-6, 1e6]: moments are divided by rho to compare them with forces. Default: the "
                                  "largest distance from object.origin to a contact (required for raw matrices).")
    cone_edges: Annotated[int, Field(ge=3, le=64)] = Field(default=8, description="edges per friction cone for the "
                                                                                  "hull measures")
    max_normal_force: Annotated[float, Field(ge=1e-9, le=1e12, allow_inf_nan=False)] = Field(
        default=1.0, description="[N], in [1e-9, 1e12]: the normal-force budget of every contact for task_resistance")
    task_wrenches: list[Annotated[Wrench, AfterValidator(_force_rows)]] = Field(default_factory=list, max_length=32,
                                        description="load directions d [fx, fy, fz, mx, my, mz] about object.origin")


class Options(StrictModel):
    objective: Literal["min_torque", "min_force", "max_margin"] = "min_torque"
    friction_cone: Literal["exact", "pyramid"] = "exact"
    pyramid_edges: Annotated[int, Field(ge=3, le=64)] = 8
    min_normal_force: NonNegativeForce = Field(default=0.0, description="[N], in [0, 1e7]")
    max_normal_force: PositiveForce | None = Field(default=None, description="[N], in (0, 1e7]")
    min_friction_margin: NonNegativeForce = Field(
        default=0.0, description="[N] every contact keeps at least this friction margin (distance of its force from "
                                 "the friction set's boundary), whatever the objective; infeasible when impossible")
    torque_limits: list[PositiveMoment] | None = Field(
        default=None, max_length=MAX_FINGERS * MAX_JOINTS_PER_FINGER,
        description="|sigma_j| bounds, one per actuator (per joint without couplings) [N·m] or [N], in (0, 1e10].")
    uncontrollable_internal: list[ForceValue] | None = Field(
        default=None, max_length=MAX_MATRIX_COLUMNS,
        description="Coefficients of the nominal fh2 in the returned uncontrollable_internal basis.")
    rank_tolerance: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)] = 1e-9
    solver: Annotated[str, Field(min_length=1, max_length=32, pattern=r"^[A-Za-z0-9_.:-]+$")] = "auto"
    include_bases: bool = True
    couplings: Literal["model", "none"] = Field(
        default="model", description="model: apply hand.couplings or, without it, the model's mimic joints and "
                                     "equality constraints; none: treat every joint as independently driven.")

    @model_validator(mode="after")
    def _normal_bounds(self) -> "Options":
        if self.max_normal_force is not None and self.max_normal_force < self.min_normal_force:
            raise ValueError("max_normal_force must be >= min_normal_force")
        return self


class SceneRequest(StrictModel):
    """A MuJoCo scene holding the hand, the object and anything else; MuJoCo's collision detection finds the
    contacts (docs/api.md, Scenes)."""

    mjcf: str = Field(min_length=1, max_length=MAX_MODEL_CHARS, description="the scene as one MJCF string")
    assets: dict[Annotated[str, Field(min_length=1, max_length=256)], str] | None = Field(
        default=None, max_length=256, description="the files the model names (meshes, textures): file name -> "
                                                  "base64 content; nothing is read from the server's disk")
    object: Name = Field(description="the grasped body (its subtree is the object; a free joint on it is allowed)")
    qpos: list[Annotated[float, Field(ge=-MAX_JOINT_POSITION, le=MAX_JOINT_POSITION, allow_inf_nan=False)]] | None = (
        Field(default=None, max_length=100000, description="the whole configuration in MuJoCo's order (model.nq "
                                                          "values); default the model's reference qpos0"))
    keyframe: Name | None = Field(default=None, description="a keyframe of the model, instead of qpos")
    margin: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = Field(
        default=0.0, description="[m] also take contacts whose distance is at most this (within the geoms' margin)")


class QualityRequestOptions(Options):
    """/v1/quality's options: the common ones and how the quality measures are taken."""

    quality: QualitySpec | None = Field(default=None, description="how the quality measures are taken")


class BasePose(StrictModel):
    position: Vector3 = Field(default=[0.0, 0.0, 0.0], description="model root position in the world [m]")
    quaternion: Annotated[list[Annotated[float, Field(ge=-1e6, le=1e6, allow_inf_nan=False)]],
                          Field(min_length=4, max_length=4)] | None = Field(
        default=None, description="model root orientation as [x, y, z, w], scalar LAST (MuJoCo and Eigen's "
                                  "constructor write [w, x, y, z]: reorder), any non-zero length; default identity")
    rotation: Annotated[list[Direction3], Field(min_length=3, max_length=3)] | None = Field(
        default=None, description="model root orientation as a 3 x 3 rotation matrix (rows), instead of quaternion: "
                                  "world = rotation @ model + position")

    @field_validator("quaternion")
    @classmethod
    def _nonzero_quaternion(cls, q: list[float] | None) -> list[float] | None:
        if q is not None and not any(q):
            raise ValueError("must be a non-zero quaternion")
        return q

    @model_validator(mode="after")
    def _one_orientation(self) -> "BasePose":
        if self.quaternion is not None and self.rotation is not None:
            raise ValueError("give either quaternion or rotation, not both")
        return self


class GraspRequest(StrictModel):
    """A grasp, in geometric form (hand + contacts with position and normal) or raw form (matrices): the fields
    every endpoint takes (it is /v1/optimize's request)."""

    object: ObjectSpec = Field(default_factory=ObjectSpec)
    hand: HandSpec = Field(default_factory=HandSpec)
    contacts: list[ContactSpec] = Field(default_factory=list, max_length=MAX_CONTACTS,
                                        description="The contacts (at least one), unless a scene brings them.")
    scene: SceneRequest | None = Field(default=None, description="A MuJoCo scene instead of hand + contacts: its "
                                                                 "contacts come from MuJoCo's collision detection.")
    locked_joints: list[Name] | None = Field(
        default=None, max_length=MAX_FINGERS * MAX_JOINTS_PER_FINGER,
        description="Model hands and scenes: joints held fixed, their columns left out of J (an arm carrying the "
                    "hand).")
    matrices: MatricesSpec | None = None
    joint_positions: dict[Name, JointPosition] | None = Field(
        default=None, max_length=MAX_FINGERS * MAX_JOINTS_PER_FINGER,
        description="Model hands: joint name -> position [rad] or [m]; joints not named take the neutral value.")
    base_pose: BasePose | None = Field(default=None, description="Model hands: the model root's pose in the world.")
    joint_stiffness: dict[Name, Stiffness] | None = Field(
        default=None, max_length=MAX_FINGERS * MAX_JOINTS_PER_FINGER,
        description="Joint name -> stiffness > 0 [N·m/rad revolute, N/m prismatic] for the compliance model; joints "
                    "not named are rigid. Names as in the answer's joint_names (raw matrices: j0, j1, ...). Needs "
                    "contacts[].stiffness.")
    wrench: Wrench = Field(default=[0.0] * 6, description="External wrench on the object about object.origin "
                                                          "(scenes: default the object's weight).")
    options: Options = Field(default_factory=Options)

    _wrench_forces = field_validator("wrench")(_force_rows)

    @field_validator("contacts")
    @classmethod
    def _unique_contacts(cls, contacts: list[ContactSpec]) -> list[ContactSpec]:
        _require_unique([c.name for c in contacts if c.name is not None], "contact")
        return contacts


class OptimizeRequest(GraspRequest):
    """POST /v1/optimize: a grasp and its load."""


class AnalyzeRequest(GraspRequest):
    """POST /v1/analyze: a grasp, and optionally a force to split into its four components."""

    contact_forces: list[MomentValue] | None = Field(default=None, max_length=MAX_MATRIX_COLUMNS,
                                                     description="An n-vector to split into the four components.")


class QualityRequest(GraspRequest):
    """POST /v1/quality: a grasp, and how its quality is measured."""

    options: QualityRequestOptions = Field(default_factory=QualityRequestOptions)


#: The request model of each operation.
REQUEST_MODELS: dict[str, type[GraspRequest]] = {"analyze": AnalyzeRequest, "optimize": OptimizeRequest,
                                                 "quality": QualityRequest}


def _require_unique(names: list[str], what: str) -> None:
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise ValueError(f"{what} names must be unique: {name!r} appears twice")
        seen.add(name)

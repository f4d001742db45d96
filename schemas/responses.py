"""Response models of the HTTP contract (API.md): what /v1/analyze, /v1/optimize and /v1/batch/optimize return.

Handlers build plain dictionaries (numpy arrays included) and encode them with orjson; these models describe the
same documents in the OpenAPI schema, and the API tests validate real responses against them.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field


class _Out(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Ranks(_Out):
    W: int = Field(description="rank of the grasp matrix W (6 x n)")
    J: int = Field(description="rank of the hand Jacobian J_S = J S (n x z; J itself without couplings)")
    A: int = Field(description="rank of A = [W^T  -J_S] (n x (6 + z))")


class GraspClasses(_Out):
    redundant: bool = Field(description="Nr > 0: joint motions that leave the contacts still")
    indeterminate: bool = Field(description="Ni > 0: object motions the contacts do not constrain")
    graspable: bool = Field(description="dim N(W) > 0: internal forces exist")
    defective: bool = Field(description="dim N(J^T) > 0: forces no joint torque produces")


class Subspace(_Out):
    dim: int
    basis: list[list[float]] | None = Field(description="Orthonormal basis, one n-vector per entry; null when "
                                            "options.include_bases is false.")


class Subspaces(_Out):
    active: Subspace = Field(description="Gamma_p1 = R(W^T) ∩ R(J): active forces fp1")
    passive: Subspace = Field(description="Gamma_p2 = N(J^T) ⊖ Gamma_h2: passive forces fp2")
    controllable_internal: Subspace = Field(description="Gamma_h1 = N(W) ⊖ Gamma_h2: controllable internal forces fh1")
    uncontrollable_internal: Subspace = Field(description="Gamma_h2 = N(W) ∩ N(J^T): uncontrollable internal forces fh2")


class Matrices(_Out):
    W: list[list[float]] = Field(description="grasp matrix, 6 rows of n")
    J: list[list[float]] = Field(description="hand Jacobian, n rows of m (joints in joint_names order)")
    S: list[list[float]] | None = Field(default=None, description="couplings qdot = S zdot, m rows of z (actuators "
                                        "in actuator_names order); null when every joint is driven on its own")


class Frame(_Out):
    n: list[float] = Field(description="unit normal, into the object (world frame)")
    t1: list[float] = Field(description="unit tangent t1: `direction` projected on the tangent plane, or the default")
    t2: list[float] = Field(description="unit tangent t2 = n x t1")


class ContactSliceOut(_Out):
    name: str
    model: str
    start: int = Field(description="index of the contact's first component in f")
    size: int = Field(description="number of components (normal first, in the contact frame)")
    frame: Frame | None = Field(description="the contact frame the components are expressed in; null for raw matrices")


class ComponentsOut(_Out):
    active: list[float]
    passive: list[float]
    controllable_internal: list[float]
    uncontrollable_internal: list[float]


class ComplianceOut(_Out):
    grasp_stiffness: list[list[float]] = Field(description="Kg = W Keq W^T (6 x 6), Keq = (C + J Kq^-1 J^T)^-1: "
                                               "object twist [m, rad] -> wrench [N, N·m]")
    object_displacement: list[float] | None = Field(description="du = Kg^-1 w [m, rad] about object.origin; null "
                                                    "when rank W < 6")
    load_response: list[float] | None = Field(description="df = -Keq W^T du (n,) [N, N·m]: the contact-force change "
                                              "the load causes; null when rank W < 6")
    load_response_components: ComponentsOut | None = Field(description="the split of load_response")
    message: str | None = Field(description="why a field is null")


class AnalysisTiming(_Out):
    analysis_ms: float
    total_ms: float | None = None
    optimization_ms: float | None = None


class SceneContactOut(_Out):
    name: str = Field(description="'<object geom>|<other geom>' (geom<id> for unnamed geoms)")
    geoms: list[str] = Field(description="[object geom, other geom]")
    body: str = Field(description="the other geom's body: the contact's link (world or a body no hand joint moves: "
                                  "palm-like)")
    dist: float = Field(description="MuJoCo's signed distance [m] (negative: penetration)")
    condim: int = Field(description="MuJoCo's contact dimension: 1, 3, 4 or 6")
    contact: dict[str, Any] = Field(description="the contact as a request gives it (hand.mjcf form): model, "
                                                "position, normal, direction, mu, torsion, rolling, link")


class SceneOut(_Out):
    object: str
    mass: float = Field(description="the object's subtree mass [kg]")
    origin: list[float] = Field(description="object.origin [m]: the request's, or the subtree's centre of mass")
    hand_joints: list[str] = Field(description="the hinge and slide joints outside the object that J's columns are")
    locked_joints: list[str]
    contacts: list[SceneContactOut] = Field(description="in the order of contact_slices")


class AnalyzeResponse(_Out):
    n: int = Field(description="number of contact constraints")
    m: int = Field(description="number of joints")
    z: int = Field(description="number of independent inputs: the actuators of a coupled hand (columns of S), "
                   "else m; ranks and dimensions use J_S = J S, so z takes the place of m in them")
    ranks: Ranks
    indeterminacy: int = Field(description="Ni = 6 - rank W")
    redundancy: int = Field(description="Nr = z - rank J_S (z = m without couplings)")
    mobility: int = Field(description="M = z + 6 - rank A (eq. 17)")
    connectivity: int = Field(description="Nc = M - Nr")
    grasp_type: Literal["dexterous", "intermediate", "power"]
    classes: GraspClasses
    subspaces: Subspaces
    matrices: Matrices
    joint_names: list[str]
    actuator_names: list[str] = Field(description="the z inputs: actuator names of a coupled hand, else joint_names")
    couplings: str | None = Field(description="where S came from: request, urdf mimic or mjcf equality; null "
                                  "without couplings")
    warnings: list[dict[str, Any]] = Field(description="things about the request to check, each with a code and a "
                                           "message (and the contacts or joint concerned)")
    contact_slices: list[ContactSliceOut]
    components: ComponentsOut | None = Field(description="split of the given (analyze) or optimal (optimize) force")
    metric: Literal["euclidean", "compliance"] = Field(
        description="inner product of the complements, the split and the fh2 condition: euclidean (C = I on the SI "
                    "components, the default) or compliance (C = K^-1 from contacts[].stiffness)")
    compliance: ComplianceOut | None = Field(description="the compliance model (when stiffness is given), else null")
    length_scale: float = Field(description="rank decisions only: the lever arm L [m] in which W and J are made "
                                "dimensionless before ranks are counted; no subspace depends on it")
    rank_tolerance: float
    rank_threshold: float = Field(description="absolute singular-value threshold on the dimensionless W and J")
    scene: SceneOut | None = Field(description="what MuJoCo found in a scene request; null otherwise")
    timing: AnalysisTiming


class ContactForceOut(_Out):
    name: str
    model: str
    force: list[float] = Field(description="the contact's components, normal first, in its contact frame [N, N·m]")
    friction_margin: float = Field(description="distance from the friction set's boundary [N]")
    frame: Frame | None = Field(description="the contact frame of `force`; null for raw matrices")
    force_world: list[float] | None = Field(description="the contact force on the object in the world frame [N]")
    moment_world: list[float] | None = Field(description="the contact moment on the object about the contact point, "
                                             "world frame [N·m] (zero for point contacts)")


class BlockingOut(_Out):
    constraint: Literal["friction", "min_normal_force", "max_normal_force", "torque_limits"]
    field: str = Field(description="the request field to change: contacts[i] or options.<bound>")
    contact: str | None = Field(default=None, description="the contact concerned")
    joint: str | None = Field(default=None, description="the actuator (joint) concerned")
    violation: float = Field(description="how far the constraint must give way, in `unit`")
    unit: Literal["N", "N·m"] = Field(description="N for forces and prismatic joints, N·m for revolute joints")


class SolverOut(_Out):
    name: str
    iterations: int | None
    solve_time_ms: float
    build_time_ms: float
    formulation: str
    attempts: list[str]


class OptimizeResponse(AnalyzeResponse):
    status: Literal["optimal", "infeasible", "unbalanceable", "solver_error"]
    objective: Literal["min_torque", "min_force", "max_margin"]
    objective_value: float | None
    contact_forces: list[float] | None = Field(description="f (n,) applied by the hand on the object")
    contacts: list[ContactForceOut] | None
    joint_torques: list[float] | None = Field(description="tau = J^T f (m,) [N·m] (revolute) or [N] (prismatic)")
    actuator_forces: list[float] | None = Field(description="sigma = S^T tau = J_S^T f (z,): what each actuator "
                                                "exerts (equals joint_torques without couplings); the min_torque "
                                                "objective and torque_limits concern these")
    solver: SolverOut
    residuals: dict[str, float] | None = Field(description="relative residuals of the verification")
    unbalanced_wrench: list[float] | None = Field(description="part of the wrench outside R(W) (unbalanceable)")
    message: str
    blocking: list[BlockingOut] = Field(description="infeasible answers: the constraints that make the problem "
                                        "infeasible (the least total relaxation that restores feasibility)")


class Manipulability(_Out):
    min_singular_value: float = Field(description="smallest singular value of HO = Gc^T J_S (joint rates -> object "
                                      "twist): the distance from a singular configuration")
    uniformity: float | None = Field(description="sigma_max / sigma_min of HO; null when sigma_min = 0")
    ellipsoid_volume: float = Field(description="sqrt(det(HO HO^T)): the manipulability ellipsoid's volume (SI)")


class TaskResistanceOut(_Out):
    wrench: list[float] = Field(description="the task wrench d [N, N·m] about object.origin")
    max_scale: float | None = Field(description="the largest s >= 0 with s d held (exact cones, fn <= "
                                    "max_normal_force, fh2 at its nominal value, torque limits); null when "
                                    "infeasible or unbounded")
    status: Literal["optimal", "unbounded", "unbalanceable", "infeasible", "solver_error"]
    message: str | None = None


class QualityOut(_Out):
    torque_scale: float = Field(description="rho [m] used to divide moments")
    cone_edges: int
    force_closure: bool = Field(description="rank W = 6 and closure_margin > 0: an internal force strictly inside "
                                "every exact friction set exists")
    closure_margin: float | None = Field(description="[N] the largest normal force every contact keeps beyond its "
                                         "cone, for internal forces with a total normal force of 1 N; null when none")
    epsilon: float = Field(description="Ferrari-Canny Q1: radius of the largest origin-centred ball inside the hull "
                           "of the primitive wrenches (moments / rho); negative when the origin is outside; 0 when flat")
    volume: float = Field(description="6-volume of that hull (0 when flat)")
    min_singular_value: float = Field(description="sigma_6 of W with moment rows / rho")
    isotropy: float = Field(description="sigma_6 / sigma_1 of W with moment rows / rho")
    wrench_ellipsoid_volume: float = Field(description="product of the singular values of W with moment rows / rho")
    manipulability: Manipulability | None = Field(description="SynGrasp's indices; null when z = 0 or rank W < 6")
    task_resistance: list[TaskResistanceOut]
    message: str | None = Field(description="why a measure is 0 or null (a flat hull, no internal force)")
    timing: dict[str, float]


class QualityResponse(_Out):
    n: int
    m: int
    z: int
    ranks: Ranks
    connectivity: int
    grasp_type: Literal["dexterous", "intermediate", "power"]
    metric: Literal["euclidean", "compliance"]
    warnings: list[dict[str, Any]]
    scene: SceneOut | None
    quality: QualityOut
    timing: AnalysisTiming


class FieldError(_Out):
    field: str = Field(description="JSON path of the bad field, e.g. contacts[2].normal")
    message: str
    type: str


class Problem(_Out):
    """RFC 9457 problem details."""

    type: str
    title: str
    status: int
    detail: str
    instance: str | None = None
    errors: list[FieldError] | None = None


class BatchRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")
    requests: list[dict[str, Any]] = Field(description="requests of the batch's operation (each a body of the "
                                           "single endpoint); each is validated and answered on its own")


class BatchItem(_Out):
    index: int
    ok: bool
    result: OptimizeResponse | None = None
    error: Problem | None = None


class BatchResponse(_Out):
    results: list[BatchItem]


class AnalyzeBatchItem(BatchItem):
    result: AnalyzeResponse | None = None


class AnalyzeBatchResponse(_Out):
    results: list[AnalyzeBatchItem]


class QualityBatchItem(BatchItem):
    result: QualityResponse | None = None


class QualityBatchResponse(_Out):
    results: list[QualityBatchItem]


class Limits(_Out):
    max_body_bytes: int = Field(description="larger bodies get 413 [bytes]")
    max_batch: int = Field(description="items per /v1/batch request")
    max_contacts: int
    max_joints: int
    max_components: int = Field(description="n: the columns of W")
    solver_time_limit: float = Field(description="one time budget for all the solves of a request [s]")


class Health(_Out):
    status: Literal["ok"]
    version: str
    pid: int = Field(description="the worker process that answered (the service runs several)")
    limits: Limits = Field(description="the limits this service answers within")

"""The one place where request JSON becomes numpy (and solver results become JSON-ready values)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from graspforce.solver.contacts import ContactModel, validate_parameters
from graspforce.solver.errors import InvalidGraspError
from graspforce.solver.checks import analysis_warnings, solution_warnings
from graspforce.solver.compliance import ComplianceSolution, solve_compliance
from graspforce.solver.grasp import Grasp
from graspforce.solver.couplings import Couplings
from graspforce.solver.couplings import from_matrix as couplings_from_matrix
from graspforce.solver.hand_models import link_distance_warnings, load_hand_model
from graspforce.solver.metric import Metric
from graspforce.solver.optimize import FrictionCone, Objective, OptimizeOptions

from .requests import GraspRequest


def contact_names(request: GraspRequest) -> list[str]:
    return [c.name if c.name is not None else f"c{i}" for i, c in enumerate(request.contacts)]


def to_grasp(request: GraspRequest) -> Grasp:
    """Build the solver's :class:`Grasp` from a validated request; geometric errors name their field."""
    names = contact_names(request)
    if len(set(names)) != len(names):
        raise InvalidGraspError("contact names must be unique (defaults are 'c<index>')", field="contacts")
    if request.matrices is not None:
        grasp = _grasp_from_matrices(request, names)
    elif request.hand.urdf is not None or request.hand.mjcf is not None:
        return _grasp_from_model(request, names)
    else:
        grasp = _grasp_from_chains(request, names)
    return grasp.with_couplings(_requested_couplings(request, grasp, None))


def _requested_couplings(request: GraspRequest, grasp: Grasp, model_couplings: Couplings | None) -> Couplings | None:
    """hand.couplings when given, else the model's own; none at all with options.couplings = "none"."""
    if request.options.couplings == "none":
        return None
    spec = request.hand.couplings
    if spec is None:
        return model_couplings
    return couplings_from_matrix(spec.S, spec.actuators, grasp.m, spec.stiffness)


def _grasp_from_chains(request: GraspRequest, names: list[str]) -> Grasp:
    if request.joint_positions is not None or request.base_pose is not None:
        field = "joint_positions" if request.joint_positions is not None else "base_pose"
        raise InvalidGraspError("applies to model hands (hand.urdf or hand.mjcf) only", field=field)
    fingers = request.hand.fingers
    for fi, finger in enumerate(fingers):
        for ji, joint in enumerate(finger.joints):
            if joint.type == "revolute" and joint.point is None:
                raise InvalidGraspError("is required for a revolute joint (a point on its axis) [m]",
                                        field=f"hand.fingers[{fi}].joints[{ji}].point")
    finger_index = {f.name: i for i, f in enumerate(fingers)}
    finger_sizes = [len(f.joints) for f in fingers]
    joints = [j for f in fingers for j in f.joints]
    positions, normals, directions, has_direction, models, parameters = _contact_geometry(request)
    contact_finger, contact_link = [], []
    for i, c in enumerate(request.contacts):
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
    palm = [i for i, c in enumerate(request.contacts) if c.finger is None]
    warnings = []
    if fingers and palm:
        listed = ", ".join(f"contacts[{i}]" for i in palm[:8])
        warnings.append({"code": "palm_contact", "contacts": palm,
                         "message": f"{listed} name{'s' if len(palm) == 1 else ''} no finger: "
                                    f"{'it is a palm contact' if len(palm) == 1 else 'they are palm contacts'} "
                                    "(no joint moves it); give 'finger' (and 'link') if a finger touches there"})
    grasp = Grasp.from_arrays(
        origin=np.asarray(request.object.origin, dtype=float), names=names, models=models, positions=positions,
        normals=normals, directions=directions, has_direction=has_direction, parameters=parameters,
        contact_finger=contact_finger, contact_link=contact_link,
        joint_axes=np.array([j.axis for j in joints], dtype=float).reshape(-1, 3),
        joint_points=np.array([j.point if j.point is not None else (0.0, 0.0, 0.0) for j in joints],
                              dtype=float).reshape(-1, 3),
        prismatic=np.array([j.type == "prismatic" for j in joints], dtype=bool),
        joint_names=[j.name for j in joints], finger_sizes=finger_sizes)
    return grasp.with_warnings(warnings)


_MODELS = {model.value: model for model in ContactModel}
_NO_DIRECTION = (0.0, 0.0, 0.0)


def _contact_geometry(request: GraspRequest):
    """Positions, normals, directions (k, 3), has_direction (k,), models and parameters of geometric contacts."""
    k = len(request.contacts)
    positions, normals, directions, has_direction, models, parameters = [], [], [], [], [], []
    for i, c in enumerate(request.contacts):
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
            parameters.append(_checked_parameters(model, c.mu, c.torsion, c.length, extents))
        except InvalidGraspError:  # the same check again, to name this contact's field
            validate_parameters(model, c.mu, c.torsion, c.length, extents, field=f"contacts[{i}]")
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


def _grasp_from_model(request: GraspRequest, names: list[str]) -> Grasp:
    kind = "urdf" if request.hand.urdf is not None else "mjcf"
    links = []
    for i, c in enumerate(request.contacts):
        if c.finger is not None:
            raise InvalidGraspError("model hands name the touching link in 'link'; 'finger' is for joint chains",
                                    field=f"contacts[{i}].finger")
        if not isinstance(c.link, str):
            raise InvalidGraspError("must name a link of the hand model", field=f"contacts[{i}].link")
        links.append(c.link)
    hand = load_hand_model(kind, request.hand.urdf if kind == "urdf" else request.hand.mjcf)
    pose = request.base_pose
    origin = np.asarray(request.object.origin, dtype=float)
    kin = hand.kinematics(request.joint_positions or {},
                          np.zeros(3) if pose is None else np.asarray(pose.position, dtype=float),
                          _base_rotation(pose), links, origin)
    positions, normals, directions, has_direction, models, parameters = _contact_geometry(request)
    grasp = Grasp.from_kinematics(origin=origin, names=names, models=models, positions=positions, normals=normals,
                                  directions=directions, has_direction=has_direction, parameters=parameters,
                                  twists=kin.twists, moves=kin.moves, prismatic=kin.prismatic,
                                  joint_names=kin.joint_names)
    warnings = list(kin.warnings)
    if kin.link_origins is not None:
        warnings += link_distance_warnings(positions, kin.link_origins, links, kin.link_length)
    return grasp.with_couplings(_requested_couplings(request, grasp, kin.couplings)).with_warnings(warnings)


def _grasp_from_matrices(request: GraspRequest, names: list[str]) -> Grasp:
    models = []
    for i, c in enumerate(request.contacts):
        field = f"contacts[{i}]"
        if c.position is not None or c.normal is not None or c.finger is not None:
            raise InvalidGraspError("with 'matrices', contacts give only 'model' and its parameters", field=field)
        model = ContactModel(c.model)
        mu, torsion, length, extents = validate_parameters(model, c.mu, c.torsion, c.length,
                                                           None if c.half_extents is None else tuple(c.half_extents),
                                                           field=field)
        models.append((names[i], model, mu, torsion, length, extents))
    W = np.asarray(request.matrices.W, dtype=float)
    J = np.asarray(request.matrices.J, dtype=float).reshape(W.shape[1], -1)
    return Grasp.from_matrices(W, J, models)


_COMPONENTS = {"point_frictionless": "fn", "point_friction": "fn, ft1, ft2", "soft_finger": "fn, ft1, ft2, mn",
               "line": "fn, ft1, ft2, mn, mb", "plane": "fn, ft1, ft2, mn, mt1, mt2"}


def to_metric(request: GraspRequest) -> Metric:
    """The metric of the complements: Euclidean, or C = K^-1 from every contact's ``stiffness``."""
    given = [i for i, c in enumerate(request.contacts) if c.stiffness is not None]
    if not given:
        if request.joint_stiffness is not None:
            raise InvalidGraspError("the compliance model needs contacts[].stiffness on every contact as well",
                                    field="joint_stiffness")
        return Metric.euclidean()
    values = []
    for i, c in enumerate(request.contacts):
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


def to_joint_compliance(request: GraspRequest, grasp: Grasp) -> np.ndarray | None:
    """Kq^-1 as its diagonal (m,) [rad/(N·m) or m/N]; rigid (0) for joints ``joint_stiffness`` does not name."""
    if request.joint_stiffness is None:
        return None
    index = {name: j for j, name in enumerate(grasp.joint_names)}
    compliance = np.zeros(grasp.m)
    for name, k in request.joint_stiffness.items():
        if name not in index:
            shown = ", ".join(grasp.joint_names[:12]) + (", ..." if grasp.m > 12 else "")
            raise InvalidGraspError(f"names no joint of the hand (joints: {shown or 'none'})",
                                    field=f"joint_stiffness.{name}")
        compliance[index[name]] = 1.0 / k
    return compliance


def compliance_of(request: GraspRequest, analysis) -> ComplianceSolution | None:
    """The compliance model for the request's wrench, when the request carries stiffness."""
    if analysis.metric.is_euclidean:
        return None
    return solve_compliance(analysis, np.asarray(request.wrench, dtype=float),
                            to_joint_compliance(request, analysis.grasp))


def compliance_document(solution: ComplianceSolution | None) -> dict | None:
    if solution is None:
        return None
    return {
        "grasp_stiffness": solution.grasp_stiffness,
        "object_displacement": solution.object_displacement,
        "load_response": solution.load_response,
        "load_response_components": None if solution.load_response_components is None
        else components_document(solution.load_response_components),
        "message": solution.message or None,
    }


def to_options(request: GraspRequest, time_limit: float):
    """The solver's OptimizeOptions from a request's options."""
    o = request.options
    return OptimizeOptions(
        objective=Objective(o.objective), friction_cone=FrictionCone(o.friction_cone), pyramid_edges=o.pyramid_edges,
        min_normal_force=o.min_normal_force, max_normal_force=o.max_normal_force,
        min_friction_margin=o.min_friction_margin,
        torque_limits=None if o.torque_limits is None else tuple(o.torque_limits),
        uncontrollable_internal=None if o.uncontrollable_internal is None else tuple(o.uncontrollable_internal),
        solver=o.solver, time_limit=time_limit)


def _rows(B: np.ndarray) -> np.ndarray:
    """Basis columns as a C-contiguous (dim, n) array: one basis vector per JSON list entry."""
    return np.ascontiguousarray(B.T)


def components_document(components) -> dict[str, np.ndarray]:
    return {name: np.ascontiguousarray(v) for name, v in components.as_dict().items()}


def analysis_document(analysis, *, include_bases: bool, components=None, compliance=None, frames=None) -> dict:
    """JSON-ready dict (numpy arrays inside, for orjson) of an Analysis, in API.md's field names."""
    grasp = analysis.grasp
    frames = frame_documents(grasp) if frames is None else frames
    return {
        "n": analysis.n,
        "m": grasp.m,
        "z": grasp.z,
        "ranks": {"W": analysis.rank_W, "J": analysis.rank_J, "A": analysis.rank_A},
        "indeterminacy": analysis.indeterminacy,
        "redundancy": analysis.redundancy,
        "mobility": analysis.mobility,
        "connectivity": analysis.connectivity,
        "grasp_type": analysis.grasp_type.value,
        "classes": analysis.classes,
        "subspaces": {name: {"dim": dim, "basis": _rows(analysis.bases[name]) if include_bases else None}
                      for name, dim in analysis.dims.items()},
        "matrices": {"W": np.ascontiguousarray(grasp.W), "J": np.ascontiguousarray(grasp.J),
                     "S": None if grasp.couplings is None else np.ascontiguousarray(grasp.couplings.S)},
        "joint_names": list(grasp.joint_names),
        "actuator_names": list(grasp.actuator_names),
        "couplings": None if grasp.couplings is None else grasp.couplings.source,
        "warnings": list(grasp.warnings) + analysis_warnings(analysis),
        "contact_slices": [{"name": s.name, "model": s.model.value, "start": s.start, "size": s.size,
                            "frame": frame} for s, frame in zip(grasp.contact_slices, frames)],
        "components": None if components is None else components_document(components),
        "metric": analysis.metric.kind,
        "compliance": compliance_document(compliance),
        "length_scale": grasp.length_scale,
        "rank_tolerance": analysis.rank_tolerance,
        "rank_threshold": analysis.threshold,
        "timing": {"analysis_ms": analysis.analysis_time * 1e3},
    }


def solution_document(analysis, solution, *, include_bases: bool, compliance=None) -> dict:
    """JSON-ready dict of an optimization result (the analysis fields plus the forces)."""
    grasp = analysis.grasp
    frames = frame_documents(grasp)
    doc = analysis_document(analysis, include_bases=include_bases, components=solution.components,
                            compliance=compliance, frames=frames)
    optimal = solution.f is not None
    info = solution.info
    doc.update({
        "status": solution.status.value,
        "objective": solution.problem.options.objective.value,
        "objective_value": solution.objective_value,
        "contact_forces": solution.f if optimal else None,
        "contacts": contact_force_documents(grasp, solution.f, solution.margins, frames) if optimal else None,
        "joint_torques": grasp.J.T @ solution.f if optimal else None,
        "actuator_forces": solution.tau if optimal else None,
        "solver": {"name": info.name, "iterations": info.iterations, "solve_time_ms": info.solve_time * 1e3,
                   "build_time_ms": info.build_time * 1e3, "formulation": info.formulation,
                   "attempts": list(info.attempts)},
        "residuals": solution.residuals or None,
        "unbalanced_wrench": solution.problem.unbalanced_wrench if solution.status.value == "unbalanceable" else None,
        "message": solution.message,
        "blocking": list(solution.blocking),
    })
    doc["warnings"] = doc["warnings"] + solution_warnings(solution)
    return doc


def frame_documents(grasp: Grasp) -> list[dict | None]:
    """The contact frames {n, t1, t2} (world, unit) of a geometric grasp's contacts; None each for raw matrices."""
    if grasp.frames is None:
        return [None] * len(grasp.contact_slices)
    return [{"n": n, "t1": t1, "t2": t2} for n, t1, t2 in grasp.frames.tolist()]


def contact_force_documents(grasp: Grasp, f: np.ndarray, margins: np.ndarray, frames: list) -> list[dict]:
    """Each contact's force in its frame, and (geometric contacts) the same force and moment in the world frame.

    The world force of contact i is the sum of its force components along their axes, W[:3, i] f_i (moment columns
    have no force rows); its moment about the contact point is the sum of its moment components about their axes,
    W[3:, moments of i] f_i (a moment column of W is [0; e])."""
    forces = f.tolist()
    slices = grasp.contact_slices
    world = [(None, None)] * len(slices)
    if grasp.frames is not None:
        structure = grasp.structure
        force_world = np.add.reduceat(grasp.W[:3] * f, structure.starts, axis=1).T.tolist()
        if structure.has_moments:
            moment_parts = np.zeros((3, f.size))
            moment_parts[:, structure.moment_columns] = grasp.W[3:, structure.moment_columns] * f[structure.moment_columns]
            moment_world = np.add.reduceat(moment_parts, structure.starts, axis=1).T.tolist()
        else:
            moment_world = [[0.0, 0.0, 0.0]] * len(slices)
        world = list(zip(force_world, moment_world))
    return [{"name": s.name, "model": s.model.value, "force": forces[s.start:s.stop], "friction_margin": margin,
             "frame": frame, "force_world": fw, "moment_world": mw}
            for s, margin, frame, (fw, mw) in zip(slices, margins.tolist(), frames, world)]


def to_quality_options(request: GraspRequest, time_limit: float):
    """The solver's QualityOptions from options.quality (and the request's torque limits and fh2 nominal)."""
    from graspforce.solver.quality import QualityOptions
    o = request.options
    q = o.quality
    return QualityOptions(
        torque_scale=None if q is None else q.torque_scale, cone_edges=8 if q is None else q.cone_edges,
        max_normal_force=1.0 if q is None else q.max_normal_force,
        task_wrenches=() if q is None else tuple(tuple(w) for w in q.task_wrenches),
        torque_limits=None if o.torque_limits is None else tuple(o.torque_limits),
        uncontrollable_internal=None if o.uncontrollable_internal is None else tuple(o.uncontrollable_internal),
        time_limit=time_limit)


def quality_document(analysis, report) -> dict:
    """JSON-ready dict of a quality report with the grasp's classification."""
    grasp = analysis.grasp
    return {
        "n": analysis.n, "m": grasp.m, "z": grasp.z,
        "ranks": {"W": analysis.rank_W, "J": analysis.rank_J, "A": analysis.rank_A},
        "connectivity": analysis.connectivity, "grasp_type": analysis.grasp_type.value,
        "metric": analysis.metric.kind,
        "warnings": list(grasp.warnings) + analysis_warnings(analysis),
        "quality": {
            "torque_scale": report.torque_scale, "cone_edges": report.cone_edges,
            "force_closure": report.force_closure, "closure_margin": report.closure_margin,
            "epsilon": report.hull.epsilon, "volume": report.hull.volume,
            "min_singular_value": report.min_singular_value, "isotropy": report.isotropy,
            "wrench_ellipsoid_volume": report.wrench_ellipsoid_volume, "manipulability": report.manipulability,
            "task_resistance": [{"wrench": r.wrench, "max_scale": r.max_scale, "status": r.status,
                                 "message": r.message or None} for r in report.task_resistance],
            "message": "; ".join(report.messages) or None,
            "timing": report.timings,
        },
        "timing": {"analysis_ms": analysis.analysis_time * 1e3},
    }

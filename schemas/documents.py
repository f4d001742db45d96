"""Answer documents: an analysis, an optimization or a quality report rendered as the JSON-ready dict the API returns
(numpy arrays inside, written by orjson). Rendering only: warnings, the compliance model and the joint torques are
computed by the solver and the services layer and handed in.
"""

from __future__ import annotations

import numpy as np

from graspforce.solver.compliance import ComplianceSolution
from graspforce.solver.grasp import Grasp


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


def _rows(B: np.ndarray) -> np.ndarray:
    """Basis columns as a C-contiguous (dim, n) array: one basis vector per JSON list entry."""
    return np.ascontiguousarray(B.T)


def components_document(components) -> dict[str, np.ndarray]:
    return {name: np.ascontiguousarray(v) for name, v in components.as_dict().items()}


def analysis_document(analysis, *, include_bases: bool, warnings: list[dict], components=None, compliance=None,
                      frames=None) -> dict:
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
        "warnings": warnings,
        "contact_slices": [{"name": name, "model": model, "start": start, "size": size, "frame": frame}
                           for (name, model, start, _, size), frame in zip(grasp.structure.contact_rows, frames)],
        "components": None if components is None else components_document(components),
        "metric": analysis.metric.kind,
        "compliance": compliance_document(compliance),
        "length_scale": grasp.length_scale,
        "rank_tolerance": analysis.rank_tolerance,
        "rank_threshold": analysis.threshold,
        "scene": None if grasp.scene is None else grasp.scene.report(),
        "timing": {"analysis_ms": analysis.analysis_time * 1e3},
    }


def solution_document(analysis, solution, *, include_bases: bool, warnings: list[dict], compliance=None,
                      world: list | None = None) -> dict:
    """JSON-ready dict of an optimization result (the analysis fields plus the forces); ``world``: the contacts'
    world forces and moments, when formed with the batch's (contact_worlds_many)."""
    grasp = analysis.grasp
    frames = frame_documents(grasp)
    doc = analysis_document(analysis, include_bases=include_bases, warnings=warnings, components=solution.components,
                            compliance=compliance, frames=frames)
    optimal = solution.f is not None
    info = solution.info
    doc.update({
        "status": solution.status.value,
        "objective": solution.problem.options.objective.value,
        "objective_value": solution.objective_value,
        "contact_forces": solution.f if optimal else None,
        "contacts": contact_force_documents(grasp, solution.f, solution.margins, frames, world) if optimal else None,
        "joint_torques": solution.joint_torques if optimal else None,
        "actuator_forces": solution.tau if optimal else None,
        "solver": {"name": info.name, "iterations": info.iterations, "solve_time_ms": info.solve_time * 1e3,
                   "build_time_ms": info.build_time * 1e3, "formulation": info.formulation,
                   "attempts": list(info.attempts)},
        "residuals": solution.residuals or None,
        "unbalanced_wrench": solution.problem.unbalanced_wrench if solution.status.value == "unbalanceable" else None,
        "message": solution.message,
        "blocking": list(solution.blocking),
    })
    return doc


def frame_documents(grasp: Grasp) -> list[dict | None]:
    """The contact frames {n, t1, t2} (world, unit) of a geometric grasp's contacts; None each for raw matrices."""
    if grasp.frames is None:
        return [None] * len(grasp.contact_slices)
    return [{"n": n, "t1": t1, "t2": t2} for n, t1, t2 in grasp.frames.tolist()]


def contact_force_documents(grasp: Grasp, f: np.ndarray, margins: np.ndarray, frames: list,
                            world: list | None = None) -> list[dict]:
    """Each contact's force in its frame, and (geometric contacts) the same force and moment in the world frame
    (``world``: those pairs, when contact_worlds_many formed them with the other grasps of a batch).

    The world force of contact i is the sum of its force components along their axes, W[:3, i] f_i (moment columns
    have no force rows); its moment about the contact point is the sum of its moment components about their axes,
    W[3:, moments of i] f_i (a moment column of W is [0; e])."""
    forces = f.tolist()
    rows = grasp.structure.contact_rows
    if world is None:
        world = _contact_worlds(grasp, f)
    return [{"name": name, "model": model, "force": forces[start:stop], "friction_margin": margin, "frame": frame,
             "force_world": fw, "moment_world": mw}
            for (name, model, start, stop, _), margin, frame, (fw, mw) in zip(rows, margins.tolist(), frames, world)]


def _contact_worlds(grasp: Grasp, f: np.ndarray) -> list[tuple]:
    """contact_worlds_many of one grasp, as its 2-D statement (a single answer's few calls; the same sums: each
    contact's one np.add.reduceat segment)."""
    rows = grasp.structure.contact_rows
    if grasp.frames is None:
        return [(None, None)] * len(rows)
    structure = grasp.structure
    force_world = np.add.reduceat(grasp.W[:3] * f, structure.starts, axis=1).T.tolist()
    if structure.has_moments:
        columns = structure.moment_columns
        moment_parts = np.zeros((3, f.size))
        moment_parts[:, columns] = grasp.W[3:, columns] * f[columns]
        moment_world = np.add.reduceat(moment_parts, structure.starts, axis=1).T.tolist()
    else:
        moment_world = [[0.0, 0.0, 0.0]] * len(rows)
    return list(zip(force_world, moment_world))


def contact_worlds_many(grasps: list[Grasp], forces: np.ndarray) -> list[list[tuple]]:
    """(force_world, moment_world) of each contact of each grasp, for grasps of one structure and their forces
    (b, n): the products elementwise and each contact's sum one np.add.reduceat segment along the components, as for
    one grasp; (None, None) each for raw matrices."""
    first = grasps[0]
    rows = first.structure.contact_rows
    if first.frames is None:
        return [[(None, None)] * len(rows) for _ in grasps]
    structure = first.structure
    W = np.array([grasp.W for grasp in grasps])
    force_world = np.add.reduceat(W[:, :3] * forces[:, None, :], structure.starts, axis=2).transpose(0, 2, 1).tolist()
    if structure.has_moments:
        columns = structure.moment_columns
        moment_parts = np.zeros((len(grasps), 3, forces.shape[1]))
        moment_parts[:, :, columns] = W[:, 3:, columns] * forces[:, None, columns]
        moment_world = np.add.reduceat(moment_parts, structure.starts, axis=2).transpose(0, 2, 1).tolist()
    else:
        moment_world = [[[0.0, 0.0, 0.0]] * len(rows) for _ in grasps]  # one list per answer, as alone
    return [list(zip(fw, mw)) for fw, mw in zip(force_world, moment_world)]


def quality_document(analysis, report, *, warnings: list[dict]) -> dict:
    """JSON-ready dict of a quality report with the grasp's classification."""
    grasp = analysis.grasp
    return {
        "n": analysis.n, "m": grasp.m, "z": grasp.z,
        "ranks": {"W": analysis.rank_W, "J": analysis.rank_J, "A": analysis.rank_A},
        "connectivity": analysis.connectivity, "grasp_type": analysis.grasp_type.value,
        "metric": analysis.metric.kind,
        "warnings": warnings,
        "scene": None if grasp.scene is None else grasp.scene.report(),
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

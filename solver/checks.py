"""Warnings: answers that are right but easy to misuse, said in the grasp's terms.

Each warning is a dict {code, message[, contacts]} (contacts: indices into the request's contacts).

| code                         | when                                                                            |
|------------------------------|---------------------------------------------------------------------------------|
| indeterminate_grasp          | rank W < 6: some object motions are not restrained by the contacts at all       |
| normal_points_away           | (c - p) . n < -NORMAL_AWAY_TOL |c - p|, c the contacts' centroid: see below      |
| at_friction_limit            | a loaded contact's friction margin is below FRICTION_LIMIT_RTOL x max fn        |
| palm_contact                 | the hand has fingers but this contact names none: no joint moves it (joint chains) |
| (hand models add joint_outside_limits, contact_far_from_link, equality_violated) |                         |

The normal check uses the grasp's own geometry, never object.origin (which changes no answer): the centroid c of
the contact points lies in their convex hull, so inside any convex object touched at them, and an inward normal n
at a surface point p of a convex object has (x - p) . n >= 0 for every point x of the object. A normal with
(c - p) . n < 0 therefore points out of every convex object through those contacts: flipped, or an internal grasp
(fingers spreading inside a ring or a cup), which the message names. One contact (c = p) is never flagged.
"""

from __future__ import annotations

import math

import numpy as np

from .linalg import abs_max

#: A contact is "at its friction limit" when its margin is below this fraction of the largest normal force; a
#: contact whose normal force is below it carries no load and is not flagged (a force of zero is at the cone's apex).
FRICTION_LIMIT_RTOL = 1e-3
#: normal_points_away: (c - p) . n below -NORMAL_AWAY_TOL |c - p| (the cosine of the angle between n and c - p).
NORMAL_AWAY_TOL = 1e-6


def analysis_warnings(analysis) -> list[dict]:
    """Warnings about the grasp itself (every answer)."""
    grasp = analysis.grasp
    away = None
    if grasp.positions is not None and len(grasp.positions) > 1:
        centroid = np.add.reduce(grasp.positions, axis=0) / len(grasp.positions)
        away = [i for i, (d, a) in enumerate(_distances_and_inward(centroid, grasp.positions, grasp.frames))
                if d > 0 and a < -NORMAL_AWAY_TOL * d]
    return _grasp_warnings(analysis.rank_W, away)


def analysis_warnings_many(analyses: list) -> list[list[dict]]:
    """analysis_warnings of each analysis. The normal check of grasps of one structure is one stacked pass: the
    centroid a sum over the contacts (np.add.reduce along them, as alone), (c - p) and its squares and dots the same
    elementwise operations and sums of three, from 0.0 left to right (numpy's reduction of a row of three, the
    single loop's order), so every distance and cosine is the single one and so is every warning."""
    out: list[list[dict] | None] = [None] * len(analyses)
    groups: dict[tuple, list[int]] = {}
    for index, analysis in enumerate(analyses):
        grasp = analysis.grasp
        if grasp.positions is not None and len(grasp.positions) > 1 and grasp.frames is not None:
            groups.setdefault((id(grasp.structure), len(grasp.positions)), []).append(index)
        else:
            out[index] = analysis_warnings(analysis)
    for members in groups.values():
        if len(members) == 1:
            out[members[0]] = analysis_warnings(analyses[members[0]])
            continue
        positions = np.array([analyses[i].grasp.positions for i in members])  # (b, k, 3)
        normals = np.array([analyses[i].grasp.frames[:, 0] for i in members])
        centroids = np.add.reduce(positions, axis=1) / positions.shape[1]
        distances, inward = _distances_and_inward_stack(centroids, positions, normals)
        flagged = ((distances > 0) & (inward < -NORMAL_AWAY_TOL * distances)).tolist()
        for i, row in zip(members, flagged):
            out[i] = _grasp_warnings(analyses[i].rank_W, [k for k, away in enumerate(row) if away])
    return out


def _grasp_warnings(rank_W: int, away: list[int] | None) -> list[dict]:
    """The indeterminate_grasp and normal_points_away warnings of a grasp of rank W ``rank_W`` whose contacts
    ``away`` (None: not checked) have normals pointing away from their centroid."""
    out = []
    if rank_W < 6:
        out.append({"code": "indeterminate_grasp",
                    "message": f"rank W = {rank_W} < 6: {6 - rank_W} object motion(s) are not "
                               "restrained by the contacts (indeterminacy Ni > 0). The classification and the "
                               "subspaces assume the object is held; loads along those motions cannot be balanced."})
    if away:
        listed = ", ".join(f"contacts[{i}]" for i in away[:8])
        out.append({"code": "normal_points_away", "contacts": away,
                    "message": f"the normal of {listed} points away from the centroid of the contacts, out of any "
                               "convex object through them: normals point INTO the object (the direction in which "
                               "the hand pushes). Check for a flipped normal, unless this is an internal grasp "
                               "(fingers pushing outward inside a ring or a cup)"})
    return out


#: Up to this many contacts the normal check runs on Python floats (numpy's calls cost more there).
LOOP_MAX_CONTACTS = 20


def _distances_and_inward(origin: np.ndarray, positions: np.ndarray, frames: np.ndarray) -> list[tuple[float, float]]:
    """(|o - p_i|, (o - p_i) . n_i) per contact [m]. The loop sums as np.add.reduce does over a row of 3, from 0.0
    and left to right (so -0.0 terms sum to +0.0): the loop and the vectorized pass give the same values."""
    if len(positions) <= LOOP_MAX_CONTACTS:
        o0, o1, o2 = np.asarray(origin, dtype=float).tolist()
        out = []
        for (p0, p1, p2), (n0, n1, n2) in zip(positions.tolist(), frames[:, 0].tolist()):
            t0, t1, t2 = o0 - p0, o1 - p1, o2 - p2
            out.append((math.sqrt(0.0 + t0 * t0 + t1 * t1 + t2 * t2), 0.0 + t0 * n0 + t1 * n1 + t2 * n2))
        return out
    distance, inward = _distances_and_inward_stack(origin[None, :], positions[None], frames[None, :, 0])
    return list(zip(distance[0].tolist(), inward[0].tolist()))


def _distances_and_inward_stack(origins: np.ndarray, positions: np.ndarray,
                                normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(|o - p|, (o - p) . n) of each contact of each grasp of a stack [m], (b, k) each, for origins (b, 3) and
    positions and normals (b, k, 3): the elementwise products and numpy's sums of three, as for one grasp."""
    towards = origins[:, None, :] - positions
    return np.sqrt(np.add.reduce(towards * towards, axis=2)), np.add.reduce(towards * normals, axis=2)


def solution_warnings(solution) -> list[dict]:
    """Warnings about an optimal force distribution."""
    if solution.f is None or solution.margins is None or solution.margins.size == 0:
        return []
    grasp = solution.problem.analysis.grasp
    normals = solution.f[grasp.friction.normal_rows]
    scale = max(abs_max(normals), 1e-300)
    threshold = FRICTION_LIMIT_RTOL * scale
    return _friction_warnings([i for i, (margin, fn) in enumerate(zip(solution.margins.tolist(), normals.tolist()))
                               if margin < threshold and fn > threshold])


def solution_warnings_many(solutions: list) -> list[list[dict]]:
    """solution_warnings of each solution; optimal ones of grasps of one structure in one stacked pass (the largest
    normal force is exact in any order, the comparisons elementwise), each the single one."""
    out: list[list[dict] | None] = [None] * len(solutions)
    groups: dict[int, list[int]] = {}
    for index, solution in enumerate(solutions):
        if solution.f is None or solution.margins is None or solution.margins.size == 0:
            out[index] = []
        else:
            groups.setdefault(id(solution.problem.analysis.grasp.structure), []).append(index)
    for members in groups.values():
        if len(members) == 1:
            out[members[0]] = solution_warnings(solutions[members[0]])
            continue
        rows = solutions[members[0]].problem.analysis.grasp.friction.normal_rows
        normals = np.array([solutions[i].f for i in members])[:, rows]
        margins = np.array([solutions[i].margins for i in members])
        with np.errstate(invalid="ignore"):  # a NaN force: the comparisons below are False, as alone
            thresholds = FRICTION_LIMIT_RTOL * np.maximum(np.abs(normals).max(axis=1), 1e-300)
        tight = ((margins < thresholds[:, None]) & (normals > thresholds[:, None])).tolist()
        for i, row in zip(members, tight):
            out[i] = _friction_warnings([k for k, flagged in enumerate(row) if flagged])
    return out


def _friction_warnings(tight: list[int]) -> list[dict]:
    """The at_friction_limit warning of contacts ``tight`` (none when empty)."""
    if not tight:
        return []
    listed = ", ".join(f"contacts[{i}]" for i in tight[:8])
    return [{"code": "at_friction_limit", "contacts": tight,
             "message": f"{listed} {'is' if len(tight) == 1 else 'are'} at the friction limit (margin below "
                        f"{FRICTION_LIMIT_RTOL:g} x the largest normal force): a small disturbance makes them slip. "
                        "Ask for options.min_friction_margin [N] or the max_margin objective."}]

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
    out = []
    grasp = analysis.grasp
    if analysis.rank_W < 6:
        out.append({"code": "indeterminate_grasp",
                    "message": f"rank W = {analysis.rank_W} < 6: {6 - analysis.rank_W} object motion(s) are not "
                               "restrained by the contacts (indeterminacy Ni > 0). The classification and the "
                               "subspaces assume the object is held; loads along those motions cannot be balanced."})
    if grasp.positions is not None and len(grasp.positions) > 1:
        centroid = np.add.reduce(grasp.positions, axis=0) / len(grasp.positions)
        away = [i for i, (d, a) in enumerate(_distances_and_inward(centroid, grasp.positions, grasp.frames))
                if d > 0 and a < -NORMAL_AWAY_TOL * d]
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
    towards = origin[None, :] - positions
    distance = np.sqrt(np.add.reduce(towards * towards, axis=1))
    inward = np.add.reduce(towards * frames[:, 0], axis=1)
    return list(zip(distance.tolist(), inward.tolist()))


def solution_warnings(solution) -> list[dict]:
    """Warnings about an optimal force distribution."""
    if solution.f is None or solution.margins is None or solution.margins.size == 0:
        return []
    grasp = solution.problem.analysis.grasp
    normals = solution.f[grasp.friction.normal_rows]
    scale = max(abs_max(normals), 1e-300)
    threshold = FRICTION_LIMIT_RTOL * scale
    tight = [i for i, (margin, fn) in enumerate(zip(solution.margins.tolist(), normals.tolist()))
             if margin < threshold and fn > threshold]
    if not tight:
        return []
    listed = ", ".join(f"contacts[{i}]" for i in tight[:8])
    return [{"code": "at_friction_limit", "contacts": tight,
             "message": f"{listed} {'is' if len(tight) == 1 else 'are'} at the friction limit (margin below "
                        f"{FRICTION_LIMIT_RTOL:g} x the largest normal force): a small disturbance makes them slip. "
                        "Ask for options.min_friction_margin [N] or the max_margin objective."}]

"""Warnings: answers that are right but easy to misuse, said in the grasp's terms.

Each warning is a dict {code, message[, contacts]} (contacts: indices into the request's contacts).

| code                         | when                                                                            |
|------------------------------|---------------------------------------------------------------------------------|
| indeterminate_grasp          | rank W < 6: some object motions are not restrained by the contacts at all       |
| normal_points_away           | (origin - p) . n < 0: the normal (into the object) points away from the origin  |
| at_friction_limit            | an optimal force has a friction margin below FRICTION_LIMIT_RTOL x max fn       |
| palm_contact                 | the hand has fingers but this contact names none: no joint moves it (joint chains) |
| (hand models add joint_outside_limits, contact_far_from_link, equality_violated) |                         |
"""

from __future__ import annotations

import numpy as np

from .linalg import abs_max

#: A contact is "at its friction limit" when its margin is below this fraction of the largest normal force.
FRICTION_LIMIT_RTOL = 1e-3


def analysis_warnings(analysis, origin: np.ndarray | None) -> list[dict]:
    """Warnings about the grasp itself (every answer)."""
    out = []
    grasp = analysis.grasp
    if analysis.rank_W < 6:
        out.append({"code": "indeterminate_grasp",
                    "message": f"rank W = {analysis.rank_W} < 6: {6 - analysis.rank_W} object motion(s) are not "
                               "restrained by the contacts (indeterminacy Ni > 0). The classification and the "
                               "subspaces assume the object is held; loads along those motions cannot be balanced."})
    if origin is not None and grasp.positions is not None:
        towards = origin[None, :] - grasp.positions
        distance = np.sqrt(np.add.reduce(towards * towards, axis=1))
        inward = np.add.reduce(towards * grasp.frames[:, 0], axis=1)
        # per contact on Python floats (a few of them: cheaper than four more numpy calls)
        away = [i for i, (d, a) in enumerate(zip(distance.tolist(), inward.tolist()))
                if a < -1e-9 * max(d, 1e-300) and d > 0]
        if away:
            listed = ", ".join(f"contacts[{i}]" for i in away[:8])
            out.append({"code": "normal_points_away", "contacts": away,
                        "message": f"the normal of {listed} points away from object.origin: normals point INTO the "
                                   "object (the direction in which the hand pushes); check for a flipped normal"})
    return out


def solution_warnings(solution) -> list[dict]:
    """Warnings about an optimal force distribution."""
    if solution.f is None or solution.margins is None or solution.margins.size == 0:
        return []
    grasp = solution.problem.analysis.grasp
    normals = solution.f[grasp.friction.normal_rows]
    scale = max(abs_max(normals), 1e-300)
    threshold = FRICTION_LIMIT_RTOL * scale
    tight = [i for i, margin in enumerate(solution.margins.tolist()) if margin < threshold]
    if not tight:
        return []
    listed = ", ".join(f"contacts[{i}]" for i in tight[:8])
    return [{"code": "at_friction_limit", "contacts": tight,
             "message": f"{listed} {'is' if len(tight) == 1 else 'are'} at the friction limit (margin below "
                        f"{FRICTION_LIMIT_RTOL:g} x the largest normal force): a small disturbance makes them slip. "
                        "Ask for options.min_friction_margin [N] or the max_margin objective."}]

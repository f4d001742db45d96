"""A straightforward four-subspace analysis: one SVD per null space, then intersections and complements.

The baseline the benchmark compares against (what one writes first with scipy.linalg.null_space/orth).
Works in the plain Euclidean metric (it is meant for point-contact benchmark grasps).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import null_space, orth


def reference_analysis(W: np.ndarray, J: np.ndarray, rcond: float = 1e-9) -> dict[str, np.ndarray]:
    n = W.shape[1]
    N_W = null_space(W, rcond=rcond)
    N_JT = null_space(J.T, rcond=rcond)
    A = np.hstack((W.T, -J))
    h2 = null_space(A.T, rcond=rcond)  # N(W) ∩ N(J^T)

    def complement_within(space, sub):
        if space.shape[1] == 0:
            return space
        proj = space - sub @ (sub.T @ space)
        return orth(proj, rcond=rcond) if proj.size else proj

    h1 = complement_within(N_W, h2)
    p2 = complement_within(N_JT, h2)
    both = np.hstack((N_W, N_JT))
    p1 = null_space(both.T, rcond=rcond) if both.shape[1] else np.eye(n)
    return {"active": p1, "passive": p2, "controllable_internal": h1, "uncontrollable_internal": h2,
            "rank_W": np.linalg.matrix_rank(W), "rank_J": np.linalg.matrix_rank(J), "rank_A": np.linalg.matrix_rank(A)}

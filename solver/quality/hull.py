"""Hull measures: Ferrari-Canny epsilon (Q1, L1 normal-force budget) and the hull volume, from one Qhull call.

    H = conv{primitive wrenches}  (6-D, moments / rho)
    epsilon = min over facets of -offset    (origin inside H: facet a . x + offset <= 0 inside, |a| = 1, so -offset is
                                             the distance from the origin to the facet's plane and the ball of the
                                             smallest one is inside H)
            = -dist(0, H)                   (origin outside H: how far the nearest wrench of H is, from the small QP
                                             min ||G l|| subject to l >= 0, sum l = 1)
    volume  = vol_6(H)

A flat hull (the primitives span fewer than 6 dimensions, e.g. rank W < 6) has epsilon 0 and volume 0.
"""

from __future__ import annotations

from collections.abc import Callable

from dataclasses import dataclass

import numpy as np

#: Primitive wrenches whose 6th singular value is below this fraction of the largest span a flat hull.
FLAT_RTOL = 1e-9
#: Joggled input ("QJ": the points are perturbed by ~1e-11 relative so that no facet is degenerate) is 2x faster than
#: Qhull's 6-D default (exact pre-merging, "Qx") on these symmetric point sets and agrees with it to ~1e-9 relative;
#: its seed is fixed, so answers are identical from run to run. Plain "Q0" (no merging) is faster but does not merge
#: the coplanar facets of these symmetric sets, which makes its volume unreliable. On a precision error the default
#: options are tried. Volumes are accurate
#: to ~1e-10 absolute (wrenches of order one): relative accuracy is lost only on hulls that are nearly flat anyway.
QHULL_OPTIONS = "QJ"


@dataclass(frozen=True)
class HullMeasures:
    epsilon: float
    volume: float
    facets: int
    message: str = ""


def hull_measures(G: np.ndarray, time_left: Callable[[], float] | None = None) -> HullMeasures:
    """Epsilon and volume of conv(columns of G (6, N)); ``time_left()`` [s]: the budget of the distance program run
    when the origin is outside the hull (1 s when not given)."""
    if G.shape[1] < 7:
        return HullMeasures(0.0, 0.0, 0, f"{G.shape[1]} primitive wrenches cannot enclose a 6-D volume")
    s = np.linalg.svd(G, compute_uv=False)
    if s.size < 6 or s[5] <= FLAT_RTOL * s[0]:
        rank = int(np.count_nonzero(s > FLAT_RTOL * s[0]))
        return HullMeasures(0.0, 0.0, 0, f"the primitive wrenches span {rank} < 6 dimensions (rank W < 6 or too few "
                                         "friction directions): the hull is flat, so epsilon and volume are 0")
    from scipy.spatial import ConvexHull, QhullError  # Qhull loads with scipy.spatial (~0.15 s): on first use

    try:
        hull = ConvexHull(G.T, qhull_options=QHULL_OPTIONS)
    except QhullError:
        try:
            hull = ConvexHull(G.T)
        except QhullError as exc:  # numerically flat although the singular values passed
            return HullMeasures(0.0, 0.0, 0, f"Qhull found the hull degenerate: {str(exc).splitlines()[0]}")
    offsets = hull.equations[:, -1]
    epsilon = float(np.min(-offsets))
    if epsilon < 0.0:
        epsilon = -distance_to_hull(G, 1.0 if time_left is None else time_left())
    return HullMeasures(epsilon, float(hull.volume), int(len(hull.equations)))


def distance_to_hull(G: np.ndarray, time_limit: float = 1.0) -> float:
    """dist(0, conv(columns of G)): min ||G l|| over the simplex, as the SOCP min r s.t. ||G l|| <= r."""
    from ..conic import plain_form, solve_conic

    k = G.shape[1]
    nx = k + 1  # x = [l, r]
    A_eq = np.zeros((1, nx))
    A_eq[0, :k] = 1.0
    A_nonneg = np.hstack((-np.eye(k), np.zeros((k, 1))))
    A_soc = np.zeros((7, nx))
    A_soc[0, k] = -1.0
    A_soc[1:, :k] = -G
    A = np.vstack((A_eq, A_nonneg, A_soc))
    b = np.concatenate(([1.0], np.zeros(k), np.zeros(7)))
    q = np.zeros(nx)
    q[k] = 1.0
    answer = solve_conic(plain_form(q, A, b, [("zero", 1), ("nonneg", k), ("soc", 7)], formulation="hull distance"),
                         time_limit)
    return float(answer.x[k]) if answer.kind == "solved" else 0.0

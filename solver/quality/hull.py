"""Hull measures: Ferrari-Canny epsilon (Q1, L1 normal-force budget) and the hull volume, from one Qhull call.

    H = conv{primitive wrenches}  (6-D, moments / rho)
    epsilon = min over facets of -offset    (origin inside H: facet a . x + offset <= 0 inside, |a| = 1, so -offset is
                                             the distance from the origin to the facet's plane and the ball of the
                                             smallest one is inside H)
            = -dist(0, H)                   (origin outside H: how far the nearest wrench of H is, from the small QP
                                             min ||G l|| subject to l >= 0, sum l = 1)
    volume  = vol_6(H)

A flat hull (the primitives' affine hull has fewer than 6 dimensions) has volume 0, and epsilon -dist(0, H): 0 when
the origin is in H. Flat is decided on the centred primitives: rank W < 6 makes the hull flat, and so do primitives
that span 6 dimensions from the origin but lie on one hyperplane away from it (one contact, or contacts that share
a normal: every primitive has unit normal force along it).

Qhull works in the primitives' principal axes, each scaled to the largest extent (x = c + V^T diag(s / s_1) y):
Qhull's joggle is relative to the widest coordinate, so on a thin hull (a 6th extent 1e-7 of the first) it would
move the facets by more than the thin extent; scaled, every extent is joggled in proportion. The facets and the
volume are mapped back exactly (a facet a_y . y + b_y <= 0 is (M^T a_y) . x + b_y - (M^T a_y) . c <= 0, M =
diag(s_1 / s) V, and vol(H) = vol(H_y) / det M).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..conic import plain_form, solve_conic
from ..errors import SolverFailureError

#: Centred primitive wrenches whose 6th singular value is below this fraction of the largest span a flat hull.
FLAT_RTOL = 1e-9
#: A flat hull's origin is in it when the distance QP finds it closer than this fraction of the largest primitive
#: wrench (the QP's own precision): epsilon is then 0.
INSIDE_RTOL = 1e-8
#: Joggled input ("QJ": the points are perturbed by ~1e-11 of the widest coordinate so that no facet is degenerate)
#: is 2x faster than Qhull's 6-D default (exact pre-merging, "Qx") on these symmetric point sets; its seed is fixed,
#: so answers are identical from run to run. In the scaled principal axes, epsilon and the volume agree with a plain
#: Qhull hull of the primitives to 1e-7 relative, or 1e-9 absolute near zero (tests/quality_campaign.py). Plain "Q0" (no
#: merging) is faster but does not merge the coplanar facets of these symmetric sets, which makes its volume
#: unreliable. On a precision error the default options are tried.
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
    budget = (lambda: 1.0) if time_left is None else time_left
    if G.shape[1] < 7:
        return _flat(G, budget, f"{G.shape[1]} primitive wrenches cannot enclose a 6-D volume")
    center = G.mean(axis=1)
    _, s, Vt = np.linalg.svd(G.T - center, full_matrices=False)
    if s.size < 6 or s[5] <= FLAT_RTOL * s[0]:
        rank = int(np.count_nonzero(s > FLAT_RTOL * s[0]))
        return _flat(G, budget, f"the primitive wrenches span {rank} < 6 dimensions (rank W < 6, too few friction "
                                "directions, or contacts that share a normal): the hull is flat, so its volume is 0")
    M = (s[0] / s)[:, None] * Vt  # y = M (x - c): the principal axes, each scaled to the first one's extent
    Y = (G.T - center) @ M.T
    from scipy.spatial import ConvexHull, QhullError  # Qhull loads with scipy.spatial (~0.15 s): on first use

    try:
        hull = ConvexHull(Y, qhull_options=QHULL_OPTIONS)
    except QhullError:
        try:
            hull = ConvexHull(Y)
        except QhullError as exc:  # numerically flat although the singular values passed
            return _flat(G, budget, f"Qhull found the hull degenerate: {str(exc).splitlines()[0]}")
    normals = hull.equations[:, :-1] @ M  # rows M^T a_y, the facets' normals in the wrench space
    lengths = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    offsets = (hull.equations[:, -1] - normals @ center) / lengths
    epsilon = float(np.min(-offsets))
    if epsilon < 0.0:
        epsilon = -distance_to_hull(G, budget())
    volume = float(hull.volume) / float(np.prod(s[0] / s))
    return HullMeasures(epsilon, volume, int(len(hull.equations)))


def _flat(G: np.ndarray, time_left: Callable[[], float], message: str) -> HullMeasures:
    """A flat hull: volume 0, epsilon minus the origin's distance to it (0 when the origin is in it)."""
    if G.shape[1] == 0:
        return HullMeasures(0.0, 0.0, 0, message)
    distance = distance_to_hull(G, time_left())
    inside = distance <= INSIDE_RTOL * float(np.max(np.linalg.norm(G, axis=0)))
    return HullMeasures(0.0 if inside else -distance, 0.0, 0, message)


def distance_to_hull(G: np.ndarray, time_limit: float = 1.0) -> float:
    """dist(0, conv(columns of G)): min ||G l|| over the simplex, as the SOCP min r s.t. ||G l|| <= r; raises
    SolverFailureError when Clarabel cannot finish it, at the default and the fine regularization."""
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
    form = plain_form(q, A, b, [("zero", 1), ("nonneg", k), ("soc", 7)], formulation="hull distance")
    answer = solve_conic(form, time_limit)
    if answer.kind != "solved":  # always feasible and bounded: a solve that stops short, once more finely regularized
        answer = solve_conic(form, time_limit, fine=True)
    if answer.kind != "solved":  # a distance of 0 would claim the origin is in the hull
        raise SolverFailureError(f"the distance from the origin to the hull of the primitive wrenches was not found "
                                 f"({answer.message})")
    return float(answer.x[k])

"""The grasp matrix W (6, n): contact-force components -> resultant wrench on the object.

Column for a force component along unit d at contact point p: [d; (p - o) x d]; for a moment about
unit e: [0; e]; o is the object origin. Units: force columns [-; m], moment columns [-; -], so
``W @ f`` is [N; N·m] when f holds [N] and [N·m] components.

Every component is described by the grasp's structure (contact index, frame axis 0 = n / 1 = t1 / 2 = t2,
is-moment; solver.structure), so W for all contacts is built in one vectorized pass.
"""

from __future__ import annotations

import numpy as np

from .linalg import cross3
from .structure import ContactStructure


#: Up to this many components W is written column by column on Python floats (numpy's ~20 calls cost more there).
LOOP_MAX_COMPONENTS = 24


def grasp_matrix(origin: np.ndarray, positions: np.ndarray, frames: np.ndarray, structure: ContactStructure) -> np.ndarray:
    """W: (6, n) for contacts at ``positions`` (k, 3) [m] with ``frames`` (k, 3, 3) whose rows are n, t1, t2, laid out
    by ``structure`` (which component is which frame axis of which contact, and which are moments).

    Small grasps take a loop on Python floats, larger ones one vectorized pass: the same products and differences,
    so the same W to the last bit (tests/solver/test_request_path.py compares them)."""
    n = structure.n
    if 0 < n <= LOOP_MAX_COMPONENTS:
        return _grasp_matrix_loop(origin, positions, frames, structure.components)
    W = np.empty((6, n))
    if n == 0:
        return W
    contact = structure.component_contact
    axes = frames[contact, structure.component_axis]  # (n, 3): the unit direction of each component
    W[:3] = axes.T
    W[3:] = cross3(positions[contact] - origin, axes).T  # (p - o) x d
    if structure.has_moments:
        moments = structure.moment_columns
        W[:3, moments] = 0.0
        W[3:, moments] = axes[moments].T
    return W


def _grasp_matrix_loop(origin: np.ndarray, positions: np.ndarray, frames: np.ndarray,
                       components: tuple[tuple[int, int, bool], ...]) -> np.ndarray:
    """grasp_matrix, column by column on Python floats: [d; (p - o) x d] for a force, [0; e] for a moment."""
    o0, o1, o2 = np.asarray(origin, dtype=float).tolist()
    offsets = [(p0 - o0, p1 - o1, p2 - o2) for p0, p1, p2 in np.asarray(positions, dtype=float).tolist()]
    axes = np.asarray(frames, dtype=float).tolist()
    columns = []
    for contact, axis, moment in components:
        d0, d1, d2 = axes[contact][axis]
        if moment:
            columns.append((0.0, 0.0, 0.0, d0, d1, d2))
        else:
            r0, r1, r2 = offsets[contact]
            columns.append((d0, d1, d2, r1 * d2 - r2 * d1, r2 * d0 - r0 * d2, r0 * d1 - r1 * d0))
    return np.array(list(zip(*columns)), dtype=float)  # (6, n), rows contiguous as the vectorized build's

"""The grasp matrix W (6, n): contact-force components -> resultant wrench on the object.

Column for a force component along unit d at contact point p: [d; (p - o) x d]; for a moment about
unit e: [0; e]; o is the object origin. Units: force columns [-; m], moment columns [-; -], so
``W @ f`` is [N; N·m] when f holds [N] and [N·m] components.

Every component is described by the grasp's structure (contact index, frame axis 0 = n / 1 = t1 / 2 = t2,
is-moment; solver.structure), so W for all contacts is built in one pass.
"""

from __future__ import annotations

import numpy as np

from . import _grasp_kernels
from .structure import ContactStructure


def grasp_matrix(origin: np.ndarray, positions: np.ndarray, frames: np.ndarray, structure: ContactStructure) -> np.ndarray:
    """W: (6, n) for contacts at ``positions`` (k, 3) [m] with ``frames`` (k, 3, 3) whose rows are n, t1, t2, laid out
    by ``structure`` (which component is which frame axis of which contact, and which are moments).

    Written column by column by the compiled loop (solver._grasp_kernels) that also writes a stack's
    (solver.grasp_stack), so the same W to the last bit."""
    W = np.empty((6, structure.n))
    _grasp_kernels.grasp_matrix(np.ascontiguousarray(origin, dtype=float),
                                np.ascontiguousarray(positions, dtype=float).reshape(-1, 3),
                                np.ascontiguousarray(frames, dtype=float).reshape(-1, 3, 3),
                                structure.component_contact, structure.component_axis,
                                structure.moment_mask.view(np.uint8), W)
    return W

"""The grasp matrix W (6, n): contact-force components -> resultant wrench on the object.

Column for a force component along unit d at contact point p: [d; (p - o) x d]; for a moment about
unit e: [0; e]; o is the object origin. Units: force columns [-; m], moment columns [-; -], so
``W @ f`` is [N; N·m] when f holds [N] and [N·m] components.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .contacts import Contact, cross3


def contact_wrench_basis(contact: Contact, origin: np.ndarray) -> np.ndarray:
    """G_i: (6, size) block of W for one contact, wrenches about ``origin`` (3,) [m]."""
    forces, moments = contact.component_axes()
    lever = contact.position - origin
    block = np.zeros((6, contact.size))
    k = forces.shape[0]
    block[:3, :k] = forces.T
    block[3:, :k] = cross3(lever, forces).T
    block[3:, k:] = moments.T
    return block


def grasp_matrix(contacts: Sequence[Contact], origin: np.ndarray) -> np.ndarray:
    """W: (6, n) with the contacts' blocks side by side in request order."""
    if not contacts:
        return np.zeros((6, 0))
    return np.hstack([contact_wrench_basis(c, origin) for c in contacts])

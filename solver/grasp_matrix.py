"""The grasp matrix W (6, n): contact-force components -> resultant wrench on the object.

Column for a force component along unit d at contact point p: [d; (p - o) x d]; for a moment about
unit e: [0; e]; o is the object origin. Units: force columns [-; m], moment columns [-; -], so
``W @ f`` is [N; N·m] when f holds [N] and [N·m] components.

Every component is described by a template (contact index, frame axis 0 = n / 1 = t1 / 2 = t2, is-moment),
so W for all contacts is built in one vectorized pass.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .contacts import ContactModel, cross3

# (frame axis, is_moment) of each component of each model, normal first
COMPONENT_TEMPLATES: dict[ContactModel, tuple[tuple[int, bool], ...]] = {
    ContactModel.POINT_FRICTIONLESS: ((0, False),),
    ContactModel.POINT_FRICTION: ((0, False), (1, False), (2, False)),
    ContactModel.SOFT_FINGER: ((0, False), (1, False), (2, False), (0, True)),
    ContactModel.LINE: ((0, False), (1, False), (2, False), (0, True), (2, True)),
    ContactModel.PLANE: ((0, False), (1, False), (2, False), (0, True), (1, True), (2, True)),
}


def component_layout(models: Sequence[ContactModel]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(contact index, frame axis, is_moment), each (n,), for the components of contacts of ``models``."""
    contact, axis, moment = [], [], []
    for index, model in enumerate(models):
        for frame_axis, is_moment in COMPONENT_TEMPLATES[model]:
            contact.append(index)
            axis.append(frame_axis)
            moment.append(is_moment)
    return np.array(contact, dtype=int), np.array(axis, dtype=int), np.array(moment, dtype=bool)


def grasp_matrix(origin: np.ndarray, positions: np.ndarray, frames: np.ndarray,
                 layout: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """W: (6, n) for contacts at ``positions`` (k, 3) [m] with ``frames`` (k, 3, 3) whose rows are n, t1, t2;
    ``layout`` is :func:`component_layout` of the contacts' models."""
    contact, axis, moment = layout
    n = contact.size
    W = np.zeros((6, n))
    if n == 0:
        return W
    axes = frames[contact, axis]  # (n, 3): the unit direction of each component
    force = ~moment
    W[:3, force] = axes[force].T
    W[3:, force] = cross3(positions[contact[force]] - origin, axes[force]).T
    W[3:, moment] = axes[moment].T
    return W

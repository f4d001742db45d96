"""Primitive contact forces and wrenches: the edges of the friction sets at unit normal force.

Per contact, in its components (normal first, contact frame), k = cone_edges, edge j at angle th_j = 2 pi j / k from
t1 towards t2 (so the k edges are among the 2k ones):

    point_frictionless  (1)
    point_friction      (1, mu cos th_j, mu sin th_j)
    soft_finger         (1, mu cos th_j, mu sin th_j, 0) and (1, 0, 0, +-gamma)
    soft_rolling        (1, mu cos th_j, mu sin th_j, 0, 0, 0), (1, 0, 0, +-gamma, 0, 0), (1, 0, 0, 0, +-rho, 0),
                        (1, 0, 0, 0, 0, +-rho)
    line, plane         L_e (1, mu cos th_j, mu sin th_j) for each end point / corner e (L_e its block of the lifting)

Every primitive lies in the exact friction set (on its boundary), so the hull of the primitive wrenches is inside
the wrench set the exact cones allow at unit normal forces (an inner approximation).
The primitive wrench of a primitive force g of contact c is W_c g with moment rows divided by rho (torque_scale).
"""

from __future__ import annotations

import numpy as np

from ..contacts import ConeKind, ContactModel


def ring(mu: float, edges: int) -> np.ndarray:
    """(edges, 3) hard-finger edges (1, mu cos th_j, mu sin th_j), th_j = 2 pi j / edges."""
    theta = 2.0 * np.pi * np.arange(edges) / edges
    return np.column_stack((np.ones(edges), mu * np.cos(theta), mu * np.sin(theta)))


def contact_primitives(contact_slice, edges: int) -> np.ndarray:
    """(size, count) primitive forces of one contact, in its components."""
    fs = contact_slice.friction
    model = contact_slice.model
    if model is ContactModel.POINT_FRICTIONLESS:
        return np.ones((1, 1))
    cone = fs.cones[0]
    if model is ContactModel.POINT_FRICTION:
        return ring(cone.mu, edges).T
    if model is ContactModel.SOFT_FINGER:
        hard = np.hstack((ring(cone.mu, edges), np.zeros((edges, 1))))
        torsion = np.array([[1.0, 0.0, 0.0, cone.gamma], [1.0, 0.0, 0.0, -cone.gamma]])
        return np.vstack((hard, torsion)).T
    if model is ContactModel.SOFT_ROLLING:
        hard = np.hstack((ring(cone.mu, edges), np.zeros((edges, 3))))
        poles = np.zeros((6, 6))
        poles[:, 0] = 1.0
        for axis, length in ((3, cone.gamma), (4, cone.rho), (5, cone.rho)):
            poles[2 * (axis - 3), axis], poles[2 * (axis - 3) + 1, axis] = length, -length
        return np.vstack((hard, poles)).T
    blocks, offset = [], 0  # line and plane: the hard-finger edges of every corner, through the lifting
    for corner in fs.cones:
        assert corner.kind is ConeKind.HARD
        blocks.append(fs.lifting[:, offset:offset + 3] @ ring(corner.mu, edges).T)
        offset += 3
    return np.hstack(blocks)


def primitive_wrenches(grasp, torque_scale: float, edges: int) -> np.ndarray:
    """(6, N) primitive wrenches [N; N·m / rho] of every contact of ``grasp``."""
    columns = []
    for s in grasp.contact_slices:
        columns.append(grasp.W[:, s.start:s.stop] @ contact_primitives(s, edges))
    G = np.hstack(columns)
    G[3:] /= torque_scale
    return G

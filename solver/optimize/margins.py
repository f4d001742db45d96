"""Friction margins [N]: how far each contact force is from the boundary of its friction set.

Every elementary cone is read in the coordinates z = (gn, g1, g2[, (mu/gamma) gm]) where it is the round cone
||z[1:]|| <= mu z0 (the soft finger's torsion counts as the equivalent tangential force (mu/gamma) mn):

    frictionless:        margin = fn
    hard / soft finger:  margin = (mu z0 - ||z[1:]||) / sqrt(1 + mu^2)   (Euclidean distance to the cone's surface)
    line / plane:        margin = max over liftings f_i = L g of the smallest corner margin
                         (a four- or thirteen-variable SOCP, solved with Clarabel)

Positive inside, zero on the boundary, negative outside (then minus the violation).
"""

from __future__ import annotations

import numpy as np

from ..grasp import ContactSlice
from .csc import dense_to_csc
from .standard_form import ConicForm


def friction_margins(grasp, f: np.ndarray, time_limit: float = 1.0) -> np.ndarray:
    """Margins [N] of every contact of ``grasp`` for contact forces ``f`` (n,), vectorized over point contacts."""
    layout = grasp.friction
    margins = np.empty(len(grasp.contact_slices))
    if layout.soc_rows.size:
        x = layout.soc_scale * f[layout.soc_rows]
        squares = x * x
        squares[layout.soc_starts] = 0.0
        tangential = np.sqrt(np.add.reduceat(squares, layout.soc_starts))
        margins[layout.soc_contacts] = (x[layout.soc_starts] - tangential) / layout.soc_margin_scale
    if layout.frictionless_rows.size:
        margins[layout.frictionless_contacts] = f[layout.frictionless_rows]
    for index in layout.lifted:
        s = grasp.contact_slices[index]
        margins[index] = _lifted_margin(s, f[s.start:s.stop], time_limit)
    return margins


def _lifted_margin(contact: ContactSlice, f_i: np.ndarray, time_limit: float) -> float:
    """max t s.t. L g = f_i, (mu gn_k - c t, g1_k, g2_k) in SOC for every corner k.  x = [g, t]."""
    from .clarabel_ import solve_conic  # imported here: clarabel_ builds on this module's neighbours

    fs = contact.friction
    k = fs.lifted_dim
    nx = k + 1
    A_rows, b_rows, cones = [np.hstack((fs.lifting, np.zeros((contact.size, 1))))], [f_i], [("zero", contact.size)]
    offset = 0
    for cone in fs.cones:
        block = np.zeros((cone.dim, nx))
        block[:, offset:offset + cone.dim] = -np.diag(cone.soc_scale())
        block[0, k] = cone.margin_scale()
        A_rows.append(block)
        b_rows.append(np.zeros(cone.dim))
        cones.append(("soc", cone.dim))
        offset += cone.dim
    q = np.zeros(nx)
    q[k] = -1.0
    form = ConicForm(P=dense_to_csc(np.zeros((nx, nx))), P_dense=np.zeros((nx, nx)), q=q, A=dense_to_csc(np.vstack(A_rows)),
                     b=np.concatenate(b_rows), cones=cones, force_map=np.zeros((0, nx)), force_offset=np.zeros(0),
                     formulation="margin", build_time=0.0)
    kind, x, _, _, message = solve_conic(form, time_limit)
    if kind != "solved":
        return float("-inf")  # a line/plane force whose margin cannot be certified counts as outside
    return float(x[k])

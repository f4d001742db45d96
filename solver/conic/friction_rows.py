"""Rows that keep contact forces in their friction sets, shared by the force optimization and the quality measures.

For f = F x + f0 (n,): every contact's components in its friction set, stated in the coordinates z = (gn, g1, g2[,
(mu/gamma) gm]) of each elementary cone: SOC (mu z0 - c t, z1, z2[, z3]) with c = sqrt(1 + mu^2) so that t is the
friction margin [N] (t = 0 without max_margin); frictionless: z0 - t >= 0. Lifted (line, plane) contacts add the
equality L_i g_i = f_i on their corner forces g.

Pyramids: each round cone replaced by an inscribed polyhedral cone, so every feasible point is also inside the exact
cone. Hard finger: the k-edge pyramid, facets a_j . z <= 0 with a_j = (-mu cos(pi/k), cos th_j, sin th_j),
th_j = (2j + 1) pi / k. Soft finger: the inscribed bipyramid with poles on the torsion axis, facets
a_j± = (-mu cos(pi/k), cos th_j, sin th_j, ±cos(pi/k)). soft_rolling: the free sum of that k-gon and the octahedron
of its three moment axes (all vertices on the round cone), facets (-mu cos(pi/k), cos th_j, sin th_j, ±c, ±c, ±c),
c = cos(pi/k). With a margin each facet row reads a . z + ||a|| t <= 0.
"""

from __future__ import annotations

import numpy as np

from ..contacts import ConeKind
from .form import ConeRows


def pyramid_facets(cone, edges: int) -> np.ndarray:
    """Facet normals (rows) a of the polyhedral cone inscribed in ``cone``, in z coordinates: a . z <= 0."""
    theta = (2.0 * np.arange(edges) + 1.0) * np.pi / edges
    c = np.cos(np.pi / edges)
    ring = np.column_stack((np.full(edges, -cone.mu * c), np.cos(theta), np.sin(theta)))
    if cone.kind is ConeKind.HARD:
        return ring
    if cone.kind is ConeKind.ROLLING:  # the free sum of the k-gon and the octahedron of the three moment axes
        signs = np.array([[a, b, d] for a in (1.0, -1.0) for b in (1.0, -1.0) for d in (1.0, -1.0)]) * c
        return np.vstack([np.column_stack((ring, np.tile(sign, (edges, 1)))) for sign in signs])
    return np.vstack((np.column_stack((ring, np.full(edges, c))), np.column_stack((ring, np.full(edges, -c)))))


def _add_corner_cones(rows: ConeRows, layout, g0: int, margin_column: int | None, min_margin: float) -> None:
    """The round corner cones of the lifted contacts, one block: cone e keeps s_e * g_e in the standard SOC.

    The corner variables g are x[g0:g0 + r] in the order of the cones, so row i of the block is -s_i x[g0 + i]
    (b = 0). Written as -(s_i * selection) would write it, signed zeros included, so the form is the per-cone one
    bit for bit.
    """
    scale = layout.lifted_soc_scale
    count = scale.size
    A = np.full((count, rows.nx), -0.0)  # -(s * 0.0): every entry off the diagonal is a negative zero
    diagonal = np.arange(count)
    A[diagonal, g0 + diagonal] = -scale
    _add_round_cones(rows, A, np.zeros(count), layout.lifted_cone_starts, layout.lifted_margin_scale,
                     layout.lifted_cone_contacts, layout.lifted_cone_dims, margin_column, min_margin)


def _add_round_cones(rows: ConeRows, A: np.ndarray, b: np.ndarray, starts: np.ndarray, margin_scale: np.ndarray,
                     contacts: np.ndarray, dims: tuple[int, ...], margin_column: int | None, min_margin: float) -> None:
    """Consecutive second-order cones A x + s = b (rows scaled to the standard cone), cone e starting at row
    ``starts[e]``: its first row keeps the margin t (column ``margin_column``) or the minimum margin, c_e m0 off
    (c_e = ``margin_scale[e]``), and is labelled as contact ``contacts[e]``'s friction."""
    if margin_column is not None:
        A[starts, margin_column] += margin_scale
    elif min_margin > 0.0:
        b[starts] -= margin_scale * min_margin
    labels = coefs = None
    if rows.labelled:
        labels = [None] * b.size
        coefs = np.zeros(b.size)
        for start, contact, c in zip(starts, contacts, margin_scale):
            labels[start] = ("friction", int(contact))
            coefs[start] = c
    rows.add_socs(A, b, dims, labels, coefs)


def _add_one_row_cones(rows: ConeRows, G: np.ndarray, h: np.ndarray, contacts, margin_column: int | None,
                       min_margin: float) -> None:
    """One-row (frictionless) cones on g = G x + h, one row per contact in ``contacts``: g - t >= 0, or g >= m0."""
    A = -G
    if margin_column is not None:
        A[:, margin_column] += 1.0
    rows.add("nonneg", A, h - (0.0 if margin_column is not None else min_margin),
             [("friction", int(i)) for i in contacts], np.ones(len(h)))


def _add_pyramid(rows: ConeRows, cone, G: np.ndarray, h: np.ndarray, contact: int, margin_column: int | None,
                 min_margin: float, edges: int) -> None:
    """The inscribed pyramid of round ``cone`` on its variables g = G x + h: a Z (G x + h) + ||a|| t <= 0 per facet a
    (Z the cone's scaling in g's coordinates), or ||a|| m0 off each facet without a margin variable."""
    z_scale = cone.soc_scale() / np.r_[cone.mu, np.ones(cone.dim - 1)]
    facets = pyramid_facets(cone, edges) * z_scale[None, :]  # a_j Z: acts on g
    A = facets @ G  # -> (a Z G) x + ||a|| t <= -a Z h
    norms = np.linalg.norm(facets / z_scale[None, :], axis=1)
    if margin_column is not None:
        A[:, margin_column] += norms
    rows.add("nonneg", A, -(facets @ h) - (0.0 if margin_column is not None else min_margin * norms),
             [("friction", contact)] * len(norms), norms)


def add_friction_rows(rows: ConeRows, grasp, F: np.ndarray, f_offset: np.ndarray, g0: int, *,
                      margin_column: int | None = None, min_margin: float = 0.0,
                      pyramid_edges: int | None = None) -> int:
    """Rows keeping f = F x + f_offset (n,) in every contact's friction set; returns the end of the lifted variables.

    Line and plane contacts use lifted corner forces g (x[g0:...]) with L g = f_c. ``margin_column``: the variable t
    of the max_margin objective (each cone keeps margin t); otherwise each cone keeps ``min_margin`` [N] (c m0 off
    the first row of a round cone, ||a|| m0 off a pyramid facet). ``pyramid_edges`` selects inscribed pyramids.
    """
    nx = rows.nx
    slices = grasp.contact_slices
    t0, m0 = margin_column, min_margin
    layout = grasp.friction
    # cones stated as inscribed pyramids (pyramid_edges): g_e = G x + h, contact index; round cones are rows below
    pyramid_sources: list[tuple[object, np.ndarray, np.ndarray, int]] = []
    g = g0
    for index in layout.lifted:
        s = slices[index]
        fs = s.friction
        Fi, hi = F[s.start:s.stop], f_offset[s.start:s.stop]
        k = fs.lifted_dim
        sel = np.zeros((k, nx))
        sel[:, g:g + k] = np.eye(k)
        rows.add("zero", fs.lifting @ sel - Fi, hi)  # L g - f = 0  ->  (L G - F) x + s = f_offset
        if pyramid_edges is not None:
            offset = 0
            for cone in fs.cones:
                pyramid_sources.append((cone, sel[offset:offset + cone.dim], np.zeros(cone.dim), index))
                offset += cone.dim
        g += k
    if layout.frictionless_rows.size:
        _add_one_row_cones(rows, F[layout.frictionless_rows], f_offset[layout.frictionless_rows],
                           layout.frictionless_contacts, t0, m0)
    if layout.soc_rows.size:
        if pyramid_edges is None:
            _add_round_cones(rows, -(layout.soc_scale[:, None] * F[layout.soc_rows]),
                             layout.soc_scale * f_offset[layout.soc_rows], layout.soc_starts, layout.soc_margin_scale,
                             layout.soc_contacts, layout.soc_dims, t0, m0)
        else:
            for index in layout.soc_contacts:
                s = slices[index]
                pyramid_sources.append((s.friction.cones[0], F[s.start:s.stop], f_offset[s.start:s.stop], int(index)))
    if layout.lifted and pyramid_edges is None:
        _add_corner_cones(rows, layout, g0, t0, m0)
    for cone, G, h, contact in pyramid_sources:
        _add_pyramid(rows, cone, G, h, contact, t0, m0, pyramid_edges)

    return g


def add_cone_rows(rows: ConeRows, grasp, G: np.ndarray, g_offset: np.ndarray, *, margin_column: int | None = None,
                  min_margin: float = 0.0, pyramid_edges: int | None = None) -> None:
    """Rows keeping g = G x + g_offset in every elementary cone, g the cone variables of all contacts in order
    (f_c = L_c g_c: for a point or soft contact g_c is f_c itself, for a line or plane its corner forces). The same
    rows as :func:`add_friction_rows` gives its cones, without the lifting equalities: the caller has eliminated them.

    Exact cones are stated as two blocks, the one-row cones and the second-order ones, from the structure's index
    arrays (``FrictionLayout.g_*``): the rows cone by cone would be the same, bit for bit, in the same order."""
    if pyramid_edges is not None:
        _add_cone_pyramids(rows, grasp, G, g_offset, margin_column, min_margin, pyramid_edges)
        return
    layout = grasp.friction
    if layout.g_nonneg_rows.size:
        _add_one_row_cones(rows, G[layout.g_nonneg_rows], g_offset[layout.g_nonneg_rows], layout.g_nonneg_contacts,
                           margin_column, min_margin)
    if layout.g_soc_rows.size:
        _add_round_cones(rows, -(layout.g_soc_scale[:, None] * G[layout.g_soc_rows]),
                         layout.g_soc_scale * g_offset[layout.g_soc_rows], layout.g_soc_starts,
                         layout.g_soc_margin_scale, layout.g_soc_contacts, layout.g_soc_dims, margin_column, min_margin)


def _add_cone_pyramids(rows: ConeRows, grasp, G: np.ndarray, g_offset: np.ndarray, margin_column: int | None,
                       min_margin: float, pyramid_edges: int) -> None:
    """add_cone_rows with every round cone replaced by its inscribed pyramid (one-row cones as they are)."""
    offset = 0
    for index, s in enumerate(grasp.contact_slices):
        for cone in s.friction.cones:
            Gc, hc = G[offset:offset + cone.dim], g_offset[offset:offset + cone.dim]
            offset += cone.dim
            if cone.kind is ConeKind.NONNEGATIVE:
                _add_one_row_cones(rows, Gc, hc, (index,), margin_column, min_margin)
            else:
                _add_pyramid(rows, cone, Gc, hc, index, margin_column, min_margin, pyramid_edges)

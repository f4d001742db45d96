"""Friction margins [N]: how far each contact force is from the boundary of its friction set.

Every elementary cone is read in the coordinates z = (gn, g1, g2[, (mu/gamma) gm]) where it is the round cone
||z[1:]|| <= mu z0 (the soft finger's torsion counts as the equivalent tangential force (mu/gamma) mn):

    frictionless:        margin = fn
    hard / soft finger:  margin = (mu z0 - ||z[1:]||) / sqrt(1 + mu^2)   (Euclidean distance to the cone's surface)
    line / plane:        margin = max over liftings f_i = L g of the smallest corner margin
                         (line: closed form, see line_margin; plane: a thirteen-variable SOCP with Clarabel)

Positive inside, zero on the boundary, negative outside (then minus the violation).
"""

from __future__ import annotations

import numpy as np

from ..contacts import ContactModel
from ..structure import ContactSlice
from ..conic import ConicForm, solve_conic
from ..conic.csc import dense_to_csc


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
    lines = _line_contacts(grasp)
    if lines:
        margins[lines] = _line_contact_margins([grasp], f[None], lines)[0]
    for index in layout.lifted:
        if index not in lines:
            s = grasp.contact_slices[index]
            margins[index] = _lifted_margin(s, f[s.start:s.stop], time_limit)
    return margins


def friction_margins_many(grasps: list, forces: np.ndarray, time_limits: list[float]) -> np.ndarray:
    """friction_margins of forces[i] (b, n) for grasps of one structure, (b, contacts): point contacts in one pass
    over the stack (the same elementwise operations, each cone's tangential norm by one 1-D reduceat, as alone), line
    and plane contacts grasp by grasp (plane contacts within each one's ``time_limits``)."""
    layout = grasps[0].friction
    count = len(grasps)
    margins = np.empty((count, len(grasps[0].contact_slices)))
    if layout.soc_rows.size:
        x = layout.soc_scale * forces[:, layout.soc_rows]
        squares = x * x
        squares[:, layout.soc_starts] = 0.0
        width = x.shape[1]
        starts = (layout.soc_starts[None, :] + width * np.arange(count)[:, None]).ravel()
        tangential = np.sqrt(np.add.reduceat(squares.ravel(), starts)).reshape(count, layout.soc_starts.size)
        margins[:, layout.soc_contacts] = (x[:, layout.soc_starts] - tangential) / layout.soc_margin_scale
    if layout.frictionless_rows.size:
        margins[:, layout.frictionless_contacts] = forces[:, layout.frictionless_rows]
    lines = _line_contacts(grasps[0])
    if lines:
        margins[:, lines] = _line_contact_margins(grasps, forces, lines)
    for index in layout.lifted:
        if index in lines:
            continue
        for b, grasp in enumerate(grasps):
            s = grasp.contact_slices[index]
            margins[b, index] = _lifted_margin(s, forces[b, s.start:s.stop], time_limits[b])
    return margins


def _line_contacts(grasp) -> list[int]:
    """The contact indices of a grasp's line contacts (among its lifted ones)."""
    return [index for index in grasp.friction.lifted if grasp.contact_slices[index].model is ContactModel.LINE]


def _line_contact_margins(grasps: list, forces: np.ndarray, lines: list[int]) -> np.ndarray:
    """line_margins (b, len(lines)) of the line contacts ``lines`` of grasps of one structure under forces (b, n), all
    in one pass: a grasp alone is a stack of one, and each margin the same elementwise operations either way."""
    slices = [[grasp.contact_slices[index] for index in lines] for grasp in grasps]
    rows = np.array([forces[b, s.start:s.stop] for b, own in enumerate(slices) for s in own])
    mus = np.array([s.friction.cones[0].mu for own in slices for s in own])
    halves = np.array([_half_length(s) for own in slices for s in own])
    return line_margins(rows, mus, halves).reshape(len(grasps), len(lines))


def _half_length(contact: ContactSlice) -> float:
    """L/2 of a line contact, read back from its lifting (row mn of the first end point is +L/2)."""
    return float(contact.friction.lifting[3, 2])


def line_margin(f_i: np.ndarray, mu: float, half_length: float) -> float:
    """line_margins of one line contact force f_i (5,)."""
    return float(line_margins(np.asarray(f_i, dtype=float)[None], np.array([mu]), np.array([half_length]))[0])


def line_margins(F: np.ndarray, mu: np.ndarray, half_length: np.ndarray) -> np.ndarray:
    """Best-lifting margins [N] (k,) of k line contact forces F (k, 5) = (fn, ft1, ft2, mn, mb) [N, N·m], with their
    friction coefficients mu (k,) and half lengths (k,) [m], exactly, without a solver, elementwise over the k.

    End points p +- s t1 (s = L/2) carry (gn±, g1±, g2±) with gn± = (fn -+ mb/s)/2, g2± = (ft2 ± mn/s)/2 fixed
    by f_i and g1± = ft1/2 ± d free. m±(d) = (mu gn± - ||(g1±, g2±)||)/sqrt(1 + mu^2) is concave with its
    peak at d = -+ft1/2; g(d) = min(m+, m-) is maximal at a peak or where m+ = m-. Squaring that equation twice
    gives a quadratic in d, so the maximum is the best g over the two peaks and the quadratic's real roots
    (spurious roots only give lower values of g); a candidate that does not exist is NaN, which the maximum skips.
    """
    fn, ft1, ft2, mn, mb = (F[:, j] for j in range(5))
    s = half_length
    gp, gm = 0.5 * (fn - mb / s), 0.5 * (fn + mb / s)
    bp, bm = 0.5 * (ft2 + mn / s), 0.5 * (ft2 - mn / s)
    h = 0.5 * ft1
    c = np.sqrt(1.0 + mu * mu)
    # sqrt((h+d)^2 + B1) - sqrt((h-d)^2 + B2) = K  ->  (16h^2 - 4K^2) d^2 + 8h(C + K^2) d + C^2 - 4K^2(h^2 + B2) = 0
    B1, B2, K = bp * bp, bm * bm, mu * (gp - gm)
    C = B1 - B2 - K * K
    qa, qb, qc = 16.0 * h * h - 4.0 * K * K, 8.0 * h * (C + K * K), C * C - 4.0 * K * K * (h * h + B2)
    scale = np.maximum(np.maximum(np.abs(qa), np.abs(qb)), np.maximum(np.abs(qc), 1e-300))
    quadratic = np.abs(qa) > 1e-14 * scale
    linear = ~quadratic & (np.abs(qb) > 1e-14 * scale)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        disc = qb * qb - 4.0 * qa * qc
        real = quadratic & (disc >= 0.0)
        root = np.sqrt(np.where(real, disc, 0.0))
        candidates = [-h, h, np.where(real, (-qb + root) / (2.0 * qa), np.nan),
                      np.where(real, (-qb - root) / (2.0 * qa), np.nan), np.where(linear, -qc / qb, np.nan)]
        lo, hi = np.minimum(-h, h), np.maximum(-h, h)
        best = np.full(F.shape[0], np.nan)
        for d in candidates:
            d = np.minimum(np.maximum(d, lo), hi)
            plus = (mu * gp - np.hypot(h + d, bp)) / c
            minus = (mu * gm - np.hypot(h - d, bm)) / c
            best = np.fmax(best, np.minimum(plus, minus))
    return best


def _lifted_margin(contact: ContactSlice, f_i: np.ndarray, time_limit: float) -> float:
    """max t s.t. L g = f_i, (mu gn_k - c t, g1_k, g2_k) in SOC for every corner k.  x = [g, t]."""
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
    answer = solve_conic(form, time_limit)
    kind, x, message = answer.kind, answer.x, answer.message
    if kind != "solved":
        return float("-inf")  # a line/plane force whose margin cannot be certified counts as outside
    return float(x[k])

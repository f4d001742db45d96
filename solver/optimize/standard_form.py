"""Conic standard form of a :class:`ForceProblem`: minimize ½ x^T P x + q^T x s.t. A x + s = b, s in K.

K is a product of zero cones (equalities), nonnegative orthants and second-order cones
{s0 >= ||s[1:]||}, in that order of rows, as Clarabel expects.

Two formulations of the same problem:

- **reduced**: x = [y (h1), g (lifted line/plane corner forces), t (max_margin only)], f = fixed + B y.
  Fewest variables; dense in y, so best for small grasps.
- **full**: x = [f (n), g, t] with the equalities U_r^T D_w W f = -U_r^T D_w w (rank W independent rows) and
  B~_h2^T D_f f = B~_h2^T D_f fh2_nom (hold fh2); min_torque's P = 2 J J^T is block-sparse (J is block-diagonal
  by finger). Every cone acts on a few variables, so the KKT system stays sparse and the cost grows about
  linearly with the number of contacts.

Cones per contact, in the coordinates z = (gn, g1, g2[, (mu/gamma) gm]) of each elementary cone:
SOC (mu z0 - c t, z1, z2[, z3]) with c = sqrt(1 + mu^2) so that t is the friction margin [N] (t = 0 without
max_margin); frictionless: z0 - t >= 0. Lifted contacts add the equality L_i g_i = f_i.

Pyramid option: each round cone is replaced by an inscribed polyhedral cone, so every feasible point of the
QP is also inside the exact cone. Hard finger: the k-edge pyramid, facets a_j . z <= 0 with
a_j = (-mu cos(pi/k), cos th_j, sin th_j), th_j = (2j + 1) pi / k (apothem mu cos(pi/k) of the inscribed k-gon).
Soft finger (a 4-D round cone): the inscribed bipyramid over that k-gon with poles on the torsion axis, facets
a_j± = (-mu cos(pi/k), cos th_j, sin th_j, ±cos(pi/k)). With max_margin each facet row reads
a . z + ||a|| t <= 0: t is then at most the distance to the pyramid, hence at most the exact margin.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..contacts import ConeKind
from .csc import CscArrays, dense_pattern_csc, dense_to_csc
from .problem import ForceProblem, Objective

#: Grasps with at most this many force components use the reduced formulation under "auto".
REDUCED_MAX_COMPONENTS = 21  # measured crossover: n = 21 reduced 0.38 ms vs full 0.41; n = 24 0.50 vs 0.46


@dataclass
class ConicForm:
    P: CscArrays  # upper triangle
    P_dense: np.ndarray  # full symmetric P, for QP backends
    q: np.ndarray
    A: CscArrays
    b: np.ndarray
    cones: list[tuple[str, int]]  # ("zero" | "nonneg" | "soc", dim) in row order
    force_map: np.ndarray  # F: f = F x + force_offset
    force_offset: np.ndarray
    formulation: str
    build_time: float
    well_scaled: bool = False  # every entry of order one by construction: the solver may skip equilibration
    variable_scale: float = 1.0  # F_ref [N]: the form's variables are the problem's divided by it
    row_labels: list | None = None  # (kind, index) or None per row, when built ``labelled``
    relax_coef: np.ndarray | None = None  # slack added per unit relaxation of the row's constraint
    A_dense: np.ndarray | None = None  # A itself when the form is small and dense (reduced): cheaper products

    @property
    def structure_key(self) -> tuple | None:
        """Key of the sparsity structure when it depends on shapes only (reduced form), else None."""
        if self.formulation != "reduced":
            return None
        return (self.A.shape, self.P.shape, tuple(self.cones))


def plain_form(q: np.ndarray, A: np.ndarray, b: np.ndarray, cones: list[tuple[str, int]], *, formulation: str,
               P: np.ndarray | None = None) -> ConicForm:
    """A ConicForm for a program that is not a force problem (margins, diagnosis, quality measures)."""
    nx = q.size
    P = np.zeros((nx, nx)) if P is None else P
    return ConicForm(P=dense_to_csc(P, upper_triangle=True), P_dense=P, q=q, A=dense_to_csc(A), b=b, cones=cones,
                     force_map=np.zeros((0, nx)), force_offset=np.zeros(0), formulation=formulation, build_time=0.0)


#: Bounds of the objective divisor (see objective_scale).
OBJECTIVE_SCALE_RANGE = (1e-12, 1e12)


def sizing_force(problem: ForceProblem, *, with_cap: bool = True) -> float:
    """[N] The largest of the load's force, its moment over the lever arm L, the minimum normal force and (with_cap)
    the maximum normal force; 0 when all are."""
    L = problem.analysis.grasp.length_scale
    w = problem.wrench
    options = problem.options
    force, moment = w[:3], w[3:]
    candidates = [math.sqrt(float(force @ force)), math.sqrt(float(moment @ moment)) / L, options.min_normal_force]
    if with_cap and options.max_normal_force is not None:
        candidates.append(options.max_normal_force)
    return max(candidates)


#: A maximum normal force above this multiple of the force that sizes a min-force or min-torque optimum (the load, the
#: minimum normal force) is loose: optimize() leaves it out of its first solve and checks it on the answer.
LOOSE_CAP_RATIO = 1e3


def cap_is_loose(problem: ForceProblem, sizing: float) -> bool:
    """True when ``problem`` has a maximum normal force above LOOSE_CAP_RATIO x ``sizing`` (sizing_force without the
    cap) and a min objective: max_margin's margin grows to its cap, which therefore always sizes it."""
    cap = problem.options.max_normal_force
    return cap is not None and problem.options.objective is not Objective.MAX_MARGIN and cap > LOOSE_CAP_RATIO * sizing


def force_reference(problem: ForceProblem) -> float:
    """F_ref [N], the force the conic form's variables are divided by: the force that sizes the optimum, so that forces
    and objective are of order one and Clarabel's tolerances are relative to the answer.

    That is the load (its moment over the lever arm L) and the minimum normal force; the maximum normal force only
    for max_margin (the margin grows to it), when nothing else sizes the problem, or when it is loose
    (LOOSE_CAP_RATIO; such a cap is only solved with when the answer without it exceeded it, so it binds). A cap of
    100x the load taken as F_ref left min-force optima 1e-4 above the true one with a passing certificate (its
    objective was 1e-4 in the form's units, its gap an absolute 1e-8). 1 N when nothing sizes the problem.
    """
    reference = sizing_force(problem, with_cap=False)
    cap = problem.options.max_normal_force
    if cap is not None and (problem.options.objective is Objective.MAX_MARGIN or cap_is_loose(problem, reference)):
        reference = max(reference, cap)  # (nothing else sizing the problem makes any cap loose)
    return reference if reference > 0.0 else 1.0


def objective_scale(problem: ForceProblem, F_ref: float | None = None) -> float:
    """Divisor that makes the quadratic objective of order one: (F_ref l)^2 for torques, F_ref^2 for forces, with l
    the RMS lever of the inputs (L for revolute ones, 1 for prismatic ones, whose "torques" are forces).

    Interior-point tolerances are absolute as well as relative; ||tau||^2 in [N²·m²] is ~1e-4 for a typical
    grasp and ~0 for an unloaded one, where unscaled tolerances would leave forces of ~1e-4 N at the apex.
    """
    F_ref = force_reference(problem) if F_ref is None else F_ref
    if problem.options.objective is Objective.MIN_TORQUE:
        grasp = problem.analysis.grasp
        lever = np.where(grasp.actuated_prismatic, 1.0, grasp.length_scale) if grasp.z else np.ones(1)
        squares = lever * lever
        scale = F_ref * F_ref * (float(np.add.reduce(squares, axis=None)) / squares.size)  # the mean, bit for bit
    else:
        scale = F_ref ** 2
    # only conditioning depends on it: keep it a normal float whatever the (valid but extreme) bounds
    return min(max(scale, OBJECTIVE_SCALE_RANGE[0]), OBJECTIVE_SCALE_RANGE[1])


def choose_formulation(problem: ForceProblem) -> str:
    requested = problem.options.formulation
    if requested in ("reduced", "full"):
        return requested
    return "reduced" if problem.n <= REDUCED_MAX_COMPONENTS else "full"


def other_formulation(formulation: str) -> str:
    """The formulation a retry takes: full after reduced, else reduced (a ``pyramid-`` prefix is read past)."""
    return "full" if formulation.removeprefix("pyramid-") == "reduced" else "reduced"


class ConeRows:
    """Accumulates rows of A and b grouped by cone kind.

    With ``labelled``, every row may carry a label (kind, index) naming the constraint it belongs to (friction of
    contact i, a normal-force bound of contact i, the torque limit of input j) and a coefficient c: relaxing the
    constraint by v >= 0 [N, or N·m for torques] adds c v to the row's slack. Diagnosis uses these (diagnose.py).
    """

    def __init__(self, nx: int, labelled: bool = False) -> None:
        self.nx = nx
        self.labelled = labelled
        self.blocks: dict[str, list[tuple]] = {"zero": [], "nonneg": []}
        self.socs: list[tuple] = []

    def add(self, kind: str, A: np.ndarray, b: np.ndarray, labels=None, coefs=None) -> None:
        """Rows A (k, nx) with right-hand side b (k,) of one cone kind; labels (k,) and coefs (k,) optional."""
        if not self.labelled:
            labels = coefs = None
        if kind == "soc":
            self.socs.append((A, b, (A.shape[0],), labels, coefs))
        else:
            self.blocks[kind].append((A, b, labels, coefs))

    def add_socs(self, A: np.ndarray, b: np.ndarray, dims: tuple[int, ...], labels=None, coefs=None) -> None:
        """Consecutive second-order cones of the given dims stacked in one block of rows."""
        if not self.labelled:
            labels = coefs = None
        self.socs.append((A, b, dims, labels, coefs))

    def assemble(self):
        """(A, b, cones, labels, coefs); labels and coefs are None unless ``labelled``."""
        As, bs, cones, labels, coefs = [], [], [], [], []

        def keep(k, block_labels, block_coefs):
            if self.labelled:
                labels.extend(block_labels if block_labels is not None else [None] * k)
                coefs.append(block_coefs if block_coefs is not None else np.zeros(k))

        for kind in ("zero", "nonneg"):
            if self.blocks[kind]:
                A = np.vstack([blk[0] for blk in self.blocks[kind]])
                As.append(A)
                bs.append(np.concatenate([blk[1] for blk in self.blocks[kind]]))
                cones.append((kind, A.shape[0]))
                for blk in self.blocks[kind]:
                    keep(blk[0].shape[0], blk[2], blk[3])
        for A, b, dims, block_labels, block_coefs in self.socs:
            As.append(A)
            bs.append(b)
            cones.extend(("soc", d) for d in dims)
            keep(A.shape[0], block_labels, block_coefs)
        row_labels = labels if self.labelled else None
        row_coefs = (np.concatenate(coefs) if coefs else np.zeros(0)) if self.labelled else None
        if not As:
            return np.zeros((0, self.nx)), np.zeros(0), [], row_labels, row_coefs
        if len(As) == 1:
            return As[0], bs[0], cones, row_labels, row_coefs
        return np.vstack(As), np.concatenate(bs), cones, row_labels, row_coefs


def pyramid_facets(cone, edges: int) -> np.ndarray:
    """Facet normals (rows) a of the polyhedral cone inscribed in ``cone``, in z coordinates: a . z <= 0."""
    theta = (2.0 * np.arange(edges) + 1.0) * np.pi / edges
    c = np.cos(np.pi / edges)
    ring = np.column_stack((np.full(edges, -cone.mu * c), np.cos(theta), np.sin(theta)))
    if cone.kind is ConeKind.HARD:
        return ring
    return np.vstack((np.column_stack((ring, np.full(edges, c))), np.column_stack((ring, np.full(edges, -c)))))


def _add_corner_cones(rows: "ConeRows", layout, g0: int, margin_column: int | None, min_margin: float) -> None:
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


def _add_round_cones(rows: "ConeRows", A: np.ndarray, b: np.ndarray, starts: np.ndarray, margin_scale: np.ndarray,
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


def add_friction_rows(rows: "ConeRows", grasp, F: np.ndarray, f_offset: np.ndarray, g0: int, *,
                      margin_column: int | None = None, min_margin: float = 0.0,
                      pyramid_edges: int | None = None) -> int:
    """Rows keeping f = F x + f_offset (n,) in every contact's friction set; returns the end of the lifted variables.

    Line and plane contacts use lifted corner forces g (x[g0:...]) with L g = f_c. ``margin_column``: the variable t
    of the max_margin objective (each cone keeps margin t); otherwise each cone keeps ``min_margin`` [N] (c m0 off
    the first row of a round cone, ||a|| m0 off a pyramid facet). ``pyramid_edges`` selects inscribed pyramids.
    """
    nx = rows.nx
    slices = grasp.contact_slices
    margin = margin_column is not None
    t0 = margin_column
    m0 = min_margin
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
        A = -F[layout.frictionless_rows]
        if margin:
            A[:, t0] += 1.0
        rows.add("nonneg", A, f_offset[layout.frictionless_rows] - (0.0 if margin else m0),
                 [("friction", int(i)) for i in layout.frictionless_contacts], np.ones(layout.frictionless_rows.size))
    if layout.soc_rows.size:
        if pyramid_edges is None:
            _add_round_cones(rows, -(layout.soc_scale[:, None] * F[layout.soc_rows]),
                             layout.soc_scale * f_offset[layout.soc_rows], layout.soc_starts, layout.soc_margin_scale,
                             layout.soc_contacts, layout.soc_dims, t0 if margin else None, m0)
        else:
            for index in layout.soc_contacts:
                s = slices[index]
                pyramid_sources.append((s.friction.cones[0], F[s.start:s.stop], f_offset[s.start:s.stop], int(index)))
    if layout.lifted and pyramid_edges is None:
        _add_corner_cones(rows, layout, g0, t0 if margin else None, m0)
    for cone, G, h, contact in pyramid_sources:
        z_scale = cone.soc_scale() / np.r_[cone.mu, np.ones(cone.dim - 1)]
        facets = pyramid_facets(cone, pyramid_edges) * z_scale[None, :]  # a_j Z: acts on g
        A = facets @ G  # a Z (G x + h) + ||a|| t <= 0  ->  (a Z G) x + ||a|| t <= -a Z h
        norms = np.linalg.norm(facets / z_scale[None, :], axis=1)
        if margin:
            A[:, t0] += norms
        rows.add("nonneg", A, -(facets @ h) - (0.0 if margin else m0 * norms), [("friction", contact)] * len(norms),
                 norms)

    return g


def build_conic_form(problem: ForceProblem, formulation: str | None = None, pyramid_edges: int | None = None,
                     labelled: bool = False) -> ConicForm:
    """Build the standard form (see the module docstring); ``pyramid_edges`` selects inscribed pyramids;
    ``labelled`` records which constraint each row belongs to (ConicForm.row_labels, for diagnosis)."""
    start = time.perf_counter()
    formulation = formulation or choose_formulation(problem)
    analysis, options = problem.analysis, problem.options
    grasp = analysis.grasp
    n, m = grasp.n, grasp.z
    J = grasp.J_act  # actuator forces sigma = J_S^T f (joint torques without couplings)
    slices = grasp.contact_slices
    lifted = grasp.friction.lifted
    lifted_dim = sum(slices[i].friction.lifted_dim for i in lifted) if lifted else 0
    margin = options.objective is Objective.MAX_MARGIN

    # variable layout
    nf = problem.h1 if formulation == "reduced" else n
    g0 = nf
    t0 = g0 + lifted_dim
    nx = t0 + (1 if margin else 0)

    if formulation == "reduced" and nx == nf:  # x = y: the problem's own maps, no padding
        F, f_offset = problem.B, problem.fixed
        T, t_offset = problem.torque_map, problem.torque_offset
    else:
        F = np.zeros((n, nx))
        if formulation == "reduced":
            T = np.zeros((m, nx))
            F[:, :nf] = problem.B
            T[:, :nf] = problem.torque_map
            f_offset, t_offset = problem.fixed, problem.torque_offset
        else:  # f = x: F = [I 0]; T = [J^T 0] is formed below if torque limits read it (P uses J J^T directly)
            diagonal = np.arange(n)
            F[diagonal, diagonal] = 1.0
            T = None
            f_offset, t_offset = np.zeros(n), np.zeros(m)

    F_ref = force_reference(problem)
    rows = ConeRows(nx, labelled)
    if formulation == "full":
        E = analysis.equilibrium_rows  # U_r^T D_w W: rank W independent rows
        A_eq = np.zeros((E.shape[0], nx))
        A_eq[:, :n] = E
        rows.add("zero", A_eq, -(analysis.range_W_left.T @ (analysis.wrench_scale * problem.wrench)))
        Q_h2 = analysis.metric_bases["uncontrollable_internal"]
        if Q_h2.shape[1]:  # fh2 held: Q_h2^T R (f - fh2_nom) = 0, Gamma_h2 being metric-orthogonal to the rest
            M = Q_h2.T * analysis.metric_sqrt[None, :]
            A_h2 = np.zeros((M.shape[0], nx))
            A_h2[:, :n] = M
            rows.add("zero", A_h2, M @ problem.fh2_nominal)

    add_friction_rows(rows, grasp, F, f_offset, g0, margin_column=t0 if margin else None,
                      min_margin=options.min_friction_margin, pyramid_edges=pyramid_edges)
    m0 = options.min_friction_margin
    layout = grasp.friction

    if margin:  # t >= m0 (>= 0): a best margin below it means no force keeps it, i.e. infeasible
        t_row = np.zeros((1, nx))
        t_row[0, t0] = -1.0
        rows.add("nonneg", t_row, -np.array([m0]))
    # normal-force bounds and torque limits
    normal_rows = layout.normal_rows
    k = normal_rows.size
    if options.min_normal_force > 0.0:
        rows.add("nonneg", -F[normal_rows], f_offset[normal_rows] - options.min_normal_force,
                 [("min_normal_force", i) for i in range(k)], np.ones(k))
    if options.max_normal_force is not None:
        rows.add("nonneg", F[normal_rows], options.max_normal_force - f_offset[normal_rows],
                 [("max_normal_force", i) for i in range(k)], np.ones(k))
    if options.torque_limits is not None and m:
        # revolute rows in N·m divided by L: every row then reads in newtons (see nondimensionalization below)
        lever = np.where(grasp.actuated_prismatic, 1.0, grasp.length_scale)
        limits = np.asarray(options.torque_limits, dtype=float)
        if T is None:
            T = np.zeros((m, nx))
            T[:, :n] = J.T
        T_rows = T / lever[:, None]
        labels = [("torque_limits", j) for j in range(m)]
        rows.add("nonneg", T_rows, (limits - t_offset) / lever, labels, 1.0 / lever)
        rows.add("nonneg", -T_rows, (limits + t_offset) / lever, labels, 1.0 / lever)

    A, b, cones, row_labels, row_coefs = rows.assemble()
    q = np.zeros(nx)
    if options.objective is Objective.MAX_MARGIN:
        P = np.zeros((nx, nx))
        q[t0] = -1.0
    else:
        scale = objective_scale(problem, F_ref)
        P = np.zeros((nx, nx))
        if formulation == "full":  # ||tau||^2 = f^T J J^T f (block-sparse) or ||f||^2, on the f variables
            P[:n, :n] = (2.0 / scale) * (J @ J.T if options.objective is Objective.MIN_TORQUE else np.eye(n))
        else:
            M, offset = (T, t_offset) if options.objective is Objective.MIN_TORQUE else (F, f_offset)
            P = (2.0 / scale) * (M.T @ M)
            q = (2.0 / scale) * (M.T @ offset)
    # Nondimensionalization: every row reads in newtons (torque rows were divided by the lever L) and every variable
    # is a force or moment, so x = F_ref x' makes the problem one of order one whatever the load and the length unit:
    # A x' + s' = b / F_ref, objective (F_ref^2 P, F_ref q) (already divided by its own scale). f = (F_ref F) x' + f_0.
    b = b / F_ref
    if options.objective is not Objective.MAX_MARGIN:
        P = P * (F_ref * F_ref)
        q = q * F_ref
    F = F * F_ref
    # reduced forms are small and dense: keep their zeros so the pattern is a function of the shape alone
    to_csc = dense_pattern_csc if formulation == "reduced" else dense_to_csc
    # reduced form, point contacts only: A = -S B with B orthonormal, mu-scaled rows and an O(1) objective
    well_scaled = formulation == "reduced" and analysis.metric_is_identity and pyramid_edges is None
    return ConicForm(P=to_csc(P, upper_triangle=True), P_dense=P, q=q, A=to_csc(A), b=b, well_scaled=well_scaled,
                     A_dense=A if formulation == "reduced" else None,
                     cones=cones, force_map=F, force_offset=f_offset, formulation=formulation,
                     build_time=time.perf_counter() - start, row_labels=row_labels, relax_coef=row_coefs,
                     variable_scale=F_ref)

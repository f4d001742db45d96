"""Conic standard form of a :class:`ForceProblem`: minimize ½ x^T P x + q^T x s.t. A x + s = b, s in K.

K is a product of zero cones (equalities), nonnegative orthants and second-order cones
{s0 >= ||s[1:]||}, in that order of rows, as Clarabel expects.

Two formulations of the same problem:

- **reduced**: x = [y (h1), t (max_margin only)], f = fixed + B y, for point and soft contacts. With line or plane
  contacts the cones are stated on the elementary-cone variables g of every contact (f = L g: the corner forces of
  a line or plane, f_c itself otherwise) and every equality is eliminated: g = g0 + N z spans exactly the g whose
  f = L g lies in fixed + R(B) (N an orthonormal basis of N(Q^T L), Q of R(B)^⊥, g0 the least-norm solution), so
  x = [z, t] and the form has no zero cones. Fewest variables; dense, so best for small grasps.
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

import time
from dataclasses import dataclass

import numpy as np

from ..conic import ConeRows, ConicForm, add_cone_rows, add_friction_rows
from ..conic.csc import dense_pattern_csc, dense_to_csc
from ..finger_blocks import gram, jacobian_blocks
from ..linalg import svd_full
from .problem import ForceProblem, Objective

#: Grasps with at most this many force components use the reduced formulation under "auto".
REDUCED_MAX_COMPONENTS = 21  # measured crossover: n = 21 reduced 0.38 ms vs full 0.41; n = 24 0.50 vs 0.46


#: Bounds of the objective divisor (see objective_scale).
OBJECTIVE_SCALE_RANGE = (1e-12, 1e12)


def sizing_force(problem: ForceProblem, *, with_cap: bool = True) -> float:
    """[N] The largest of the load's force, its moment over the lever arm L, the minimum normal force and (with_cap)
    the maximum normal force; 0 when all are."""
    cap = problem.options.max_normal_force
    return max(problem.load_force, cap) if with_cap and cap is not None else problem.load_force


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
    (LOOSE_CAP_RATIO; such a cap is only solved with when the answer without it exceeded it, so it binds). A loose cap
    is not a reference: it would make the min objectives tiny in the form's units, and an absolute duality gap would
    then pass optima well above the true one. 1 N when nothing sizes the problem.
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


@dataclass
class VariableLayout:
    """Where the variables of a form sit: x = [f or y (nf), g (lifted corner forces, from g0), t (max_margin, t0)];
    f = F x + f_offset (n,) and tau = T x + t_offset (z,), T None until a row needs it (full formulation)."""

    nf: int
    g0: int
    t0: int
    nx: int
    margin: bool
    F: np.ndarray
    f_offset: np.ndarray
    T: np.ndarray | None
    t_offset: np.ndarray
    cone_map: np.ndarray | None = None  # lifted reduced form: g = cone_map x + cone_offset, the cone variables
    cone_offset: np.ndarray | None = None


def build_conic_form(problem: ForceProblem, formulation: str | None = None, pyramid_edges: int | None = None,
                     labelled: bool = False) -> ConicForm:
    """Build the standard form (see the module docstring); ``pyramid_edges`` selects inscribed pyramids;
    ``labelled`` records which constraint each row belongs to (ConicForm.row_labels, for diagnosis).

    The steps: the variables, the equalities (full formulation), the friction rows, the bounds, the objective,
    then the scaling to a problem of order one."""
    start = time.perf_counter()
    formulation = formulation or choose_formulation(problem)
    layout = _variables(problem, formulation)
    rows = ConeRows(layout.nx, labelled)
    if formulation == "full":
        _add_equalities(rows, problem)
    if layout.cone_map is not None:
        add_cone_rows(rows, problem.analysis.grasp, layout.cone_map, layout.cone_offset,
                      margin_column=layout.t0 if layout.margin else None,
                      min_margin=problem.options.min_friction_margin, pyramid_edges=pyramid_edges)
    else:
        add_friction_rows(rows, problem.analysis.grasp, layout.F, layout.f_offset, layout.g0,
                          margin_column=layout.t0 if layout.margin else None,
                          min_margin=problem.options.min_friction_margin, pyramid_edges=pyramid_edges)
    _add_bounds(rows, problem, layout)
    A, b, cones, row_labels, row_coefs = rows.assemble()
    F_ref = force_reference(problem)
    P, q = _objective(problem, layout, formulation, F_ref)
    return _scaled_form(problem, layout, formulation, pyramid_edges, F_ref, A, b, P, q, cones, row_labels, row_coefs,
                        start)


def _variables(problem: ForceProblem, formulation: str) -> VariableLayout:
    grasp = problem.analysis.grasp
    if formulation == "reduced" and grasp.friction.lifted:
        return _lifted_reduced_variables(problem)
    n, m = grasp.n, grasp.z
    slices = grasp.contact_slices
    lifted = grasp.friction.lifted
    lifted_dim = sum(slices[i].friction.lifted_dim for i in lifted) if lifted else 0
    margin = problem.options.objective is Objective.MAX_MARGIN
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
        else:  # f = x: F = [I 0]; T = [J^T 0] is formed by _add_bounds if torque limits read it (P uses J J^T)
            diagonal = np.arange(n)
            F[diagonal, diagonal] = 1.0
            T = None
            f_offset, t_offset = np.zeros(n), np.zeros(m)
    return VariableLayout(nf, g0, t0, nx, margin, F, f_offset, T, t_offset)


#: Singular values of Q^T L below this fraction of the largest are zero (L's blocks have full row rank: none is).
LIFTED_RANK_RTOL = 1e-12


def _lifted_reduced_variables(problem: ForceProblem) -> VariableLayout:
    """x = [z, t]: g = g0 + N z the cone variables of every contact, f = L g in fixed + R(B) (module docstring)."""
    grasp = problem.analysis.grasp
    L = grasp.structure.lifting
    B = problem.B
    U, _, _ = svd_full(B)
    Q = U[:, B.shape[1]:]  # R(B)'s orthogonal complement (B has full column rank h1)
    E = Q.T @ L
    U2, sigma, Vt = svd_full(E)
    rank = int(np.count_nonzero(sigma > LIFTED_RANK_RTOL * (sigma[0] if sigma.size else 0.0)))
    g0 = Vt[:rank].T @ ((U2[:, :rank].T @ (Q.T @ problem.fixed)) / sigma[:rank])
    N = Vt[rank:].T
    k = N.shape[1]
    margin = problem.options.objective is Objective.MAX_MARGIN
    nx = k + (1 if margin else 0)
    cone_map = np.zeros((L.shape[1], nx))
    cone_map[:, :k] = N
    F = L @ cone_map
    f_offset = L @ g0
    J = grasp.J_act
    return VariableLayout(nf=k, g0=k, t0=k, nx=nx, margin=margin, F=F, f_offset=f_offset, T=J.T @ F,
                          t_offset=J.T @ f_offset, cone_map=cone_map, cone_offset=g0)


def _add_equalities(rows: ConeRows, problem: ForceProblem) -> None:
    """Full formulation: U_r^T D_w (W f + w) = 0 (rank W independent rows) and fh2 held,
    Q_h2^T R (f - fh2_nom) = 0 (Gamma_h2 is metric-orthogonal to the other three subspaces)."""
    analysis, nx, n = problem.analysis, rows.nx, problem.analysis.grasp.n
    E = analysis.equilibrium_rows
    A_eq = np.zeros((E.shape[0], nx))
    A_eq[:, :n] = E
    rows.add("zero", A_eq, -(analysis.range_W_left.T @ (analysis.wrench_scale * problem.wrench)))
    Q_h2 = analysis.metric_bases["uncontrollable_internal"]
    if Q_h2.shape[1]:
        M = Q_h2.T * analysis.metric_sqrt[None, :]
        A_h2 = np.zeros((M.shape[0], nx))
        A_h2[:, :n] = M
        rows.add("zero", A_h2, M @ problem.fh2_nominal)


def _add_bounds(rows: ConeRows, problem: ForceProblem, layout: VariableLayout) -> None:
    """The margin's floor t >= m0 (max_margin), normal-force bounds and torque limits [rows in newtons]."""
    options, grasp = problem.options, problem.analysis.grasp
    nx, F, f_offset = layout.nx, layout.F, layout.f_offset
    if layout.margin:  # t >= m0 (>= 0): a best margin below it means no force keeps it, i.e. infeasible
        t_row = np.zeros((1, nx))
        t_row[0, layout.t0] = -1.0
        rows.add("nonneg", t_row, -np.array([options.min_friction_margin]))
    normal_rows = grasp.friction.normal_rows
    k = normal_rows.size
    if options.min_normal_force > 0.0:
        rows.add("nonneg", -F[normal_rows], f_offset[normal_rows] - options.min_normal_force,
                 [("min_normal_force", i) for i in range(k)], np.ones(k))
    if options.max_normal_force is not None:
        rows.add("nonneg", F[normal_rows], options.max_normal_force - f_offset[normal_rows],
                 [("max_normal_force", i) for i in range(k)], np.ones(k))
    m = grasp.z
    if options.torque_limits is not None and m:
        # revolute rows in N·m divided by L: every row then reads in newtons (see _scaled_form)
        lever = np.where(grasp.actuated_prismatic, 1.0, grasp.length_scale)
        limits = np.asarray(options.torque_limits, dtype=float)
        if layout.T is None:
            layout.T = np.zeros((m, nx))
            layout.T[:, :grasp.n] = grasp.J_act.T
        T_rows = layout.T / lever[:, None]
        labels = [("torque_limits", j) for j in range(m)]
        rows.add("nonneg", T_rows, (limits - layout.t_offset) / lever, labels, 1.0 / lever)
        rows.add("nonneg", -T_rows, (limits + layout.t_offset) / lever, labels, 1.0 / lever)


def _objective(problem: ForceProblem, layout: VariableLayout, formulation: str,
               F_ref: float) -> tuple[np.ndarray, np.ndarray]:
    """(P, q) of the objective before scaling: -t for max_margin; ||tau||^2 or ||f||^2 over objective_scale."""
    options, nx, n = problem.options, layout.nx, problem.analysis.grasp.n
    q = np.zeros(nx)
    P = np.zeros((nx, nx))
    if options.objective is Objective.MAX_MARGIN:
        q[layout.t0] = -1.0
        return P, q
    scale = objective_scale(problem, F_ref)
    if formulation == "full":  # ||tau||^2 = f^T J J^T f (block-sparse: taken block by block) or ||f||^2, on f
        J = problem.analysis.grasp.J_act
        P[:n, :n] = (2.0 / scale) * (gram(J, jacobian_blocks(J)) if options.objective is Objective.MIN_TORQUE
                                     else np.eye(n))
    else:
        M, offset = ((layout.T, layout.t_offset) if options.objective is Objective.MIN_TORQUE
                     else (layout.F, layout.f_offset))
        P = (2.0 / scale) * (M.T @ M)
        q = (2.0 / scale) * (M.T @ offset)
    return P, q


#: The widest Newton system (variables plus rows) of a full form that is polished (conic.polish, which needs A dense)
#: and solved without equilibration: the polish's dense LU grows as its cube, and past about this width it costs
#: more than the equilibrated solve it makes unique (20 fingertips: 126 wide, 8-12% less time a line; with both
#: normal-force bounds, 166, 4% less; with torque limits too, 266, 28% more). Wider full forms are solved as they
#: were, equilibrated and unpolished.
FULL_FORM_POLISH_MAX = 200


def polishes_dense(formulation: str, shape: tuple[int, int]) -> bool:
    """Whether a form of ``formulation`` whose A has ``shape`` keeps A dense for the polish: every reduced form, and
    a full form up to FULL_FORM_POLISH_MAX wide."""
    return formulation == "reduced" or shape[0] + shape[1] <= FULL_FORM_POLISH_MAX


def dense_and_scaled(problem: ForceProblem, layout: VariableLayout, formulation: str, pyramid_edges: int | None,
                     shape: tuple[int, int]) -> tuple[bool, bool]:
    """(whether the form keeps A dense for the polish, whether it is ConicForm.well_scaled) for a form whose A has
    ``shape``: of order one and solved without equilibration only where the polish then takes it to its optimum."""
    polished = polishes_dense(formulation, shape)
    return polished, pyramid_edges is None and polished and _of_order_one(problem, layout, formulation)


def _of_order_one(problem: ForceProblem, layout: VariableLayout, formulation: str) -> bool:
    """Whether an exact-cone form is of order one by construction (ConicForm.well_scaled), its rows in newtons over
    F_ref and its variables forces over F_ref:
    - the reduced form of point contacts under the Euclidean metric: A = -S B with B orthonormal, mu-scaled rows,
      an O(1) objective;
    - the lifted reduced form, whose cone rows act on an orthonormal N (any metric, any contact model);
    - the full form of point contacts under the Euclidean metric: the cone rows read f itself (mu-scaled), the
      equilibrium rows E = U_r^T D_w W are W's with moments over L, the fh2 rows an orthonormal basis, torque rows
      over their lever, and P = 2 I (min_force) or J J^T over the levers' mean square (min_torque)."""
    if formulation == "reduced":
        return problem.analysis.metric_is_identity or layout.cone_map is not None
    return problem.analysis.metric_is_identity and not problem.analysis.grasp.friction.lifted


def _scaled_form(problem: ForceProblem, layout: VariableLayout, formulation: str, pyramid_edges: int | None,
                 F_ref: float, A: np.ndarray, b: np.ndarray, P: np.ndarray, q: np.ndarray, cones, row_labels, row_coefs,
                 start: float) -> ConicForm:
    """The form in units of F_ref. Every row reads in newtons (torque rows were divided by the lever L) and every
    variable is a force or moment, so x = F_ref x' makes the problem one of order one whatever the load and the
    length unit: A x' + s' = b / F_ref, objective (F_ref^2 P, F_ref q) (already divided by its own scale),
    f = (F_ref F) x' + f_0."""
    b = b / F_ref
    if problem.options.objective is not Objective.MAX_MARGIN:
        P = P * (F_ref * F_ref)
        q = q * F_ref
    F = layout.F * F_ref
    # reduced forms are small and dense: keep their zeros so the pattern is a function of the shape alone
    to_csc = dense_pattern_csc if formulation == "reduced" else dense_to_csc
    polished, well_scaled = dense_and_scaled(problem, layout, formulation, pyramid_edges, A.shape)
    return ConicForm(P=to_csc(P, upper_triangle=True), P_dense=P, q=q, A=to_csc(A), b=b, well_scaled=well_scaled,
                     A_dense=A if polished else None,
                     cones=cones, force_map=F, force_offset=layout.f_offset, formulation=formulation,
                     build_time=time.perf_counter() - start, row_labels=row_labels, relax_coef=row_coefs,
                     variable_scale=F_ref, margin_index=layout.t0 if layout.margin else None,
                     quadratic=problem.options.objective is not Objective.MAX_MARGIN,
                     free_directions=layout.cone_map is not None)

"""Reduced conic forms of problems of one structure built together: :func:`build_conic_form`'s rows, objective and
scaling for a stack of problems in (b, ...) arrays, each form the one the problem gets alone, to the last bit.

Stacked are the problems the batch lane solves most (solver.optimize.batch): the reduced formulation, exact cones.
Without line or plane contacts the rows are elementwise operations and gathers of f = B y + fixed, stacked as they
are. With them, the lifted form's two SVDs (of B, for R(B)'s complement Q, and of Q^T L) are one gesdd call per
problem on a stack, and its matrix-vector products stacked ones on matrices laid out as alone. The products of matrices are taken per problem, as alone (numpy multiplies M^T M by a
symmetric rank-k update that a stacked matmul does not use, so a stack would change its last bits), and so is
everything scalar (F_ref, the objective's scale). tests/solver/test_stacks.py compares every array of every form.

    forms = build_conic_forms([problem, ...])   # each build_conic_form(problem), or its exception
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..conic import ConeRows, ConicForm, add_friction_rows
from ..conic.csc import CscArrays, _dense_pattern, _upper_mask
from ..finger_blocks import gram, gram_blocks, jacobian_blocks
from ..linalg import layout_key, layouts, stack_like, stacked_matvec, svd_stack
from .problem import ForceProblem, FrictionCone, Objective
from .standard_form import (LIFTED_RANK_RTOL, OBJECTIVE_SCALE_RANGE, _add_bounds, _add_equalities, _variables,
                            build_conic_form, choose_formulation, dense_and_scaled, force_reference, objective_scale)


def build_conic_forms(problems: list[ForceProblem]) -> list[ConicForm | Exception]:
    """build_conic_form(problem) of each problem (default formulation), or the exception it raises; problems of one
    stack key are built together, the others alone."""
    out: list[ConicForm | Exception | None] = [None] * len(problems)
    groups: dict[tuple, list[int]] = {}
    for index, problem in enumerate(problems):
        try:
            key = _stack_key(problem)
        except Exception as exc:  # noqa: BLE001 - the item's own error
            out[index] = exc
            continue
        if key is not None:
            groups.setdefault(key, []).append(index)
    for members in groups.values():
        if len(members) < 2:
            continue
        try:
            forms = _stacked_forms([problems[i] for i in members])
        except Exception:  # noqa: BLE001 - each problem is built alone below
            continue
        for index, form in zip(members, forms):
            out[index] = form
    for index, problem in enumerate(problems):
        if out[index] is None:
            try:
                out[index] = build_conic_form(problem)
            except Exception as exc:  # noqa: BLE001 - the item's own error
                out[index] = exc
    return out


def _stack_key(problem: ForceProblem) -> tuple | None:
    """What the problems of one stack share (shapes, which rows there are, the layouts products depend on); None
    when the problem is built alone (pyramids, the full formulation with line or plane contacts)."""
    grasp = problem.analysis.grasp
    options = problem.options
    if options.friction_cone is not FrictionCone.EXACT:
        return None
    rows = (id(grasp.structure), grasp.z, options.objective, options.min_normal_force > 0.0,
            options.max_normal_force is not None, options.torque_limits is not None, options.min_friction_margin)
    if choose_formulation(problem) == "full":
        if grasp.friction.lifted:
            return None
        analysis = problem.analysis
        return ("full", *rows, analysis.rank_W, analysis.metric_bases["uncontrollable_internal"].shape[1])
    return ("reduced", *rows, problem.h1, problem.analysis.metric_is_identity, layouts(problem.B))


@dataclass
class _StackedVariables:
    """The variables of a stack of reduced forms (standard_form.VariableLayout, each array with a leading (b,)):
    f = F x + f_offset, tau = T x + t_offset (T None unless a row or the objective needs it), and the variables the
    friction cones act on, g = G x + g_offset with the layout's index arrays for them (f itself for point and soft
    contacts; the lifted form's cone variables with line or plane contacts)."""

    nf: int
    nx: int
    F: np.ndarray
    f_offset: np.ndarray
    T: np.ndarray | None
    t_offset: np.ndarray | None
    G: np.ndarray
    g_offset: np.ndarray
    nonneg_rows: np.ndarray
    soc_rows: np.ndarray
    soc_scale: np.ndarray
    soc_starts: np.ndarray
    soc_margin_scale: np.ndarray
    soc_dims: tuple[int, ...]
    lifted: bool


def _stacked_forms(problems: list[ForceProblem]) -> list[ConicForm]:
    start = time.perf_counter()
    if choose_formulation(problems[0]) == "full":
        return _stacked_full_forms(problems, start)
    if problems[0].analysis.grasp.friction.lifted:
        variables = _stacked_lifted_variables(problems)
    else:
        variables = _stacked_point_variables(problems)
    return _stacked_rows(problems, variables, start)


def _wants_torques(options) -> bool:
    return options.objective is Objective.MIN_TORQUE or options.torque_limits is not None


def _stacked_point_variables(problems: list[ForceProblem]) -> _StackedVariables:
    """x = [y, t]: f = fixed + B y (standard_form._variables, reduced, no lifted contacts)."""
    first = problems[0]
    grasp, options = first.analysis.grasp, first.options
    layout = grasp.friction
    count, n, m = len(problems), grasp.n, grasp.z
    nf = first.h1
    nx = nf + (1 if options.objective is Objective.MAX_MARGIN else 0)
    B = stack_like([p.B for p in problems])  # (b, n, h1), each in its own layout (force_map keeps it)
    fixed = np.array([p.fixed for p in problems])
    wants_torques = _wants_torques(options)
    torque_map, t_offset = _torque_maps(problems, B, fixed) if wants_torques else (None, None)
    if nx == nf:  # x = y: the problem's own maps, no padding
        F = B
        T = torque_map
    else:
        F = np.zeros((count, n, nx))
        F[:, :, :nf] = B
        T = None
        if wants_torques:
            T = np.zeros((count, m, nx))
            T[:, :, :nf] = torque_map
    return _StackedVariables(nf, nx, F, fixed, T, t_offset, F, fixed, layout.frictionless_rows, layout.soc_rows,
                             layout.soc_scale, layout.soc_starts, layout.soc_margin_scale, layout.soc_dims, False)


def _stacked_lifted_variables(problems: list[ForceProblem]) -> _StackedVariables:
    """x = [z, t]: g = g0 + N z the cone variables, f = L g (standard_form._lifted_reduced_variables), each product
    and factorization one LAPACK or BLAS call per problem on matrices laid out as alone. L is the structure's
    (ContactStructure.lifting: the liftings are a function of the contacts' parameters, part of the structure). Raises ValueError when
    the problems' null spaces differ in dimension or a factorization does not converge: they are built alone."""
    first = problems[0]
    grasp, options = first.analysis.grasp, first.options
    n, h1 = grasp.n, first.h1
    L = grasp.structure.lifting
    if n - h1 <= 0 or not L.shape[1]:
        raise ValueError("an empty complement of R(B): each problem alone")
    U = svd_stack(np.array([p.B for p in problems]))[0]  # gesdd reads a copy: the layout of B does not matter
    Q_T = U[:, :, h1:].transpose(0, 2, 1)  # each Q.T as alone: a view of its U
    E = np.matmul(Q_T, L)
    U2, sigma, Vt = svd_stack(E)
    if not np.isfinite(np.add.reduce(sigma, axis=None)):
        raise ValueError("an SVD did not converge: each problem alone")
    ranks = np.count_nonzero(sigma > LIFTED_RANK_RTOL * sigma[:, :1], axis=1)
    rank = int(ranks[0])
    if np.any(ranks != rank):
        raise ValueError("null spaces of different dimensions: each problem alone")
    fixed = np.array([p.fixed for p in problems])
    projected = stacked_matvec(U2[:, :, :rank].transpose(0, 2, 1), stacked_matvec(Q_T, fixed)) / sigma[:, :rank]
    g0 = stacked_matvec(Vt[:, :rank].transpose(0, 2, 1), projected)
    k = Vt.shape[1] - rank
    nx = k + (1 if options.objective is Objective.MAX_MARGIN else 0)
    cone_map = np.zeros((len(problems), L.shape[1], nx))
    cone_map[:, :, :k] = Vt[:, rank:].transpose(0, 2, 1)
    F = np.matmul(L, cone_map)
    f_offset = np.matmul(L, g0[:, :, None])[:, :, 0]
    T = t_offset = None
    if _wants_torques(options):
        T, t_offset = _torque_maps(problems, F, f_offset)
    layout = grasp.friction
    return _StackedVariables(k, nx, F, f_offset, T, t_offset, cone_map, g0, layout.g_nonneg_rows, layout.g_soc_rows,
                             layout.g_soc_scale, layout.g_soc_starts, layout.g_soc_margin_scale, layout.g_soc_dims,
                             True)


def _stacked_rows(problems: list[ForceProblem], v: _StackedVariables, start: float) -> list[ConicForm]:
    """The rows, objective and scaling of build_conic_form on stacked variables."""
    first = problems[0]
    grasp, options = first.analysis.grasp, first.options
    layout = grasp.friction
    count, m = len(problems), grasp.z
    margin = options.objective is Objective.MAX_MARGIN
    nf, nx = v.nf, v.nx
    t0 = nf
    m0 = options.min_friction_margin
    F, fixed, T, t_offset = v.F, v.f_offset, v.T, v.t_offset

    # rows, in the order build_conic_form adds them: one-row cones and bounds (nonneg), then the round cones (soc)
    nonneg_A, nonneg_b = [], []
    G, g_offset = v.G, v.g_offset
    if v.nonneg_rows.size:
        A = -G[:, v.nonneg_rows]
        if margin:
            A[:, :, t0] += 1.0
        nonneg_A.append(A)
        nonneg_b.append(g_offset[:, v.nonneg_rows] - (0.0 if margin else m0))
    soc_A = soc_b = None
    if v.soc_rows.size:
        soc_A = -(v.soc_scale[None, :, None] * G[:, v.soc_rows])
        soc_b = v.soc_scale * g_offset[:, v.soc_rows]
        if margin:
            soc_A[:, v.soc_starts, t0] += v.soc_margin_scale
        elif m0 > 0.0:
            soc_b[:, v.soc_starts] -= v.soc_margin_scale * m0
    if margin:  # t >= m0
        t_row = np.zeros((count, 1, nx))
        t_row[:, 0, t0] = -1.0
        nonneg_A.append(t_row)
        nonneg_b.append(np.broadcast_to(-np.array([m0]), (count, 1)))
    normal_rows = layout.normal_rows
    if options.min_normal_force > 0.0:
        nonneg_A.append(-F[:, normal_rows])
        nonneg_b.append(fixed[:, normal_rows] - np.array([p.options.min_normal_force for p in problems])[:, None])
    if options.max_normal_force is not None:
        nonneg_A.append(F[:, normal_rows])
        nonneg_b.append(np.array([p.options.max_normal_force for p in problems])[:, None] - fixed[:, normal_rows])
    if options.torque_limits is not None and m:
        levers = np.array([np.where(p.analysis.grasp.actuated_prismatic, 1.0, p.analysis.grasp.length_scale)
                           for p in problems])
        limits = np.array([np.asarray(p.options.torque_limits, dtype=float) for p in problems])
        T_rows = T / levers[:, :, None]
        nonneg_A += [T_rows, -T_rows]
        nonneg_b += [(limits - t_offset) / levers, (limits + t_offset) / levers]
    blocks_A, blocks_b, cones = [], [], []
    if nonneg_A:
        blocks_A.append(nonneg_A[0] if len(nonneg_A) == 1 else np.concatenate(nonneg_A, axis=1))
        blocks_b.append(nonneg_b[0] if len(nonneg_b) == 1 else np.concatenate(nonneg_b, axis=1))
        cones.append(("nonneg", blocks_A[-1].shape[1]))
    if soc_A is not None:
        blocks_A.append(soc_A)
        blocks_b.append(soc_b)
        cones.extend(("soc", d) for d in v.soc_dims)
    # contiguous rows, as the single builder's (its gathers and stacks make new arrays; a gather of a stack here
    # keeps the stack's row stride, which BLAS would read in another order): A's, and b's, whose blocks can come
    # out column-major (a form's b then a strided view, whose dot numpy and BLAS sum in another order)
    A = np.ascontiguousarray(blocks_A[0] if len(blocks_A) == 1 else np.concatenate(blocks_A, axis=1))
    b = np.ascontiguousarray(blocks_b[0] if len(blocks_b) == 1 else np.concatenate(blocks_b, axis=1))

    F_refs = [force_reference(p) for p in problems]
    scales = np.array(F_refs)
    b = b / scales[:, None]
    if margin:
        P = np.zeros((count, nx, nx))
        q = np.zeros((count, nx))
        q[:, t0] = -1.0
    else:
        M, offset = (T, t_offset) if options.objective is Objective.MIN_TORQUE else (F, fixed)
        two_over = 2.0 / _objective_scales(problems, scales)
        P = two_over[:, None, None] * np.array([M[i].T @ M[i] for i in range(count)])  # alone: numpy's syrk
        q = two_over[:, None] * np.array([M[i].T @ offset[i] for i in range(count)])
        P = P * (scales * scales)[:, None, None]
        q = q * scales[:, None]
    force_maps = F * scales[:, None, None]
    P_pattern, A_pattern = _dense_pattern(nx, nx, True), _dense_pattern(A.shape[1], nx, False)
    P_data = P.transpose(0, 2, 1).reshape(count, -1)[:, P_pattern[2]]
    A_data = A.transpose(0, 2, 1).reshape(count, -1)[:, A_pattern[2]]
    well_scaled = v.lifted or first.analysis.metric_is_identity  # reduced, exact cones: see _scaled_form
    share = (time.perf_counter() - start) / count
    return [ConicForm(P=CscArrays(shape=(nx, nx), indptr=P_pattern[0], indices=P_pattern[1], data=P_data[i]),
                      P_dense=P[i], q=q[i], A=CscArrays(shape=A.shape[1:], indptr=A_pattern[0], indices=A_pattern[1],
                                                        data=A_data[i]),
                      b=b[i], well_scaled=well_scaled, A_dense=A[i], cones=list(cones), force_map=force_maps[i],
                      force_offset=fixed[i], formulation="reduced", build_time=share, row_labels=None,
                      relax_coef=None, variable_scale=F_refs[i], margin_index=t0 if margin else None,
                      quadratic=not margin, free_directions=v.lifted)
            for i in range(count)]


def _stacked_full_forms(problems: list[ForceProblem], start: float) -> list[ConicForm]:
    """build_conic_form's full formulation (x = [f, t], no line or plane contacts) of problems of one stack key.

    Most of its rows are the structure's alone: the friction cones and the normal-force bounds act on f itself (F = [I
    0], f_offset = 0) and the margin's row on t. So the first problem's rows, stated by the single builder's own
    steps, are every problem's, and each problem's own entries are written over them: the equilibrium rows E (and
    Gamma_h2's rows) with their right-hand sides, the bounds' right-hand sides and the torque-limit rows, each formed by
    the single builder's operations. The objective's J J^T is finger_blocks.gram's, block by block; the CSC
    arrays of every problem's A and P come from one walk of the stack, the same non-zeros in the same order."""
    first = problems[0]
    grasp, options = first.analysis.grasp, first.options
    count, n, m = len(problems), grasp.n, grasp.z
    margin = options.objective is Objective.MAX_MARGIN
    layout = _variables(first, "full")
    nx, t0 = layout.nx, layout.t0
    rows = ConeRows(nx)
    _add_equalities(rows, first)
    add_friction_rows(rows, grasp, layout.F, layout.f_offset, layout.g0, margin_column=t0 if margin else None,
                      min_margin=options.min_friction_margin)
    _add_bounds(rows, first, layout)
    A0, b0, cones, _, _ = rows.assemble()
    if not A0.shape[0]:
        raise ValueError("a form without rows: each problem alone")
    A = np.repeat(A0[None], count, axis=0)
    b = np.repeat(b0[None], count, axis=0)

    # the zero cones: E f = -U_r^T D_w w, then Q_h2^T R f = Q_h2^T R fh2_nom (standard_form._add_equalities)
    analyses = [p.analysis for p in problems]
    r_w = analyses[0].rank_W
    A[:, :r_w, :n] = np.array([a.equilibrium_rows for a in analyses])
    b[:, :r_w] = np.array([-(a.range_W_left.T @ (a.wrench_scale * p.wrench)) for a, p in zip(analyses, problems)])
    h2 = analyses[0].metric_bases["uncontrollable_internal"].shape[1]
    if h2:
        M = [a.metric_bases["uncontrollable_internal"].T * a.metric_sqrt[None, :] for a in analyses]
        A[:, r_w:r_w + h2, :n] = np.array(M)
        b[:, r_w:r_w + h2] = np.array([Mi @ p.fh2_nominal for Mi, p in zip(M, problems)])

    # the nonneg rows after the frictionless cones, in _add_bounds' order: t >= m0, min and max normal force, torques
    row = r_w + h2 + grasp.friction.frictionless_rows.size + (1 if margin else 0)
    k = grasp.friction.normal_rows.size
    if options.min_normal_force > 0.0:  # f_offset[normal_rows] - min_normal_force, f_offset = 0
        b[:, row:row + k] = 0.0 - np.array([p.options.min_normal_force for p in problems])[:, None]
        row += k
    if options.max_normal_force is not None:
        b[:, row:row + k] = np.array([p.options.max_normal_force for p in problems])[:, None] - 0.0
        row += k
    if options.torque_limits is not None and m:
        levers = np.array([np.where(a.grasp.actuated_prismatic, 1.0, a.grasp.length_scale) for a in analyses])
        limits = np.array([np.asarray(p.options.torque_limits, dtype=float) for p in problems])
        T = np.zeros((count, m, nx))
        T[:, :, :n] = np.array([a.grasp.J_act.T for a in analyses])
        T_rows = T / levers[:, :, None]
        A[:, row:row + m] = T_rows
        A[:, row + m:row + 2 * m] = -T_rows
        b[:, row:row + m] = (limits - 0.0) / levers  # (limits - t_offset) / lever, t_offset = 0
        b[:, row + m:row + 2 * m] = (limits + 0.0) / levers

    F_refs = [force_reference(p) for p in problems]
    scales = np.array(F_refs)
    b = b / scales[:, None]
    P = np.zeros((count, nx, nx))
    q = np.zeros((count, nx))
    if margin:
        q[:, t0] = -1.0
    else:
        two_over = 2.0 / _objective_scales(problems, scales)
        if options.objective is Objective.MIN_TORQUE:
            _place_torque_grams(P, [a.grasp.J_act for a in analyses], two_over, scales * scales)
        else:
            P[:, :n, :n] = two_over[:, None, None] * np.eye(n)
            P = P * (scales * scales)[:, None, None]
        q = q * scales[:, None]
    force_maps = layout.F * scales[:, None, None]
    A_csc, P_csc = _stacked_csc(A, upper_triangle=False), _stacked_csc(P, upper_triangle=True)
    share = (time.perf_counter() - start) / count
    dense, scaled = zip(*(dense_and_scaled(p, layout, "full", None, A.shape[1:]) for p in problems))
    return [ConicForm(P=P_csc[i], P_dense=P[i], q=q[i], A=A_csc[i], b=b[i], well_scaled=scaled[i],
                      A_dense=A[i] if dense[i] else None,
                      cones=list(cones), force_map=force_maps[i], force_offset=np.zeros(n), formulation="full",
                      build_time=share, row_labels=None, relax_coef=None, variable_scale=F_refs[i],
                      margin_index=t0 if margin else None, quadratic=not margin, free_directions=False)
            for i in range(count)]


def _place_torque_grams(P: np.ndarray, actuated: list[np.ndarray], two_over: np.ndarray, squares: np.ndarray) -> None:
    """min_torque's P[:n, :n] = ((2 / scale) J J^T) F_ref^2 of each problem, written into the zeros of P (b, nx, nx),
    C-contiguous:
    J J^T is finger_blocks.gram's, and the two products are standard_form's, in its order (off the blocks they are
    zeros either way). J's of one non-zero pattern are taken block group by block group over the stack."""
    J = np.array(actuated)
    n = J.shape[1]
    pattern = J != 0
    if not (pattern == pattern[0]).all():
        for Pi, Ji, c, f2 in zip(P, actuated, two_over.tolist(), squares.tolist()):
            Pi[:n, :n] = (c * gram(Ji, jacobian_blocks(Ji))) * f2
        return
    count, nx = P.shape[0], P.shape[1]
    flat = P.reshape(count, -1)  # a view: entry (i, j) at i nx + j (one gather axis is cheaper than two)
    for (r, _), _, rows, cols in jacobian_blocks(J[0]).groups:
        if r:
            blocks = gram_blocks(J[:, rows[:, :, None], cols[:, None, :]])  # (b, g, r, r)
            flat[:, (rows[:, :, None] * nx + rows[:, None, :]).ravel()] = (
                (two_over[:, None, None, None] * blocks) * squares[:, None, None, None]).reshape(count, -1)


def _stacked_csc(M: np.ndarray, upper_triangle: bool) -> list[CscArrays]:
    """conic.csc.dense_to_csc of each matrix of a stack M (b, rows, cols), rows > 0, M C-contiguous. Matrices of one
    pattern share its walk; otherwise one column-major walk of the whole stack (np.nonzero visits matrix by matrix,
    column by column, row by row: each matrix's own walk)."""
    count, rows, cols = M.shape
    mask = M != 0.0
    if upper_triangle:
        mask &= _upper_mask(cols, rows).T
    pattern = mask[0]
    if (mask == pattern).all():  # one pattern (the common case): one walk of it, and each matrix's entries gathered
        column_of, row_of = np.nonzero(pattern.T)  # column by column, row by row
        indptr = np.zeros(cols + 1, dtype=np.int64)
        np.cumsum(np.count_nonzero(pattern, axis=0), out=indptr[1:])
        data = M.reshape(count, -1)[:, row_of * cols + column_of]
        indptr.flags.writeable = row_of.flags.writeable = False  # shared by the stack's forms
        return [CscArrays(shape=(rows, cols), indptr=indptr, indices=row_of, data=data[i]) for i in range(count)]
    walk = M.transpose(0, 2, 1)  # (b, cols, rows)
    mask = mask.transpose(0, 2, 1)
    indptr = np.zeros((count, cols + 1), dtype=np.int64)
    np.cumsum(np.count_nonzero(mask, axis=2), axis=1, out=indptr[:, 1:])
    _, _, indices = np.nonzero(mask)
    data = walk[mask]
    bounds = np.zeros(count + 1, dtype=np.int64)
    np.cumsum(indptr[:, -1], out=bounds[1:])
    return [CscArrays(shape=(rows, cols), indptr=indptr[i], indices=indices[bounds[i]:bounds[i + 1]],
                      data=data[bounds[i]:bounds[i + 1]]) for i in range(count)]


def _torque_maps(problems: list[ForceProblem], B: np.ndarray, fixed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """J_act^T B (b, z, k) and J_act^T fixed (b, z), for a stack B of matrices laid out as alone (the problems' own B,
    _stack_key groups them by layout; the lifted form's contiguous F): one stacked matmul each on J_act laid out as
    alone (linalg.stack_like), so one BLAS call per problem as alone. A stack of problems whose J_act differ in
    layout takes the products one by one."""
    actuated = [p.analysis.grasp.J_act for p in problems]
    first = layout_key(actuated[0])
    if any(layout_key(J) != first for J in actuated):
        return (np.array([J.T @ Bi for J, Bi in zip(actuated, B)]),
                np.array([J.T @ f for J, f in zip(actuated, fixed)]))
    J_T = stack_like(actuated).transpose(0, 2, 1)
    return np.matmul(J_T, B), stacked_matvec(J_T, fixed)


def _objective_scales(problems: list[ForceProblem], F_refs: np.ndarray) -> np.ndarray:
    """objective_scale(problem, F_ref) of each problem (b,): the same operations elementwise, the sum of the squared
    levers each problem's own np.add.reduce."""
    first = problems[0]
    if first.options.objective is not Objective.MIN_TORQUE:
        return np.array([objective_scale(p, F_ref) for p, F_ref in zip(problems, F_refs.tolist())])
    grasps = [p.analysis.grasp for p in problems]
    z = grasps[0].z
    if not z:
        return np.array([objective_scale(p, F_ref) for p, F_ref in zip(problems, F_refs.tolist())])
    lengths = np.array([g.length_scale for g in grasps])
    levers = np.where(np.array([g.actuated_prismatic for g in grasps]), 1.0, lengths[:, None])
    squares = levers * levers
    # each row's own np.add.reduce, as alone: it sums eight entries or more pairwise, which a segment sum does not
    means = np.array([float(np.add.reduce(row, axis=None)) for row in squares]) / z
    low, high = OBJECTIVE_SCALE_RANGE
    return np.minimum(np.maximum(F_refs * F_refs * means, low), high)

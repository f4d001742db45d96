"""The optimum an interior-point answer approximates, reached by Newton's method on the KKT equations, and the
certificate of whichever answer stands.

Clarabel stops inside the cones, a distance mu from the boundary. Along the surface of the active constraints the
objective is flat to first order, so an objective within 1e-10 of the optimum leaves the variables only within about
sqrt(1e-10) of it: two statements of one grasp (its contacts in another order, the grasp moved by a rigid motion)
stop at points up to 2e-6 apart in their forces, although the optimum of a strictly convex program is unique.

The polish takes POLISH_STEPS Newton steps from the interior-point answer (x, z) on the KKT equations of
min 1/2 x'Px + q'x s.t. Ax + s = b, s in K, with s = b - Ax:

    P x + q + A'z = 0,    s o z = 0 (each cone's Jordan product; s_r = 0 on zero cones),

where for a second-order cone (s0, s1) o (z0, z1) = (s'z, s0 z1 + z0 s1) and for an orthant row s_i z_i. Each step
solves the linearization

    [[P, A'], [-Arw(z) A, Arw(s) + d I]] (dx, dz) = -(P x + q + A'z, s o z),

Arw(v) = [[v0, v1'], [v1, v0 I]] the arrow matrix of each cone (an orthant row: v_i; a zero cone row: the identity
against A and nothing against z), d = DUAL_DAMPING. At a strictly complementary optimum this matrix is
non-singular, and the interior-point answer lies in the region where Newton's method converges quadratically: one
step takes a 1e-6 error in x to about 1e-12, the second to rounding. No active set is guessed: inactive cones keep
z -> 0, cones at their apex s -> 0, cones on their boundary both. The dampings change the step, not the equations,
so a converged point is the same KKT point. A solve that stopped short of its tolerances (NumericalError,
InsufficientProgress) is polished from its last iterate: the certificate, not the status, decides.

The polished (x, s, z) is kept when its KKT certificate passes to POLISHED_RTOL, at rounding level: then it is an
optimum to rounding (a KKT point of a convex program is optimal). A point left short of it, but closer than the
round before, takes another round of POLISH_STEPS from where it stands, up to POLISH_ROUNDS (an answer far from the
optimum, as Clarabel's are where the feasible set is thin, converges in the later rounds); one that stops getting
closer, or is still short after them, leaves the interior-point answer with its own certificate. Force programs are
polished, in the reduced and the full formulation alike (:func:`polishable`): min_force and min_torque, strictly
convex, so that their optimum is unique and the polished answer the same to rounding however the grasp is stated;
and both stages of max_margin, the best margin (a unique value, though its x is not: P = 0, so its step is damped on
x as along free directions) and the least-squares force that holds it, which is unique again. A full form's round
is one step (FULL_FORM_POLISH_STEPS): its system is the width of all its forces and rows.

The steps' systems are assembled by the compiled kernel (conic._kkt: from the cones' arrow structure, form after
form). A system up to COMPILED_MAX_WIDTH wide (Fig. 2's is 12, Fig. 3's 24) is solved there too, by Gaussian
elimination with partial pivoting (newton_steps). A wider one is solved by blocks where its pattern has them
(newton_steps_by_blocks, :func:`block_plan`): in a full form each finger's forces and cone rows are coupled to
nothing but themselves and the equalities, so 20 fingertips' system, 126 wide, is 20 blocks of 6 eliminated one by
one and a Schur complement of 6, about a sixth of the work of LAPACK's blocked LU of the whole (numpy's gesv over
the stack, newton_systems), which solves the wide systems without such blocks. A block whose LU meets a pivot below
BLOCK_PIVOT_RTOL of its entries has its step solved whole. Either way a form alone is a stack of one that runs the
same operations as in a batch, so the batch path and a single request get the same bits.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..components import component_labels
from ..linalg import contiguous_stack, solve_squares_unguarded
from . import _kkt
from .certificate import certificate_many, cone_plan
from .form import ConicForm, ConicResult

#: A polished answer is kept when every KKT residual of its certificate is below this (rounding, not convergence).
POLISHED_RTOL = 1e-11
#: Newton steps from the interior-point answer (see the module).
POLISH_STEPS = 2
#: The same for a full form, a round at a time: its system is n + m wide (the forces and every row: 127 for 20
#: fingertips, where an LU costs about a third of the interior-point solve), and one step from Clarabel's answer
#: leaves almost every one certified to rounding (610 of 640 20-fingertip answers; the other 30 took a second round).
FULL_FORM_POLISH_STEPS = 1
#: Rounds of POLISH_STEPS at most: a point that a round leaves short of POLISHED_RTOL, but closer than the round
#: before, takes the next round from where it stands. Where the cones leave the feasible set thin (max_margin's
#: least-squares stage, whose margins are held within a hair of the best one) Clarabel stops further off, at
#: residuals of 1e-7 to 1e-3, outside the region where two steps reach rounding: a second round takes most of them
#: there, the later ones the rest, and where the optimum is degenerate (Newton's convergence only linear, a fifth of
#: the residual a round) the sixth.
POLISH_ROUNDS = 6
#: Added to P's diagonal in the step of a form with free directions (lifted cone variables, which f does not see; and
#: every direction of max_margin's best-margin program, whose P is zero): along them only inactive cones, whose duals
#: tend to zero, constrain x, and an undamped step would move x there by the ratio of two vanishing quantities. In
#: the directions P sees (of order one by the forms' scaling) the damped step differs from Newton's by this relative
#: amount, which keeps its convergence quadratic to rounding in two steps.
FREE_DIRECTION_DAMPING = 1e-9
#: Added to Arw(s)'s diagonal in every step: where more constraints are active than the variables they hold (a
#: pyramid's apex, whose facets all meet there) the multipliers z are not unique and the undamped system singular.
DUAL_DAMPING = 1e-9
#: The widest Newton system (variables plus rows) solved whole by the compiled kernel's LU: the unblocked LU takes 3 us
#: at 24 wide against LAPACK's 6 through numpy. A wider system is solved by blocks where its pattern has them
#: (block_plan: 20 fingertips' full form, 126 wide, is 20 blocks of 6 and a border of 6: 20-30 us a step, against
#: 190-240 us for LAPACK's blocked LU of the whole system and 250 us for the unblocked one), else by LAPACK.
COMPILED_MAX_WIDTH = 64
#: Places of the Newton system that stay out of the blocks: variables that the rows of more than this many cones read.
BORDER_SPREAD = 2
#: A block or a border wider than this leaves the system to be solved whole (block_plan returns None).
BLOCK_MAX_WIDTH = 24
#: A block is eliminated alone when each pivot of its LU is at least this fraction of its largest entry; else its
#: step is solved whole (by the same LU as a narrow form's), so that a block near singularity, which a pivot from
#: outside it would have avoided, never decides the step.
BLOCK_PIVOT_RTOL = 1e-6


def polishable(form: ConicForm, result: ConicResult) -> bool:
    """Whether :func:`certified_answers` polishes ``result``: an interior-point answer (not the exact unconstrained
    optimum, which took no iteration) of a force program (min_force, min_torque, max_margin's best margin), whose
    builder keeps A dense beside its CSC arrays."""
    return ((form.quadratic or form.margin_index is not None) and form.A_dense is not None
            and result.kind in ("solved", "error") and result.iterations > 0 and result.x is not None)


def certified_answers(forms: list[ConicForm], results: list[ConicResult]) -> list[tuple[ConicResult, tuple]]:
    """(the answer, its certificate (residuals, '' or what fails)) of each candidate ``results[i]`` of ``forms[i]``:
    polished where :func:`polishable` and the polished point is certified to POLISHED_RTOL, else as it came."""
    out: list = [None] * len(forms)
    groups: dict[tuple, list[int]] = {}
    plain = []
    for index, (form, result) in enumerate(zip(forms, results)):
        if polishable(form, result):
            steps = FULL_FORM_POLISH_STEPS if form.formulation == "full" else POLISH_STEPS
            groups.setdefault((form.A.shape, tuple(form.cones), form.free_directions, form.quadratic, steps),
                              []).append(index)
        else:
            plain.append(index)
    for (*_, steps), members in groups.items():
        points = [results[i] for i in members]
        worst = [np.inf] * len(members)
        for _ in range(POLISH_ROUNDS):  # each round on the points the rounds before left short of rounding
            polished = _polished([forms[i] for i in members], points, steps)
            certified = certificate_many([forms[i] for i in members], [p.x for p in polished],
                                         [p.s for p in polished], [p.z for p in polished])
            short = []
            for index, answer, before, (residuals, failure) in zip(members, polished, worst, certified):
                largest = max(residuals.values())
                if not failure and largest <= POLISHED_RTOL:
                    out[index] = (answer, (residuals, failure))
                elif largest < before:  # closer than the round before: another round; else Newton diverges there
                    short.append((index, answer, largest))
                else:
                    plain.append(index)
            members, points, worst = [i for i, _, _ in short], [p for _, p, _ in short], [w for _, _, w in short]
            if not members:
                break
        plain.extend(members)
    certified = certificate_many([forms[i] for i in plain], [results[i].x for i in plain],
                                 [results[i].s for i in plain], [results[i].z for i in plain])
    for index, certificate in zip(plain, certified):
        out[index] = (results[index], certificate)
    return out


def _polished(forms: list[ConicForm], results: list[ConicResult], steps: int = POLISH_STEPS) -> list[ConicResult]:
    """The answers after ``steps`` Newton steps (forms of one structure; NaN where a step's system is singular, which
    fails the certificate): the compiled kernel's steps up to COMPILED_MAX_WIDTH; beyond it, by blocks where a
    form's pattern has them (block_plan), else the kernel's systems solved by LAPACK (_steps_whole)."""
    first = forms[0]
    m, n = first.A_dense.shape
    free_damping = FREE_DIRECTION_DAMPING if first.free_directions or not first.quadratic else 0.0
    stack, cones = contiguous_stack, cone_plan(tuple(first.cones))
    A, P = stack([f.A_dense for f in forms]), stack([f.P_dense for f in forms])
    q, b = stack([f.q for f in forms]), stack([f.b for f in forms])
    X0, Z0 = stack([r.x for r in results]), stack([r.z for r in results])
    if n + m <= COMPILED_MAX_WIDTH:
        X, S, Z = _kkt.newton_steps(A, P, q, b, X0, Z0, *cones, steps, free_damping, DUAL_DAMPING)
        return _answers(results, X, S, Z)
    # by blocks only where P holds every variable (a block's own system is then as well posed as the whole one):
    # with free directions, or max_margin's P = 0, a block's variables are held by the damping alone. Each form by
    # the plan of its own pattern (an exact zero can split a block), so that it gets the bits it gets alone.
    plans = ([block_plan(form.A_dense != 0.0, form.P_dense != 0.0, tuple(first.cones)) for form in forms]
             if first.quadratic and not first.free_directions else [None] * len(forms))
    groups: dict[int, list[int]] = {}
    for index, plan in enumerate(plans):
        groups.setdefault(id(plan), []).append(index)
    X, S, Z = np.empty_like(X0), np.empty((len(forms), m)), np.empty_like(Z0)
    for members in groups.values():
        plan, rows = plans[members[0]], members if len(members) < len(forms) else slice(None)
        X[rows], S[rows], Z[rows] = _steps_whole(A[rows], P[rows], q[rows], b[rows], X0[rows], Z0[rows], cones,
                                                 steps, free_damping) if plan is None else \
            _kkt.newton_steps_by_blocks(A[rows], P[rows], q[rows], b[rows], X0[rows], Z0[rows], *cones, steps,
                                        free_damping, DUAL_DAMPING, *plan, BLOCK_PIVOT_RTOL)
    return _answers(results, X, S, Z)


def _steps_whole(A, P, q, b, X0, Z0, cones, steps: int, free_damping: float) -> tuple:
    """(X, S, Z) after ``steps`` Newton steps of wide forms without blocks: the kernel's systems solved by LAPACK's
    gesv (one call for the stack, each matrix as alone)."""
    n = X0.shape[1]
    V = np.concatenate((X0, Z0), axis=1)
    # a diverging step (NaN where a system is singular) fails its certificate
    with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):
        for _ in range(steps):
            K, residual = _kkt.newton_systems(A, P, q, b, V, *cones, free_damping, DUAL_DAMPING)
            V = V - solve_squares_unguarded(K, residual)[:, :, 0]
    X, Z = np.ascontiguousarray(V[:, :n]), np.ascontiguousarray(V[:, n:])
    return X, _kkt.final_slacks(A, b, X, *cones), Z


def block_plan(A_pattern: np.ndarray, P_pattern: np.ndarray, cones: tuple) -> tuple | None:
    """(block_ptr, block_index, border_index) of _kkt.newton_steps_by_blocks for a form whose A and P are non-zero
    where ``A_pattern`` (m, n) and ``P_pattern`` (n, n) are, or None where a block or the border is wider than
    BLOCK_MAX_WIDTH (the step is then solved whole: a reduced form's rows read every variable). Cached by pattern
    (the same object for every form of one pattern): forms of one structure share it."""
    plan = _block_plan(np.packbits(A_pattern).tobytes(), A_pattern.shape, np.packbits(P_pattern).tobytes(), cones)
    block_ptr, _, border = plan
    if len(block_ptr) < 2 or np.diff(block_ptr).max() > BLOCK_MAX_WIDTH or border.size > BLOCK_MAX_WIDTH:
        return None
    return plan


@lru_cache(maxsize=64)
def _block_plan(A_bits: bytes, shape: tuple[int, int], P_bits: bytes, cones: tuple) -> tuple:
    """block_plan's blocks: the places of the Newton system (0..n-1 the variables, n + i row i's dual) that it
    couples, as connected components, once the border is set aside: the zero-cone rows (the equalities, whose rows
    read every force) and the variables that rows of more than BORDER_SPREAD cones read (max_margin's margin t).
    A cone couples its rows to each other (Arw(s), Arw(z)) and to every variable any of its rows reads (the lower
    rows are Arw(z) A); P couples variables; an orthant's rows are each a cone of one row."""
    m, n = shape
    A_pattern = np.unpackbits(np.frombuffer(A_bits, dtype=np.uint8), count=m * n).reshape(m, n).astype(bool)
    P_pattern = np.unpackbits(np.frombuffer(P_bits, dtype=np.uint8), count=n * n).reshape(n, n).astype(bool)
    units, border = [], []  # units: (rows, the variables they read), one per cone (each orthant row its own)
    start = 0
    for kind, dim in cones:
        rows = list(range(start, start + dim))
        if kind == "zero":
            border += [n + row for row in rows]
        elif kind == "nonneg" or dim == 1:
            units += [([row], np.flatnonzero(A_pattern[row])) for row in rows]
        else:
            units.append((rows, np.flatnonzero(A_pattern[start:start + dim].any(axis=0))))
        start += dim
    spread = np.zeros(n, dtype=int)
    for _, columns in units:
        spread[columns] += 1
    spread_out = np.flatnonzero(spread > BORDER_SPREAD)
    border += spread_out.tolist()
    kept = np.ones(n, dtype=bool)
    kept[spread_out] = False
    heads, tails = np.nonzero(P_pattern & kept[:, None] & kept[None, :])  # P's couplings (the diagonal joins nothing)
    heads, tails = [heads], [tails]
    for rows, columns in units:  # a cone's rows to its first row, and the variables they read to it
        places = np.concatenate((n + np.asarray(rows), columns[kept[columns]]))
        heads.append(np.full(places.size - 1, places[0]))
        tails.append(places[1:])
    labels = component_labels(n + m, np.concatenate(heads), np.concatenate(tails))
    in_border = np.zeros(n + m, dtype=bool)
    in_border[border] = True
    places = np.flatnonzero(~in_border)
    order = places[np.argsort(labels[places], kind="stable")]  # by component, each in the order of its places
    bounds = np.flatnonzero(np.diff(labels[order])) + 1
    block_ptr = np.concatenate(([0], bounds, [order.size]) if order.size else ([0],)).astype(np.intc)
    return block_ptr, order.astype(np.intc), np.array(border, dtype=np.intc)


def _answers(results: list[ConicResult], X: np.ndarray, S: np.ndarray, Z: np.ndarray) -> list[ConicResult]:
    """The polished (x, s, z) rows of X, S, Z as answers in place of ``results``."""
    return [ConicResult(r.kind, X[i], S[i], Z[i], r.iterations, r.solve_time,
                        r.message if r.message.endswith(", polished") else f"{r.message}, polished")
            for i, r in enumerate(results)]

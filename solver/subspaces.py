"""The four subspaces of the contact-force space R^n, their dimensions, and the grasp classification.

    Gamma_h2 = N(W) ∩ N(J^T)               uncontrollable internal forces  fh2
    Gamma_h1 = N(W) ⊖ Gamma_h2             controllable internal forces    fh1
    Gamma_p2 = N(J^T) ⊖ Gamma_h2           passive forces                  fp2
    Gamma_p1 = (N(W) + N(J^T))^⊥           active forces                   fp1

Metrics: rank decisions versus complements
-------------------------------------------
Two separate concerns.

*Rank decisions* are taken on dimensionless matrices, with lengths measured in the grasp's characteristic length
L (its RMS lever arm, ``Grasp.length_scale``):

    W~ = D_w W D_f^-1,   J~ = D_f^-1 J D_t,   f~ = D_f f,
    D_w = diag(1, 1, 1, 1/L, 1/L, 1/L),  D_f = diag(1 per force component, 1/L per moment component),
    D_t = diag(1/L per revolute joint, 1 per prismatic joint).

W~ and J~ are W and J with every length in units of L, so the ranks do not change with the length unit nor under
a rigid motion. The null spaces N(W) = D_f^-1 N(W~), N(J^T) = D_f^-1 N(J~^T) and Gamma_h2 are the same whatever
the scaling; only round-off depends on it.

*Complements* (⊖, ⊥), the split of a force and "fh2 at its nominal value" are taken in the grasp's metric
<f, g> = f^T C g (``solver.metric``; C = I by default, the paper's definition, or the contact compliance). With
R = C^(1/2) they are Euclidean complements in the coordinates f' = R f = T f~, T = R D_f^-1 (diagonal); the
``metric_bases`` below are orthonormal there. When T = I (point contacts, Euclidean metric) the scaled bases are
used as they are. Returned ``bases`` are orthonormal in the plain Euclidean sense of f (the API promises that);
the subspaces they span are those of the metric.

Rank policy
-----------
One threshold per analysis: tol = rank_tolerance * max(sigma_max(W~), sigma_max(J~)). It decides rank W, rank J
and rank(W~ Z_J) (Z_J an orthonormal basis of N(J~^T)), and rank A = rank J + rank(W~ Z_J) since A^T = [W; -J^T].
Every other dimension is derived from these three ranks, so the identities
p1+p2 = rank W, p1+h1 = rank J, h1+h2 = dim N(W), h2+p2 = dim N(J^T), p1+p2+h1+h2 = n hold exactly.

Computation (cost ~ n^2 for W's null space, linear in the fingers for J):
    W~ = U S V^T          -> rank W, R(W~^T) = V[:, :rW], N(W~) = Z_W = V[:, rW:]
    J~ by finger blocks   -> rank J, Z_J (J~ is block-diagonal once rows and columns are grouped by finger,
                             so one small SVD per finger replaces an n x m one; palm rows are all null)
    W~ Z_J = U_g S_g V_g^T -> Gamma_p2 = Z_J V_g[:, :p2] (the part of N(J^T) that W sees, orthogonal to
                             Gamma_h2), Gamma_h2 = Z_J V_g[:, p2:]
    Gamma_h1 = N(W) ⊖ Gamma_h2 (= Z_W itself when Gamma_h2 = 0; else a QR complement inside Z_W's coordinates)
    Gamma_p1 = {f in R(W~^T) : f ⊥ Gamma_p2} from the left null space of V[:, :rW]^T B_p2.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from .errors import InvalidOptionsError
from .grasp import Grasp
from .lazy import cached_property
from .linalg import (amax, layouts, q_factor, q_factor_stack, solve_square, solve_squares, stack_like, stacked_dots,
                     stacked_matvec, svd_full, svd_stack)
from .finger_blocks import BlockLayout, jacobian_blocks
from .metric import Metric

EUCLIDEAN = Metric.euclidean()

#: Default relative rank tolerance (times the largest singular value of the scaled W~ and J~).
DEFAULT_RANK_TOLERANCE = 1e-9


class GraspType(str, Enum):
    DEXTEROUS = "dexterous"  # Nc = 6
    INTERMEDIATE = "intermediate"  # 0 < Nc < 6
    POWER = "power"  # Nc = 0


SUBSPACE_NAMES = ("active", "passive", "controllable_internal", "uncontrollable_internal")


@dataclass(frozen=True)
class Components:
    """The unique split f = fp1 + fp2 + fh1 + fh2, each (n,) in the units of f."""

    active: np.ndarray
    passive: np.ndarray
    controllable_internal: np.ndarray
    uncontrollable_internal: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in SUBSPACE_NAMES}


@dataclass(frozen=True)
class Analysis:
    """Result of :func:`analyze`.

    ranks: rank W, rank J, rank A (A = [W^T -J], n x (6+m)).
    indeterminacy Ni = 6 - rank W; redundancy Nr = m - rank J; mobility M = m + 6 - rank A (eq. 17);
    connectivity Nc = M - Nr.
    bases: name -> (n, dim) orthonormal columns (Euclidean sense of f) spanning active (Gamma_p1), passive
    (Gamma_p2), controllable_internal (Gamma_h1), uncontrollable_internal (Gamma_h2) of the analysis' metric
    (formed on first use: for a non-Euclidean analysis they are four more QR factorizations, which an answer
    without bases never needs; the split and the optimizer use ``metric_bases``).
    threshold: the absolute singular-value threshold used on the rank-decision matrices W~, J~.
    """

    grasp: Grasp
    metric: Metric
    rank_W: int
    rank_J: int
    rank_A: int
    rank_tolerance: float
    threshold: float
    analysis_time: float
    # bases orthonormal in the metric coordinates f' = R f (R = C^(1/2)), for the split and the optimizer
    metric_bases: dict[str, np.ndarray] = field(repr=False)
    metric_sqrt: np.ndarray = field(repr=False)  # R (n,)
    to_metric: np.ndarray = field(repr=False)  # T = R D_f^-1 (n,): f' = T f~
    W_scaled: np.ndarray = field(repr=False)  # W~ (6, n), the rank-decision grasp matrix
    range_W_left: np.ndarray = field(repr=False)  # (6, rW) orthonormal basis of R(W~)
    range_W_right: np.ndarray = field(repr=False)  # (n, rW) orthonormal basis of R(W~^T)
    singular_W: np.ndarray = field(repr=False)  # (rW,) nonzero singular values of W~

    @property
    def force_scale(self) -> np.ndarray:
        """D_f diagonal (n,): 1 per force component, 1/L per moment component (rank decisions only)."""
        return self.grasp.scalings[0]

    @property
    def wrench_scale(self) -> np.ndarray:
        """D_w diagonal (6,): (1, 1, 1, 1/L, 1/L, 1/L) (rank decisions only)."""
        return self.grasp.scalings[1]

    @cached_property
    def bases(self) -> dict[str, np.ndarray]:
        if self.metric_is_identity:  # the scaled decomposition is the metric one, and Euclidean
            return self.metric_bases
        R = self.metric_sqrt
        return {name: _orthonormal(B / R[:, None]) for name, B in self.metric_bases.items()}  # orthonormal in f

    @cached_property
    def metric_is_identity(self) -> bool:
        """True when f' = f~ = f (point contacts, Euclidean metric): no coordinate change anywhere."""
        return _metric_is_identity(self.metric, self.grasp)

    @cached_property
    def controllable_basis(self) -> np.ndarray:
        """B_h1 (n, h1) in the coordinates of f: f = fixed + B_h1 y sweeps exactly the controllable internal forces
        (the metric basis mapped back from f' = R f; orthonormal only for the Euclidean metric)."""
        B = self.metric_bases["controllable_internal"]
        return B if self.metric_is_identity else B / self.metric_sqrt[:, None]

    @cached_property
    def equilibrium_rows(self) -> np.ndarray:
        """E = U_r^T D_w W (rW, n): rank W independent rows of the equilibrium W f + w = 0 (E f = -U_r^T D_w w)."""
        return self.range_W_left.T @ (self.wrench_scale[:, None] * self.grasp.W)

    # --- dimensions and classification -------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.grasp.n

    @cached_property
    def m(self) -> int:
        """Number of independent inputs z (the joints, or the actuators of a coupled hand): the m of every
        rank and dimension formula (read by most of the numbers below: kept)."""
        return self.grasp.z

    @property
    def indeterminacy(self) -> int:
        return 6 - self.rank_W

    @property
    def redundancy(self) -> int:
        return self.m - self.rank_J

    @property
    def mobility(self) -> int:
        return self.m + 6 - self.rank_A

    @property
    def connectivity(self) -> int:
        return self.mobility - self.redundancy

    @property
    def dims(self) -> dict[str, int]:
        return {name: int(self.metric_bases[name].shape[1]) for name in SUBSPACE_NAMES}

    @property
    def grasp_type(self) -> GraspType:
        nc = self.connectivity
        if nc == 6:
            return GraspType.DEXTEROUS
        if nc == 0:
            return GraspType.POWER
        return GraspType.INTERMEDIATE

    @property
    def classes(self) -> dict[str, bool]:
        """Handbook grasp classes: redundant (Nr > 0), indeterminate (Ni > 0), graspable (dim N(W) > 0),
        defective (dim N(J^T) > 0)."""
        return {
            "redundant": self.redundancy > 0,
            "indeterminate": self.indeterminacy > 0,
            "graspable": self.n - self.rank_W > 0,
            "defective": self.n - self.rank_J > 0,
        }

    # --- forces ------------------------------------------------------------------------------------
    @cached_property
    def _basis_p(self) -> np.ndarray:
        """[Q_p1 Q_p2] (n, rW): a basis of Gamma_p1 ⊕ Gamma_p2 in metric coordinates f'."""
        B = self.metric_bases
        if B["passive"].shape[1] == 0:
            return B["active"]
        return np.hstack((B["active"], B["passive"]))

    @cached_property
    def _particular_map(self) -> np.ndarray:
        """(rW, 6) map from the scaled wrench D_w W f to the coefficients of f's particular part in [Q_p1 Q_p2].

        With f~ = T^-1 Q_p c: W~ f~ = U_r S_r (V_r^T T^-1 Q_p) c, and V_r^T T^-1 Q_p (rW x rW) is invertible
        because W is one-to-one on Gamma_p1 ⊕ Gamma_p2. Without passive forces and with T = I, Q_p = V_r and the
        coupling is the identity.
        """
        rhs = self.range_W_left.T / self.singular_W[:, None]
        if rhs.shape[0] == 0:
            return rhs
        if self.metric_is_identity and self.metric_bases["passive"].shape[1] == 0:
            return rhs
        basis = self._basis_p if self.metric_is_identity else self._basis_p / self.to_metric[:, None]
        coupling = self.range_W_right.T @ basis
        solution = solve_square(coupling, rhs)
        if solution is None:  # pragma: no cover - singular only if the rank policy was violated
            return np.linalg.lstsq(coupling, rhs, rcond=None)[0]
        return solution

    def particular_force(self, wrench: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """fp (n,) in Gamma_p1 ⊕ Gamma_p2 with W fp + w_balanced = 0, for external wrench ``w`` (6,) [N, N·m].

        Returns (fp, unbalanced_wrench (6,), relative size of the unbalanced part), where the unbalanced part
        is the component of w outside R(W) (measured in the scaled metric, reported in [N, N·m]).
        """
        w_scaled = self.wrench_scale * np.asarray(wrench, dtype=float)
        in_range = self.range_W_left @ (self.range_W_left.T @ w_scaled)
        outside = w_scaled - in_range
        norm = math.sqrt(float(w_scaled @ w_scaled))
        relative = math.sqrt(float(outside @ outside)) / norm if norm > 0 else 0.0
        fp_metric = self._basis_p @ (self._particular_map @ (-in_range))
        fp = fp_metric if self.metric_is_identity else fp_metric / self.metric_sqrt
        return fp, outside / self.wrench_scale, relative

    def split(self, f: np.ndarray) -> Components:
        """The unique split of ``f`` (n,) into its four components (oblique in general).

        fp = fp1 + fp2 is the part of f in Gamma_p1 ⊕ Gamma_p2 that produces the same wrench as f; the rest,
        fh = f - fp, lies in N(W) = Gamma_h1 ⊕ Gamma_h2, an orthogonal sum in the grasp's metric, so fh1 is the
        metric projection of fh on Gamma_h1.
        """
        f = np.asarray(f, dtype=float)
        if f.shape != (self.n,):
            raise InvalidOptionsError(f"must have n = {self.n} entries", field="contact_forces")
        B = self.metric_bases
        coeffs = self._particular_map @ (self.wrench_scale * (self.grasp.W @ f))
        p1 = B["active"].shape[1]
        fp1 = B["active"] @ coeffs[:p1]
        fp2 = B["passive"] @ coeffs[p1:]
        identity = self.metric_is_identity
        fh = (f if identity else self.metric_sqrt * f) - fp1 - fp2
        fh1 = B["controllable_internal"] @ (B["controllable_internal"].T @ fh)
        fh2 = fh - fh1
        if identity:
            return Components(active=fp1, passive=fp2, controllable_internal=fh1, uncontrollable_internal=fh2)
        inv = 1.0 / self.metric_sqrt
        return Components(active=fp1 * inv, passive=fp2 * inv, controllable_internal=fh1 * inv,
                          uncontrollable_internal=fh2 * inv)


def particular_forces(analyses: list[Analysis], wrenches: list[np.ndarray]) -> list:
    """Analysis.particular_force(wrench) of each pair, or the exception it raises: analyses of one shape (n, rank W,
    the metric's kind, each matrix's layout) take theirs together, the same products as stacked matrix-vector
    matmuls (one BLAS call per grasp, as alone) and the same dots, so each is the one particular_force gives."""
    out: list = [None] * len(analyses)
    groups: dict[tuple, list[int]] = {}
    for index, analysis in enumerate(analyses):
        try:
            key = (analysis.n, analysis.rank_W, analysis.metric_is_identity,
                   layouts(analysis.range_W_left, analysis._basis_p, analysis._particular_map))
            groups.setdefault(key, []).append(index)
        except Exception as exc:  # noqa: BLE001 - the item's own error
            out[index] = exc
    for members in groups.values():
        if len(members) == 1:
            i = members[0]
            try:
                out[i] = analyses[i].particular_force(wrenches[i])
            except Exception as exc:  # noqa: BLE001
                out[i] = exc
            continue
        for i, result in zip(members, _particular_stack([analyses[i] for i in members],
                                                        np.array([wrenches[i] for i in members], dtype=float))):
            out[i] = result
    return out


def _particular_stack(analyses: list[Analysis], wrenches: np.ndarray) -> list[tuple]:
    wrench_scale = np.array([a.wrench_scale for a in analyses])
    w_scaled = wrench_scale * wrenches
    U = stack_like([a.range_W_left for a in analyses])
    in_range = stacked_matvec(U, stacked_matvec(U.transpose(0, 2, 1), w_scaled))
    outside = w_scaled - in_range
    fp_metric = stacked_matvec(stack_like([a._basis_p for a in analyses]),
                      stacked_matvec(stack_like([a._particular_map for a in analyses]), -in_range))
    fp = fp_metric if analyses[0].metric_is_identity else fp_metric / np.array([a.metric_sqrt for a in analyses])
    unbalanced = outside / wrench_scale
    out = []
    squares = zip(stacked_dots(w_scaled, w_scaled), stacked_dots(outside, outside))
    for b, (w_squared, outside_squared) in enumerate(squares):
        norm = math.sqrt(w_squared)
        out.append((fp[b], unbalanced[b], math.sqrt(outside_squared) / norm if norm > 0 else 0.0))
    return out


def split_key(analysis: Analysis) -> tuple:
    """What the analyses split together (split_many) share: shapes, the metric's kind and each matrix's layout."""
    bases = analysis.metric_bases
    return (analysis.n, analysis.rank_W, analysis.metric_is_identity,
            layouts(*[bases[name] for name in SUBSPACE_NAMES], analysis._particular_map, analysis.grasp.W))


def split_many(analyses: list[Analysis], forces: np.ndarray) -> list[Components]:
    """Analysis.split of forces[i] (b, n) for analyses of one split_key: the same products, as one stacked matmul
    each (one BLAS call per grasp, on matrices laid out as alone: linalg.stack_like), so each split is the one
    Analysis.split gives, to the last bit."""
    first = analyses[0]
    identity = first.metric_is_identity
    p1 = first.metric_bases["active"].shape[1]

    def stack(name: str) -> np.ndarray:
        return stack_like([a.metric_bases[name] for a in analyses])

    produced = stacked_matvec(stack_like([a.grasp.W for a in analyses]), forces)
    coeffs = stacked_matvec(stack_like([a._particular_map for a in analyses]),
                   np.array([a.wrench_scale for a in analyses]) * produced)
    # contiguous coefficient rows: BLAS reads a strided vector in another order
    fp1 = stacked_matvec(stack("active"), np.ascontiguousarray(coeffs[:, :p1]))
    fp2 = stacked_matvec(stack("passive"), np.ascontiguousarray(coeffs[:, p1:]))
    metric_sqrt = None if identity else np.array([a.metric_sqrt for a in analyses])
    fh = (forces if identity else metric_sqrt * forces) - fp1 - fp2
    B_h1 = stack("controllable_internal")
    fh1 = stacked_matvec(B_h1, stacked_matvec(B_h1.transpose(0, 2, 1), fh))
    fh2 = fh - fh1
    if identity:
        return [Components(active=fp1[b], passive=fp2[b], controllable_internal=fh1[b], uncontrollable_internal=fh2[b])
                for b in range(len(analyses))]
    inv = 1.0 / metric_sqrt
    return [Components(active=fp1[b] * inv[b], passive=fp2[b] * inv[b], controllable_internal=fh1[b] * inv[b],
                       uncontrollable_internal=fh2[b] * inv[b]) for b in range(len(analyses))]


def _rank(s: np.ndarray, threshold: float) -> int:
    return int(np.count_nonzero(s > threshold))


#: Below this many rows J is decomposed with one SVD; above, finger block by finger block.
BLOCK_SVD_MIN_ROWS = 48


def _block_svds(J_s: np.ndarray, layout: BlockLayout) -> list[tuple[tuple[int, ...], np.ndarray, np.ndarray, np.ndarray]]:
    """Per group of blocks of one shape (identical fingers): (block numbers, rows (b, r), U (b, r, r), s (b, min(r, c)));
    one gather and one batched SVD serve the whole group."""
    out = []
    for (r, c), indices, group_rows, group_cols in layout.groups:
        if r == 0 or c == 0:
            out.append((indices, group_rows, np.broadcast_to(np.eye(r), (len(indices), r, r)),
                        np.zeros((len(indices), 0))))
            continue
        stack = J_s[group_rows[:, :, None], group_cols[:, None, :]]  # (b, r, c): each block of the group
        U, sv, _ = np.linalg.svd(stack, full_matrices=True)
        out.append((indices, group_rows, U, sv))
    return out


def _block_null_space(n: int, groups: list, free_rows: np.ndarray, threshold: float) -> tuple[np.ndarray, int]:
    """Z_J (n, n - rank J~) and rank J~ from the blocks' SVDs: each block's left singular vectors past its rank,
    placed on the block's rows, blocks in their order (a function of the pattern), then one unit column per free row
    (rows in no block: all-zero rows of J~)."""
    count = sum(len(indices) for indices, *_ in groups)
    extras = np.zeros(count, dtype=np.intp)
    ranks = []
    for indices, rows, _U, sv in groups:
        k = np.count_nonzero(sv > threshold, axis=1)  # each block's rank
        ranks.append(k)
        extras[list(indices)] = rows.shape[1] - k
    offsets = np.zeros(count + 1, dtype=np.intp)
    np.cumsum(extras, out=offsets[1:])
    rank = int(sum(int(k.sum()) for k in ranks))
    null_jt = np.zeros((n, n - rank))
    for (indices, rows, U, _sv), k in zip(groups, ranks):
        r = rows.shape[1]
        if r == 0 or not (k < r).any():
            continue
        if (k == k[0]).all():  # one rank for the group: one assignment for all its blocks
            extra = r - int(k[0])
            columns = offsets[list(indices)][:, None] + np.arange(extra)
            null_jt[rows[:, :, None], columns[:, None, :]] = U[:, :, r - extra:]
        else:
            for b, i in enumerate(indices):
                extra = r - int(k[b])
                if extra:
                    null_jt[rows[b], offsets[i]:offsets[i] + extra] = U[b][:, r - extra:]
    column = int(offsets[-1])
    null_jt[free_rows, column + np.arange(free_rows.size)] = 1.0
    return null_jt, rank


def analyze(grasp: Grasp, rank_tolerance: float = DEFAULT_RANK_TOLERANCE, metric: Metric | None = None) -> Analysis:
    """Decompose R^n into the four subspaces of ``grasp`` and classify it (see the module docstring).

    ``metric``: the inner product of the complements (default Euclidean, the paper's definition).
    """
    return analyze_many([grasp], rank_tolerance, [metric])[0]


#: Grasps decomposed together in one stack of SVDs (a batch's chunk is cut into stacks of at most this many).
STACK_SIZE = 256


def analyze_many(grasps: list[Grasp], rank_tolerance: float = DEFAULT_RANK_TOLERANCE,
                 metrics: list[Metric | None] | None = None) -> list[Analysis]:
    """:func:`analyze` of each grasp, the answers bit for bit those of one grasp at a time.

    Grasps of one shape (n, m) whose J~ is decomposed with one SVD (n < BLOCK_SVD_MIN_ROWS) are scaled and
    decomposed together: numpy's LAPACK gufuncs factor each matrix of a stack exactly as they factor it alone, so a
    stack only saves the per-call overhead of the scaling, the two SVDs and the rank decisions (the head). The null
    spaces and complements that follow (the tail) are formed together for grasps of one set of ranks and one
    metric kind (_stacked_tails), grasp by grasp for the others.
    """
    if not (rank_tolerance > 0.0 and rank_tolerance < 1.0):
        raise InvalidOptionsError("must be a number in (0, 1)", field="options.rank_tolerance")
    metrics = [None] * len(grasps) if metrics is None else metrics
    heads: list = [None] * len(grasps)
    groups: dict[tuple[int, int], list[int]] = {}
    for index, grasp in enumerate(grasps):
        n, m = grasp.n, grasp.z
        if m == 0:
            heads[index] = _head(grasp, rank_tolerance)
        elif n < BLOCK_SVD_MIN_ROWS:
            groups.setdefault((n, m), []).append(index)
        else:  # one stack per pattern of J (a hand's topology): its blocks' SVDs in one call
            groups.setdefault((n, m, np.packbits(grasp.J_act != 0, axis=None).tobytes()), []).append(index)
    for key, members in groups.items():
        for first in range(0, len(members), STACK_SIZE):
            chunk = members[first:first + STACK_SIZE]
            stacked = (_stacked_heads if len(key) == 2 else _stacked_block_heads)
            for index, head in zip(chunk, stacked([grasps[i] for i in chunk], rank_tolerance)):
                heads[index] = head
    return _tails(grasps, [metric or EUCLIDEAN for metric in metrics], rank_tolerance, heads)


@dataclass(frozen=True)
class _Head:
    """What the rank decisions of one grasp give the rest of its analysis."""

    W_s: np.ndarray  # W~ (6, n)
    U_w: np.ndarray
    s_w: np.ndarray
    Vt_w: np.ndarray
    threshold: float
    r_w: int
    r_j: int
    null_jt: np.ndarray  # Z_J (n, n - rank J~)
    seconds: float  # the time it took (its share of a stack's)


def _scaled(grasp: Grasp) -> tuple[np.ndarray, np.ndarray]:
    force_scale, wrench_scale, joint_scale = grasp.scalings
    return (grasp.W * (wrench_scale[:, None] / force_scale[None, :]),
            grasp.J_act * ((1.0 / force_scale)[:, None] * joint_scale[None, :]))


def _threshold(rank_tolerance: float, s_w: np.ndarray, sigma_j: float) -> float:
    scale = max(float(s_w[0]) if s_w.size else 0.0, sigma_j)
    return rank_tolerance * scale if scale > 0 else rank_tolerance


def _head(grasp: Grasp, rank_tolerance: float) -> _Head:
    """The rank decisions of one grasp: J~ by one SVD, or (large grasps) one per finger block (the same singular
    values and null space)."""
    start = time.perf_counter()
    n, m = grasp.n, grasp.z
    W_s, J_s = _scaled(grasp)
    U_w, s_w, Vt_w = svd_full(W_s)
    if n < BLOCK_SVD_MIN_ROWS or m == 0:
        U_j, s_j, _ = svd_full(J_s)
        blocks = None
    else:
        layout = jacobian_blocks(J_s)
        blocks = _block_svds(J_s, layout)
        s_j = np.concatenate([sv.ravel() for *_, sv in blocks]) if blocks else np.zeros(0)
    threshold = _threshold(rank_tolerance, s_w, amax(s_j) if s_j.size else 0.0)
    r_w = _rank(s_w, threshold)
    if blocks is None:
        r_j = _rank(s_j, threshold)
        null_jt = U_j[:, r_j:]
    else:
        null_jt, r_j = _block_null_space(n, blocks, layout.free_rows, threshold)
    return _Head(W_s, U_w, s_w, Vt_w, threshold, r_w, r_j, null_jt, time.perf_counter() - start)


def _stacked_heads(grasps: list[Grasp], rank_tolerance: float) -> list[_Head]:
    """_head of grasps of one shape (n, m), m > 0 and n < BLOCK_SVD_MIN_ROWS, with one SVD call per matrix kind
    for the whole stack; a grasp whose SVD did not converge (NaN) is decomposed alone (svd_full's fallback). The
    scaling and the rank decisions are the single grasp's elementwise operations and exact maxima, on (b, ...)
    arrays."""
    start = time.perf_counter()
    if len(grasps) == 1:
        return [_head(grasps[0], rank_tolerance)]
    W_stack, J_stack = _scaled_stacks(grasps)
    U_w, s_w, Vt_w = svd_stack(W_stack)
    U_j, s_j, _ = svd_stack(J_stack)
    converged = (s_w[:, 0] == s_w[:, 0]) & (s_j[:, 0] == s_j[:, 0])
    with np.errstate(invalid="ignore"):  # the NaN rows are decomposed alone below
        thresholds, ranks_w = _stacked_thresholds(rank_tolerance, s_w, s_j.max(axis=1))
        ranks_j = np.count_nonzero(s_j > thresholds[:, None], axis=1).tolist()
    share = (time.perf_counter() - start) / len(grasps)
    heads = []
    for b, (grasp, ok, threshold, r_w, r_j) in enumerate(zip(grasps, converged.tolist(), thresholds.tolist(), ranks_w,
                                                             ranks_j)):
        if not ok:  # gesdd did not converge: svd_full decides
            heads.append(_head(grasp, rank_tolerance))
            continue
        heads.append(_Head(W_stack[b], U_w[b], s_w[b], Vt_w[b], threshold, r_w, r_j, U_j[b][:, r_j:], share))
    return heads


def _stacked_block_heads(grasps: list[Grasp], rank_tolerance: float) -> list[_Head]:
    """_head of grasps of one shape (n, m), n >= BLOCK_SVD_MIN_ROWS, m > 0, whose J has one non-zero pattern (one
    BlockLayout): the SVDs of W~ in one call, and those of every finger block of every grasp in one call per block
    shape, each matrix factored as alone. The threshold and the ranks are the single grasp's exact maxima and counts
    on (b, ...) arrays; Z_J is formed per grasp (_block_null_space), or at once where no block loses rank (then Z_J is
    the free rows' unit columns). A grasp with an SVD that did not converge takes _head (which decides)."""
    start = time.perf_counter()
    if len(grasps) == 1:
        return [_head(grasps[0], rank_tolerance)]
    count, n = len(grasps), grasps[0].n
    W_stack, J_stack = _scaled_stacks(grasps)
    pattern = J_stack != 0
    if not (pattern == pattern[0]).all():  # scaled to another pattern (an underflow): each grasp alone
        return [_head(grasp, rank_tolerance) for grasp in grasps]
    layout = jacobian_blocks(J_stack[0])
    U_w, s_w, Vt_w = svd_stack(W_stack)
    converged = s_w[:, 0] == s_w[:, 0]
    sigma_j = np.zeros(count)
    groups = []  # per block shape: (block numbers, rows (g, r), U (b, g, r, r), s (b, g, k))
    for (r, c), indices, group_rows, group_cols in layout.groups:
        if r == 0:  # columns of no row (a finger without contacts): no singular value, nothing to lose
            groups.append((indices, group_rows, np.zeros((count, len(indices), 0, 0)), np.zeros((count, len(indices), 0))))
            continue
        if c == 0:  # (a block's rows have an entry each, so it has columns: never taken)
            return [_head(grasp, rank_tolerance) for grasp in grasps]
        blocks = J_stack[:, group_rows[:, :, None], group_cols[:, None, :]]  # (b, g, r, c)
        U, sv, _ = svd_stack(blocks.reshape(-1, r, c))
        U, sv = U.reshape(count, len(indices), r, r), sv.reshape(count, len(indices), -1)
        with np.errstate(invalid="ignore"):  # NaN rows: not converged, decomposed alone below
            converged &= np.isfinite(np.add.reduce(sv, axis=(1, 2)))
            sigma_j = np.maximum(sigma_j, sv.max(axis=(1, 2)))  # exact maxima: amax of the concatenated values
        groups.append((indices, group_rows, U, sv))
    with np.errstate(invalid="ignore"):
        thresholds, ranks_w = _stacked_thresholds(rank_tolerance, s_w, sigma_j)
        block_ranks = [np.count_nonzero(sv > thresholds[:, None, None], axis=2) for _, _, _, sv in groups]
        full = np.ones(count, dtype=bool)
        for (indices, group_rows, _, _), k in zip(groups, block_ranks):
            full &= (k == group_rows.shape[1]).all(axis=1)
    free_rows = layout.free_rows
    full_rank = sum(group_rows.size for _, group_rows, _, _ in groups)  # every block's rank its row count
    share = (time.perf_counter() - start) / count
    heads = []
    for b, (grasp, ok, threshold, r_w, is_full) in enumerate(zip(grasps, converged.tolist(), thresholds.tolist(),
                                                                 ranks_w, full.tolist())):
        if not ok:  # gesdd did not converge: _head (svd_full, np.linalg.svd) decides
            heads.append(_head(grasp, rank_tolerance))
            continue
        if is_full:  # no block has a null direction: Z_J is the free rows' unit columns (_block_null_space's)
            null_jt = np.zeros((n, n - full_rank))
            null_jt[free_rows, np.arange(free_rows.size)] = 1.0
            r_j = full_rank
        else:
            null_jt, r_j = _block_null_space(n, [(indices, rows, U[b], sv[b]) for indices, rows, U, sv in groups],
                                             free_rows, threshold)
        heads.append(_Head(W_stack[b], U_w[b], s_w[b], Vt_w[b], threshold, r_w, r_j, null_jt, share))
    return heads


def _scaled_stacks(grasps: list[Grasp]) -> tuple[np.ndarray, np.ndarray]:
    """_scaled of each grasp of one shape: the stacks W~ (b, 6, n) and J~ (b, n, m), the same elementwise operations."""
    force_scale, wrench_scale, joint_scale = _stacked_scalings(grasps)
    W_stack = np.array([grasp.W for grasp in grasps]) * (wrench_scale[:, :, None] / force_scale[:, None, :])
    J_stack = np.array([grasp.J_act for grasp in grasps]) * ((1.0 / force_scale)[:, :, None] * joint_scale[:, None, :])
    return W_stack, J_stack


def _stacked_thresholds(rank_tolerance: float, s_w: np.ndarray, sigma_j: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """_threshold of each grasp of a stack from W~'s singular values (b, k) and J~'s largest (b,), and rank W~ by it."""
    scale = np.maximum(s_w[:, 0], sigma_j)  # _threshold's max(sigma_max(W~), sigma_max(J~))
    thresholds = np.where(scale > 0, rank_tolerance * scale, rank_tolerance)
    return thresholds, np.count_nonzero(s_w > thresholds[:, None], axis=1).tolist()


def _stacked_scalings(grasps: list[Grasp]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grasp.scalings of grasps of one shape as (b, n), (b, 6) and (b, m) stacks, each row the grasp's own (the same
    elementwise operations on the stacked lengths), and handed to the grasps that have not formed theirs yet."""
    if any("scalings" in grasp.__dict__ for grasp in grasps):  # formed already: those are the grasps' values
        scalings = [grasp.scalings for grasp in grasps]
        return tuple(np.array([s[i] for s in scalings]) for i in range(3))
    inverse = (1.0 / np.array([grasp.length_scale for grasp in grasps]))[:, None]
    force_scale = np.where(np.array([grasp.moment_mask for grasp in grasps]), inverse, 1.0)  # shapes, not structures
    wrench_scale = np.ones((len(grasps), 6))
    wrench_scale[:, 3:] = inverse
    joint_scale = np.where(np.array([grasp.actuated_prismatic for grasp in grasps]), 1.0, inverse)
    for grasp, f, w, j in zip(grasps, force_scale, wrench_scale, joint_scale):
        grasp.__dict__["scalings"] = (f, w, j)  # what its cached property would have formed, bit for bit
    return force_scale, wrench_scale, joint_scale


def _tails(grasps: list[Grasp], metrics: list[Metric], rank_tolerance: float, heads: list[_Head]) -> list[Analysis]:
    """_tail of each grasp. Grasps of one shape, one set of rank decisions and one metric kind, whose heads are laid
    out alike, take theirs together (_stacked_tails); a group the stack cannot take (a rank that differs after the
    SVD of W~ Z_J, a factorization that does not converge) and every other grasp take _tail."""
    if len(grasps) == 1:  # one grasp (a single request): its tail, without a stack's bookkeeping
        return [_tail(grasps[0], metrics[0], rank_tolerance, heads[0])]
    out: list[Analysis | None] = [None] * len(grasps)
    groups: dict[tuple, list[int]] = {}
    for index, (grasp, metric, head) in enumerate(zip(grasps, metrics, heads)):
        key = (grasp.n, head.r_w, head.r_j, _metric_is_identity(metric, grasp), metric.is_euclidean,
               layouts(head.W_s, head.Vt_w, head.U_w, head.null_jt))
        groups.setdefault(key, []).append(index)
    for members in groups.values():
        if len(members) < 2:
            continue
        try:
            analyses = _stacked_tails([grasps[i] for i in members], [metrics[i] for i in members], rank_tolerance,
                                      [heads[i] for i in members])
        except _Unstackable:
            continue
        for index, analysis in zip(members, analyses):
            out[index] = analysis
    return [_tail(grasp, metric, rank_tolerance, head) if analysis is None else analysis
            for grasp, metric, head, analysis in zip(grasps, metrics, heads, out)]


class _Unstackable(Exception):
    """The grasps of a stack part ways (a rank, a factorization): each takes its own tail."""


def _stacked_tails(grasps: list[Grasp], metrics: list[Metric], rank_tolerance: float,
                   heads: list[_Head]) -> list[Analysis]:
    """_tail of grasps whose heads share n, rank W~, rank J~, the metric's kind and layouts: each
    product one BLAS call per grasp on matrices laid out as alone (linalg.stack_like), each SVD and QR one gufunc
    call for the stack (each matrix factored as alone), so each analysis is _tail's to the last bit."""
    start = time.perf_counter()
    first, count = heads[0], len(heads)
    n, r_w, r_j = grasps[0].n, first.r_w, first.r_j
    W_s = stack_like([h.W_s for h in heads])
    Z_J = stack_like([h.null_jt for h in heads])
    V_w = stack_like([h.Vt_w for h in heads]).transpose(0, 2, 1)
    range_right, null_w = V_w[:, :, :r_w], V_w[:, :, r_w:]
    if Z_J.shape[2]:  # Gamma_p2 / Gamma_h2 inside N(J^T): right singular vectors of W~ Z_J
        s_g, Vt_g = _converged_svds(np.matmul(W_s, Z_J))[1:]
        thresholds = np.array([h.threshold for h in heads])
        p2s = np.count_nonzero(s_g > thresholds[:, None], axis=1)
        p2 = min(max(int(p2s[0]), r_w - r_j, 0), r_w, n - r_j)
        if any(min(max(int(p), r_w - r_j, 0), r_w, n - r_j) != p2 for p in p2s.tolist()):
            raise _Unstackable()
        B_p2 = np.matmul(Z_J, Vt_g[:, :p2].transpose(0, 2, 1))
        B_h2 = np.matmul(Z_J, Vt_g[:, p2:].transpose(0, 2, 1))
    else:  # J~^T one-to-one (a fingertip grasp): no passive and no uncontrollable internal force
        p2 = 0
        B_p2 = B_h2 = np.zeros((count, n, 0))
    r_a = r_j + p2
    p1 = r_w + r_j - r_a
    R = [metric.sqrt(n) for metric in metrics]
    T = [r / grasp.scalings[0] for r, grasp in zip(R, grasps)]  # f' = T f~
    if _metric_is_identity(metrics[0], grasps[0]):
        bases = _complements_stack(null_w, B_p2, B_h2, range_right, p1, p2)
    else:
        T_stack = np.array(T)[:, :, None]
        Q_h2 = _orthonormal_stack(T_stack * B_h2)
        Q_p2 = _complement_within_stack(_orthonormal_stack(T_stack * Z_J), Q_h2) if p2 else None
        bases = _complements_stack(_orthonormal_stack(T_stack * null_w), Q_p2, Q_h2,
                                   _orthonormal_stack(range_right / T_stack) if p1 else None, p1, p2)
    maps = _stacked_particular_maps(heads, bases, T, range_right, metrics[0], grasps[0]) if r_w and p2 else None
    share = (time.perf_counter() - start) / count
    analyses = [Analysis(grasp=grasp, metric=metric, rank_W=r_w, rank_J=r_j, rank_A=r_a, rank_tolerance=rank_tolerance,
                         threshold=head.threshold, analysis_time=head.seconds + share, metric_bases={
                             name: basis[b] for name, basis in bases.items()}, metric_sqrt=R[b], to_metric=T[b],
                         W_scaled=head.W_s, range_W_left=head.U_w[:, :r_w], range_W_right=range_right[b],
                         singular_W=head.s_w[:r_w])
                for b, (grasp, metric, head) in enumerate(zip(grasps, metrics, heads))]
    if maps is not None:
        for analysis, formed in zip(analyses, maps):
            if formed is not None:  # what the cached properties would have formed, bit for bit
                analysis.__dict__["_basis_p"], analysis.__dict__["_particular_map"] = formed
    return analyses


def _stacked_particular_maps(heads: list[_Head], bases: dict[str, np.ndarray], T: list[np.ndarray],
                             range_right: np.ndarray, metric: Metric, grasp: Grasp) -> list[tuple | None]:
    """(Analysis._basis_p, Analysis._particular_map) of each grasp of a stacked tail with passive forces (where the
    map takes a solve): the solves one gesv gufunc call (each matrix solved as alone), the rest the properties' own
    expressions; None where the coupling is singular (the analysis then forms both itself)."""
    r_w = heads[0].r_w
    basis_p = np.concatenate((bases["active"], bases["passive"]), axis=2)  # np.hstack's contiguous rows, each
    identity = _metric_is_identity(metric, grasp)
    couplings, rhss = [], []
    for b, head in enumerate(heads):
        rhss.append(head.U_w[:, :r_w].T / head.s_w[:r_w][:, None])
        basis = basis_p[b] if identity else basis_p[b] / T[b][:, None]
        couplings.append(range_right[b].T @ basis)
    solutions = solve_squares(np.array(couplings), np.array(rhss))
    finite = np.isfinite(np.add.reduce(solutions, axis=(1, 2))).tolist()
    return [(basis_p[b], solutions[b]) if ok else None for b, ok in enumerate(finite)]


def _converged_svds(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """svd_stack of ``a`` (b, r, c), r, c > 0; _Unstackable where gesdd did not converge (svd_full decides)."""
    U, s, Vt = svd_stack(a)
    if not np.all(s[:, 0] == s[:, 0]):
        raise _Unstackable()
    return U, s, Vt


def _orthonormal_stack(B: np.ndarray) -> np.ndarray:
    """_orthonormal of each matrix of a stack (b, r, c)."""
    return B if B.shape[2] == 0 else q_factor_stack(B)


def _complement_within_stack(Q_big: np.ndarray, Q_small: np.ndarray) -> np.ndarray:
    """_complement_within of each pair of a stack."""
    s = Q_small.shape[2]
    if s == 0:
        return Q_big
    coords = np.matmul(Q_big.transpose(0, 2, 1), Q_small)
    return np.matmul(Q_big, q_factor_stack(coords, complete=True)[:, :, s:])


def _complements_stack(null_w: np.ndarray, B_p2: np.ndarray | None, B_h2: np.ndarray, range_right: np.ndarray | None,
                       p1: int, p2: int) -> dict[str, np.ndarray]:
    """_complements of each grasp of a stack, as (b, n, dim) stacks."""
    count, n = null_w.shape[:2]
    B_h1 = _complement_within_stack(null_w, B_h2)
    if p2 == 0 or B_p2 is None:
        B_p2 = np.zeros((count, n, 0))
    if p1 == 0:
        B_p1 = np.zeros((count, n, 0))
    elif p2 > 0:
        U_m = _converged_svds(np.matmul(range_right.transpose(0, 2, 1), B_p2))[0]
        B_p1 = np.matmul(range_right, U_m[:, :, p2:])
    else:
        B_p1 = range_right
    return {"active": B_p1, "passive": B_p2, "controllable_internal": B_h1, "uncontrollable_internal": B_h2}


def _tail(grasp: Grasp, metric: Metric, rank_tolerance: float, head: _Head) -> Analysis:
    """The subspaces, dimensions and bases of one grasp from its rank decisions (module docstring)."""
    start = time.perf_counter()
    n = grasp.n
    W_s, r_w, r_j, null_jt, threshold = head.W_s, head.r_w, head.r_j, head.null_jt, head.threshold
    force_scale = grasp.scalings[0]
    V_w = head.Vt_w.T
    range_right, null_w = V_w[:, :r_w], V_w[:, r_w:]

    # Gamma_p2 / Gamma_h2 inside N(J^T): right singular vectors of W~ Z_J
    if null_jt.shape[1]:
        _, s_g, Vt_g = svd_full(W_s @ null_jt)
        p2 = _rank(s_g, threshold)
        # exact arithmetic has max(rW, rJ) <= rank A <= rW + rJ; keep the derived dimensions consistent with it
        p2 = min(max(p2, r_w - r_j, 0), r_w, n - r_j)
        B_p2 = null_jt @ Vt_g[:p2].T
        B_h2 = null_jt @ Vt_g[p2:].T
    else:  # J~^T one-to-one (a fingertip grasp): no passive and no uncontrollable internal force
        p2 = 0
        B_p2 = B_h2 = np.zeros((n, 0))
    r_a = r_j + p2
    p1 = r_w + r_j - r_a
    R = metric.sqrt(n)
    T = R / force_scale  # f' = T f~
    if _metric_is_identity(metric, grasp):  # f' = f~ = f: the scaled decomposition is the metric one, and Euclidean
        bases_m = _complements(null_w, B_p2, B_h2, range_right, p1, p2)
    else:
        Q_h2 = _orthonormal(T[:, None] * B_h2)
        Q_J = _orthonormal(T[:, None] * null_jt) if p2 else None
        Q_p2 = None if Q_J is None else _complement_within(Q_J, Q_h2)
        bases_m = _complements(_orthonormal(T[:, None] * null_w), Q_p2, Q_h2,
                               _orthonormal(range_right / T[:, None]) if p1 else None, p1, p2)
    return Analysis(
        grasp=grasp, metric=metric, rank_W=r_w, rank_J=r_j, rank_A=r_a, rank_tolerance=rank_tolerance,
        threshold=threshold, analysis_time=head.seconds + time.perf_counter() - start, metric_bases=bases_m,
        metric_sqrt=R, to_metric=T, W_scaled=W_s, range_W_left=head.U_w[:, :r_w], range_W_right=range_right,
        singular_W=head.s_w[:r_w],
    )


def _metric_is_identity(metric: Metric, grasp: Grasp) -> bool:
    """f' = f~ = f: the Euclidean metric and no moment components (D_f = I)."""
    return metric.is_euclidean and not grasp.has_moments


def _complements(null_w: np.ndarray, B_p2: np.ndarray | None, B_h2: np.ndarray, range_right: np.ndarray | None, p1: int, p2: int) -> dict[str, np.ndarray]:
    """The four bases, orthonormal in one set of coordinates, from orthonormal N(W), Gamma_p2, Gamma_h2, R(W^T).

    Gamma_h1 = N(W) ⊖ Gamma_h2; Gamma_p1 = {x in R(W^T) : x ⊥ Gamma_p2} (R(W^T) = N(W)^⊥ is already ⊥ Gamma_h2).
    """
    n = null_w.shape[0]
    B_h1 = _complement_within(null_w, B_h2)
    if p2 == 0 or B_p2 is None:
        B_p2 = np.zeros((n, 0))
    if p1 == 0:
        B_p1 = np.zeros((n, 0))
    elif p2 > 0:
        U_m, _, _ = svd_full(range_right.T @ B_p2)
        B_p1 = range_right @ U_m[:, p2:]
    else:
        B_p1 = range_right
    return {"active": B_p1, "passive": B_p2, "controllable_internal": B_h1, "uncontrollable_internal": B_h2}


def _complement_within(Q_big: np.ndarray, Q_small: np.ndarray) -> np.ndarray:
    """Orthonormal basis of span(Q_big) ⊖ span(Q_small), both orthonormal and span(Q_small) ⊂ span(Q_big)."""
    s = Q_small.shape[1]
    if s == 0:
        return Q_big
    coords = Q_big.T @ Q_small  # (k, s) orthonormal columns up to round-off
    return Q_big @ q_factor(coords, complete=True)[:, s:]


def _orthonormal(B: np.ndarray) -> np.ndarray:
    """Orthonormal basis (Euclidean) of the column span of full-column-rank ``B``."""
    if B.shape[1] == 0:
        return B
    return q_factor(B)

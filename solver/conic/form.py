"""The conic standard form every program here is solved in: minimize 1/2 x^T P x + q^T x s.t. A x + s = b, s in K.

K is a product of zero cones (equalities), nonnegative orthants and second-order cones {s0 >= ||s[1:]||}, in that
order of rows, as Clarabel expects. :class:`ConicForm` carries the data (CSC arrays without scipy.sparse's checks,
dense copies where products are cheaper), the map back to contact forces f = F x + f0 for force problems, and what
the solver may assume about its scaling; :class:`ConeRows` collects rows by cone kind; :func:`plain_form` wraps a
program that is not a force problem (margins, diagnosis, quality measures).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .csc import CscArrays, dense_to_csc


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
    A_dense: np.ndarray | None = None  # A itself, dense, for a force program: the polish and cheaper products
    margin_index: int | None = None  # max_margin: the variable t (the margin [N] is x[margin_index] * variable_scale)
    # a force problem's min_force or min_torque objective, P = M'M for the force or torque map M: its unconstrained
    # minimizer exists (conic.unconstrained); False for max_margin and the programs that are not force problems
    quadratic: bool = False
    free_directions: bool = False  # x has directions f does not see (lifted cone variables): P is singular along them

    def margin(self, x: np.ndarray) -> float | None:
        """The margin [N] a max_margin solution x maximized (exact cones: the friction margin; pyramids: the
        distance to the inscribed pyramids); None for other forms."""
        return None if self.margin_index is None else float(x[self.margin_index]) * self.variable_scale

    @property
    def structure_key(self) -> tuple | None:
        """Key of the sparsity structure a solver built for this form can be updated to: the shapes and cones of a
        reduced form (its pattern is a function of its shape, csc.dense_pattern_csc); for a well-scaled full form,
        whose non-zeros depend on the grasp, the patterns of A and P themselves; None for the other forms (never
        reused: conic.clarabel_)."""
        if self.formulation == "reduced":
            return (self.A.shape, self.P.shape, tuple(self.cones))
        if not self.well_scaled:
            return None
        return (self.formulation, self.A.shape, self.P.shape, tuple(self.cones), self.A.indptr.tobytes(),
                self.A.indices.tobytes(), self.P.indptr.tobytes(), self.P.indices.tobytes())


@dataclass
class ConicResult:
    """A solve's answer: kind (solved | infeasible | unbounded | error), the primal x, slack s and dual z (None unless
    solved), iterations, solve time [s] and the solver's status text."""

    kind: str
    x: np.ndarray | None
    s: np.ndarray | None
    z: np.ndarray | None
    iterations: int
    solve_time: float
    message: str


def plain_form(q: np.ndarray, A: np.ndarray, b: np.ndarray, cones: list[tuple[str, int]], *, formulation: str,
               P: np.ndarray | None = None) -> ConicForm:
    """A ConicForm for a program that is not a force problem (margins, diagnosis, quality measures)."""
    nx = q.size
    P = np.zeros((nx, nx)) if P is None else P
    return ConicForm(P=dense_to_csc(P, upper_triangle=True), P_dense=P, q=q, A=dense_to_csc(A), b=b, cones=cones,
                     force_map=np.zeros((0, nx)), force_offset=np.zeros(0), formulation=formulation, build_time=0.0)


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

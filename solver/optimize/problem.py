"""The force-optimization problem and its solution (restricted to the controllable components).

    f = fp + fh2_nom + B y,      B = B_h1 (n, h1) spans Gamma_h1, y in R^h1 the decision variable

    minimize    objective(f)
    subject to  every contact's components in its friction set,
                fn >= min_normal_force, fn <= max_normal_force (when given),
                |tau_j| <= tau_max_j (when given),  tau = J_S^T f.

tau is the vector of actuator forces sigma = J_S^T f = S^T J^T f of a coupled hand (solver.couplings) and the
joint torques J^T f otherwise (S = I).

fp = fp1 + fp2 is fixed by the external wrench (W fp + w = 0), fh2 by its nominal value; joint torques only
move fh1. Objectives: min_torque (||tau||^2 [N²·m²]), min_force (||f||^2), max_margin (maximize the smallest
friction margin [N]; it needs max_normal_force or torque_limits, or the margins grow without bound).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from ..choices import as_choice, as_choice_text
from ..errors import InvalidOptionsError
from ..lazy import cached_property
from ..subspaces import Analysis, Components, particular_forces

#: w is unbalanceable when its part outside R(W) exceeds this fraction of it (scaled metric).
UNBALANCED_RTOL = 1e-8
#: Below this many seconds left of a request's solver budget, no further solve is started (it could not finish).
MIN_SOLVE_BUDGET = 1e-3


class Objective(str, Enum):
    MIN_TORQUE = "min_torque"
    MIN_FORCE = "min_force"
    MAX_MARGIN = "max_margin"


class FrictionCone(str, Enum):
    EXACT = "exact"
    PYRAMID = "pyramid"


#: Conic forms the Clarabel backend can build (see standard_form); "auto" picks by size.
FORMULATIONS = ("auto", "reduced", "full")


class Status(str, Enum):
    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    UNBALANCEABLE = "unbalanceable"
    SOLVER_ERROR = "solver_error"


@dataclass(frozen=True)
class OptimizeOptions:
    """Options of one optimization; forces [N], torques [N·m] (revolute) or [N] (prismatic), time [s]."""

    objective: Objective = Objective.MIN_TORQUE
    friction_cone: FrictionCone = FrictionCone.EXACT
    pyramid_edges: int = 8
    min_normal_force: float = 0.0
    max_normal_force: float | None = None
    min_friction_margin: float = 0.0  # [N]: every contact keeps at least this friction margin
    torque_limits: tuple[float, ...] | None = None
    uncontrollable_internal: tuple[float, ...] | None = None
    solver: str = "auto"
    time_limit: float = 1.0
    formulation: str = "auto"  # auto | reduced | full (Clarabel); see standard_form

    def __post_init__(self) -> None:
        # strings are the options' JSON spelling: take them as their enums, refuse anything else by name
        object.__setattr__(self, "objective", as_choice(self.objective, Objective, "options.objective"))
        object.__setattr__(self, "friction_cone", as_choice(self.friction_cone, FrictionCone, "options.friction_cone"))
        object.__setattr__(self, "formulation", as_choice_text(self.formulation, FORMULATIONS, "options.formulation"))
        if not isinstance(self.solver, str):
            raise InvalidOptionsError(f"must be a solver name, got {self.solver!r}", field="options.solver")


@dataclass(frozen=True)
class ForceProblem:
    """The problem of the module docstring, with every array it needs precomputed.

    fixed: fp + fh2_nom (n,) [N, N·m]; B: (n, h1) map from y to fh1 (raw units);
    torque_offset: J^T fixed (m,) and torque_map: J^T B (m, h1), formed on first use (only the reduced formulation
    reads them: for a full one of 50 contacts they are a third of a millisecond of matrix products).
    """

    analysis: Analysis
    wrench: np.ndarray
    options: OptimizeOptions
    fp: np.ndarray
    fh2_nominal: np.ndarray
    fixed: np.ndarray
    B: np.ndarray
    unbalanced_wrench: np.ndarray
    unbalanced_relative: float
    build_time: float

    @cached_property
    def load_force(self) -> float:
        """[N] The largest of the load's force, its moment over the lever arm L and the minimum normal force: what
        sizes a min-force or min-torque optimum (standard_form.sizing_force; the form, the loose-cap test and the
        verification all read it)."""
        force, moment = self.wrench[:3], self.wrench[3:]
        return max(math.sqrt(float(force @ force)), math.sqrt(float(moment @ moment)) / self.analysis.grasp.length_scale,
                   self.options.min_normal_force)

    @cached_property
    def torque_offset(self) -> np.ndarray:
        return self.analysis.grasp.J_act.T @ self.fixed

    @cached_property
    def torque_map(self) -> np.ndarray:
        return self.analysis.grasp.J_act.T @ self.B

    @property
    def balanceable(self) -> bool:
        return self.unbalanced_relative <= UNBALANCED_RTOL

    @property
    def n(self) -> int:
        return self.analysis.n

    @property
    def m(self) -> int:
        return self.analysis.m

    @property
    def h1(self) -> int:
        return int(self.B.shape[1])

    @classmethod
    def build(cls, analysis: Analysis, wrench: np.ndarray, options: OptimizeOptions) -> "ForceProblem":
        start = time.perf_counter()
        wrench, fh2 = cls._checked(analysis, wrench, options)
        return cls._assembled(analysis, wrench, options, fh2, analysis.particular_force(wrench),
                              time.perf_counter() - start)

    @classmethod
    def build_many(cls, requests) -> list:
        """build(analysis, wrench, options) of each request, or the exception it raises; the particular forces of
        grasps of one shape are taken together (subspaces.particular_forces), each bit for bit as alone."""
        start = time.perf_counter()
        out: list = [None] * len(requests)
        checked = []
        for index, (analysis, wrench, options) in enumerate(requests):
            try:
                checked.append((index, analysis, options, *cls._checked(analysis, wrench, options)))
            except Exception as exc:  # noqa: BLE001 - the item's own error
                out[index] = exc
        particulars = particular_forces([c[1] for c in checked], [c[3] for c in checked])
        share = (time.perf_counter() - start) / max(len(requests), 1)
        for (index, analysis, options, wrench, fh2), particular in zip(checked, particulars):
            if isinstance(particular, Exception):
                out[index] = particular
            else:
                out[index] = cls._assembled(analysis, wrench, options, fh2, particular, share)
        return out

    @staticmethod
    def _checked(analysis: Analysis, wrench, options: OptimizeOptions) -> tuple[np.ndarray, np.ndarray]:
        """The wrench (6,) and fh2_nom (n,) of a request whose options are checked against its grasp."""
        wrench = np.asarray(wrench, dtype=float)
        if wrench.shape != (6,):
            raise InvalidOptionsError("must have 6 entries", field="wrench")
        checked_torque_limits(analysis.grasp, options.torque_limits)
        fh2 = nominal_uncontrollable(analysis, options.uncontrollable_internal)
        if options.objective is Objective.MAX_MARGIN and options.max_normal_force is None and options.torque_limits is None:
            raise InvalidOptionsError("max_margin needs max_normal_force or torque_limits (margins grow with the forces)",
                                      field="options.objective")
        if options.friction_cone is FrictionCone.PYRAMID and not 3 <= options.pyramid_edges <= 64:
            raise InvalidOptionsError("must be between 3 and 64", field="options.pyramid_edges")
        return wrench, fh2

    @classmethod
    def _assembled(cls, analysis: Analysis, wrench: np.ndarray, options: OptimizeOptions, fh2: np.ndarray,
                   particular: tuple, seconds: float) -> "ForceProblem":
        fp, unbalanced, relative = particular
        return cls(analysis=analysis, wrench=wrench, options=options, fp=fp, fh2_nominal=fh2, fixed=fp + fh2,
                   B=analysis.controllable_basis, unbalanced_wrench=unbalanced, unbalanced_relative=relative,
                   build_time=seconds)


def checked_torque_limits(grasp, limits) -> np.ndarray | None:
    """``limits`` as an array (z,) [N·m or N], one per input; InvalidOptionsError naming options.torque_limits."""
    if limits is None:
        return None
    if len(limits) != grasp.z:
        what = "one per actuator" if grasp.couplings is not None else "one per joint"
        raise InvalidOptionsError(f"must have {grasp.z} entries ({what})", field="options.torque_limits")
    return np.asarray(limits, dtype=float)


def nominal_uncontrollable(analysis: Analysis, coefficients) -> np.ndarray:
    """fh2_nom (n,) [N, N·m] from its coefficients in the returned uncontrollable_internal basis (zero when None)."""
    if coefficients is None:
        return np.zeros(analysis.n)
    dim = analysis.dims["uncontrollable_internal"]
    if len(coefficients) != dim:
        raise InvalidOptionsError(f"must have dim(Gamma_h2) = {dim} entries", field="options.uncontrollable_internal")
    return analysis.bases["uncontrollable_internal"] @ np.asarray(coefficients, dtype=float)


@dataclass
class SolverInfo:
    name: str
    iterations: int | None = None
    solve_time: float = 0.0  # [s] reported by the backend (or measured around its call)
    build_time: float = 0.0  # [s] building the backend's problem data
    formulation: str = ""
    message: str = ""
    attempts: list[str] = field(default_factory=list)
    certificate: dict[str, float] = field(default_factory=dict)  # optimality residuals (relative), see solve.py
    maximized_margin: float | None = None  # max_margin: the margin t [N] the solver maximized (pyramids: theirs)
    # the attempt this answer replaced within its solve, as an attempts entry: an interior-point answer whose
    # certificate failed, which Clarabel then answered (optimize.clarabel_)
    replaced: str = ""


@dataclass
class BackendResult:
    """What a backend returns: a status and, when solved, f (n,) and the lifted variables per contact."""

    status: Status
    f: np.ndarray | None
    info: SolverInfo


@dataclass
class ForceSolution:
    """Verified result of :func:`optimize`.

    f: (n,) contact forces on the object; tau: (z,) = J_S^T f (actuator forces; joint torques without couplings),
    the vector the verification checked; joint_torques: (m,) = J^T f [N·m or N] (= tau without couplings);
    margins: (contacts,) friction margins [N];
    objective_value: ||tau||^2, ||f||^2 or the smallest margin, computed from the returned f.
    residuals: relative (dimensionless) residuals of the verification and the optimality certificate; see verify.py
    and graspforce.solver.conic.certificate for each key.
    """

    status: Status
    problem: ForceProblem
    info: SolverInfo
    f: np.ndarray | None = None
    tau: np.ndarray | None = None
    joint_torques: np.ndarray | None = None
    components: Components | None = None
    margins: np.ndarray | None = None
    objective_value: float | None = None
    residuals: dict[str, float] = field(default_factory=dict)
    message: str = ""
    blocking: list[dict] = field(default_factory=list)  # infeasible: the constraints that must give way (diagnose)

"""Verification of every optimizer answer before it is returned.

Checks, each relative to the size of the forces involved: equilibrium W f + w = 0, fh2 at its nominal value,
every contact inside its exact friction set (margin >= -FRICTION_RTOL * force scale), normal-force bounds and
torque limits. tau is computed here as J^T f, so tau = J^T f holds by construction.

The sizes the residuals are relative to never go below PRECISION_FLOOR x S, S the force that sizes the optimum: the
load (its moment over the lever arm L) and the minimum normal force, and for max_margin also the maximum normal force
(the margin grows to it). The conic form's variables are f / F_ref, solved to the solver's feasibility tolerance, so no
answer is more precise than about TOL_FEAS x F_ref in absolute terms: an unloaded grasp squeezed to 5 N (w = 0)
balances to about 1e-14 N, and that is exact, not a relative error of a zero load. When nothing sizes the optimum (no
load, no minimum, a min objective), the optimum is f = 0 and what the solver returns is noise of that precision: S is
then the form's own reference F_ref. A maximum normal force does not size a min-force or min-torque optimum, so a loose
cap does not loosen these checks. Equilibrium is relative to the largest of the load, W f and the forces
themselves (W f sums terms of their size).
"""

from __future__ import annotations

import math

import numpy as np

from ..linalg import abs_max, amin
from ..conic import TOL_FEAS
from .margins import friction_margins
from ..subspaces import Components
from .problem import ForceProblem, Objective
from .standard_form import force_reference, sizing_force

EQUILIBRIUM_RTOL = 1e-7
FRICTION_RTOL = 1e-7
BOUND_RTOL = 1e-7
NOMINAL_RTOL = 1e-7
#: Smallest force and wrench size [in units of S] the relative residuals divide by: a residual then passes when it is
#: below RTOL x PRECISION_FLOOR x S = TOL_FEAS x S in absolute terms, the precision the solver works to.
PRECISION_FLOOR = TOL_FEAS / FRICTION_RTOL


def precision_floor(problem: ForceProblem) -> float:
    """[N] PRECISION_FLOOR x S (module docstring): the force and wrench size below which an answer is zero."""
    sizing = sizing_force(problem, with_cap=problem.options.objective is Objective.MAX_MARGIN)
    return PRECISION_FLOOR * (sizing if sizing > 0.0 else force_reference(problem))


def verify(problem: ForceProblem, f: np.ndarray, tau: np.ndarray) -> tuple[bool, dict[str, float], np.ndarray, Components, str]:
    """(passed, residuals, margins, components of f, message) for candidate contact forces ``f`` (n,) and the
    torques ``tau`` = J^T f (m,) that would be returned with them."""
    analysis, options = problem.analysis, problem.options
    grasp = analysis.grasp
    floor = max(precision_floor(problem), 1e-12)
    force_scale = max(abs_max(f), abs_max(problem.fp) if f.size else 0.0, floor)
    w_scaled = analysis.wrench_scale * problem.wrench
    produced = analysis.W_scaled @ (analysis.force_scale * f)  # = D_w W f [N]
    residual = produced + w_scaled  # = D_w (W f + w)
    # W f sums terms of the size of the forces: an unloaded answer whose internal forces are 300x its minimum normal
    # force balances to 2e-13 of them, which is exact, not a relative error of the zero load
    wrench_ref = max(math.sqrt(float(w_scaled @ w_scaled)), math.sqrt(float(produced @ produced)), force_scale)
    equilibrium = math.sqrt(float(residual @ residual)) / wrench_ref
    components = analysis.split(f)
    deviation = components.uncontrollable_internal - problem.fh2_nominal
    nominal = math.sqrt(float(deviation @ deviation)) / force_scale
    margins = friction_margins(grasp, f, options.time_limit)
    worst_margin = amin(margins) if margins.size else 0.0
    friction_violation = max(0.0, options.min_friction_margin - worst_margin) / force_scale
    bound = 0.0
    if options.min_normal_force > 0 or options.max_normal_force is not None:
        normals = f[grasp.friction.normal_rows]
        if options.min_normal_force > 0:
            bound = max(bound, float(np.max(options.min_normal_force - normals)) / force_scale)
        if options.max_normal_force is not None:
            bound = max(bound, float(np.max(normals - options.max_normal_force)) / force_scale)
    if options.torque_limits is not None and tau.size:
        limits = np.asarray(options.torque_limits, dtype=float)
        bound = max(bound, float(np.max((np.abs(tau) - limits) / np.maximum(limits, 1e-12))))
    residuals = {"equilibrium": equilibrium, "friction": friction_violation, "uncontrollable_internal": nominal,
                 "bounds": max(bound, 0.0)}
    failures = []
    if not math.isfinite(float(f @ f)):
        failures.append("non-finite force")
    if equilibrium > EQUILIBRIUM_RTOL:
        failures.append(f"equilibrium residual {equilibrium:.2e}")
    if friction_violation > FRICTION_RTOL:
        failures.append(f"friction violation {friction_violation:.2e}")
    if nominal > NOMINAL_RTOL:
        failures.append(f"fh2 deviates from nominal by {nominal:.2e}")
    if bound > BOUND_RTOL:
        failures.append(f"bound violation {bound:.2e}")
    return not failures, residuals, margins, components, "; ".join(failures)

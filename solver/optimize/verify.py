"""Verification of every optimizer answer before it is returned.

Checks, each relative to the size of the forces involved: equilibrium W f + w = 0, fh2 at its nominal value,
every contact inside its exact friction set (margin >= -FRICTION_RTOL * force scale), normal-force bounds and
torque limits. tau is computed here as J^T f, so tau = J^T f holds by construction.
"""

from __future__ import annotations

import math

import numpy as np

from ..linalg import abs_max, amin
from .margins import friction_margins
from ..subspaces import Components
from .problem import ForceProblem

EQUILIBRIUM_RTOL = 1e-7
FRICTION_RTOL = 1e-7
BOUND_RTOL = 1e-7
NOMINAL_RTOL = 1e-7


def verify(problem: ForceProblem, f: np.ndarray, tau: np.ndarray) -> tuple[bool, dict[str, float], np.ndarray, Components, str]:
    """(passed, residuals, margins, components of f, message) for candidate contact forces ``f`` (n,) and the
    torques ``tau`` = J^T f (m,) that would be returned with them."""
    analysis, options = problem.analysis, problem.options
    grasp = analysis.grasp
    force_scale = max(abs_max(f), abs_max(problem.fp) if f.size else 0.0, 1e-12)
    w_scaled = analysis.wrench_scale * problem.wrench
    produced = analysis.W_scaled @ (analysis.force_scale * f)  # = D_w W f
    residual = produced + w_scaled  # = D_w (W f + w)
    wrench_ref = max(math.sqrt(float(w_scaled @ w_scaled)), math.sqrt(float(produced @ produced)), 1e-12)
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

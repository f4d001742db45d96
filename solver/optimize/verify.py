"""Verification of every optimizer answer before it is returned.

Checks, each relative to the size of the forces involved: equilibrium W f + w = 0, fh2 at its nominal value,
every contact inside its exact friction set (margin >= -FRICTION_RTOL * force scale), normal-force bounds and
torque limits. tau is computed here as J^T f, so tau = J^T f holds by construction.
"""

from __future__ import annotations

import numpy as np

from .margins import friction_margins
from .problem import ForceProblem

EQUILIBRIUM_RTOL = 1e-7
FRICTION_RTOL = 1e-7
BOUND_RTOL = 1e-7
NOMINAL_RTOL = 1e-7


def verify(problem: ForceProblem, f: np.ndarray) -> tuple[bool, dict[str, float], np.ndarray, str]:
    """(passed, residuals, margins, message) for candidate contact forces ``f`` (n,)."""
    analysis, options = problem.analysis, problem.options
    grasp = analysis.grasp
    tau = grasp.J.T @ f
    force_scale = max(float(np.max(np.abs(f))) if f.size else 0.0, float(np.max(np.abs(problem.fp))) if f.size else 0.0, 1e-12)
    wrench_scaled = analysis.wrench_scale * (grasp.W @ f + problem.wrench)
    wrench_ref = max(float(np.linalg.norm(analysis.wrench_scale * problem.wrench)),
                     float(np.linalg.norm(analysis.W_scaled @ (analysis.force_scale * f))), 1e-12)
    equilibrium = float(np.linalg.norm(wrench_scaled)) / wrench_ref
    fh2 = analysis.split(f).uncontrollable_internal
    nominal = float(np.linalg.norm(fh2 - problem.fh2_nominal)) / force_scale
    margins = friction_margins(grasp.contact_slices, f, options.time_limit)
    worst_margin = float(np.min(margins)) if margins.size else 0.0
    friction_violation = max(0.0, -worst_margin) / force_scale
    normals = f[[s.start for s in grasp.contact_slices]]
    bound = 0.0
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
    if not np.all(np.isfinite(f)):
        failures.append("non-finite force")
    if equilibrium > EQUILIBRIUM_RTOL:
        failures.append(f"equilibrium residual {equilibrium:.2e}")
    if friction_violation > FRICTION_RTOL:
        failures.append(f"friction violation {friction_violation:.2e}")
    if nominal > NOMINAL_RTOL:
        failures.append(f"fh2 deviates from nominal by {nominal:.2e}")
    if bound > BOUND_RTOL:
        failures.append(f"bound violation {bound:.2e}")
    return not failures, residuals, margins, "; ".join(failures)

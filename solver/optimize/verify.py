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
from typing import NamedTuple

import numpy as np

from ..linalg import abs_max, amin, layouts, row_abs_max, row_extremes, stack_like, stacked_dots, stacked_matvec
from ..conic import TOL_FEAS
from .margins import friction_margins, friction_margins_many
from ..subspaces import Components, split_key, split_many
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


class Measures(NamedTuple):
    """The vector quantities of one verification, from which :func:`verify` judges it (each the same, to the last
    bit, whether measured alone or in a stack: verify_many)."""

    f_peak: float  # max |f_i|
    fp_peak: float  # max |fp_i|
    w_squared: float  # ||D_w w||^2
    produced_squared: float  # ||D_w W f||^2
    residual_squared: float  # ||D_w (W f + w)||^2
    components: Components
    deviation_squared: float  # ||fh2 - fh2_nom||^2
    margins: np.ndarray
    worst_margin: float
    f_squared: float  # ||f||^2


def verify(problem: ForceProblem, f: np.ndarray, tau: np.ndarray) -> tuple[bool, dict[str, float], np.ndarray, Components, str]:
    """(passed, residuals, margins, components of f, message) for candidate contact forces ``f`` (n,) and the
    torques ``tau`` = J^T f (m,) that would be returned with them."""
    analysis = problem.analysis
    w_scaled = analysis.wrench_scale * problem.wrench
    produced = analysis.W_scaled @ (analysis.force_scale * f)  # = D_w W f [N]
    residual = produced + w_scaled  # = D_w (W f + w)
    components = analysis.split(f)
    deviation = components.uncontrollable_internal - problem.fh2_nominal
    margins = friction_margins(analysis.grasp, f, problem.options.time_limit)
    measures = Measures(abs_max(f), abs_max(problem.fp) if f.size else 0.0, float(w_scaled @ w_scaled),
                        float(produced @ produced), float(residual @ residual), components,
                        float(deviation @ deviation), margins, amin(margins) if margins.size else 0.0, float(f @ f))
    return judge(problem, f, tau, measures)


def judge(problem: ForceProblem, f: np.ndarray, tau: np.ndarray,
          measures: Measures) -> tuple[bool, dict[str, float], np.ndarray, Components, str]:
    """verify's verdict from its measures (module docstring)."""
    options = problem.options
    grasp = problem.analysis.grasp
    floor = max(precision_floor(problem), 1e-12)
    force_scale = max(measures.f_peak, measures.fp_peak, floor)
    # W f sums terms of the size of the forces: an unloaded answer whose internal forces are 300x its minimum normal
    # force balances to 2e-13 of them, which is exact, not a relative error of the zero load
    wrench_ref = max(math.sqrt(measures.w_squared), math.sqrt(measures.produced_squared), force_scale)
    equilibrium = math.sqrt(measures.residual_squared) / wrench_ref
    nominal = math.sqrt(measures.deviation_squared) / force_scale
    friction_violation = max(0.0, options.min_friction_margin - measures.worst_margin) / force_scale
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
    if not math.isfinite(measures.f_squared):
        failures.append("non-finite force")
    if equilibrium > EQUILIBRIUM_RTOL:
        failures.append(f"equilibrium residual {equilibrium:.2e}")
    if friction_violation > FRICTION_RTOL:
        failures.append(f"friction violation {friction_violation:.2e}")
    if nominal > NOMINAL_RTOL:
        failures.append(f"fh2 deviates from nominal by {nominal:.2e}")
    if bound > BOUND_RTOL:
        failures.append(f"bound violation {bound:.2e}")
    return not failures, residuals, measures.margins, measures.components, "; ".join(failures)


def verify_many(problems: list[ForceProblem], forces: list[np.ndarray]) -> list[tuple[np.ndarray, tuple]]:
    """(tau = J_S^T f, :func:`verify`'s answer) of each (problem, f): problems of one shape (grasp structure, inputs,
    metric, subspace dimensions) are measured together, each measure the one verify takes alone, to the last bit
    (stacked matmul, exact extremes, dots as numpy's stacked matmul: one BLAS call per grasp)."""
    out: list = [None] * len(problems)
    groups: dict[tuple, list[int]] = {}
    for index, problem in enumerate(problems):
        analysis = problem.analysis
        key = (id(analysis.grasp.structure), analysis.grasp.z, split_key(analysis),
               layouts(analysis.grasp.J_act, analysis.W_scaled))
        groups.setdefault(key, []).append(index)
    for members in groups.values():
        if len(members) == 1:
            i = members[0]
            tau = problems[i].analysis.grasp.J_act.T @ forces[i]
            out[i] = (tau, verify(problems[i], forces[i], tau))
            continue
        group = [problems[i] for i in members]
        for i, result in zip(members, _verified_stack(group, np.array([forces[i] for i in members]))):
            out[i] = result
    return out


def _verified_stack(problems: list[ForceProblem], F: np.ndarray) -> list[tuple[np.ndarray, tuple]]:
    analyses = [p.analysis for p in problems]
    grasps = [a.grasp for a in analyses]

    taus = stacked_matvec(stack_like([g.J_act for g in grasps]).transpose(0, 2, 1), F)
    w_scaled = np.array([a.wrench_scale for a in analyses]) * np.array([p.wrench for p in problems])
    force_scales = np.array([a.force_scale for a in analyses])
    produced = stacked_matvec(stack_like([a.W_scaled for a in analyses]), force_scales * F)
    residual = produced + w_scaled
    components = split_many(analyses, F)
    deviation = np.array([c.uncontrollable_internal for c in components]) - np.array([p.fh2_nominal for p in problems])
    margins = friction_margins_many(grasps, F, [p.options.time_limit for p in problems])
    f_peaks, fp_peaks = row_abs_max(F), row_abs_max(np.array([p.fp for p in problems]))
    worst = row_extremes(margins, np.ndarray.min, amin) if margins.shape[1] else [0.0] * len(problems)
    measured = zip(f_peaks, fp_peaks, stacked_dots(w_scaled, w_scaled), stacked_dots(produced, produced),
                   stacked_dots(residual, residual), components, stacked_dots(deviation, deviation), margins, worst,
                   stacked_dots(F, F))
    out = []
    for b, (problem, values) in enumerate(zip(problems, measured)):
        out.append((taus[b], judge(problem, F[b], taus[b], Measures(*values))))
    return out

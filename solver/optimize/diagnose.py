"""Why a force problem is infeasible: the constraints that must give way.

The elastic form of the problem relaxes every labelled constraint (each contact's friction set, each normal-force
bound, each torque limit) by a violation v_l >= 0 and minimizes the total violation

    minimize    sum_l w_l v_l        (v in units of F_ref; w = 1/L for revolute torque limits, 1 otherwise, times
                                      FRICTION_WEIGHT for friction sets: dimensionless costs)
    subject to  the problem's constraints, each row's slack increased by c_r v_label(r).

It is always feasible (large enough violations satisfy everything), and an L1 objective concentrates the
violation on few constraints: those with v_l > 0 are the ones that make the problem infeasible. Friction sets are
physics and the bounds and limits are the request's choices, so the weights prefer relaxing the latter: a
friction set is named when no bound or limit can restore feasibility at a lower cost. One extra solve, on
infeasible answers only.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..conic import ConicForm, solve_conic
from ..conic.csc import dense_to_csc
from .problem import ForceProblem, Objective
from .standard_form import build_conic_form, choose_formulation

#: A constraint is reported as blocking when its weighted violation exceeds this (a fraction of the force scale).
BLOCKING_RTOL = 1e-6
#: Relaxing a friction set costs this many times relaxing a bound or limit by the same force.
FRICTION_WEIGHT = 10.0


def blocking_constraints(problem: ForceProblem) -> list[dict]:
    """The constraints to relax, as dicts {constraint, field, violation [N or N·m]} (largest first)."""
    options = replace(problem.options, objective=Objective.MIN_FORCE)
    relaxed_problem = replace(problem, options=options)
    pyramid = options.pyramid_edges if options.friction_cone.value == "pyramid" else None
    form = build_conic_form(relaxed_problem, choose_formulation(relaxed_problem), pyramid_edges=pyramid, labelled=True)
    keys = sorted({label for label in form.row_labels if label is not None})
    if not keys:
        return []
    column = {key: j for j, key in enumerate(keys)}
    A = form.A.to_scipy().toarray()
    nx, nv = A.shape[1], len(keys)
    E = np.zeros((A.shape[0], nv))
    for r, label in enumerate(form.row_labels):
        if label is not None:
            E[r, column[label]] = form.relax_coef[r]
    zero = sum(d for kind, d in form.cones if kind == "zero")
    nonneg = sum(d for kind, d in form.cones if kind == "nonneg")
    A_relaxed = np.hstack((A, -E))
    v_rows = np.hstack((np.zeros((nv, nx)), -np.eye(nv)))  # v >= 0
    A_full = np.vstack((A_relaxed[:zero + nonneg], v_rows, A_relaxed[zero + nonneg:]))
    b_full = np.concatenate((form.b[:zero + nonneg], np.zeros(nv), form.b[zero + nonneg:]))
    cones = [("zero", zero)] if zero else []
    cones.append(("nonneg", nonneg + nv))
    cones += [c for c in form.cones if c[0] == "soc"]
    L = problem.analysis.grasp.length_scale
    grasp = problem.analysis.grasp
    revolute = ~grasp.actuated_prismatic

    def weight(key: tuple[str, int]) -> float:
        """Per unit of the form's violation variable (the violation divided by F_ref): dimensionless costs."""
        if key[0] == "torque_limits":
            return 1.0 / L if revolute[key[1]] else 1.0
        return FRICTION_WEIGHT if key[0] == "friction" else 1.0
    weights = np.array([weight(key) for key in keys])
    n_all = nx + nv
    relaxed = ConicForm(P=dense_to_csc(np.zeros((n_all, n_all))), P_dense=np.zeros((n_all, n_all)),
                        q=np.concatenate((np.zeros(nx), weights)), A=dense_to_csc(A_full), b=b_full, cones=cones,
                        force_map=np.zeros((0, n_all)), force_offset=np.zeros(0), formulation="elastic", build_time=0.0)
    answer = solve_conic(relaxed, options.time_limit)
    kind, x = answer.kind, answer.x
    if kind != "solved":
        return []
    costs = x[nx:] * weights  # dimensionless
    violations = x[nx:] * form.variable_scale  # [N], or [N·m] for revolute torque limits
    order = np.argsort(-costs, kind="stable")
    return [_describe(grasp, keys[i], float(violations[i])) for i in order if costs[i] > BLOCKING_RTOL]


def _describe(grasp, key: tuple[str, int], violation: float) -> dict:
    kind, index = key
    if kind == "torque_limits":
        name = grasp.actuator_names[index]
        unit = "N" if grasp.actuated_prismatic[index] else "N·m"
        return {"constraint": "torque_limits", "field": f"options.torque_limits[{index}]", "joint": name,
                "violation": violation, "unit": unit}
    contact = grasp.contact_slices[index].name
    field = f"contacts[{index}]" if kind == "friction" else f"options.{kind}"
    return {"constraint": kind, "field": field, "contact": contact, "violation": violation, "unit": "N"}


def describe_blocking(blocking: list[dict]) -> str:
    """One sentence for the answer's message."""
    if not blocking:
        return ""
    parts = []
    for item in blocking[:6]:
        if item["constraint"] == "friction":
            what = f"the friction set of {item['field']} ({item['contact']})"
        elif item["constraint"] == "torque_limits":
            what = f"{item['field']} ({item['joint']})"
        else:
            what = f"{item['constraint']} at {item['contact']}"
        parts.append(f"{what} by {item['violation']:.3g} {item['unit']}")
    more = f" and {len(blocking) - 6} more" if len(blocking) > 6 else ""
    return "; it becomes feasible when relaxing " + ", ".join(parts) + more

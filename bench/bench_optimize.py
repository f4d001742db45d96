"""Analysis + optimization speed beside cvxpy, same run (medians, ratios).

naive cvxpy   : build the cvxpy problem on f (W f + w = 0, cones, min ||J^T f||^2) and solve it, every call
cached cvxpy  : the same problem built once with the wrench as a cp.Parameter (DPP), re-solved per call
graspforce    : analyze(grasp) + optimize(...) — the whole fast path, from W and J to verified forces

Run: make bench-optimize  (or: python -m bench.bench_optimize)
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from bench.scenes import benchmark_documents
from bench.timing import fmt_us, median_seconds
from graspforce.schemas.to_solver import to_grasp
from graspforce.schemas.requests import GraspRequest
from graspforce.solver import analyze
from graspforce.solver.optimize import OptimizeOptions, optimize
from graspforce.solver.optimize.cvxpy_ import build_cvxpy_problem
from graspforce.solver.optimize.problem import ForceProblem


def naive(grasp, wrench):
    problem = ForceProblem.build(analyze(grasp), wrench, OptimizeOptions())
    cvx, f, _ = build_cvxpy_problem(problem)
    cvx.solve(solver="CLARABEL")
    return f.value


def cached(grasp):
    """A DPP problem whose only parameter is the wrench; returns solve(wrench) -> f."""
    w = cp.Parameter(6)
    f = cp.Variable(grasp.n)
    cons = [grasp.W @ f + w == 0]
    for s in grasp.contact_slices:
        g = f[s.start:s.stop]
        if s.friction.is_lifted:
            lifted = cp.Variable(s.friction.lifted_dim)
            cons.append(s.friction.lifting @ lifted == g)
            g = lifted
        offset = 0
        for cone in s.friction.cones:
            part = g[offset:offset + cone.dim]
            offset += cone.dim
            scale = cone.soc_scale()
            cons.append(cp.SOC(scale[0] * part[0], cp.multiply(scale[1:], part[1:])))
    problem = cp.Problem(cp.Minimize(cp.sum_squares(grasp.J.T @ f)), cons)

    def solve(wrench):
        w.value = wrench
        problem.solve(solver="CLARABEL")
        return f.value

    return solve


def main() -> None:
    print(f"{'grasp':18s} {'n':>4s} {'m':>4s} {'naive cvxpy':>13s} {'cached cvxpy':>13s} {'graspforce':>12s} "
          f"{'vs naive':>9s} {'vs cached':>9s}")
    results = {}
    for name, doc in benchmark_documents().items():
        grasp = to_grasp(GraspRequest.model_validate(doc))
        wrench = np.array(doc["wrench"])
        ours = median_seconds(lambda: optimize(analyze(grasp), wrench), min_time=0.5)
        slow = median_seconds(lambda: naive(grasp, wrench), min_time=0.5, min_runs=5)
        solve_cached = cached(grasp)
        warm = median_seconds(lambda: solve_cached(wrench), min_time=0.5, min_runs=5)
        solution = optimize(analyze(grasp), wrench)
        check = np.asarray(solve_cached(wrench))
        agree = abs(float(check @ grasp.J @ grasp.J.T @ check) - solution.objective_value) <= 1e-5 * solution.objective_value + 1e-7
        results[name] = ours
        print(f"{name:18s} {grasp.n:4d} {grasp.m:4d} {fmt_us(slow):>13s} {fmt_us(warm):>13s} {fmt_us(ours):>12s} "
              f"{slow / ours:8.1f}x {warm / ours:8.1f}x  {solution.status.value}/{solution.info.formulation}"
              f"{'' if agree else '  (objectives differ!)'}")
    print(f"\n50-contact / 5-contact time: {results['50_contacts'] / results['5_contacts']:.1f}x "
          f"(n grows 10x)")


if __name__ == "__main__":
    main()

"""Numerical guard over 10,000 random grasps (fixed seed): no returned force outside its friction set by more
than 1e-7 relative, tau exactly J^T f, equilibrium to 1e-7, no solver_error. The worst residuals are printed
(run with -s) and asserted."""

import numpy as np

from graspforce.schemas.examples import fingertip_grasp
from graspforce.solver import analyze
from graspforce.solver.optimize import Objective, OptimizeOptions, Status, optimize
from tests.helpers import grasp_of, random_rotation, transform_document

GRASPS = 10_000
MODELS = ["point_friction"] * 6 + ["soft_finger"] * 2 + ["point_frictionless", "line", "plane"]


def test_no_returned_force_leaves_its_cone():
    rng = np.random.default_rng(20261212)
    worst = {"friction": 0.0, "equilibrium": 0.0}
    counts = {s: 0 for s in Status}
    for i in range(GRASPS):
        k = int(rng.integers(3, 7))
        models = [MODELS[j] for j in rng.integers(0, len(MODELS), k)]
        if i % 10:  # mostly point contacts, every tenth grasp anything
            models = [m if m in ("point_friction", "soft_finger") else "point_friction" for m in models]
        load = np.concatenate((rng.normal(0, 3, 3), rng.normal(0, 0.03, 3)))
        doc = fingertip_grasp(k, mu=float(rng.uniform(0.2, 1.2)), models=models, wrench=list(load),
                              radius=float(rng.uniform(0.02, 0.08)))
        doc = transform_document(doc, random_rotation(rng), rng.normal(0, 0.2, 3))
        grasp = grasp_of(doc)
        objective = Objective(["min_torque", "min_force", "max_margin"][i % 3])
        options = OptimizeOptions(objective=objective, max_normal_force=50.0 if i % 3 == 2 else None,
                                  min_normal_force=float(rng.uniform(0, 0.5)))
        solution = optimize(analyze(grasp), load, options)
        counts[solution.status] += 1
        if solution.status is not Status.OPTIMAL:
            assert solution.f is None and solution.tau is None
            continue
        f = solution.f
        scale = max(float(np.abs(f).max()), 1e-12)
        assert np.array_equal(solution.tau, grasp.J.T @ f)
        worst["friction"] = max(worst["friction"], max(0.0, -float(solution.margins.min())) / scale)
        worst["equilibrium"] = max(worst["equilibrium"],
                                   float(np.linalg.norm(grasp.W @ f + load)) / max(float(np.linalg.norm(load)), 1e-12))
    print(f"\nnumerical guard over {GRASPS} grasps: {dict((s.value, c) for s, c in counts.items())}; worst relative "
          f"friction violation {worst['friction']:.2e}, worst relative equilibrium residual {worst['equilibrium']:.2e}")
    assert counts[Status.OPTIMAL] >= GRASPS // 2, counts
    assert counts[Status.SOLVER_ERROR] == 0, counts
    assert worst["friction"] <= 1e-7 and worst["equilibrium"] <= 1e-7, worst

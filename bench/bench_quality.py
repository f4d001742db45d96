"""Grasp quality: the whole /v1/quality document in-process (raw JSON body in, document out) and each measure,
beside what a user would write without graspforce and beside a Dex-Net-style epsilon, all timed in this run.

- naive: per call, build the grasp, test closure with a cvxpy SOCP, take a scipy hull of the primitive wrenches
  and the numpy SVDs of W and HO (what graspforce computes, written the straightforward way);
- Dex-Net style epsilon: the hull's facets from Qhull, then the distance from the origin to each facet as one
  small QP (min ||x||^2 on the facet's plane, through cvxpy), as Dex-Net's ferrari_canny_L1 does.

Targets: the whole document for Fig. 2 under 2 ms and at least 10x faster than the naive version.
Run: make bench-quality  (or: python -m bench.bench_quality)
"""

from __future__ import annotations

import json

import cvxpy as cp
import numpy as np
from scipy.spatial import ConvexHull

from graspforce.app.config import Settings
from graspforce.app.services import quality_json
from bench.timing import fmt_us, median_seconds
from graspforce.schemas.to_solver import to_grasp
from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from graspforce.schemas.requests import GraspRequest
from graspforce.solver import analyze
from graspforce.solver.quality import closure_margin
from graspforce.solver.quality.hull import hull_measures
from graspforce.solver.quality.primitives import primitive_wrenches
from graspforce.solver.quality.resistance import task_resistance
from graspforce.solver.quality.singular import grasp_matrix_measures, manipulability

GRAVITY = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
TARGET_MS, TARGET_RATIO = 2.0, 10.0


def documents() -> dict[str, dict]:
    docs = {name: make() for name, make in PAPER_GRASPS.items()}
    docs["10_contacts"] = fingertip_grasp(10)
    for doc in docs.values():
        doc["options"] = {"quality": {"task_wrenches": [GRAVITY]}}
    return docs


def naive_quality(body: bytes) -> tuple:
    grasp = to_grasp(GraspRequest.model_validate_json(body))
    W = grasp.W
    f, t = cp.Variable(grasp.n), cp.Variable()
    cons = [W @ f == 0, cp.sum(f[grasp.friction.normal_rows]) == 1]
    for s in grasp.contact_slices:
        fi = f[s.start:s.stop]
        mu = s.friction.cones[0].mu
        if s.size == 1:
            cons.append(fi[0] - t >= 0)
        else:  # a hard-finger cone on the first three components (the naive user's approximation)
            cons.append(cp.norm(fi[1:3]) <= mu * (fi[0] - t))
    cp.Problem(cp.Maximize(t), cons).solve(solver="CLARABEL")
    rho = float(np.max(np.linalg.norm([c.position for c in grasp.contacts], axis=1)))
    hull = ConvexHull(primitive_wrenches(grasp, rho, 8).T)
    epsilon = float(np.min(-hull.equations[:, -1]))
    np.linalg.svd(W)
    np.linalg.svd(np.linalg.solve(W @ W.T, W @ grasp.J))
    return t.value, epsilon


def dexnet_epsilon(G: np.ndarray) -> float:
    """One QP per facet: the closest point of each facet's plane to the origin (Dex-Net's ferrari_canny_L1)."""
    hull = ConvexHull(G.T)
    best = np.inf
    for facet in hull.simplices:
        vertices = G[:, facet]
        x = cp.Variable(vertices.shape[1])
        cp.Problem(cp.Minimize(cp.sum_squares(vertices @ x)), [cp.sum(x) == 1]).solve(solver="CLARABEL")
        best = min(best, float(np.linalg.norm(vertices @ x.value)))
    return best


def main() -> None:
    settings = Settings()
    print(f"{'grasp':14s} {'n':>3s} {'document':>12s} {'naive':>12s} {'vs naive':>9s}   "
          f"{'closure':>10s} {'hull':>10s} {'singular':>10s} {'resistance':>10s}   {'Dex-Net eps':>12s}")
    results = {}
    for name, doc in documents().items():
        body = json.dumps(doc).encode()
        whole = median_seconds(lambda: quality_json(body, settings), min_time=0.5)
        naive = median_seconds(lambda: naive_quality(body), min_time=0.5, min_runs=5)
        analysis = analyze(to_grasp(GraspRequest.model_validate_json(body)))
        grasp = analysis.grasp
        rho = float(np.max(np.linalg.norm([c.position for c in grasp.contacts], axis=1)))
        G = primitive_wrenches(grasp, rho, 8)
        t_closure = median_seconds(lambda: closure_margin(analysis), min_time=0.2)
        t_hull = median_seconds(lambda: hull_measures(primitive_wrenches(grasp, rho, 8)), min_time=0.2)
        t_sing = median_seconds(lambda: (grasp_matrix_measures(grasp.W, rho, grasp.moment_mask),
                                         manipulability(grasp.W, grasp.J_act, analysis.rank_W)), min_time=0.2)
        t_res = median_seconds(lambda: task_resistance(analysis, np.array(GRAVITY), max_normal_force=1.0,
                                                       fh2_nominal=np.zeros(grasp.n)), min_time=0.2)
        dexnet = median_seconds(lambda: dexnet_epsilon(G), min_time=0.3, min_runs=3) if name != "10_contacts" else None
        results[name] = (whole, naive)
        print(f"{name:14s} {grasp.n:3d} {fmt_us(whole)} {fmt_us(naive)} {naive / whole:8.1f}x   "
              f"{fmt_us(t_closure)} {fmt_us(t_hull)} {fmt_us(t_sing)} {fmt_us(t_res)}   "
              f"{fmt_us(dexnet) if dexnet else '      (skipped)'}")
    whole, naive = results["fig2_dexterous"]
    ok_time = whole * 1e3 <= TARGET_MS
    ok_ratio = naive / whole >= TARGET_RATIO
    print(f"\nFig. 2 document {whole * 1e3:.2f} ms (target <= {TARGET_MS} ms): {'PASS' if ok_time else 'MISS'}")
    print(f"Fig. 2 vs naive {naive / whole:.1f}x (target >= {TARGET_RATIO}x): {'PASS' if ok_ratio else 'MISS'}")


if __name__ == "__main__":
    main()

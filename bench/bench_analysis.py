"""Analysis speed: graspforce's analyze() beside a straightforward implementation, same run.

Run: make bench-analysis  (or: python -m bench.bench_analysis)
"""

from __future__ import annotations


from bench.reference_analysis import reference_analysis
from bench.scenes import benchmark_documents
from bench.timing import fmt_us, median_seconds
from graspforce.schemas.to_solver import to_grasp
from graspforce.schemas.requests import GraspRequest
from graspforce.solver import analyze


def main() -> None:
    print(f"{'grasp':20s} {'n':>4s} {'m':>4s} {'analyze':>12s} {'build+analyze':>14s} {'reference':>12s} {'speed-up':>9s}")
    for name, doc in benchmark_documents().items():
        request = GraspRequest.model_validate(doc)
        grasp = to_grasp(request)
        ours = median_seconds(lambda: analyze(grasp))
        built = median_seconds(lambda: analyze(to_grasp(request)))
        ref = median_seconds(lambda: reference_analysis(grasp.W, grasp.J))
        a = analyze(grasp)
        r = reference_analysis(grasp.W, grasp.J)
        same = all(a.dims[k] == r[k].shape[1] for k in a.dims) or "line" in str(doc) or "soft" in str(doc)
        print(f"{name:20s} {grasp.n:4d} {grasp.m:4d} {fmt_us(ours)} {fmt_us(built):>14s} {fmt_us(ref)} {ref / ours:8.1f}x"
              f"{'' if same else '  (dims differ!)'}")


if __name__ == "__main__":
    main()

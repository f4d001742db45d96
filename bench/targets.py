"""The request-path targets, each with its measured value and PASS or MISS (run last by `make bench`).

In-process rows time the whole path a library user or a worker pays: raw JSON body -> validated request -> grasp
-> analysis -> certified optimum -> response document -> JSON bytes, bases left out (a planner's inner loop does
not read them), over 16 bodies that differ in their load. HTTP rows come from bench_http (same definitions).

The in-process targets are absolute times, set on the machine the request-path work was planned on. That machine
ran the naive cvxpy build-and-solve of Fig. 2 in about NAIVE_AT_TARGETS (its HTTP p50 of 1.32 ms was 7.5x faster
than it); each run also prints the same targets scaled by this run's own naive time, so a slower or faster machine
reads them on its own scale. The verdict stays the absolute one.

Beside each in-process row stands the solve alone on the same bodies, as the service makes it
(optimize.clarabel_.first_solve: the unconstrained optimum where no constraint is active, else for a small dense form
graspforce's own interior-point method, else the Clarabel call, building or updating the solver and solving): the
part of the path that the rest of it cannot shorten. Where that
alone exceeds the target, the target cannot be met by the rest of the path.

Run: make bench-targets  (or: python -m bench.targets [--seconds 10])
"""

from __future__ import annotations

import argparse

import numpy as np

from graspforce.app.config import Settings
from graspforce.app.services import parse_request, request_analysis
from bench import bench_http
from bench.scenes import benchmark_documents
from bench.timing import median_seconds
from graspforce.schemas.to_solver import to_options
from graspforce.solver.optimize.clarabel_ import first_solve
from graspforce.solver.optimize.problem import ForceProblem
from graspforce.solver.conic import ConicForm
from graspforce.solver.optimize.standard_form import build_conic_form

#: (grasp, target [s]) of the in-process path.
IN_PROCESS_TARGETS = (("fig2_dexterous", 250e-6), ("fig3_intermediate", 350e-6), ("fig4_power", 350e-6),
                      ("50_contacts", 2e-3))
#: [s] the naive cvxpy Fig. 2 solve on the machine the absolute targets were set on (1.32 ms x 7.5).
NAIVE_AT_TARGETS = 9.9e-3
HTTP_RATIO_TARGET = 12.0  # naive in-process cvxpy / HTTP p50
TAIL_TARGET = 3.0  # p99 / p50
THROUGHPUT_TARGET = 2500.0  # req/s, wrk 16 connections, 2 workers
BATCH_TARGET = 1.3  # batch per grasp / in-process per grasp
HEALTHZ_TARGET = 50e-3  # [s] /healthz p99 while the workers are loaded


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def service_forms(bodies: list[bytes]) -> list[ConicForm]:
    """The conic forms the service's optimizer builds for ``bodies``, by its own steps (services.request_analysis,
    then ForceProblem.build and build_conic_form, as ClarabelBackend.solve does)."""
    settings = Settings()
    forms = []
    for body in bodies:
        request = parse_request("optimize", body)
        analysis = request_analysis(request, settings)
        options = to_options(request, settings.solver_time_limit)
        forms.append(build_conic_form(ForceProblem.build(analysis, np.asarray(request.wrench, dtype=float), options)))
    return forms


def solve_call(bodies: list[bytes]) -> float:
    """[s] median of the solve alone over ``bodies``: the service's conic forms of them, solved in turn by
    first_solve as the optimizer calls it (the unconstrained optimum where no constraint is active; else the
    interior-point method on a small dense form; else a cached Clarabel solver updated, or a new one when
    equilibrated)."""
    settings = Settings()
    forms = service_forms(bodies)
    state = {"i": 0}

    def once():
        state["i"] += 1
        return first_solve(forms[state["i"] % len(forms)], settings.solver_time_limit)

    return median_seconds(once, min_time=1.0)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=int, default=10, help="wrk duration")
    args = parser.parse_args()
    docs = benchmark_documents()
    rows, floors = [], []
    r = bench_http.measure(args.seconds)
    machine = r.naive / NAIVE_AT_TARGETS  # > 1: this machine is slower than the one the targets were set on
    for name, target in IN_PROCESS_TARGETS:
        bodies = bench_http.load_variants(docs[name])
        t = bench_http.in_process_per_grasp(bodies)
        scaled = target * machine
        rows.append((f"in-process JSON -> JSON, {name}",
                     f"{t * 1e6:.0f} us (scaled target {scaled * 1e6:.0f} us: {verdict(t <= scaled)})",
                     f"<= {target * 1e6:.0f} us", t <= target))
        floors.append((name, solve_call(bodies), t, target))
    ratio = r.naive / r.lean.p50
    rows.append(("HTTP /v1/optimize Fig. 2, lean client: naive cvxpy / p50",
                 f"{ratio:.1f}x (p50 {r.lean.p50 * 1e6:.0f} us, naive {r.naive * 1e6:.0f} us)",
                 f">= {HTTP_RATIO_TARGET:g}x", ratio >= HTTP_RATIO_TARGET))
    tail = r.lean.p99 / r.lean.p50
    rows.append(("HTTP /v1/optimize Fig. 2, lean client: p99 / p50", f"{tail:.2f} (p99 {r.lean.p99 * 1e6:.0f} us)",
                 f"<= {TAIL_TARGET:g}", tail <= TAIL_TARGET))
    rate = r.wrk.requests_per_second
    rows.append(("wrk, 16 connections, 2 workers, Fig. 2", "not measured (no wrk)" if rate is None else f"{rate:.0f} req/s",
                 f">= {THROUGHPUT_TARGET:g} req/s", rate is not None and rate >= THROUGHPUT_TARGET))
    health = r.wrk.healthz_p99
    rows.append(("/healthz p99 during the wrk run", "not measured" if health is None else f"{health * 1e3:.1f} ms",
                 f"< {HEALTHZ_TARGET * 1e3:g} ms", health is not None and health < HEALTHZ_TARGET))
    batch = r.batch / r.in_process
    rows.append(("batch of 64 in one call, per grasp / in-process per grasp",
                 f"{batch:.2f}x ({r.batch * 1e6:.0f} us against {r.in_process * 1e6:.0f} us)",
                 f"<= {BATCH_TARGET:g}x", batch <= BATCH_TARGET))
    bench_http.report(r)
    print(f"\nthis machine's naive cvxpy Fig. 2: {r.naive * 1e3:.1f} ms, {machine:.2f}x the {NAIVE_AT_TARGETS * 1e3:.1f} ms "
          "of the machine the absolute targets were set on (scaled targets: target x that factor)")
    print(f"\n{'target':62s} {'measured':48s} {'wanted':>16s}")
    for label, measured, wanted, ok in rows:
        print(f"{label:62s} {measured:48s} {wanted:>16s}  {verdict(ok)}")
    print(f"\n{'the solve alone (first_solve, as the service makes it)':62s} {'solve':>10s} {'the rest':>10s} "
          f"{'target':>10s}")
    for name, solve, total, target in floors:
        print(f"{name:62s} {solve * 1e6:8.0f} us {(total - solve) * 1e6:7.0f} us {target * 1e6:7.0f} us"
              f"  {'the solve alone exceeds the target' if solve > target else ''}")


if __name__ == "__main__":
    main()

"""The dataset targets: each measured in one run and printed with its target and PASS or MISS.

    graspforce run optimize --workers 1, 10,000 Fig. 2-like grasps, per grasp   <= 3x the Clarabel call alone on the
                                                                                 same forms, >= 60x naive cvxpy
    the same, Fig. 3-like grasps and 20-fingertip grasps (count / 2 of each)    <= 2x the Clarabel call alone
    the solve alone, Fig. 3 and Fig. 4 forms                                     <= 250 us each (Clarabel itself and
                                                                                 naive cvxpy beside)
    /v1/batch/optimize, 64 Fig. 2-like grasps, per grasp                         <= 1.2x the in-process batch path
                                                                                 (the same batch, one of each in turn)
    graspforce run quality --workers 1, Fig. 2-like, per grasp                   <= 2x Qhull + the closure solve alone
    --workers 2 against --workers 1                                              >= 1.8x
    single-request HTTP p50 (regression guard)                                   >= 12x naive, p99/p50 <= 3
                                                                                 (server and naive on one core)

"Per grasp" is the whole command a user runs (process start, reading, answering, writing) over the count, bases
left out (--no-bases). "The Clarabel call alone" is building or updating the solver and solving, on the forms the
service builds for the same requests (bench.targets.service_forms), as the service calls it (the per-grasp baselines
leave out the service's look for an unconstrained optimum, which never applies to these sets: the baseline is
Clarabel's alone; the service itself answers the small forms of these sets with its own interior-point method, which
is part of the per-grasp time). "The solve alone" is the solve the service makes on a form (bench.targets.solve_call,
first_solve: the unconstrained optimum where no constraint is active, else the interior-point method on a small
dense form, else Clarabel). Qhull alone is scipy's
ConvexHull on the same primitive wrenches, the closure solve its conic program.

Run: make bench-datasets  (or: python -m bench.datasets [--count N])
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench import bench_http
from bench.timing import fmt_us, median_seconds
from bench.targets import service_forms, solve_call
from graspforce.app.config import Settings
from graspforce.app.datasets import GZIP_LEVEL, STACK_LINES, stack_slices
from graspforce.app.services import batch_documents, parse_request, request_analysis
from graspforce.schemas.examples import fig2_dexterous, fig3_intermediate, fig4_power, fingertip_grasp
from graspforce.solver.conic import solve_conic
from graspforce.solver.quality.closure import closure_margin
from graspforce.solver.quality.primitives import primitive_wrenches
from tests.helpers import random_rotation, transform_document

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
KINDS = {"Fig. 2-like": fig2_dexterous, "Fig. 3-like": fig3_intermediate, "20 fingertips": lambda: fingertip_grasp(20)}


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def dataset(make, count: int, seed: int = 1) -> list[bytes]:
    """``count`` requests: the grasp under random rigid motions and loads."""
    rng = np.random.default_rng(seed)
    lines = []
    for _ in range(count):
        doc = transform_document(make(), random_rotation(rng), rng.normal(0, 0.1, 3))
        doc["wrench"] = list(np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.01, 3))))
        lines.append(json.dumps(doc).encode())
    return lines


def command_seconds(operation: str, lines: list[bytes], workers: int, output: str = "out.jsonl",
                    options: tuple[str, ...] = ()) -> float:
    """Wall time of `graspforce run OPERATION` over ``lines`` (the whole command) into OUTPUT (a name), with the
    command line's further ``options``."""
    with tempfile.TemporaryDirectory() as folder:
        source = Path(folder) / "in.jsonl"
        source.write_bytes(b"\n".join(lines) + b"\n")
        start = time.perf_counter()
        result = subprocess.run([sys.executable, "-m", "graspforce.app.cli", "run", operation, str(source), "-o",
                                 f"{folder}/{output}", "--workers", str(workers), "--no-bases", *options], env=ENV,
                                capture_output=True)
        elapsed = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(result.stderr.decode()[-2000:])
    return elapsed


def clarabel_alone(lines: list[bytes]) -> float:
    """Median Clarabel call on the service's forms of (a sample of) ``lines``, per grasp."""
    forms = service_forms(lines[:64])
    state = {"i": 0}

    def once():
        state["i"] += 1
        return solve_conic(forms[state["i"] % len(forms)], 1.0)

    return median_seconds(once, min_time=1.0)


def answered_by(lines: list[bytes]) -> str:
    """What answers the service's first solve of the forms of ``lines`` (the unconstrained optimum, the interior-point
    method or Clarabel)."""
    from graspforce.solver.optimize.clarabel_ import first_solve

    return " and ".join(sorted({first_solve(form, 1.0)[1] for form in service_forms(lines[:64])}))


def hull_and_closure_alone(lines: list[bytes]) -> float:
    """Qhull on the primitive wrenches plus the closure program, per grasp, on (a sample of) ``lines``."""
    from scipy.spatial import ConvexHull

    settings = Settings()
    analyses = [request_analysis(parse_request("quality", line), settings) for line in lines[:32]]
    prepared = []
    for analysis in analyses:
        grasp = analysis.grasp
        rho = float(np.max(np.linalg.norm(grasp.positions - grasp.origin, axis=1)))
        prepared.append((analysis, primitive_wrenches(grasp, rho, 8)))
    state = {"i": 0}

    def once():
        state["i"] += 1
        analysis, G = prepared[state["i"] % len(prepared)]
        ConvexHull(G.T, qhull_options="QJ")
        closure_margin(analysis, 1.0)

    return median_seconds(once, min_time=1.0)


@contextlib.contextmanager
def one_core(server_pid: int):
    """This process and the server's process tree on the first core of this one's while the block runs.

    A request waits for its answer, so a server and its client never compute at once; on two cores the two processes
    sit on different ones, and on this machine the cores' speeds drifted apart by up to 2x for seconds at a time,
    which made the ratio of the HTTP path to the in-process path anything from 1.0 to 2.0. On one core both see the
    same speed. (Linux; elsewhere the block runs as it is.)"""
    if not hasattr(os, "sched_setaffinity"):
        yield
        return
    own = os.sched_getaffinity(0)
    core = {min(own)}
    pids = [server_pid]
    for pid in pids:  # the server's tree: uvicorn and its worker
        try:
            pids += [int(child) for child in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
        except OSError:
            pass
    saved = {pid: os.sched_getaffinity(pid) for pid in pids}
    try:
        for pid in pids:
            os.sched_setaffinity(pid, core)
        os.sched_setaffinity(0, core)
        yield
    finally:
        os.sched_setaffinity(0, own)
        for pid, cores in saved.items():
            try:
                os.sched_setaffinity(pid, cores)
            except ProcessLookupError:
                pass


def batch_over_http_and_in_process(port: int, lines: list[bytes], rounds: int = 40) -> tuple[float, float]:
    """One /v1/batch/optimize call of 64 of ``lines`` (lean client) and the same batch answered in this process
    (batch_documents, encoded), in turn: the machine's speed changes in phases of about a second, which both see
    alike. Medians per grasp (HTTP, in-process)."""
    import orjson

    items = [json.loads(line) for line in lines[:64]]
    settings = Settings()
    client = bench_http.LeanClient(port)
    raw = bench_http.LeanClient.request("/v1/batch/optimize", orjson.dumps({"requests": items}))
    over_http, in_process = [], []
    try:
        for round_ in range(rounds + 3):
            start = time.perf_counter()
            status, data = client.exchange(raw)
            middle = time.perf_counter()
            orjson.dumps(batch_documents(items, settings, "/v1/batch/optimize"), option=orjson.OPT_SERIALIZE_NUMPY)
            end = time.perf_counter()
            assert status == 200 and data.count(b'"optimal"') == len(items), data[:300]
            if round_ >= 3:  # warm-up
                over_http.append(middle - start)
                in_process.append(end - middle)
    finally:
        client.close()
    return float(np.median(over_http)) / len(items), float(np.median(in_process)) / len(items)


def stages(lines: list[bytes]) -> list[tuple[str, float]]:
    """Where one grasp's time goes in a run's worker, stage by stage on ``lines`` (each the mean over the lines, one
    pass per stage, so that every stage sees all of them): the floor of JSON in and out beside what is built on it."""
    import orjson

    from graspforce.app.services import analyses_of, grasp_warnings, optimization_of, prepare_many
    from graspforce.schemas.documents import solution_document
    from graspforce.solver.checks import solution_warnings
    from graspforce.solver.optimize.batch import optimize_many

    limits = Settings()

    def mean(fn, items):
        # every stage's outputs (thousands of objects) are kept for the next one, and the collector would scan them
        # again and again; a worker drops each line's objects before the next line, so it is timed without it
        gc.collect()
        gc.disable()
        try:
            start = time.perf_counter()
            out = [fn(item) for item in items]
            return out, (time.perf_counter() - start) / len(items)
        finally:
            gc.enable()

    rows = []
    _, seconds = mean(orjson.loads, lines)
    rows.append(("JSON parse alone (orjson.loads)", seconds))
    requests, seconds = mean(lambda line: parse_request("optimize", line), lines)
    rows.append(("parse and validate (services.parse_request)", seconds))

    slices = list(stack_slices(lines))

    def chunked(fn, items):  # as a worker answers its lines: a slice at a time
        chunks = [items[first:end] for first, end in slices]
        out, seconds = mean(fn, chunks)
        return [x for chunk in out for x in chunk], seconds * len(chunks) / len(items)

    prepared, seconds = chunked(lambda chunk: prepare_many(chunk, limits), requests)
    rows.append((f"the grasp: spec, W, J, frames (chunks of {STACK_LINES})", seconds))
    analyses, seconds = chunked(analyses_of, prepared)
    rows.append((f"the analysis: ranks, four bases (chunks of {STACK_LINES})", seconds))
    pairs = list(zip(prepared, analyses))
    solutions, seconds = chunked(lambda chunk: optimize_many([optimization_of(p, a, limits) for p, a in chunk]), pairs)
    rows.append((f"optimize (chunks of {STACK_LINES}, Clarabel calls included)", seconds))
    documents, seconds = mean(lambda pair: solution_document(pair[1], pair[2], include_bases=False, warnings=
                              grasp_warnings(pair[1]) + solution_warnings(pair[2])),
                              [(p, a, s) for (p, a), s in zip(pairs, solutions)])
    rows.append(("the answer document", seconds))
    _, seconds = mean(lambda doc: orjson.dumps(doc, option=orjson.OPT_SERIALIZE_NUMPY), documents)
    rows.append(("JSON encode (orjson.dumps)", seconds))
    return rows


#: Rounds of naive cvxpy and 500 single HTTP requests taken in turn for their ratio (the median of the rounds').
HTTP_RATIO_ROUNDS = 4


def naive_cvxpy(make) -> float:
    from bench.bench_optimize import naive
    from graspforce.schemas.to_solver import to_grasp
    from graspforce.schemas.requests import OptimizeRequest

    doc = make()
    grasp = to_grasp(OptimizeRequest.model_validate(doc))
    return median_seconds(lambda: naive(grasp, np.array(doc["wrench"])), min_time=1.0, min_runs=10)


def main() -> None:
    from graspforce.app.allocator import settle_allocator
    from graspforce.app.collector import settle_collector

    settle_collector()  # the baselines run in this process under the collector and allocator the workers have
    settle_allocator()
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=10_000)
    parser.add_argument("--http-seconds", type=int, default=5)
    count = parser.parse_args().count
    rows = []
    naive = {"Fig. 2": naive_cvxpy(fig2_dexterous), "Fig. 3": naive_cvxpy(fig3_intermediate),
             "Fig. 4": naive_cvxpy(fig4_power)}
    data = {kind: dataset(make, count if kind == "Fig. 2-like" else max(count // 2, 64)) for kind, make in KINDS.items()}
    fixed = command_seconds("optimize", data["Fig. 2-like"][:20], 1)
    per_grasp, alone = {}, {}
    for kind, lines in data.items():  # Clarabel alone just before and just after the command: phases drift
        before = clarabel_alone(lines)
        per_grasp[kind] = command_seconds("optimize", lines, 1) / len(lines)
        alone[kind] = (before + clarabel_alone(lines)) / 2
    fig2 = per_grasp["Fig. 2-like"]
    rows.append(("run optimize --workers 1, Fig. 2-like, per grasp / Clarabel alone", f"{fmt_us(fig2)} / "
                 f"{fmt_us(alone['Fig. 2-like'])} = {fig2 / alone['Fig. 2-like']:.1f}x", "<= 3x",
                 fig2 <= 3 * alone["Fig. 2-like"]))
    rows.append(("the same, naive cvxpy / per grasp", f"{fmt_us(naive['Fig. 2'])} / {fmt_us(fig2)} = "
                 f"{naive['Fig. 2'] / fig2:.0f}x", ">= 60x", naive["Fig. 2"] >= 60 * fig2))
    for kind in ("Fig. 3-like", "20 fingertips"):
        rows.append((f"run optimize --workers 1, {kind}, per grasp / Clarabel alone",
                     f"{fmt_us(per_grasp[kind])} / {fmt_us(alone[kind])} = {per_grasp[kind] / alone[kind]:.1f}x",
                     "<= 2x", per_grasp[kind] <= 2 * alone[kind]))
    for name, make in (("Fig. 3", fig3_intermediate), ("Fig. 4", fig4_power)):
        line = [json.dumps(make()).encode()]
        seconds, answered = solve_call(line), answered_by(line)
        rows.append((f"the solve alone, {name} form ({answered}; Clarabel itself {fmt_us(clarabel_alone(line)).strip()}"
                     f", naive cvxpy {fmt_us(naive[name]).strip()})", fmt_us(seconds), "<= 250 us", seconds <= 250e-6))
    # the two worker counts in turn, twice, the faster run of each (the machine's speed drifts between runs)
    workers2 = command_seconds("optimize", data["Fig. 2-like"], 2)
    workers1 = command_seconds("optimize", data["Fig. 2-like"], 1)
    workers2 = min(workers2, command_seconds("optimize", data["Fig. 2-like"], 2))
    scaling = min(workers1, fig2 * len(data["Fig. 2-like"])) / workers2
    rows.append(("run optimize --workers 2 against --workers 1, Fig. 2-like", f"{scaling:.2f}x", ">= 1.8x",
                 scaling >= 1.8))
    gzip_workers2 = command_seconds("optimize", data["Fig. 2-like"], 2, "out.jsonl.gz")
    zlib_workers2 = command_seconds("optimize", data["Fig. 2-like"], 2, "out.jsonl.gz", ("--gzip-level", "6"))
    quality_lines = dataset(fig2_dexterous, max(count // 2, 64), seed=2)
    quality = command_seconds("quality", quality_lines, 1) / len(quality_lines)
    floor = hull_and_closure_alone(quality_lines)
    rows.append(("run quality --workers 1, Fig. 2-like, per grasp / Qhull + closure alone",
                 f"{fmt_us(quality)} / {fmt_us(floor)} = {quality / floor:.1f}x", "<= 2x", quality <= 2 * floor))
    proc, port = bench_http.start_server(1)
    try:
        with one_core(proc.pid):  # the server and its baselines on one core (see one_core)
            batch, local = batch_over_http_and_in_process(port, data["Fig. 2-like"])
            lean = bench_http.lean_latency(port, bench_http.fig2_bodies(), 2000)
            # the ratio from rounds of the two in turn: this machine's phases move either by up to 2x in a minute
            rounds = [(naive_cvxpy(fig2_dexterous), bench_http.lean_latency(port, bench_http.fig2_bodies(), 500).p50)
                      for _ in range(HTTP_RATIO_ROUNDS)]
    finally:
        bench_http.stop_server(proc)
    rows.append(("/v1/batch/optimize, 64 Fig. 2-like, per grasp / in-process batch path",
                 f"{fmt_us(batch)} / {fmt_us(local)} = {batch / local:.2f}x", "<= 1.2x", batch <= 1.2 * local))
    ratio = float(np.median([naive_seconds / p50 for naive_seconds, p50 in rounds]))
    rows.append(("single-request HTTP p50, naive / p50", f"{ratio:.1f}x (p50 {fmt_us(lean.p50)}, "
                 f"{HTTP_RATIO_ROUNDS} rounds in turn)", ">= 12x", ratio >= 12))
    rows.append(("single-request HTTP p99 / p50", f"{lean.p99 / lean.p50:.2f}", "<= 3", lean.p99 <= 3 * lean.p50))
    breakdown = stages(data["Fig. 2-like"][:2000])
    width = max(len(r[0]) for r in rows)
    print(f"{count} Fig. 2-like grasps ({len(data['Fig. 3-like'])} of the others and for quality); naive cvxpy Fig. 2 "
          f"{fmt_us(naive['Fig. 2'])}; a run's fixed cost (start, imports, 20 lines) {fixed:.2f} s, in every run "
          "below")
    for name, measured, target, ok in rows:
        print(f"{name:{width}s}  {measured:32s}  target {target:10s} {verdict(ok)}")
    print(f"a gzip output (--workers 2, compressed by the workers; no target): {gzip_workers2:.2f} s at the default "
          f"({GZIP_LEVEL}: ISA-L), {zlib_workers2:.2f} s at zlib's level 6, against {workers2:.2f} s for the plain file")
    print(f"where a Fig. 2-like grasp's time goes in a worker (in-process, 2,000 lines; Clarabel alone "
          f"{fmt_us(alone['Fig. 2-like']).strip()}):")
    for name, seconds in breakdown:
        print(f"  {name:50s} {fmt_us(seconds)}  {seconds / alone['Fig. 2-like']:5.2f}x Clarabel alone")


if __name__ == "__main__":
    main()

"""The `graspforce` command: serve the HTTP API, or run an operation over a JSON Lines file of requests.

    graspforce serve [--host H] [--port P] [--workers N]
    graspforce run {analyze|optimize|quality} INPUT -o OUTPUT [--workers N] [--engine local|ray]
                   [--ray-address ADDR] [--resume] [--chunk-size K] [--progress]

Data goes to OUTPUT (or stdout with -o -), progress and the summary to stderr. Exit status: 0 when every line has an
answer (error lines included), 1 on a usage error, an unreadable input or an unwritable output, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from .datasets import DatasetError, count_lines, run_dataset

EXAMPLES = """examples:
  graspforce run optimize grasps.jsonl -o answers.jsonl
  graspforce run quality candidates.jsonl.gz -o ranked.jsonl.gz --workers 2
  graspforce run optimize big.jsonl -o big-out.jsonl --resume          # continue an interrupted run
  graspforce run analyze - -o - < grasps.jsonl | jq .result.grasp_type
  graspforce run optimize big.jsonl -o out.jsonl --engine ray --ray-address auto   # on a Ray cluster
"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # usage errors exit 1, as every other failure the caller must handle
        self.print_usage(sys.stderr)
        self.exit(1, f"graspforce: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="graspforce", description="Contact-force analysis and optimization for multifingered "
                     "robot hands.", epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    serve = commands.add_parser("serve", help="serve the HTTP API (what `make serve` runs)",
                                epilog="example:\n  graspforce serve --port 8000 --workers 2",
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    serve.add_argument("--host", default=os.environ.get("HOST", "127.0.0.1"))
    serve.add_argument("--port", type=int, default=int(os.environ.get("PORT", "8000")))
    serve.add_argument("--workers", type=int, default=int(os.environ.get("WORKERS", "2")))
    run = commands.add_parser("run", help="answer every line of a JSON Lines file of requests",
                              epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.add_argument("operation", choices=("analyze", "optimize", "quality"))
    run.add_argument("input", help="JSON Lines of requests ('-' for stdin; '.gz' is read as gzip)")
    run.add_argument("-o", "--output", required=True, help="JSON Lines of answers ('-' for stdout; '.gz' written as gzip)")
    run.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    run.add_argument("--engine", choices=("local", "ray"), default="local")
    run.add_argument("--ray-address", default=None, help="an existing Ray cluster (default: start one for the run)")
    run.add_argument("--resume", action="store_true", help="continue after the complete lines already in OUTPUT")
    run.add_argument("--chunk-size", type=int, default=64, help="lines per task (default 64)")
    run.add_argument("--progress", action="store_true", help="show progress even when stderr is not a terminal")
    run.add_argument("--timings", action="store_true", help="keep the wall-clock fields of the answers (then two "
                     "runs of one input differ in those fields only)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "serve":
        return serve(args)
    return run(args)


def serve(args) -> int:
    try:
        import uvicorn
    except ImportError:
        print("graspforce: error: serving needs the server extra: pip install 'graspforce[server]'", file=sys.stderr)
        return 1

    uvicorn.run("graspforce.app.main:app", host=args.host, port=args.port, workers=args.workers, access_log=False,
                timeout_graceful_shutdown=10)
    return 0


def run(args) -> int:
    if args.chunk_size < 1 or (args.workers is not None and args.workers < 1):
        print("graspforce: error: --chunk-size and --workers must be at least 1", file=sys.stderr)
        return 1
    if args.engine == "local" and args.ray_address:
        print("graspforce: error: --ray-address needs --engine ray", file=sys.stderr)
        return 1
    try:
        total = count_lines(args.input)
        if args.engine == "ray":
            from .engines import RayEngine
            engine = RayEngine(args.ray_address, args.workers)
        else:
            from .engines import LocalEngine
            engine = LocalEngine(args.workers)
        bar = _progress_bar(total, args.progress)
        summary = run_dataset(args.operation, args.input, args.output, engine, chunk_size=args.chunk_size,
                              resume=args.resume, progress=bar.update if bar else None, timings=args.timings)
        if bar:
            bar.close()
    except DatasetError as exc:
        print(f"graspforce: {exc}", file=sys.stderr)
        return 1
    print(summary.line(), file=sys.stderr)
    return 130 if summary.interrupted else 0


class _Bar:
    """Progress on stderr: lines done, rate and time left (when the total is known)."""

    def __init__(self, total: int | None) -> None:
        self.total, self.done, self.start, self.shown = total, 0, time.perf_counter(), 0.0

    def update(self, count: int) -> None:
        self.done += count
        now = time.perf_counter()
        if now - self.shown < 0.1 and (self.total is None or self.done < self.total):
            return
        self.shown = now
        rate = self.done / max(now - self.start, 1e-9)
        if self.total:
            left = (self.total - self.done) / rate if rate > 0 else 0.0
            width = 30
            filled = int(width * self.done / max(self.total, 1))
            text = (f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} lines  {rate:.0f}/s  "
                    f"{left:.0f} s left ")
        else:
            text = f"\r{self.done} lines  {rate:.0f}/s "
        sys.stderr.write(text)
        sys.stderr.flush()

    def close(self) -> None:
        sys.stderr.write("\n")


def _progress_bar(total: int | None, forced: bool):
    return _Bar(total) if forced or sys.stderr.isatty() else None


if __name__ == "__main__":
    sys.exit(main())

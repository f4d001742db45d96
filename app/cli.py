"""The `graspforce` command: serve the HTTP API, or run an operation over a JSON Lines file of requests.

    graspforce serve [--host H] [--port P] [--workers N]
    graspforce run {analyze|optimize|quality} INPUT -o OUTPUT [--workers N] [--engine local|ray]
                   [--ray-address ADDR] [--resume] [--chunk-size K] [--progress] [--no-bases] [--fields a,b,...]
                   [--gzip-level fast|1-9]

Data goes to OUTPUT (or stdout with -o -), progress and the summary to stderr. Exit status: 0 when every line has an
answer (error lines included), 1 on a usage error, an unreadable input or an unwritable output, 130 when interrupted
(Ctrl-C), 143 when stopped (SIGTERM); a stopped run leaves only complete lines and no process behind, and --resume
continues it.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time


#: Exit statuses of a run that did not finish: Ctrl-C (SIGINT) and SIGTERM, as a shell reports a signal's end.
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143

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
    from .datasets import CHUNK_LINES, GZIP_LEVEL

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
    run.add_argument("--chunk-size", type=int, default=CHUNK_LINES, help=f"lines per task (default {CHUNK_LINES})")
    run.add_argument("--progress", action="store_true", help="show progress even when stderr is not a terminal")
    run.add_argument("--timings", action="store_true", help="keep the wall-clock fields of the answers (then two "
                     "runs of one input differ in those fields only)")
    run.add_argument("--no-bases", action="store_true", help="leave the subspace bases out (options.include_bases "
                     "false) where a line does not say; a Fig. 2 answer is 7 kB with them")
    run.add_argument("--fields", default=None, help="keep only these top-level fields of each answer, comma-separated "
                     "(e.g. status,objective_value,joint_torques)")
    run.add_argument("--gzip-level", type=gzip_level, default=GZIP_LEVEL, metavar="fast|1-9",
                     help=f"compression of a '.gz' OUTPUT: fast (ISA-L's deflate) or zlib's level, 1 fastest to 9 "
                     f"smallest (default {GZIP_LEVEL}); the workers compress their chunks")
    return parser


def gzip_level(text: str) -> int | str:
    """--gzip-level: "fast" or a zlib level 1-9."""
    if text == "fast":
        return text
    if text.isdigit() and 1 <= int(text) <= 9:
        return int(text)
    raise argparse.ArgumentTypeError(f"{text!r} is neither fast nor a level 1-9")


def console_main() -> None:
    """The `graspforce` command: main, then an exit without the interpreter's teardown. When main returns the
    command's work is done (a run's output written and closed, its workers joined, its temporary files removed), and
    a run's process holds the solver its workers were forked with (app.worker_start): freeing it object by object
    took 50-70 ms of every run."""
    try:
        code = main()
    except SystemExit as exc:  # argparse's usage errors and --help: the status sys.exit would give
        if exc.code is None or isinstance(exc.code, int):
            code = exc.code or 0
        else:
            print(exc.code, file=sys.stderr)
            code = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader that went away, or a stream closed already: nothing left to say
            pass
    os._exit(code)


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
    from .datasets import STOP, AnswerShape, DatasetError, Stopped, run_dataset

    if args.chunk_size < 1 or (args.workers is not None and args.workers < 1):
        print("graspforce: error: --chunk-size and --workers must be at least 1", file=sys.stderr)
        return 1
    if args.engine == "local" and args.ray_address:
        print("graspforce: error: --ray-address needs --engine ray", file=sys.stderr)
        return 1
    try:
        shape = AnswerShape(include_bases=not args.no_bases, fields=answer_fields(args.operation, args.fields))
    except ValueError as exc:
        print(f"graspforce: error: {exc}", file=sys.stderr)
        return 1
    terminated = []

    def stop(signum, frame):  # SIGTERM: end like Ctrl-C, after the chunks already answered are written
        terminated.append(signum)
        STOP.set()  # the engine raises Stopped at its next look, outside any lock of the pool

    STOP.clear()

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        if args.engine == "ray":
            from .engines import RayEngine
            engine = RayEngine(args.ray_address, args.workers)
        else:
            from .engines import LocalEngine
            engine = LocalEngine(args.workers)
        bar = _progress_bar(args.input, args.progress)
        summary = run_dataset(args.operation, args.input, args.output, engine, chunk_size=args.chunk_size,
                              resume=args.resume, progress=bar.update if bar else None, timings=args.timings,
                              shape=shape, on_resume=bar.resumed if bar else None, gzip_level=args.gzip_level)
        if bar:
            bar.close()
    except DatasetError as exc:
        print(f"graspforce: {exc}", file=sys.stderr)
        return 1
    except Stopped:  # stopped before the run began
        return EXIT_TERMINATED
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(summary.line(), file=sys.stderr)
    if summary.interrupted:
        # Everything is written and the workers are gone; exit now: the pool's manager thread, which Python's exit
        # would join, may be waiting on a result a killed worker never finished writing.
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        os._exit(EXIT_TERMINATED if terminated else EXIT_INTERRUPTED)
    return 0


def answer_fields(operation: str, text: str | None) -> frozenset[str]:
    """The --fields names, checked against the operation's answer document."""
    if not text:
        return frozenset()
    from graspforce.schemas.responses import AnalyzeResponse, OptimizeResponse, QualityResponse

    known = {"analyze": AnalyzeResponse, "optimize": OptimizeResponse, "quality": QualityResponse}[operation].model_fields
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f"--fields: {', '.join(unknown)} {'is' if len(unknown) == 1 else 'are'} not a field of the "
                         f"{operation} answer (fields: {', '.join(known)})")
    return frozenset(names)


class _Bar:
    """Progress on stderr: lines done, rate and time left (when the total is known)."""

    def __init__(self, total: int | None) -> None:
        self.total, self.done, self.start, self.shown = total, 0, time.perf_counter(), 0.0
        self.resumed_from = 0

    def resumed(self, count: int) -> None:
        """The output already holds ``count`` lines (--resume): the bar starts there; the rate counts this run."""
        self.resumed_from = count
        self.update(count)

    def update(self, count: int) -> None:
        self.done += count
        now = time.perf_counter()
        if now - self.shown < 0.1 and (self.total is None or self.done < self.total):
            return
        self.shown = now
        rate = (self.done - self.resumed_from) / max(now - self.start, 1e-9)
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


def _progress_bar(input_path: str, forced: bool):
    """The bar when it is shown (its total counted only then: a gzip input is read once more for it)."""
    from .datasets import count_lines

    return _Bar(count_lines(input_path)) if forced or sys.stderr.isatty() else None


if __name__ == "__main__":
    console_main()

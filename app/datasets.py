"""Datasets of grasp requests: JSON Lines in, JSON Lines out, in order, resumable (what `graspforce run` does).

Each input line is one request of the operation; output line i is the batch item of input line i,
``{"index": i, "ok": true, "result": {...}, "error": null}`` or ``{"index": i, "ok": false, "result": null,
"error": {...}}``, computed by app.services.run_items (the function the batch endpoints use), without the wall-clock
fields unless asked (so a dataset's answers are reproducible byte for byte). Lines are processed in
chunks by an engine (app.engines: a local process pool or Ray tasks) and written strictly in input order, chunk by
chunk, so an interrupted run leaves a file of complete lines and ``resume`` continues after the last one.

``.gz`` files are read and written transparently; each written chunk is one complete gzip member (files of
concatenated members are valid gzip), so an interruption never leaves a corrupt gzip file behind, and resuming
drops at most an incomplete last member.
"""

from __future__ import annotations

import contextlib
import errno
import gzip
import io
import os
import stat
import sys
import tempfile
import threading
import time
import zlib
from collections.abc import Iterator
from dataclasses import dataclass

import orjson

from .collector import held_collection
from .limits import RequestLimits

#: numpy arrays written by orjson itself, and each line's newline appended in the same buffer
ENCODE_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_APPEND_NEWLINE
#: What an error line holds within its first 48 bytes (after its index), and an answer line does not.
ERROR_MARK = b',"ok":false,'
#: A '.gz' output's compression by default: ISA-L's deflate (isal.igzip) at its own default level, ISAL_LEVEL. On
#: Fig. 2 answer lines it takes 17 us a line against zlib's 192 us at level 6 and 52 us at level 1, for a file 12%
#: larger than level 6's and 7% smaller than level 1's; a level 1-9 is zlib's (gzip.compress).
GZIP_LEVEL = "fast"
ISAL_LEVEL = 2


class DatasetError(Exception):
    """An input or output file cannot be used (the CLI exits 1 with this message)."""


def run_chunk(operation: str, start: int, lines: list[bytes] | LineRange, timings: bool = False,
              shape: AnswerShape | None = None) -> list[bytes]:
    """Answer lines start, start + 1, ...: one encoded output line (ending in a newline) per input line (``lines``,
    or the range of a plain input file that holds them).

    Without ``timings`` the wall-clock fields are left out, so the same input gives the same bytes on any engine
    and any machine."""
    settings = _worker_settings()
    if isinstance(lines, LineRange):
        lines = lines.read()
    out: list[bytes] = []
    # answered a slice at a time: a slice's grasps are analyzed together, and a large --chunk-size holds no more
    # than a slice's requests and answers as objects (the rest as encoded lines)
    for first, end in stack_slices(lines):
        with held_collection():
            out += _answered_lines(operation, start + first, lines[first:end], settings, timings, shape)
    return out


def stack_slices(lines: list[bytes]) -> Iterator[tuple[int, int]]:
    """(first, end) of the slices a chunk's lines are answered in: consecutive lines, at most STACK_LINES of them
    and STACK_BYTES of input (a line longer than that alone). Answers do not depend on the slicing."""
    first, size = 0, 0
    for index, line in enumerate(lines):
        if index > first and (index - first == STACK_LINES or size + len(line) > STACK_BYTES):
            yield first, index
            first, size = index, 0
        size += len(line)
    if first < len(lines):
        yield first, len(lines)


@dataclass(frozen=True)
class EncodedChunk:
    """A chunk's output lines joined in ``data`` (one gzip member when ``compressed``), with how many lines and
    error lines it holds; or, when ``spilled`` names a file, that file holds the data."""

    data: bytes
    lines: int
    errors: int
    compressed: bool = False
    spilled: str | None = None

    def read(self) -> bytes:
        """The data, wherever it is held."""
        if self.spilled is None:
            return self.data
        with open(self.spilled, "rb") as f:
            return f.read()


def encoded_chunk(operation: str, start: int, lines: list[bytes] | LineRange, timings: bool = False,
                  shape: AnswerShape | None = None, gzip_level: int | str | None = None,
                  spill_dir: str | None = None) -> EncodedChunk:
    """run_chunk's lines joined, and compressed as one gzip member at ``gzip_level`` (None: not compressed); with
    ``spill_dir``, written to a file there instead of returned.

    Engines' workers call this. When every core has a worker, a gzip output is compressed by the workers, side by
    side, not by the one process that writes: compressing a Fig. 2 answer at level 9 took the writer 0.42 ms, more
    than a worker takes to answer it, so the writer held every run to one core's pace. For the same reason a local
    worker reads its lines from the input file and leaves its answers in a file: 10,000 Fig. 2 lines are 29 MB in
    and 71 MB out, and moving them through the pool's pipes took the writer about 0.1 s of CPU more (0.33-0.38 s
    for the run, against 0.24-0.28 s), on a core the workers need."""
    out = run_chunk(operation, start, lines, timings, shape)
    data = b"".join(out)
    if gzip_level is not None:
        data = gzip_member(data, gzip_level)
    errors = sum(1 for line in out if ERROR_MARK in line[:48])
    if spill_dir is None:
        return EncodedChunk(data, len(out), errors, gzip_level is not None)
    path = os.path.join(spill_dir, f"{start}.jsonl")
    try:
        with open(path, "wb") as f:
            f.write(data)
    except OSError as exc:
        raise DatasetError(f"cannot write the run's temporary file {path!r}: {exc} (TMPDIR chooses the folder of a "
                           "run's temporary files; the lines before are written: run again with --resume)") from exc
    return EncodedChunk(b"", len(out), errors, gzip_level is not None, spilled=path)


def gzip_member(data: bytes, level: int | str) -> bytes:
    """One gzip member of ``data`` at ``level`` ("fast": ISA-L's deflate; 1-9: zlib's), without a time stamp: the
    same bytes whichever process of the run makes it."""
    if level == "fast":
        from isal import igzip  # loaded by the processes that compress

        return igzip.compress(data, compresslevel=ISAL_LEVEL, mtime=0)
    return gzip.compress(data, compresslevel=level, mtime=0)


#: Lines answered together (their grasps analyzed in one stack per shape), at most: a stack's numpy and LAPACK calls
#: are paid once for its lines, so longer stacks cost less a line (10,000 Fig. 2-like lines, --workers 1: 2.60-2.78 s
#: in slices of 256 against 2.73-3.02 s in slices of 64, four runs each, alternated; Fig. 3-like 3% less) ...
STACK_LINES = 256
#: ... and input bytes at most: a slice's stacks outgrow the caches (2,000 20-fingertip lines of 18 kB each: 2.79-2.85
#: s in slices of 256 against 2.68-2.75 s in slices of 64). 1 MB is 256 Fig. 2- or Fig. 3-like lines (2.9-3.0 kB)
#: and 56 20-fingertip ones.
STACK_BYTES = 1 << 20
#: Lines a task answers by default (--chunk-size): one full slice. Larger only delays the last task's end (a run's
#: workers wait on the slowest) and the answers a stopped run loses and does again on --resume.
CHUNK_LINES = STACK_LINES


def _answered_lines(operation: str, start: int, lines: list[bytes], settings, timings: bool,
                    shape: AnswerShape | None) -> list[bytes]:
    from .services import run_items  # the solver: imported by the workers that answer, not by the run's writer

    filled = [offset for offset, line in enumerate(lines) if line.strip()]
    answered = run_items(operation, [lines[offset] for offset in filled], settings,
                         where=lambda position: f"line {start + filled[position] + 1}",
                         include_bases=None if shape is None else shape.include_bases)
    items: list[dict | None] = [None] * len(lines)
    for offset, item in zip(filled, answered):
        item["index"] = start + offset
        if item["result"] is not None:
            if not timings:
                strip_timings(item["result"])
            if shape is not None and shape.fields:
                item["result"] = {k: v for k, v in item["result"].items() if k in shape.fields}
        items[offset] = item
    for offset, item in enumerate(items):
        if item is None:
            items[offset] = {"index": start + offset, "ok": False, "result": None,
                             "error": _empty_line_problem(start + offset)}
    return [orjson.dumps(item, option=ENCODE_OPTIONS) for item in items]


def strip_timings(document: dict) -> dict:
    """Remove the wall-clock fields of an answer (timing, solver times, quality timing), in place."""
    document.pop("timing", None)
    solver = document.get("solver")
    if isinstance(solver, dict):
        solver.pop("solve_time_ms", None)
        solver.pop("build_time_ms", None)
    quality = document.get("quality")
    if isinstance(quality, dict):
        quality.pop("timing", None)
    return document


_limits: RequestLimits | None = None


def _worker_settings() -> RequestLimits:
    global _limits
    if _limits is None:
        _limits = RequestLimits.from_environment()
    return _limits


@dataclass(frozen=True)
class AnswerShape:
    """What a run's answers hold: ``include_bases`` the default for lines whose options do not say; ``fields`` the
    top-level fields kept (all when empty)."""

    include_bases: bool = True
    fields: frozenset[str] = frozenset()


def _empty_line_problem(index: int) -> dict:
    from .problems import problem
    return problem(422, "an empty line: every line holds one JSON request", instance=f"line {index + 1}")


# --- input --------------------------------------------------------------------------------------------------------
#: [bytes] What a scan of an input, or a copy of a spilled chunk, reads at a time.
SCAN_BLOCK = 1 << 20


def open_input(path: str):
    """A binary stream of the input: stdin for '-', gzip for '*.gz'."""
    if path == "-":
        return sys.stdin.buffer
    try:
        if path.endswith(".gz"):
            from isal import igzip  # ISA-L's inflate: a gzip input costs the run's writer 0.4 of zlib's CPU

            stream = igzip.open(path, "rb")
            stream.peek(1)  # a file that is not gzip fails here, not halfway through the run
            return stream
        return open(path, "rb")
    except _read_errors() as exc:
        raise DatasetError(f"cannot read input {path!r}: {exc}") from exc


def _read_errors() -> tuple[type[BaseException], ...]:
    """What reading an input raises where it cannot be read: the system's errors, a gzip stream cut short, and the
    corrupt data of zlib's and (once a gzip input loaded it) ISA-L's inflate."""
    isal = sys.modules.get("isal.isal_zlib")
    return (OSError, EOFError, zlib.error) + (() if isal is None else (isal.error,))


def count_lines(path: str) -> int | None:
    """Number of input lines (for the progress bar), or None for stdin."""
    if path == "-":
        return None
    with open_input(path) as stream:
        count, last = 0, b"\n"
        try:
            for block in iter(lambda: stream.read(SCAN_BLOCK), b""):
                count += block.count(b"\n")
                last = block[-1:]
        except _read_errors() as exc:
            raise DatasetError(f"cannot read input {path!r}: {exc}") from exc
        return count + (0 if last == b"\n" else 1)


@dataclass(frozen=True)
class LineRange:
    """``count`` lines of a plain input file, its bytes [offset, offset + length): what a local worker is handed
    instead of the lines, which it reads itself. ``file`` is the (device, inode) the run opened: a file put in its
    place since (written anew and renamed over it) is not read."""

    path: str
    offset: int
    length: int
    count: int
    file: tuple[int, int]

    def read(self) -> list[bytes]:
        """The lines (line breaks removed), as read_chunks gives them."""
        try:
            with open(self.path, "rb") as f:
                status = os.fstat(f.fileno())
                data = os.pread(f.fileno(), self.length, self.offset)
        except OSError as exc:
            raise DatasetError(f"cannot read input {self.path!r}: {exc}") from exc
        lines = data.split(b"\n")
        if data.endswith(b"\n"):
            lines.pop()
        if (status.st_dev, status.st_ino) != self.file or len(data) != self.length or len(lines) != self.count:
            raise DatasetError(f"cannot read input {self.path!r}: it changed during the run")
        return [line.rstrip(b"\r\n") for line in lines]


def is_plain_file(path: str) -> bool:
    """Whether INPUT is a regular file read as it is (not stdin, not gzip): one whose lines can be handed out as
    ranges."""
    if path == "-" or path.endswith(".gz"):
        return False
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


def line_ranges(stream, path: str, chunk_size: int, skip: int) -> Iterator[tuple[int, LineRange]]:
    """(start index, range) chunks of the plain input file ``stream`` (open on ``path``) after its first ``skip``
    lines: the same chunks as read_chunks, found by their line breaks alone."""
    index, begin, count, offset, line_start = 0, 0, 0, 0, 0
    path = os.path.abspath(path)  # the workers' own folder may be another
    try:
        status = os.fstat(stream.fileno())
        file = (status.st_dev, status.st_ino)
        for block in iter(lambda: stream.read(SCAN_BLOCK), b""):
            at = block.find(b"\n")
            while at >= 0:
                index += 1
                line_start = offset + at + 1
                if index <= skip:
                    begin = line_start
                else:
                    count += 1
                    if count == chunk_size:
                        yield index - count, LineRange(path, begin, line_start - begin, count, file)
                        begin, count = line_start, 0
                at = block.find(b"\n", at + 1)
            offset += len(block)
    except OSError as exc:
        raise DatasetError(f"cannot read input: {exc}") from exc
    if offset > line_start:  # a last line without its line break
        index += 1
        if index > skip:
            count += 1
    if count:
        yield index - count, LineRange(path, begin, offset - begin, count, file)


def read_chunks(stream, chunk_size: int, skip: int) -> Iterator[tuple[int, list[bytes]]]:
    """(start index, lines) chunks of the input after its first ``skip`` lines (line breaks removed)."""
    index, chunk, start = 0, [], skip
    try:
        for raw in stream:
            if index >= skip:
                chunk.append(raw.rstrip(b"\r\n"))
                if len(chunk) == chunk_size:
                    yield start, chunk
                    start += len(chunk)
                    chunk = []
            index += 1
    except _read_errors() as exc:
        raise DatasetError(f"cannot read input: {exc}") from exc
    if chunk:
        yield start, chunk


# --- output -------------------------------------------------------------------------------------------------------
class Output:
    """Appends complete chunks of lines to OUTPUT (stdout for '-'); gzip members for '*.gz'."""

    def __init__(self, path: str, *, resume: bool, gzip_level: int | str = GZIP_LEVEL) -> None:
        self.path = path
        self.gz = path.endswith(".gz")
        #: what the chunks are compressed at (None: the output is not gzip)
        self.gzip_level = gzip_level if self.gz else None
        self.done = 0
        if path == "-":
            self.stream = sys.stdout.buffer
            return
        try:
            if resume and os.path.exists(path):
                self.done = _truncate_to_complete_lines(path, self.gz)
                self.stream = open(path, "ab")
            else:
                self.stream = open(path, "wb")
        except OSError as exc:
            raise DatasetError(f"cannot write output {path!r}: {exc}") from exc

    def write(self, chunk: EncodedChunk) -> None:
        """Append a chunk; a gzip output's chunk is compressed here unless its worker did it. A spilled chunk's file
        is copied by the kernel (its bytes never enter this process) and removed."""
        compress = self.gz and not chunk.compressed
        try:
            if chunk.spilled is not None and not compress:
                self.stream.flush()
                _copy_file(chunk.spilled, self.stream.fileno())
            else:
                data = chunk.read()
                self.stream.write(gzip_member(data, self.gzip_level) if compress else data)
                self.stream.flush()
        except OSError as exc:
            raise DatasetError(f"cannot write output {self.path!r}: {exc}") from exc
        if chunk.spilled is not None:
            with contextlib.suppress(OSError):
                os.unlink(chunk.spilled)
        self.done += chunk.lines

    def close(self) -> None:
        if self.path != "-":
            self.stream.close()


def _copy_file(source: str, target: int) -> None:
    """Append the file ``source`` to the open file descriptor ``target`` (os.sendfile; read and write where the
    platform's sendfile cannot write to ``target``)."""
    with open(source, "rb") as f:
        size, sent = os.fstat(f.fileno()).st_size, 0
        try:
            while sent < size:
                copied = os.sendfile(target, f.fileno(), sent, size - sent)
                if copied == 0:  # the file is shorter than it was: never wait for the rest
                    raise OSError(errno.EIO, f"{source!r} ended after {sent} of its {size} bytes")
                sent += copied
            return
        except OSError as exc:
            if sent or exc.errno not in (errno.EINVAL, errno.ENOSYS, errno.ENOTSOCK, errno.EOPNOTSUPP):
                raise
        except AttributeError:  # no os.sendfile
            pass
        for block in iter(lambda: f.read(SCAN_BLOCK), b""):
            view = memoryview(block)
            while view:  # a pipe may take part of a block at a time
                view = view[os.write(target, view):]


def _truncate_to_complete_lines(path: str, gz: bool) -> int:
    """Cut OUTPUT after its last complete line (gzip: its last complete member); returns how many lines it keeps,
    which must be the indices 0, 1, ... in order."""
    with open(path, "rb") as f:
        data = f.read()
    if gz:
        text, keep = _complete_members(data)
    else:
        keep = data.rfind(b"\n") + 1
        text = data[:keep]
    lines = text.splitlines()
    for position, line in enumerate(lines):
        try:
            index = orjson.loads(line)["index"]
        except (orjson.JSONDecodeError, KeyError, TypeError) as exc:
            raise DatasetError(f"cannot resume: line {position + 1} of {path!r} is not an output line") from exc
        if index != position:
            raise DatasetError(f"cannot resume: line {position + 1} of {path!r} has index {index}, expected {position} "
                               "(is this the output of another input?)")
    if keep != len(data):
        with open(path, "r+b") as f:
            f.truncate(keep)
    return len(lines)


def _complete_members(data: bytes) -> tuple[bytes, int]:
    """(decompressed text of the complete gzip members at the start of ``data``, their byte length)."""
    text, position = io.BytesIO(), 0
    while position < len(data):
        decompressor = zlib.decompressobj(16 + zlib.MAX_WBITS)
        try:
            chunk = decompressor.decompress(data[position:])
        except zlib.error:
            break
        if not decompressor.eof:
            break
        text.write(chunk)
        position = len(data) - len(decompressor.unused_data)
    return text.getvalue(), position


# --- the run ------------------------------------------------------------------------------------------------------
@dataclass
class RunSummary:
    total: int = 0
    ok: int = 0
    errors: int = 0
    seconds: float = 0.0
    resumed_from: int = 0
    interrupted: bool = False

    def line(self) -> str:
        rate = self.total / self.seconds if self.seconds > 0 else 0.0
        text = (f"{self.total} requests: {self.ok} ok, {self.errors} errors in {self.seconds:.1f} s "
                f"({rate:.0f} per second)")
        if self.resumed_from:
            text += f"; resumed after {self.resumed_from} lines already done"
        if self.interrupted:
            text += "; interrupted: run again with --resume to continue"
        return text


class Stopped(Exception):
    """The run was asked to stop (SIGTERM): what is answered is written, and the run ends."""


#: Set by a stop request (the command line's SIGTERM handler); engines wait for chunks in short slices and raise
#: Stopped at the next one, so the stop never lands inside a lock of the pool's machinery.
STOP = threading.Event()
#: [s] The longest an engine waits for a chunk before it looks at STOP again.
STOP_POLL = 0.1


def raise_if_stopped() -> None:
    if STOP.is_set():
        raise Stopped()


def _spill_folder() -> tempfile.TemporaryDirectory | None:
    """The folder where a local run's workers leave their chunks (None where no temporary folder can be made: the
    chunks then come back through the pool's pipes)."""
    try:
        return tempfile.TemporaryDirectory(prefix="graspforce-run-")
    except OSError:
        return None


def run_dataset(operation: str, input_path: str, output_path: str, engine, *, chunk_size: int = CHUNK_LINES,
                resume: bool = False, progress=None, timings: bool = False, shape: AnswerShape | None = None,
                on_resume=None, gzip_level: int = GZIP_LEVEL) -> RunSummary:
    """Answer every line of INPUT into OUTPUT with ``engine`` (see app.engines); ``progress(done)`` is called after
    every written chunk, ``on_resume(done)`` once with the lines a resumed OUTPUT already holds. KeyboardInterrupt
    (Ctrl-C) and :class:`Stopped` (SIGTERM) end the run after the chunks already answered are written."""
    summary = RunSummary()
    stream = open_input(input_path)  # an unreadable input fails before OUTPUT is created or cut
    output = None
    spill = _spill_folder() if engine.shares_files else None
    try:
        output = Output(output_path, resume=resume, gzip_level=gzip_level)
        summary.resumed_from = output.done
        if on_resume is not None and output.done:
            on_resume(output.done)
        start = time.perf_counter()
        if engine.shares_files and is_plain_file(input_path):
            chunks = line_ranges(stream, input_path, chunk_size, output.done)
        else:
            chunks = read_chunks(stream, chunk_size, output.done)
        # the workers compress a gzip output when they have every core; with a core to spare, the writer does,
        # beside them (the bytes are the same)
        in_workers = output.gzip_level if engine.compresses_in_workers else None
        try:
            for chunk in engine.map_ordered(operation, chunks, timings, shape, in_workers,
                                            spill.name if spill else None):
                output.write(chunk)
                raise_if_stopped()
                summary.total += chunk.lines
                summary.errors += chunk.errors
                if progress is not None:
                    progress(chunk.lines)
        except (KeyboardInterrupt, Stopped):
            summary.interrupted = True
    finally:
        engine.close()
        if output is not None:
            output.close()
        if stream is not sys.stdin.buffer:
            stream.close()
        if spill is not None:  # after the engine: no worker writes there any more
            spill.cleanup()
    summary.ok = summary.total - summary.errors
    summary.seconds = time.perf_counter() - start
    return summary

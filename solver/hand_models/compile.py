"""MuJoCo's compiler under bounds: a user's MJCF can hold a worker neither longer than its time limit nor with
unbounded memory.

Two guards, both before a model reaches the service's own process:

- **Counted first.** Expanding elements are counted before anything compiles: ``<replicate count=...>`` multiplies
  what it holds, nested replicates multiply each other, and the elements a model would hold after expansion
  (bodies, geoms, joints, sites) are bounded by :class:`CompileLimits` (a 422 naming the element).
- **Compiled apart.** The compile itself runs in a child process started once per service process and kept
  waiting, with its address space capped (``resource.setrlimit``). The parent waits at most the
  request's time; a compile that runs over is killed with its process, a new one is started, and the request gets a
  422 saying so. The compiled model comes back pickled (MjModel pickles to a few kB) and is cached by the caller.

The child imports MuJoCo once; a model costs the compile plus a pickle round trip (about 1 ms for a hand).
"""

from __future__ import annotations

import os
import pickle
import select
import struct
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from ..errors import InvalidGraspError

#: Elements whose count after expansion is bounded (the rest follow them: a geom needs a body).
COUNTED = ("body", "geom", "joint", "site")


@dataclass(frozen=True)
class CompileLimits:
    """max_elements: bodies, geoms, joints and sites after replicate expansion, each; memory_mib [MiB]: the compile
    process's address space; time_limit [s]: the longest a compile may take."""

    max_elements: int = 2000
    memory_mib: int = 2048
    time_limit: float = 5.0


def count_expanded(root: ET.Element, limits: CompileLimits, field: str) -> dict[str, int]:
    """The number of each COUNTED element the model holds once every ``<replicate>`` is expanded; InvalidGraspError
    naming the replicate (or the element) that would exceed ``limits``."""
    totals = dict.fromkeys(COUNTED, 0)

    def visit(element: ET.Element, factor: int, path: str) -> None:
        for index, child in enumerate(element):
            here = factor
            where = f"{path}/{child.tag}[{index}]"
            if child.tag == "replicate":
                text = child.get("count", "1")
                try:
                    count = int(text)
                except ValueError:
                    raise InvalidGraspError(f"<replicate count={text!r}> is not a whole number", field=field) from None
                if count < 0:
                    raise InvalidGraspError(f"<replicate count={count}> is negative", field=field)
                here = factor * count
                if here > limits.max_elements:
                    raise InvalidGraspError(
                        f"<replicate count={count}> at {where} would make {here} copies of what it holds (at most "
                        f"{limits.max_elements} bodies, geoms, joints or sites after expansion)", field=field)
            elif child.tag in totals:
                totals[child.tag] += factor
                if totals[child.tag] > limits.max_elements:
                    raise InvalidGraspError(
                        f"the model would hold more than {limits.max_elements} <{child.tag}> elements once its "
                        f"replicates are expanded (the last one counted at {where})", field=field)
            visit(child, here, where)

    visit(root, 1, "")
    return totals


class CompileServer:
    """One child process (``python -m graspforce.solver.hand_models.compile_worker``) that compiles MJCF strings,
    fed through its standard input; restarted when a compile runs over its time or the process dies."""

    def __init__(self, limits: CompileLimits) -> None:
        self.limits = limits
        self._lock = threading.Lock()
        self._process: subprocess.Popen | None = None
        self._pid = os.getpid()

    def compile(self, xml: str, assets: dict[str, bytes] | None, time_limit: float, field: str):
        """The MjModel of ``xml`` (with ``assets`` as MuJoCo's assets dict), compiled within ``time_limit`` [s]."""
        deadline = time.monotonic() + time_limit
        if not self._lock.acquire(timeout=max(time_limit, 0.0)):
            raise InvalidGraspError(f"no compile slot came free within {time_limit:g} s (other models were "
                                    "compiling); send the request again", field=field)
        try:
            process = self._ready()
            try:
                write_message(process.stdin, (xml, assets or {}))
                kind, payload = read_message(process.stdout, deadline)
            except TimeoutError:
                self._stop()
                raise InvalidGraspError(f"the model did not compile within {time_limit:g} s; a model this large "
                                        "cannot be answered", field=field) from None
            except (EOFError, OSError):
                self._stop()
                raise InvalidGraspError(f"the compile process ended while compiling the model (a compile may use "
                                        f"{self.limits.memory_mib} MiB)", field=field) from None
        finally:
            self._lock.release()
        if kind == "error":
            raise InvalidGraspError(f"the model could not be compiled: {payload[:300]}", field=field)
        return pickle.loads(payload)

    def _ready(self) -> subprocess.Popen:
        if self._pid != os.getpid():  # a forked child inherits no usable server: it starts its own
            self._process, self._pid = None, os.getpid()
        if self._process is None or self._process.poll() is not None:
            env = {**os.environ, "GRASPFORCE_COMPILE_MEMORY_MIB": str(self.limits.memory_mib)}
            self._process = subprocess.Popen([sys.executable, "-m", "graspforce.solver.hand_models.compile_worker"],
                                             stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                             stderr=subprocess.DEVNULL, env=env, close_fds=True)
        return self._process

    def _stop(self) -> None:
        if self._process is not None:
            self._process.kill()
            self._process.wait(timeout=5)
            for stream in (self._process.stdin, self._process.stdout):
                stream.close()
        self._process = None


_HEADER = struct.Struct("<Q")


def write_message(stream, value) -> None:
    """One pickled value, length first."""
    data = pickle.dumps(value)
    stream.write(_HEADER.pack(len(data)) + data)
    stream.flush()


def read_message(stream, deadline: float | None = None):
    """One value written by :func:`write_message`; TimeoutError past ``deadline`` (time.monotonic), EOFError when
    the writer is gone."""
    header = _read(stream, _HEADER.size, deadline)
    return pickle.loads(_read(stream, _HEADER.unpack(header)[0], deadline))


def _read(stream, size: int, deadline: float | None) -> bytes:
    chunks, left = [], size
    fd = stream.fileno()
    while left:
        if deadline is not None:
            ready, _, _ = select.select([fd], [], [], max(deadline - time.monotonic(), 0.0))
            if not ready:
                raise TimeoutError
        chunk = os.read(fd, min(left, 1 << 20))
        if not chunk:
            raise EOFError
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


_server: CompileServer | None = None
_server_lock = threading.Lock()


def compile_mjcf(xml: str, assets: dict[str, bytes] | None = None, *, limits: CompileLimits | None = None,
                 field: str = "hand.mjcf"):
    """Count, then compile ``xml`` apart (see the module docstring); InvalidGraspError naming ``field``."""
    global _server
    limits = limits or CompileLimits()
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise InvalidGraspError(f"malformed XML: {exc}", field=field) from exc
    count_expanded(root, limits, field)
    with _server_lock:
        if _server is None or _server.limits != limits:
            _server = CompileServer(limits)
        server = _server
    return server.compile(xml, assets, limits.time_limit, field)

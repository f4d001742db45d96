"""The forkserver of `graspforce run`'s local workers: what it preloads, and its start as the run's first step.

Every local worker is a fork of one forkserver, which imports the solver once before it forks them (its own
interpreter's start and the import: about 0.2 s, before any line is answered). The command line starts it first
(app.cli.main, before it reads its arguments and imports the dataset machinery), so that this import runs beside the
run's own start instead of after it. The gain is smaller than the 40 ms of the run's own imports, since the parent,
the forkserver and multiprocessing's resource tracker then start together on this 2-core machine: a 20-line run
took a median 382 ms against 399 (25 of each, in turn). This module imports nothing but multiprocessing for that
reason; app.engines builds its pools on the same context.
"""

from __future__ import annotations

import multiprocessing

#: What the forkserver imports once, before it forks the workers: each worker starts with the solver loaded instead
#: of importing it itself (about 1.5 s of CPU per worker on a 2-core machine, paid while the others compute).
WORKER_PRELOAD = {"analyze": ["graspforce.app.services"], "optimize": ["graspforce.app.services"],
                  "quality": ["graspforce.app.services", "scipy.spatial"]}
#: Also imported by the forkserver, last: its exit skips the interpreter's teardown (app.forkserver_exit).
FORKSERVER_PRELOAD = ["graspforce.app.forkserver_exit"]


def forkserver_context(operation: str):
    """The forkserver context whose forkserver preloads what ``operation``'s workers need."""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(WORKER_PRELOAD[operation] + FORKSERVER_PRELOAD)
    return context


def start_forkserver(operation: str) -> None:
    """Start ``operation``'s forkserver (and multiprocessing's resource tracker) now; the engine's pool forks its
    workers from it when it starts. A process that never starts a pool leaves the forkserver at its exit."""
    from multiprocessing import forkserver

    forkserver_context(operation)
    forkserver.ensure_running()


def is_local_run(arguments: list[str]) -> bool:
    """Whether a command line (without the program name) is a `graspforce run OPERATION ...` of the local engine."""
    engine = next((arguments[i + 1] for i, word in enumerate(arguments[:-1]) if word == "--engine"), None)
    engine = next((word.split("=", 1)[1] for word in arguments if word.startswith("--engine=")), engine)
    return arguments[:1] == ["run"] and len(arguments) > 1 and arguments[1] in WORKER_PRELOAD and engine in (None,
                                                                                                            "local")

"""How `graspforce run`'s local workers start: forked from the run's own process once it has imported the solver.

A worker must start with the solver loaded (its import is about 0.15 s of CPU; paid by each worker, it would run
while the others compute). The run's process imports what the operation's workers need (WORKER_PRELOAD) just before
its pool forks them, and every worker is a copy of it. This replaced a forkserver that imported the solver in an
interpreter of its own (with multiprocessing's resource tracker, another one, beside it): those two interpreters'
starts competed with the run's own on a 2-core machine, and a 20-line run took 0.33-0.36 s against 0.25-0.27 s
forked from the run (alternated, on a quiet machine; 0.49-0.56 against 0.45-0.49 s in a busy phase). The fork
context's semaphores are unlinked at once, so no resource tracker starts either, and the run's process tree is the
run and its workers.

A fork copies only the thread that calls it (a lock another thread holds stays held in the child for ever), so the
workers are forks only of a process that runs one thread: the command line's, whose first pool forks before any
other thread starts (ProcessPoolExecutor forks every worker of a fork context before it starts its manager thread),
and whose pool that replaces a broken one forks once that one's manager thread has ended (app.engines). A process
running other threads (a test runner, a program driving the engine itself) gets a forkserver instead, which
preloads the same modules, with the resource tracker beside it (app.engines ends both). Each forked worker resets
the signal handlers it inherited (app.engines._start_worker): SIGTERM ends a worker at once, as for any process,
and Ctrl-C is the run's to handle.
"""

from __future__ import annotations

import importlib
import multiprocessing
import threading

#: What the run imports before its pool forks the workers: each worker starts with the solver loaded.
WORKER_PRELOAD = {"analyze": ["graspforce.app.services"], "optimize": ["graspforce.app.services"],
                  "quality": ["graspforce.app.services", "scipy.spatial"]}


def worker_context(operation: str):
    """The multiprocessing context of ``operation``'s workers: fork, WORKER_PRELOAD imported first, in a process
    running one thread; else a forkserver that preloads it."""
    if threading.active_count() == 1:
        for name in WORKER_PRELOAD[operation]:
            importlib.import_module(name)
        return multiprocessing.get_context("fork")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(WORKER_PRELOAD[operation])
    return context

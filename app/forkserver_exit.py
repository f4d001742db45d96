"""Imported by the forkserver of `graspforce run` (app.engines preloads it), and only there: the forkserver ends
without the interpreter's teardown.

The forkserver holds the whole solver it preloads for its workers; when the run is over and the engine closes the
forkserver's pipe, its exit freed every module, array and cached object one by one (0.13-0.15 s, measured on a
Fig. 2 run), and the engine waits for that exit so that no process of the run outlives it. The forkserver has
nothing to flush or remove (its workers are gone, its socket is the parent's to unlink), so it leaves with
os._exit as soon as its exit begins: this module's atexit handler is registered after multiprocessing's and so
runs first.
"""

from __future__ import annotations

import atexit
import os


def _leave() -> None:
    os._exit(0)


atexit.register(_leave)

"""The C allocator in graspforce's own long-lived worker processes (the server's workers and those of `graspforce
run`, never a library caller's process, whose allocator is its owner's).

A chunk's stacks are numpy arrays of one to a few megabytes (a 64-grasp stack of 20-fingertip forms: 2 MB each).
glibc's malloc serves blocks above its mmap threshold (128 kB at first) with a fresh mmap and returns them with
munmap, so each such array costs page faults to zero its pages again: measured on 2,000 20-fingertip lines,
0.4 s of a worker's system time, 10% of the run. From the heap instead, freed pages are reused by the next chunk.

settle_allocator raises the threshold to MMAP_THRESHOLD and keeps up to TRIM_THRESHOLD of freed memory at the top
of the heap before returning it (TOP_PAD more on each growth), so a worker's resident memory is bounded by its
largest chunk plus those. Elsewhere than glibc it does nothing.
"""

from __future__ import annotations

import ctypes

#: Blocks below this come from the heap (glibc's default starts at 128 kB and adapts up to 32 MB).
MMAP_THRESHOLD = 8 * 1024 * 1024
#: Free memory kept at the top of the heap before it is returned to the system.
TRIM_THRESHOLD = 64 * 1024 * 1024
#: Extra memory asked for on each growth of the heap.
TOP_PAD = 16 * 1024 * 1024

# mallopt's parameter numbers (malloc.h)
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3

_settled = False


def settle_allocator() -> bool:
    """Set the thresholds above with glibc's mallopt, once per process; True when they are set."""
    global _settled
    if _settled:
        return True
    try:
        # the process's own symbols, the C library's among them (find_library would run ldconfig in a subprocess)
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # no mallopt: the allocator's own defaults
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    _settled = all(mallopt(parameter, value) == 1 for parameter, value in (
        (_M_MMAP_THRESHOLD, MMAP_THRESHOLD), (_M_TRIM_THRESHOLD, TRIM_THRESHOLD), (_M_TOP_PAD, TOP_PAD)))
    return _settled

"""The C heap of a long-running node process: one malloc arena for all threads (glibc).

glibc gives threads their own malloc arenas (up to 8 per core). A node that records starts short-lived threads all
the time (a writer's flusher and a closer per recorded part, a pass of the disk budget), and what they allocate
(chunk buffers, compressed chunks, zstd workspaces) is freed in arenas that the next thread may not be given: the
freed memory stays in the process, fragmented, and the resident size grows with every part although what is in use
does not (docs/performance.md "Memory over hours": 243 -> 259 MB in 4 minutes with 15 s parts, malloc's in-use
bytes flat at 47 MB). With one arena the freed memory is reused by the next part (243 -> 244 MB over the same run).
"""
from __future__ import annotations

import ctypes
import os

#: mallopt's parameter number of the arena limit (glibc malloc.h ``M_ARENA_MAX``)
M_ARENA_MAX = -8
#: the environment variable with which a user sets the limit himself (then this module leaves it alone)
ARENA_ENV = 'MALLOC_ARENA_MAX'


def limit_malloc_arenas(count: int = 1) -> bool:
    """Limit glibc malloc to ``count`` arenas (``mallopt(M_ARENA_MAX, count)``) for the threads that start after
    this call: call it first thing in a node's ``main``. Nothing (False) when ``MALLOC_ARENA_MAX`` is set in the
    environment (glibc read it at start) or the C library is not glibc; True when the limit was set."""
    if os.environ.get(ARENA_ENV):
        return False
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(M_ARENA_MAX, int(count)))

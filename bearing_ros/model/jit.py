"""The one switch between compiled and interpreted hot functions, and the records they work on.

The hot functions of the model and the monitor loop are written once, in the subset of Python that numba compiles.
:func:`jit` compiles them with ``numba.njit(cache=True, nogil=True)`` where numba is installed, and leaves them as
plain Python where it is not (or where ``BEARING_ROS_JIT=0``, or numba's own ``NUMBA_DISABLE_JIT=1``, is set).
Both paths run the same source with the same IEEE-754 operations in the same order, so they give the same numbers.

State lives in named fields. A :class:`RecordType` is a numpy structured dtype; its *holder* is what the hot
functions take: a one-element structured array when compiled (numba passes records by reference), a one-element
list of a plain ``__slots__`` object with the same fields when interpreted (attribute access stays cheap). Inside a
hot function ``rec = holder[0]`` then reads and writes ``rec.field`` either way.
"""
from __future__ import annotations

import copy
import hashlib
import os
import re
import shutil
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .load_distribution import default_cache_dir


def jitted_sources_digest() -> str:
    """SHA-256 (first 16 hex digits) of the package's modules that hold compiled functions (those with ``@jit``).

    numba keys its disk cache of a function by that function's own file only, while a compiled function carries the
    code of what it calls (and inlines) from other modules: a change in ``thermal.py`` would leave a stale
    ``loop.py`` function in the cache. A cache directory per digest of all of them cannot serve stale code."""
    package = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob('*.py')):
        text = path.read_bytes()
        if b'@jit' in text:
            digest.update(path.relative_to(package).as_posix().encode() + b'\0' + text)
    return digest.hexdigest()[:16]


#: numba cache directories kept (the newest by modification time; older versions of the sources are pruned)
NUMBA_CACHES_KEPT = 4
_DIGEST_NAME = re.compile('[0-9a-f]{16}')


def numba_cache_dir(root: Path) -> Path:
    """``root/<digest of the compiled sources>``, created and touched; all but the :data:`NUMBA_CACHES_KEPT` newest
    of its siblings removed (best effort: a cache that cannot be written or pruned only costs compile time)."""
    here = root / jitted_sources_digest()
    try:
        here.mkdir(parents=True, exist_ok=True)
        os.utime(here)
        others = sorted((d for d in root.iterdir() if d != here and _DIGEST_NAME.fullmatch(d.name) and d.is_dir()),
                        key=lambda d: d.stat().st_mtime)
        for old in others[:max(len(others) - (NUMBA_CACHES_KEPT - 1), 0)]:
            shutil.rmtree(old, ignore_errors=True)
    except OSError:
        pass
    return here


def _load_numba():
    if os.environ.get('BEARING_ROS_JIT', '1') == '0':
        return None
    # numba's on-disk cache of the compiled functions: beside the model caches (an installed package tree may be
    # read-only), one directory per version of the compiled sources, unless NUMBA_CACHE_DIR is set. Must be set
    # before numba is imported.
    if 'NUMBA_CACHE_DIR' not in os.environ:
        os.environ['NUMBA_CACHE_DIR'] = str(numba_cache_dir(default_cache_dir() / 'compiled'))
    try:
        import numba
    except ImportError:
        return None
    return None if numba.config.DISABLE_JIT else numba


_numba = _load_numba()

#: True when the hot functions are compiled by numba.
COMPILED: bool = _numba is not None


def jit(function: Callable | None = None, *, inline: bool = False) -> Callable:
    """The ``function`` compiled by numba's ``njit`` with ``cache=True, nogil=True`` when compiling, else
    ``function`` itself. ``@jit(inline=True)``: numba inlines the function into its compiled callers (numba's
    ``inline='always'``), for the small functions called on every sub-step or event: a compiled call copies its
    arguments (a tuple of arrays as every field of every array), which costs more than such a function's arithmetic.
    Inlining changes no operation or its order, so no number.

    The compiled functions allocate nothing (their arrays and records come from the caller, who keeps them alive),
    so they are compiled without numba's reference counting (``_nrt=False``, decision 0026), which would cost an
    atomic increment and decrement for each array a call passes. A function that allocated would fail to compile."""
    def compile_(f: Callable) -> Callable:
        if _numba is None:
            return f
        return _numba.njit(cache=True, nogil=True, _nrt=False, inline='always' if inline else 'never')(f)
    return compile_ if function is None else compile_(function)


def compile_source(function: Callable) -> str:
    """How the compiled ``function`` came into this process: 'cache' (every signature loaded from numba's disk
    cache), 'compiled' (at least one compiled here), 'not loaded' (not called yet), or 'interpreted' (no numba)."""
    stats = getattr(function, 'stats', None)
    if not COMPILED or stats is None:
        return 'interpreted'
    if sum(stats.cache_misses.values()):
        return 'compiled'
    return 'cache' if sum(stats.cache_hits.values()) else 'not loaded'


class RecordType:
    """A named-field record: a numpy structured dtype and the equivalent plain-Python class.

    ``fields`` is a list of ``(name, numpy type)`` or ``(name, numpy type, length)`` for a fixed-length array field.
    """

    def __init__(self, name: str, fields: list[tuple]):
        self.name = name
        self.dtype = np.dtype([(f[0], f[1]) if len(f) == 2 else (f[0], f[1], (f[2],)) for f in fields])
        self.names: tuple[str, ...] = tuple(f[0] for f in fields)
        defaults: dict[str, Any] = {}
        for f in fields:
            kind = np.dtype(f[1]).kind
            zero = False if kind == 'b' else (0 if kind in 'iu' else 0.0)
            defaults[f[0]] = zero if len(f) == 2 else [zero] * f[2]
        self._defaults = defaults

        def __init__(obj):
            for key, value in defaults.items():
                setattr(obj, key, list(value) if isinstance(value, list) else value)

        def __copy__(obj):
            new = object.__new__(obj.__class__)
            for key in obj.__slots__:
                value = getattr(obj, key)
                setattr(new, key, list(value) if isinstance(value, list) else value)
            return new

        self.python_class = type(name, (), {'__slots__': self.names, '__init__': __init__, '__copy__': __copy__})

    def new(self):
        """A holder of one record with every field zero (False, 0, 0.0)."""
        if COMPILED:
            return np.zeros(1, self.dtype)
        return [self.python_class()]

    def new_list(self, length: int):
        """A holder of ``length`` records, for snapshots: ``holder[i] = record`` stores a copy. The records are not
        initialised (every one is written before it is read), so a long list costs only the pages it uses."""
        if COMPILED:
            return np.empty(max(length, 1), self.dtype)
        return RecordList(self.python_class() for _ in range(max(length, 1)))

    def as_dict(self, holder, index: int = 0) -> dict[str, Any]:
        """The fields of record ``index`` of ``holder`` as Python values (lists for array fields)."""
        rec = holder[index]
        if COMPILED:
            return {name: (value.tolist() if isinstance(value, np.ndarray) else value)
                    for name, value in zip(self.names, rec.item())}
        return {name: (list(getattr(rec, name)) if isinstance(getattr(rec, name), list) else getattr(rec, name))
                for name in self.names}

    def values(self, holder, index: int = 0) -> tuple:
        """The fields of record ``index`` as a tuple of Python values, in field order (scalar fields only)."""
        if COMPILED:
            return holder.item(index)          # the tuple straight from the array (no numpy.void on the way)
        rec = holder[index]
        return tuple(getattr(rec, name) for name in self.names)

    def get(self, holder, name: str, index: int = 0):
        """One field of record ``index`` as a Python value."""
        rec = holder[index]
        if COMPILED:
            value = rec[name]
            return value.tolist() if isinstance(value, np.ndarray) else value.item()
        value = getattr(rec, name)
        return list(value) if isinstance(value, list) else value

    def record(self, holder, index: int = 0):
        """Record ``index`` itself, fields readable as attributes (``numpy.record`` viewing the holder when compiled:
        a compiled function takes it by reference)."""
        return holder.view(np.recarray)[index] if COMPILED else holder[index]

    def holder_of(self, record):
        """A one-element holder with a copy of ``record`` (from :meth:`record`): what a compiled function takes
        without the cost of typing a ``numpy.record`` at each call."""
        if COMPILED:
            holder = np.zeros(1, self.dtype)
            holder[0] = record
            return holder
        return [copy.copy(record)]

    def set(self, holder, name: str, value, index: int = 0) -> None:
        rec = holder[index]
        if COMPILED:
            rec[name] = value
        else:
            setattr(rec, name, value)


class RecordList(list):
    """The interpreted snapshot list: assigning a record stores a copy, as numpy's record arrays do."""

    def __setitem__(self, index, value):
        super().__setitem__(index, copy.copy(value))


def array(values, dtype=np.float64):
    """A table for the hot functions: a contiguous numpy array when compiling, nested Python lists otherwise
    (list indexing is what keeps the interpreted path fast)."""
    a = np.ascontiguousarray(values, dtype=dtype)
    if COMPILED:
        return a
    if dtype == np.bool_ or np.dtype(dtype).kind == 'b':
        return [[bool(v) for v in row] for row in a.tolist()] if a.ndim == 2 else [bool(v) for v in a.tolist()]
    return a.tolist()


@jit(inline=True)
def bisect_right(seq, x):
    """Index of the first element of the sorted ``seq`` greater than ``x`` (``bisect.bisect_right``)."""
    lo = 0
    hi = len(seq)
    while lo < hi:
        mid = (lo + hi) // 2
        if x < seq[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@jit(inline=True)
def bisect_left(seq, x):
    """Index of the first element of the sorted ``seq`` not less than ``x`` (``bisect.bisect_left``)."""
    lo = 0
    hi = len(seq)
    while lo < hi:
        mid = (lo + hi) // 2
        if seq[mid] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@jit(inline=True)
def fmin(a, b):
    """Python's ``min(a, b)``: ``a`` unless ``b < a``."""
    return b if b < a else a


@jit(inline=True)
def fmax(a, b):
    """Python's ``max(a, b)``: ``a`` unless ``b > a``."""
    return b if b > a else a

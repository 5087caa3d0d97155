"""Loading acceleration maps for the node without stalling it (ROS-free).

A cached map loads in-process in well under 0.1 s. A cold build (10-60 s of solver work) runs in a child process
started with the ``spawn`` method, so it neither holds the node's GIL nor forks a process that has DDS threads;
the child writes the disk cache and the node then loads the map from it. ``MapLoader`` does that on a background
thread for run-time parameter changes: the node keeps its old map until the new one is ready.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import threading
from typing import Callable

from bearing_ros.model.accel_map import AccelerationMap, build_map, cache_dir, is_cached
from bearing_ros.model.parameters import BearingParameters


def _build_in_child(params: BearingParameters) -> None:
    try:
        os.setpgid(0, 0)   # its own process group: a cancel stops the build's worker processes too
    except OSError:
        pass
    try:
        os.nice(10)        # the node it serves runs in real time
    except OSError:
        pass
    build_map(params)


def _stop_group(child) -> None:
    try:
        os.killpg(child.pid, signal.SIGTERM)
    except (ProcessLookupError, PermissionError):
        child.terminate()
    child.join(timeout=5.0)
    if child.is_alive():
        try:
            os.killpg(child.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            child.kill()
        child.join()


class LoadCancelled(Exception):
    """``should_stop`` returned True while a cold build was running (the child was terminated)."""


def load_map(params: BearingParameters, log: Callable[[str], None] | None = None,
             should_stop: Callable[[], bool] | None = None) -> AccelerationMap:
    """The map of ``params``: from the cache, or built in a spawned child process first (blocking; polled every
    0.2 s with ``should_stop``, which cancels the build)."""
    if not is_cached(params):
        if log:
            log(f'building the acceleration map of bearing {params.name} (cold build, 10-60 s; cached afterwards '
                f'in {cache_dir()})')
        ctx = multiprocessing.get_context('spawn')
        child = ctx.Process(target=_build_in_child, args=(params,), name='bearing_map_build')
        child.start()
        while child.is_alive():
            child.join(timeout=0.2)
            if should_stop is not None and child.is_alive() and should_stop():
                _stop_group(child)
                raise LoadCancelled(f'map build for bearing {params.name} cancelled')
        if child.exitcode != 0:
            raise RuntimeError(f'acceleration map build for bearing {params.name} failed (exit code {child.exitcode})')
    return build_map(params)


class MapLoader:
    """Loads maps on a background thread; the newest request wins. Poll :meth:`take` from the node's thread."""

    def __init__(self, log: Callable[[str], None] | None = None):
        self._log = log
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._pending: BearingParameters | None = None
        self._result: tuple[BearingParameters, AccelerationMap | None, str | None] | None = None
        self._busy = False
        self._stop = False
        self._thread = threading.Thread(target=self._run, name='bearing_map_loader', daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        with self._lock:
            return self._busy or self._pending is not None

    def request(self, params: BearingParameters) -> None:
        with self._lock:
            self._pending = params
            self._wake.notify()

    def take(self):
        """(params, map, None) when a map is ready, (params, None, error) when it failed, else None."""
        with self._lock:
            result, self._result = self._result, None
            return result

    def close(self) -> None:
        """Stop the thread (cancelling a cold build in progress)."""
        with self._lock:
            self._stop = True
            self._wake.notify()
        self._thread.join(timeout=10.0)

    def _run(self) -> None:
        while True:
            with self._lock:
                while self._pending is None and not self._stop:
                    self._wake.wait()
                if self._stop:
                    return
                params, self._pending = self._pending, None
                self._busy = True
            try:
                amap, error = load_map(params, self._log, should_stop=lambda: self._stop), None
            except Exception as exc:  # noqa: BLE001 - reported through diagnostics, the node keeps its old map
                amap, error = None, f'{exc.__class__.__name__}: {exc}'
            with self._lock:
                self._busy = False
                if self._pending is None:  # else a newer request supersedes this result
                    self._result = (params, amap, error)

"""One fleet task: the offline re-simulation of one pair (a recorded bearing, a design) on a Dask worker (ROS-free).

:func:`run_pair` is exactly ``bearing_replay --offline RECORDING --namespace NS --bearing SPEC`` (the same
:func:`bearing_ros.recording.offline.replay_offline`, with the bearing's acceleration map handed in instead of
built) without the PNG and the progress bar, and turns its summary into result rows. The re-simulated recording
goes into a temporary folder that is removed afterwards, or, with ``keep_dir``, stays there
(``DIR/pairs/<recording-stem>[_<namespace>]__<bearing>/``). A recording that cannot be replayed gives an error row;
the task itself does not fail (what fails the task is the worker dying, and then the scheduler runs it elsewhere).
"""
from __future__ import annotations

import os
import shutil
import socket
import tempfile
import time
from typing import Any

from .results import error_row, rows_from_summary


def run_pair(recording: str, bearing: str, amap, keep_dir: str | None = None,
             namespace: str | None = None) -> dict[str, Any]:
    """The journal record of one pair, the bearing in ``namespace`` of ``recording`` (the only one when None) under
    design ``bearing``: ``{'recording', 'namespace', 'bearing', 'rows', 'notices', 'worker', 'wall_time_s'}``."""
    from bearing_ros.recording.offline import replay_offline

    t0 = time.perf_counter()
    notices: list[str] = []
    tmp = None
    try:
        if keep_dir:
            out = keep_dir
        else:
            tmp = out = tempfile.mkdtemp(prefix='bearing_fleet_')
        # one worker process a core: its pair compresses in its own thread (the same bytes as with helpers)
        summary = replay_offline(recording, out, bearing=bearing, progress='never', plot_png=False,
                                 log=notices.append, amap=amap, compress_workers=0, namespace=namespace)
        rows = rows_from_summary(recording, bearing, summary, namespace)
    except Exception as exc:  # noqa: BLE001 - any recording that cannot be replayed is a row, not a crash
        rows = [error_row(recording, bearing, f'{type(exc).__name__}: {exc}', namespace)]
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return {'recording': recording, 'namespace': namespace or '', 'bearing': bearing, 'rows': rows, 'notices': notices,
            'worker': f'{socket.gethostname()}:{os.getpid()}', 'wall_time_s': time.perf_counter() - t0}


def warm_up() -> int:
    """Import the re-simulation (and load its compiled loop) in a worker; returns the worker's pid."""
    import bearing_ros.recording.offline  # noqa: F401
    import bearing_ros.recording.resim  # noqa: F401
    return os.getpid()


def ignore_sigint() -> bool:
    """In a worker process of the embedded local cluster: leave Ctrl-C (SIGINT to the terminal's whole process
    group) to the client, which cancels the tasks and closes the cluster. True where it could be set (the
    worker's main thread)."""
    import signal
    import threading
    if threading.current_thread() is not threading.main_thread():
        return False
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return True


def sigint_plugin():
    """A distributed WorkerPlugin that runs :func:`ignore_sigint` on every worker, those started later (a restarted
    one) too."""
    from distributed import WorkerPlugin

    class IgnoreSigint(WorkerPlugin):
        name = 'bearing-fleet-ignore-sigint'

        def setup(self, worker):
            ignore_sigint()

    return IgnoreSigint()

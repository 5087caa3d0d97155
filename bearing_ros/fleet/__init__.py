"""Fleet studies: every recorded touchdown of a fleet of machines re-simulated under candidate bearing designs,
on Dask (a local cluster, or any Dask scheduler), into one results table and a per-design summary (ROS-free).

``bearing-fleet RECORDINGS... --bearing A --bearing C --out DIR`` (:mod:`bearing_ros.cli.bearing_fleet`);
docs/fleet.md. Modules: :mod:`.discover` (what the arguments name), :mod:`.tasks` (one pair on a worker),
:mod:`.results` (rows, journal, CSV/Parquet), :mod:`.summary` (per design, fleet.png), :mod:`.runner` (the run).
"""
from .discover import FleetArgumentError, find_recordings, normalize_bearing
from .results import JOURNAL, pair_key, read_journal, read_parquet_rows
from .runner import FleetRun, run_fleet, write_results

__all__ = ['FleetArgumentError', 'FleetRun', 'JOURNAL', 'find_recordings', 'normalize_bearing', 'pair_key',
           'read_journal', 'read_parquet_rows', 'run_fleet', 'write_results']

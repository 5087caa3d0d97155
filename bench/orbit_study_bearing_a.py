"""Orbit study (bearing A): direct vs quasi-static race acceleration over whole orbits of the balls, with the race
inertia scaled in both models (:func:`bearing_ros.validation.compare_orbits`; the method and its caveats are in
that module and in docs/validation.md, "Bearing A over whole orbits").

Usage (one heavy process a point; nice it):

    nice -n 19 .venv/bin/python bench/orbit_study_bearing_a.py A 700 --k 30 [--json]

The study's runs are kept one JSON line per point (``--json`` output) in bench/orbit_study_bearing_a.jsonl (the
lines without ``inertia_scale`` come from the study's first version, which settled 1.5-2 orbits, averaged 3-6 and
compared the whole window only):

    nice -n 19 .venv/bin/python bench/orbit_study_bearing_a.py A 700 --k 30 --json >> bench/orbit_study_bearing_a.jsonl
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from bearing_ros.model.parameters import preset
from bearing_ros.validation import WINDOW_ORBITS, compare_orbits


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bearing")
    ap.add_argument("speed", type=float, help="race speed, rad/s")
    ap.add_argument("--force", type=float, default=2000.0, help="N")
    ap.add_argument("--k", type=float, default=30.0, help="race inertia scale, both models")
    ap.add_argument("--closure", choices=("clearance", "rigid"), default=None,
                    help="the quasi-static ring closure (default: the preset's)")
    ap.add_argument("--orbits", type=int, default=WINDOW_ORBITS)
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a numeric bearing parameter changed in both models (e.g. ball_race_friction=0.25)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    overrides = {f: float(v) for f, v in (item.split("=", 1) for item in a.set)}
    params = preset(a.bearing).replace(**overrides)
    if a.closure:
        params = params.replace(ring_closure=a.closure)
    clock = time.perf_counter()
    doc = compare_orbits(params, a.speed, a.force, a.k, a.orbits).as_dict()
    doc.update(overrides=overrides, orbits=a.orbits,
               wall_seconds=round(time.perf_counter() - clock, 1))
    if a.json:
        print(json.dumps(doc))
    else:
        for key, value in doc.items():
            print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

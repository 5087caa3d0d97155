#!/usr/bin/env python3
"""The whirl warning scored over the matrix of drops (``bearing_ros.rotor.scoring``): the ``whirl`` section of
bench/results.json (not a timing: the issue asks for the scores there, beside docs/validation.md's table).

Keys: ``hits``, ``misses``, ``false_alarms``, ``false_alarm_fraction`` (of the planes without whirl),
``stall_warnings``, ``correct_rejections``, ``lead_time_median_s``, ``lead_time_min_s`` of the node fed by the
contact force; the same under ``position`` for the node fed by the rotor position; ``estimates``: the position
input's force RMS error (fraction of the peak, max and median) and whirl speed error (max); ``perturbed``: for the
planes without whirl that the node warned of, the share of 8 drops with the AMBs failing 0.7-5.6 ms later that
whirl (how chaotic those drops are); ``planes``: every plane's row. ``python bench/whirl_bench.py`` prints it.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

#: the AMB failure time steps of the perturbation study, s
PERTURBATION_STEP_S = 0.0007
PERTURBATIONS = 8


def perturbed_whirl_fraction(score, maps) -> float:
    """The share of :data:`PERTURBATIONS` drops like ``score``'s, the AMBs failing k x 0.7 ms later, that whirl at
    ``score``'s plane."""
    from bearing_ros.model.parameters import preset
    from bearing_ros.rotor import PLANES, RotorParameters, simulate_drop
    from bearing_ros.rotor.scoring import MATRIX_DURATION_S, MATRIX_LOADS
    bearing = preset(score.bearing).replace(rotor_race_friction=score.friction)
    amap = maps[(score.bearing, score.friction)]
    plane = PLANES.index(score.plane)
    whirls = 0
    for k in range(1, PERTURBATIONS + 1):
        rotor = RotorParameters().replace(static_load_n=MATRIX_LOADS[score.load],
                                          amb_fail_time_s=score.fail_time_s + k * PERTURBATION_STEP_S)
        result = simulate_drop(rotor, [bearing, bearing], score.speed_rad_s, MATRIX_DURATION_S, maps=[amap, amap])
        whirls += result.whirl(plane).occurred
    return whirls / PERTURBATIONS


def run() -> dict:
    from bearing_ros.rotor.scoring import estimate_totals, maps_for, score_drop, totals, whirl_matrix
    start = time.perf_counter()
    drops = whirl_matrix()
    maps = maps_for(drops)
    scores = [s for drop in drops for s in score_drop(drop, maps)]
    warned = [s for s in scores if s.outcome == 'false_alarm']
    fractions = [perturbed_whirl_fraction(s, maps) for s in warned]
    section = totals(scores, 'force')
    section.update({
        'position': totals(scores, 'position'), 'estimates': estimate_totals(scores),
        'perturbed': {'false_alarm_planes': len(warned),
                      'whirl_in_some_perturbed_drop': sum(1 for f in fractions if f > 0.0),
                      'mean_whirl_fraction': sum(fractions) / len(fractions) if fractions else None,
                      'step_s': PERTURBATION_STEP_S, 'drops_each': PERTURBATIONS},
        'planes': [dataclasses.asdict(s) for s in scores], 'wall_s': time.perf_counter() - start,
        'targets': {'misses': 0, 'false_alarm_fraction': '<= 0.10', 'lead_time_median_s': '>= 0.05',
                    'estimates.force_rms_fraction_max': '<= 0.05', 'estimates.whirl_speed_error_max': '<= 0.05'}})
    return {'whirl': section}


if __name__ == '__main__':
    result = run()
    print(json.dumps({k: v for k, v in result['whirl'].items() if k != 'planes'}, indent=2))

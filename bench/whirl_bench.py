#!/usr/bin/env python3
"""The whirl warning scored over the matrix of drops (``bearing_ros.rotor.scoring``): the ``whirl`` section of
bench/results.json (not a timing: the issue asks for the scores there, beside docs/validation.md's table).

Keys: ``hits``, ``misses``, ``false_alarms``, ``false_alarm_fraction`` (of the planes without whirl),
``stall_warnings``, ``correct_rejections``, ``lead_time_median_s``, ``lead_time_min_s`` of the node fed by the
contact force; the same under ``position`` for the node fed by the rotor position; ``estimates``: the position
input's force RMS error (fraction of the peak, max and median) and whirl speed error (max); ``ensemble``: the same
scores over each drop's ensemble (``rotor.scoring.score_ensemble``: the drop and 8 copies whose AMBs fail 0.7-5.6
ms later) and ``condition_bound``, the best a warning that depends on the drop's condition alone can do over it;
``perturbed``: for the planes without whirl that the node warned of, the share of their ensemble that whirls (how
chaotic those drops are); ``planes``: every plane's row of the matrix. ``python bench/whirl_bench.py`` prints it.
"""
from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))


def run() -> dict:
    from bearing_ros.rotor.scoring import (ENSEMBLE_SIZE, ENSEMBLE_STEP_S, condition, condition_bound,
                                           estimate_totals, maps_for, score_ensemble, totals, whirl_matrix,
                                           whirl_shares)
    start = time.perf_counter()
    drops = whirl_matrix()
    maps = maps_for(drops)
    ensemble = score_ensemble(drops, maps)
    scores = [s for s in ensemble if s.fail_time_s == ensemble[0].fail_time_s]        # the matrix itself
    shares = whirl_shares(ensemble)
    warned = [shares[condition(s)] for s in scores if s.outcome == 'false_alarm']
    bound = condition_bound(ensemble)
    section = totals(scores, 'force')
    section.update({
        'position': totals(scores, 'position'), 'estimates': estimate_totals(scores),
        'perturbed': {'false_alarm_planes': len(warned),
                      'whirl_in_some_perturbed_drop': sum(1 for f in warned if f > 0.0),
                      'mean_whirl_fraction': sum(warned) / len(warned) if warned else None,
                      'step_s': ENSEMBLE_STEP_S, 'ensemble_drops': ENSEMBLE_SIZE},
        'ensemble': {'drops_each': ENSEMBLE_SIZE, 'step_s': ENSEMBLE_STEP_S, 'force': totals(ensemble, 'force'),
                     'position': totals(ensemble, 'position'),
                     'conditions': len(shares),
                     'conditions_always_whirl': sum(1 for v in shares.values() if v == 1.0),
                     'conditions_never_whirl': sum(1 for v in shares.values() if v == 0.0),
                     'condition_bound': bound},
        'planes': [dataclasses.asdict(s) for s in scores], 'wall_s': time.perf_counter() - start,
        'targets': {'misses': 0, 'false_alarm_fraction': '<= 0.10', 'lead_time_median_s': '>= 0.05',
                    'estimates.force_rms_fraction_max': '<= 0.05', 'estimates.whirl_speed_error_max': '<= 0.05'}})
    return {'whirl': section}


if __name__ == '__main__':
    result = run()
    print(json.dumps({k: v for k, v in result['whirl'].items() if k != 'planes'}, indent=2))

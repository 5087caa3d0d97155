"""The whirl warning scored drop by drop: the node's ``whirl_risk`` (its own loop, through the offline
re-simulation) against the backward whirl that emerges in a simulated drop (docs/validation.md "The whirl warning,
scored").

For each drop of the matrix (:func:`whirl_matrix`) and each bearing plane: the truth from the simulator's orbit
(:func:`.whirl.backward_whirl`: whether sustained backward whirl occurs and its onset; :func:`race_stalled`: whether
the race stalled), and the node's first ``whirl_risk`` from the plane's inputs as the node takes them
(:func:`.recording.drop_inputs`, re-simulated by :class:`bearing_ros.recording.resim.Resimulator`, the node's loop).
Outcome: ``hit`` (risk raised before the onset; the lead time is the onset minus the first risk), ``miss`` (whirl
with no risk before its onset), ``false_alarm`` (risk in a plane with neither backward whirl nor a stall),
``stall_warned`` (risk for a stall without whirl: the rule's other purpose) and ``correct_rejection``.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass
from typing import Iterable, Sequence

import numpy as np

from bearing_ros.model.parameters import preset
from bearing_ros.monitor import NodeSettings

from .drop import DropResult, simulate_drop
from .parameters import PLANES, RotorParameters
from .recording import DEFAULT_RATE_HZ, START_NS, drop_inputs

#: a race that has not reached sync and gained less than this fraction of its sync speed over the last
#: :data:`STALL_WINDOW_S` of contact has stalled
STALL_GAIN_FRACTION = 0.01
STALL_WINDOW_S = 0.2
#: rotor speeds of the matrix: Omega_sync 3000 and 1500 rad/s of these races
MATRIX_SPEEDS_RAD_S = (3065.7, 1532.85)
MATRIX_FRICTIONS = (0.1, 0.2, 0.3)
#: load cases: gravity only; gravity and an 8 kN static side load (4 kN a plane on the example rotor)
MATRIX_LOADS = {'gravity': 0.0, 'side_load_8kN': 8000.0}
MATRIX_DURATION_S = 1.0


@dataclass(frozen=True)
class Drop:
    """One drop of the matrix: the same bearing at both planes."""

    bearing: str
    speed_rad_s: float
    friction: float
    load: str

    @property
    def label(self) -> str:
        return f'{self.bearing} {self.speed_rad_s:g} rad/s mu {self.friction:g} {self.load}'


@dataclass
class PlaneScore:
    """The outcome at one bearing plane of one drop (times s from the start of the drop; the AMBs fail at
    ``fail_time_s``)."""

    drop: str
    bearing: str
    speed_rad_s: float
    friction: float
    load: str
    plane: str
    fail_time_s: float
    whirl: bool
    whirl_onset_s: float | None
    whirl_speed_rad_s: float | None
    stalled: bool
    reached_sync: bool
    first_risk_s: float | None
    outcome: str
    lead_time_s: float | None


def whirl_matrix(bearings: Iterable[str] = 'ABCD', speeds: Sequence[float] = MATRIX_SPEEDS_RAD_S,
                 frictions: Sequence[float] = MATRIX_FRICTIONS,
                 loads: Iterable[str] = tuple(MATRIX_LOADS)) -> list[Drop]:
    """The drops of the matrix: every bearing x speed x friction x load case (48 by default)."""
    return [Drop(b, float(s), float(f), l) for b, s, f, l in itertools.product(bearings, speeds, frictions, loads)]


def race_stalled(result: DropResult, plane: int) -> bool:
    """The race has stalled by the end of the drop: it never reached sync, and over the last
    :data:`STALL_WINDOW_S` (with the journal in contact for at least half of it) it gained less than
    :data:`STALL_GAIN_FRACTION` of the sync speed."""
    s = result.samples
    if s['race_locked'][:, plane].any():
        return False
    t = s['time_s']
    window = t >= t[-1] - STALL_WINDOW_S
    if np.mean(s['contact_force_n'][window, plane] > 0.0) < 0.5:
        return False
    speed = s['race_speed_rad_s'][window, plane]
    sync = float(np.median(s['sync_speed_rad_s'][window, plane]))
    return bool(speed[-1] - speed[0] < STALL_GAIN_FRACTION * max(sync, 1.0))


def first_risk_s(result: DropResult, plane: int, amap, rate_hz: float = DEFAULT_RATE_HZ,
                 settings: NodeSettings | None = None) -> float | None:
    """The time (s, on the drop's clock) of the node's first ``whirl_risk`` at this plane: the plane's inputs at
    ``rate_hz`` re-simulated by the node's loop with its default settings (the rotor radius of the bearing)."""
    from bearing_ros.recording.resim import Resimulator
    bearing = result.bearings[plane]
    settings = settings or NodeSettings().replace(rotor_radius=bearing.rotor_radius_m)
    outputs, _summary = Resimulator(amap, settings).run(drop_inputs(result, plane, rate_hz), start_ns=START_NS)
    risky = np.flatnonzero(outputs.whirl_risk)
    return float((outputs.t[risky[0]] - START_NS) * 1e-9) if len(risky) else None


def outcome(whirl: bool, onset_s: float | None, stalled: bool, risk_s: float | None) -> tuple[str, float | None]:
    """(outcome, lead time s) of one plane (module docstring)."""
    if whirl:
        if risk_s is not None and risk_s < onset_s:
            return 'hit', onset_s - risk_s
        return 'miss', None
    if risk_s is None:
        return 'correct_rejection', None
    return ('stall_warned' if stalled else 'false_alarm'), None


def score_drop(drop: Drop, maps: dict, rotor: RotorParameters | None = None,
               duration_s: float = MATRIX_DURATION_S, rate_hz: float = DEFAULT_RATE_HZ) -> list[PlaneScore]:
    """Simulate ``drop`` and score both planes; ``maps``: (bearing letter, friction) -> its acceleration map."""
    rotor = (rotor or RotorParameters()).replace(static_load_n=MATRIX_LOADS[drop.load])
    bearing = preset(drop.bearing).replace(rotor_race_friction=drop.friction)
    amap = maps[(drop.bearing, drop.friction)]
    result = simulate_drop(rotor, [bearing, bearing], drop.speed_rad_s, duration_s, maps=[amap, amap])
    scores = []
    for p, plane in enumerate(PLANES):
        whirl = result.whirl(p)
        stalled = race_stalled(result, p)
        risk = first_risk_s(result, p, amap, rate_hz)
        kind, lead = outcome(whirl.occurred, whirl.onset_s, stalled, risk)
        scores.append(PlaneScore(drop.label, drop.bearing, drop.speed_rad_s, drop.friction, drop.load, plane,
                                 rotor.amb_fail_time_s, whirl.occurred, whirl.onset_s, whirl.speed_rad_s, stalled,
                                 bool(result.samples['race_locked'][:, p].any()), risk, kind, lead))
    return scores


def totals(scores: Sequence[PlaneScore]) -> dict:
    """Counts and lead times over ``scores``: hits, misses, false alarms (and their share of the planes without
    whirl), stall warnings, correct rejections, the median and minimum lead time (s)."""
    count = {k: sum(1 for s in scores if s.outcome == k)
             for k in ('hit', 'miss', 'false_alarm', 'stall_warned', 'correct_rejection')}
    leads = sorted(s.lead_time_s for s in scores if s.lead_time_s is not None)
    without = sum(1 for s in scores if not s.whirl)
    return {'planes': len(scores), 'drops': len({s.drop for s in scores}), 'whirl_planes': len(scores) - without,
            'hits': count['hit'], 'misses': count['miss'], 'false_alarms': count['false_alarm'],
            'false_alarm_fraction': count['false_alarm'] / without if without else 0.0,
            'stall_warnings': count['stall_warned'], 'correct_rejections': count['correct_rejection'],
            'lead_time_median_s': float(np.median(leads)) if leads else None,
            'lead_time_min_s': leads[0] if leads else None}


def as_rows(scores: Sequence[PlaneScore]) -> list[dict]:
    return [asdict(s) for s in scores]


def maps_for(drops: Iterable[Drop]) -> dict:
    """The acceleration maps the drops need, (bearing, friction) -> map, built or loaded from the cache."""
    from bearing_ros.model.accel_map import build_map
    keys = sorted({(d.bearing, d.friction) for d in drops})
    return {k: build_map(preset(k[0]).replace(rotor_race_friction=k[1])) for k in keys}


def lead_text(value: float | None) -> str:
    return '-' if value is None or not math.isfinite(value) else f'{value * 1e3:.0f} ms'

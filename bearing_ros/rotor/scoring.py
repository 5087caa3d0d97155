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
from .recording import DEFAULT_RATE_HZ, LATENCY_NS, START_NS, drop_events, publish_indices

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
#: the ensemble of a drop: the drop itself and ENSEMBLE_SIZE - 1 copies whose AMBs fail k x ENSEMBLE_STEP_S later
#: (k = 1, 2, ...): the same machine and condition, a failure instant no monitor can know to the millisecond
ENSEMBLE_SIZE = 9
ENSEMBLE_STEP_S = 0.0007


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
    first_risk_s: float | None              # force input
    outcome: str
    lead_time_s: float | None
    position_first_risk_s: float | None     # position input
    position_outcome: str
    position_lead_time_s: float | None
    force_rms_fraction: float               # position input: RMS of W (node - simulator) over the true peak
    whirl_speed_error: float | None         # position input: node's mean whirl speed over the simulator's - 1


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


def node_rows(result: DropResult, plane: int, amap, contact_source: str = 'force', rate_hz: float = DEFAULT_RATE_HZ,
              settings: NodeSettings | None = None) -> dict[str, np.ndarray]:
    """What the node at this plane publishes (its loop, :meth:`bearing_ros.monitor.Monitor.replay`, over the plane's
    inputs at ``rate_hz`` from ``contact_source``) with its default settings (the rotor radius of the bearing), as
    the output rows, and their times on the drop's clock (``time_s``)."""
    from bearing_ros.monitor import Monitor
    bearing = result.bearings[plane]
    settings = settings or NodeSettings().replace(rotor_radius=bearing.rotor_radius_m, contact_source=contact_source)
    rows = dict(Monitor(amap, settings).replay(drop_events(result, plane, rate_hz, contact_source), START_NS).rows)
    rows['time_s'] = (rows['time_ns'] - START_NS) * 1e-9
    return rows


def first_risk_s(rows: dict[str, np.ndarray]) -> float | None:
    """The time (s, on the drop's clock) of the node's first ``whirl_risk`` in its output ``rows``."""
    risky = np.flatnonzero(rows['whirl_risk'])
    return float(rows['time_s'][risky[0]]) if len(risky) else None


def estimate_errors(result: DropResult, plane: int, rows: dict[str, np.ndarray], whirl,
                    rate_hz: float = DEFAULT_RATE_HZ, filter_time_s: float = NodeSettings().whirl_filter_time) -> dict:
    """How a position-fed node's contact force and whirl speed compare with the simulator's: the RMS of W (node)
    - W (true, in the last position sample the node had taken at each of its rows) over the drop as a fraction of
    the true peak W; the node's mean whirl speed over the sustained backward whirl, after two time constants of its
    filter (its output is filtered: the mean over a stretch many time constants long is the raw rate's), against
    the simulator's mean over the same stretch (relative difference), None without whirl."""
    s = result.samples
    at = rows['time_s'] - LATENCY_NS * 1e-9                        # the stamps of the samples the rows answered
    published = publish_indices(result, rate_hz)
    last = np.clip(np.searchsorted(s['time_s'][published], at + 1e-9, side='right') - 1, 0, len(published) - 1)
    truth = s['contact_force_n'][published[last], plane]
    peak = float(s['contact_force_n'][:, plane].max())
    rms = float(np.sqrt(np.mean((rows['contact_force_n'] - truth) ** 2))) / peak if peak > 0 else 0.0
    whirl_error = None
    if whirl.occurred:
        start, stop = whirl.onset_s + 2.0 * filter_time_s, whirl.onset_s + whirl.duration_s
        window = (at >= start) & (at <= stop)
        true_window = (s['time_s'] >= start) & (s['time_s'] <= stop)
        if window.any() and true_window.any():
            whirl_error = float(np.mean(rows['whirl_speed_rad_s'][window])
                                / np.mean(s['whirl_speed_rad_s'][true_window, plane]) - 1.0)
    return {'force_rms_fraction': rms, 'whirl_speed_error': whirl_error}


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
        risk = first_risk_s(node_rows(result, p, amap, 'force', rate_hz))
        position_rows = node_rows(result, p, amap, 'position', rate_hz)
        position_risk = first_risk_s(position_rows)
        kind, lead = outcome(whirl.occurred, whirl.onset_s, stalled, risk)
        position_kind, position_lead = outcome(whirl.occurred, whirl.onset_s, stalled, position_risk)
        errors = estimate_errors(result, p, position_rows, whirl, rate_hz)
        scores.append(PlaneScore(drop.label, drop.bearing, drop.speed_rad_s, drop.friction, drop.load, plane,
                                 rotor.amb_fail_time_s, whirl.occurred, whirl.onset_s, whirl.speed_rad_s, stalled,
                                 bool(result.samples['race_locked'][:, p].any()), risk, kind, lead, position_risk,
                                 position_kind, position_lead, errors['force_rms_fraction'],
                                 errors['whirl_speed_error']))
    return scores


def totals(scores: Sequence[PlaneScore], source: str = 'force') -> dict:
    """Counts and lead times over ``scores`` for the node fed by ``source`` (force or position): hits, misses, false
    alarms (and their share of the planes without whirl), stall warnings, correct rejections, the median and minimum
    lead time (s)."""
    kinds = [s.outcome if source == 'force' else s.position_outcome for s in scores]
    leads = sorted(x for x in (s.lead_time_s if source == 'force' else s.position_lead_time_s for s in scores)
                   if x is not None)
    count = {k: kinds.count(k) for k in ('hit', 'miss', 'false_alarm', 'stall_warned', 'correct_rejection')}
    without = sum(1 for s in scores if not s.whirl)
    return {'planes': len(scores), 'drops': len({s.drop for s in scores}), 'whirl_planes': len(scores) - without,
            'hits': count['hit'], 'misses': count['miss'], 'false_alarms': count['false_alarm'],
            'false_alarm_fraction': count['false_alarm'] / without if without else 0.0,
            'stall_warnings': count['stall_warned'], 'correct_rejections': count['correct_rejection'],
            'lead_time_median_s': float(np.median(leads)) if leads else None,
            'lead_time_min_s': leads[0] if leads else None}


def estimate_totals(scores: Sequence[PlaneScore]) -> dict:
    """The position input's estimates over ``scores``: the largest and the median RMS force error (fraction of the
    peak), the largest |whirl speed error| over the planes with sustained whirl."""
    rms = [s.force_rms_fraction for s in scores]
    whirl = [abs(s.whirl_speed_error) for s in scores if s.whirl_speed_error is not None]
    return {'force_rms_fraction_max': max(rms), 'force_rms_fraction_median': float(np.median(rms)),
            'whirl_speed_error_max': max(whirl) if whirl else None, 'whirl_planes': len(whirl)}


def score_ensemble(drops: Iterable[Drop], maps: dict, size: int = ENSEMBLE_SIZE,
                   step_s: float = ENSEMBLE_STEP_S) -> list[PlaneScore]:
    """Every drop of ``drops`` and its ensemble (:data:`ENSEMBLE_SIZE`), scored by :func:`score_drop`: the planes of
    the drop itself first (``fail_time_s`` the matrix's), then those of each copy in the order of its delay."""
    base = RotorParameters()
    return [score for drop in drops for k in range(size)
            for score in score_drop(drop, maps, base.replace(amb_fail_time_s=base.amb_fail_time_s + k * step_s))]


def condition(score: PlaneScore) -> tuple:
    """What a plane's drop is, apart from its failure instant: bearing, rotor speed, friction, load, plane."""
    return (score.bearing, score.speed_rad_s, score.friction, score.load, score.plane)


def condition_bound(scores: Sequence[PlaneScore]) -> list[dict]:
    """The best any warning can do over an ensemble (:func:`score_ensemble`) when it depends on a plane's
    :func:`condition` only, however it is computed: each condition whirls in a share p of its drops, and such a
    warning is raised for all of a condition's drops or for none. Warning the conditions with p above q, for each
    q among the shares that occur: the misses (the whirling drops of the conditions not warned), the false alarms
    (the drops with neither whirl nor stall of the conditions warned) and their share of the drops without whirl.
    The rows run from q = 0 (0 misses) up; a rule reaches a row's false alarms at its misses only by telling drops
    of one condition apart, i.e. by foreseeing which bounces whirl."""
    groups = by_condition(scores)
    share = whirl_shares(scores)
    without = sum(1 for s in scores if not s.whirl)
    rows = []
    for q in sorted(set(share.values()) - {1.0}):
        warned = [key for key in groups if share[key] > q]
        false_alarms = sum(1 for key in warned for s in groups[key] if not s.whirl and not s.stalled)
        misses = sum(1 for key in groups if share[key] <= q for s in groups[key] if s.whirl)
        rows.append({'whirl_share_above': q, 'conditions_warned': len(warned), 'misses': misses,
                     'false_alarms': false_alarms, 'false_alarm_fraction': false_alarms / without if without else 0.0})
    return rows


def by_condition(scores: Sequence[PlaneScore]) -> dict[tuple, list[PlaneScore]]:
    """``scores`` grouped by :func:`condition`, in their order."""
    groups: dict[tuple, list[PlaneScore]] = {}
    for score in scores:
        groups.setdefault(condition(score), []).append(score)
    return groups


def whirl_shares(scores: Sequence[PlaneScore]) -> dict[tuple, float]:
    """The share of each :func:`condition`'s drops in ``scores`` that whirl."""
    return {key: sum(s.whirl for s in group) / len(group) for key, group in by_condition(scores).items()}


def as_rows(scores: Sequence[PlaneScore]) -> list[dict]:
    return [asdict(s) for s in scores]


def maps_for(drops: Iterable[Drop]) -> dict:
    """The acceleration maps the drops need, (bearing, friction) -> map, built or loaded from the cache."""
    from bearing_ros.model.accel_map import build_map
    keys = sorted({(d.bearing, d.friction) for d in drops})
    return {k: build_map(preset(k[0]).replace(rotor_race_friction=k[1])) for k in keys}


def lead_text(value: float | None) -> str:
    return '-' if value is None or not math.isfinite(value) else f'{value * 1e3:.0f} ms'

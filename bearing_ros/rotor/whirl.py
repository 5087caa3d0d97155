"""Backward whirl from a simulated orbit: the truth the whirl warning is scored against (docs/drop.md "Backward
whirl").

The whirl speed at a bearing plane is the angular rate of the journal centre about the bearing centre,
w = (x y' - y x') / |r|^2 (counter-clockwise positive, the rotor's spin positive). Pure rolling of the journal round
the bore at the clearance gives w = (Omega R_b - omega r_j) / c, so with the race still w = -omega r_j / c: 46 omega
for these bearings, 1.4e5 rad/s at 3066 rad/s. No drop gets there: rolling at that whirl speed needs a centripetal
force m w^2 c of 3.7e8 N for 25 kg. Backward whirl in a drop is dry whip instead: the journal slides round the bore
at about the natural frequency of the rotor on its supports, sqrt(k_s / m), 1414 rad/s for 25 kg on 5e7 N/m. So the
reference speed of the criterion is the smaller of the two, w_ref = min(omega r_j / c, sqrt(k_s / m_plane))
(docs/drop.md "Backward whirl").
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WhirlCriterion:
    """Sustained backward whirl: the whirl speed below -``speed_fraction`` w_ref (module docstring) with the journal
    in contact (W > ``contact_force_n``), for at least ``min_duration_s`` (gaps shorter than ``max_gap_s`` do not
    interrupt it)."""

    speed_fraction: float = 0.3
    min_duration_s: float = 0.05
    contact_force_n: float = 0.0
    max_gap_s: float = 0.002


@dataclass(frozen=True)
class WhirlEvent:
    """What :func:`backward_whirl` found: whether sustained backward whirl occurred, its onset (s), its median whirl
    speed (rad/s) over the sustained stretch, the total time in sustained backward whirl (s)."""

    occurred: bool
    onset_s: float | None
    speed_rad_s: float | None
    duration_s: float


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) index pairs of the runs of True, end exclusive."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(np.int8), [0]])))
    return list(zip(edges[::2], edges[1::2]))


def reference_whirl_speed_rad_s(spin_speed_rad_s, journal_radius_m: float, clearance_m: float,
                                support_frequency_rad_s: float) -> np.ndarray:
    """w_ref = min(omega r_j / c, sqrt(k_s / m_plane)), rad/s (module docstring)."""
    rolling = np.abs(np.asarray(spin_speed_rad_s, float)) * journal_radius_m / clearance_m
    return np.minimum(rolling, support_frequency_rad_s)


def backward_whirl(time_s, whirl_speed_rad_s, contact_force_n, spin_speed_rad_s, journal_radius_m: float,
                   clearance_m: float, support_frequency_rad_s: float = math.inf,
                   criterion: WhirlCriterion = WhirlCriterion()) -> WhirlEvent:
    """Sustained backward whirl in a sampled orbit by ``criterion`` (class docstring), with
    ``support_frequency_rad_s`` = sqrt(k_s / m_plane)."""
    t = np.asarray(time_s, float)
    w = np.asarray(whirl_speed_rad_s, float)
    contact = np.asarray(contact_force_n, float) > criterion.contact_force_n
    threshold = -criterion.speed_fraction * reference_whirl_speed_rad_s(spin_speed_rad_s, journal_radius_m,
                                                                        clearance_m, support_frequency_rad_s)
    flags = contact & (w < threshold)
    runs = _runs(flags)
    merged: list[list[int]] = []
    for start, end in runs:
        if merged and t[start] - t[merged[-1][1] - 1] <= criterion.max_gap_s:
            merged[-1][1] = end
        else:
            merged.append([start, end])
    sustained = [(a, b) for a, b in merged if t[b - 1] - t[a] >= criterion.min_duration_s]
    if not sustained:
        return WhirlEvent(False, None, None, 0.0)
    a, b = sustained[0]
    duration = float(sum(t[e - 1] - t[s] for s, e in sustained))
    return WhirlEvent(True, float(t[a]), float(np.median(w[a:b])), duration)

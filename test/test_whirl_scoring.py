"""The whirl warning scored against simulated drops (issue 23; bearing_ros.rotor.scoring, docs/validation.md "The
whirl warning, scored"): four drops of the matrix in `make test`, the whole matrix of 48 in `make validate`."""
from __future__ import annotations

import pytest

from bearing_ros.rotor.scoring import Drop, maps_for, score_drop, totals, whirl_matrix

#: four drops of the matrix whose outcome is not chaotic (the same under eight AMB failure times 0.7 ms apart):
#: two into backward whirl, two that stay on their race
FOUR = {Drop('A', 3065.7, 0.3, 'gravity'): 'hit', Drop('B', 3065.7, 0.2, 'gravity'): 'hit',
        Drop('C', 3065.7, 0.2, 'side_load_8kN'): 'correct_rejection',
        Drop('D', 1532.85, 0.3, 'side_load_8kN'): 'correct_rejection'}


@pytest.fixture(scope='module')
def four_scores():
    maps = maps_for(FOUR)
    return {drop: score_drop(drop, maps) for drop in FOUR}


@pytest.mark.parametrize('drop', list(FOUR), ids=[d.label for d in FOUR])
def test_the_warning_of_four_drops(four_scores, drop):
    """Each plane's outcome, from the force input and from the position input; a hit's warning comes before the
    whirl's onset, and after the first contact."""
    for score in four_scores[drop]:
        assert score.outcome == FOUR[drop], score
        assert score.position_outcome == FOUR[drop], score
        if FOUR[drop] == 'hit':
            assert score.whirl and score.whirl_onset_s > score.first_risk_s
            assert score.lead_time_s > 0.0 and score.position_lead_time_s > 0.0
            assert score.first_risk_s > score.fail_time_s
        else:
            assert not score.whirl and score.first_risk_s is None and score.position_first_risk_s is None


def test_the_position_estimates_of_four_drops(four_scores):
    """A position-fed node's contact force within 5 % RMS of the peak of the simulator's, and its whirl speed
    within 5 % of the simulator's over each sustained whirl."""
    scores = [s for drop in FOUR for s in four_scores[drop]]
    assert all(s.force_rms_fraction <= 0.05 for s in scores), [(s.drop, s.force_rms_fraction) for s in scores]
    whirls = [s for s in scores if s.whirl]
    assert len(whirls) == 4
    assert all(abs(s.whirl_speed_error) <= 0.05 for s in whirls), [(s.drop, s.whirl_speed_error) for s in whirls]


@pytest.mark.validation
def test_the_whole_matrix():
    """48 drops (A-D, two speeds, mu 0.1/0.2/0.3, gravity and an 8 kN side load), 96 planes. Asserted: the position
    estimates everywhere (force RMS <= 5 % of the peak, whirl speed within 5 %); from both inputs a median lead of
    at least 50 ms and every hit's lead > 0; at most two misses, whirls that began within 100 ms of the AMB
    failure (70 ms of the first contact), before the sustained contact and the measured whirl the rule needs
    (docs/validation.md). The false alarms are reported, not bounded here: the target of 10 % is not met
    (docs/validation.md "The whirl warning, scored")."""
    drops = whirl_matrix()
    maps = maps_for(drops)
    scores = [s for drop in drops for s in score_drop(drop, maps)]
    assert len(scores) == 96
    assert max(s.force_rms_fraction for s in scores) <= 0.05
    assert all(abs(s.whirl_speed_error) <= 0.05 for s in scores if s.whirl)
    for source, outcome, lead in (('force', 'outcome', 'lead_time_s'),
                                  ('position', 'position_outcome', 'position_lead_time_s')):
        summary = totals(scores, source)
        assert summary['lead_time_median_s'] >= 0.05, summary
        assert all(getattr(s, lead) > 0.0 for s in scores if getattr(s, outcome) == 'hit')
        misses = [s for s in scores if getattr(s, outcome) == 'miss']
        assert len(misses) <= 2, [s.drop for s in misses]
        assert all(s.whirl_onset_s - s.fail_time_s < 0.1 for s in misses), [(s.drop, s.whirl_onset_s) for s in misses]


def test_the_condition_bound_counts_what_a_warning_by_condition_could_do():
    """condition_bound on a made-up ensemble of three conditions of three drops each: X whirls in one drop, Y in
    none, Z in all three (one of Y's drops stalls). Warning the conditions that ever whirl (X, Z): no miss, X's two
    quiet drops are false alarms, of the five drops without whirl; warning only those that whirl in more than a
    third of their drops (Z): X's whirl is missed and nothing is a false alarm."""
    import dataclasses

    from bearing_ros.rotor.scoring import PlaneScore, condition_bound

    blank = {f.name: None for f in dataclasses.fields(PlaneScore)}

    def plane(bearing, whirl, stalled=False):
        return PlaneScore(**{**blank, 'bearing': bearing, 'speed_rad_s': 3065.7, 'friction': 0.2, 'load': 'gravity',
                             'plane': 'drive_end', 'whirl': whirl, 'stalled': stalled})

    ensemble = ([plane('X', True), plane('X', False), plane('X', False)]
                + [plane('Y', False, stalled=True), plane('Y', False), plane('Y', False)]
                + [plane('Z', True)] * 3)
    rows = condition_bound(ensemble)
    assert [(r['whirl_share_above'], r['conditions_warned'], r['misses'], r['false_alarms']) for r in rows] == [
        (0.0, 2, 0, 2), (pytest.approx(1 / 3), 1, 1, 0)]
    assert rows[0]['false_alarm_fraction'] == pytest.approx(2 / 5)


@pytest.mark.validation
def test_no_warning_by_condition_meets_both_targets_over_the_ensemble():
    """The 48 drops and their ensembles (432 drops, 864 planes): every condition that ever whirls has to be warned for
    0 misses, and warning them all gives more than 10 % false alarms (docs/validation.md "The ensemble"); the
    node's rule warns before the onset in at least 90 % of the whirling planes."""
    from bearing_ros.rotor.scoring import condition_bound, score_ensemble

    drops = whirl_matrix()
    ensemble = score_ensemble(drops, maps_for(drops))
    assert len(ensemble) == 864
    zero_misses = condition_bound(ensemble)[0]      # every condition that ever whirls warned: no miss by construction
    assert zero_misses['false_alarm_fraction'] > 0.10, zero_misses
    summary = totals(ensemble, 'force')
    assert summary['hits'] >= 0.9 * summary['whirl_planes'], summary

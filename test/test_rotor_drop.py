"""The rotor drop (bearing_ros.rotor): closed forms, the energy balance, the race's sync against the friction drive,
reproducible recordings and the rotor file's validation (issue 22)."""
from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bearing_ros.model.parameters import ParameterError, preset
from bearing_ros.rotor import DropOptions, RotorParameters, load_rotor_file, simulate_drop

REPO = Path(__file__).resolve().parents[1]
SYNC_3000 = 3065.7          # rad/s of the rotor for Omega_sync = 3000 rad/s of these races


@pytest.fixture(scope='module')
def maps(bearing_maps):
    return bearing_maps.build('AC')


def test_free_fall_to_first_contact_takes_sqrt_2c_over_g(maps):
    """No AMB (it fails at t = 0), no unbalance, a horizontal machine: both planes touch after sqrt(2 c / g)."""
    rotor = RotorParameters().replace(amb_fail_time_s=0.0, unbalance_kg_m=0.0)
    result = simulate_drop(rotor, [preset('A'), preset('A')], 1000.0, 0.03, maps=[maps['A'], maps['A']])
    c = preset('A').rotor_race_clearance_m
    expected = math.sqrt(2.0 * c / rotor.gravity_m_s2)            # 12.37 ms for c = 0.75 mm
    for plane in ('drive_end', 'non_drive_end'):
        first = result.summary()['planes'][plane]['first_contact_s']
        assert first == pytest.approx(expected, rel=0.01)
    # the impact speed is the free fall's sqrt(2 g c)
    assert result.summary()['planes']['drive_end']['first_impact_speed_m_s'] == pytest.approx(
        math.sqrt(2.0 * rotor.gravity_m_s2 * c), rel=0.01)


@pytest.mark.parametrize('friction, load_n', [(0.3, 0.0), (0.1, 8000.0)])
def test_energy_balance_over_a_whole_drop(maps, friction, load_n):
    """The rotor's loss of kinetic, potential and stored energy equals the bearings' heat + the contact heat + the
    races' kinetic energy + the dampers' work within 1 %: a drop into backward whirl (A and C, mu 0.3) and a
    drop onto a side load where A stalls (mu 0.1, 8 kN)."""
    rotor = RotorParameters().replace(static_load_n=load_n)
    bearings = [preset('A').replace(rotor_race_friction=friction), preset('C').replace(rotor_race_friction=friction)]
    result = simulate_drop(rotor, bearings, SYNC_3000, 0.6)
    e = result.energy_balance()
    assert e['rotor_loss_j'] > 1e3                                   # a drop that dissipates kilojoules
    assert min(e['bearing_heat_j'], e['contact_heat_j'], e['race_kinetic_j'], e['damping_j']) > 0.0
    assert abs(e['relative_residual']) < 0.01, e


def _rolling_whirl(maps, race_speed_rad_s: float, spin_rad_s: float = 2.0):
    """A vertical machine (no lateral gravity), no AMB, both races held at ``race_speed_rad_s``: the rotor starts on
    the clearance circle with the tangential speed of rolling without slip, (Omega R_b - omega r_j); its mean whirl
    speed over the last half of 0.4 s."""
    b = preset('A').replace(rotor_race_friction=0.3)
    c = b.rotor_race_clearance_m
    rolling = (race_speed_rad_s * b.bore_radius_m - spin_rad_s * b.rotor_radius_m) / c
    rotor = RotorParameters().replace(machine_axis='vertical', amb_fail_time_s=0.0)
    options = DropOptions(held_race_speeds=(race_speed_rad_s, race_speed_rad_s))
    result = simulate_drop(rotor, [b, b], spin_rad_s, 0.4, options=options, maps=[maps['A'], maps['A']],
                           initial={'x_m': c, 'vy_m_s': rolling * c})
    s = result.samples
    late = s['time_s'] > 0.2
    assert np.all(s['contact_force_n'][late] > 0.0)                 # it stays in contact all the way round
    return rolling, float(np.mean(s['whirl_speed_rad_s'][late]))


def test_pure_rolling_with_the_race_still_whirls_at_minus_omega_rj_over_c(maps):
    expected, measured = _rolling_whirl(maps, 0.0)
    assert expected < 0.0                                             # backward
    assert measured == pytest.approx(expected, rel=0.02)


def test_pure_rolling_on_a_spinning_race_whirls_at_omega_rb_minus_omega_rj_over_c(maps):
    expected, measured = _rolling_whirl(maps, 4.0)
    assert expected > 0.0                                             # the race drags the journal forward round it
    assert measured == pytest.approx(expected, rel=0.02)


def test_sync_removes_the_friction_drive_c_against_a(maps):
    """4 kN-class loads (an 8 kN side load on a 50 kg rotor): C reaches sync and shows no sustained backward whirl
    afterwards; A in the same drop stalls below sync: at 0.5 s it slides faster, has made more heat and its race is
    slower."""
    rotor = RotorParameters().replace(static_load_n=8000.0)
    results = {b: simulate_drop(rotor, [preset(b)] * 2, SYNC_3000, 0.6, maps=[maps[b]] * 2) for b in 'AC'}
    c = results['C'].summary()['planes']['drive_end']
    a = results['A'].summary()['planes']['drive_end']
    assert c['reached_sync'] and c['first_sync_s'] < 0.3
    assert not c['backward_whirl']
    assert results['C'].samples['contact_force_n'][-1, 0] > 3000.0    # still pressed on, at 4 kN-class
    assert not a['reached_sync']
    at = {b: int(np.searchsorted(r.samples['time_s'], 0.5)) for b, r in results.items()}

    def value(b, key):
        return float(results[b].samples[key][at[b], 0])
    assert value('A', 'slip_speed_m_s') > value('C', 'slip_speed_m_s') + 10.0
    assert value('A', 'race_speed_rad_s') < 0.9 * value('C', 'race_speed_rad_s')
    heat = {b: value(b, 'bearing_heat_j') + value(b, 'contact_heat_j') for b in 'AC'}
    assert heat['A'] > 5 * heat['C']


def _drop_cli(tmp_path, *extra):
    return subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_model', 'drop', '--bearing', 'C',
                           '--speed', '1000', '--duration', '0.1', '--no-plot', *extra], cwd=REPO,
                          capture_output=True, text=True, timeout=300)


def test_the_same_inputs_give_the_same_bits(tmp_path, maps):
    """Two drops with the same seeded unbalance phase write byte-identical recordings; another seed does not."""
    digests = []
    for k, seed in enumerate((7, 7, 8)):
        out = tmp_path / f'run{k}'
        proc = _drop_cli(tmp_path, '--seed', str(seed), '--out', str(out),
                         '--rotor', str(REPO / 'config' / 'rotor_example.yaml'))
        assert proc.returncode == 0, proc.stderr
        bag = out / 'drop'
        digests.append(hashlib.sha256((bag / 'drop_0.mcap').read_bytes()).hexdigest())
        assert (bag / 'metadata.yaml').is_file()
    assert digests[0] == digests[1]
    assert digests[0] != digests[2]


def test_the_drop_recording_reads_with_mcap_and_rosbags(tmp_path, maps):
    """The recording of ``bearing-model drop`` in the node's layout, read by the mcap library (CRCs checked) and by
    rosbags: each namespace has its position, force and speed at the asked rate, and its bearing_ros metadata."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    out = tmp_path / 'drop'
    proc = _drop_cli(tmp_path, '--out', str(out), '--rate', '1000', '--json')
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    bag = Path(summary['recording'])
    with open(bag / 'drop_0.mcap', 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        counts = {}
        for _schema, channel, _message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
        metadata = [m for m in reader.iter_metadata() if m.name == 'bearing_ros']
    for ns in ('/drive_end', '/non_drive_end'):
        for topic in ('rotor/position', 'rotor/contact_force', 'rotor/speed'):
            assert counts[f'{ns}/{topic}'] == pytest.approx(101, abs=1)          # 0.1 s at 1 kHz
    assert sorted(m.metadata['namespace'] for m in metadata) == ['/drive_end', '/non_drive_end']
    assert json.loads(metadata[0].metadata['bearing'])['name'] == 'C'
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == '/drive_end/rotor/position']
        positions = [reader.deserialize(raw, c.msgtype) for c, _t, raw in reader.messages(connections=conns)]
    radius = [math.hypot(m.point.x, m.point.y) for m in positions]
    assert max(radius) > 0.9 * preset('C').rotor_race_clearance_m        # it fell onto the race
    assert positions[0].header.frame_id == 'drive_end_bearing'


@pytest.mark.parametrize('line, field', [('mass_kg: -5.0', 'mass_kg'),
                                         ('drive_end_clearance_m: 0.04', 'drive_end_clearance_m'),
                                         ('rotor_colour: 3.0', 'rotor_colour')])
def test_bad_rotor_parameters_exit_2_with_one_line(tmp_path, line, field):
    path = tmp_path / 'rotor.yaml'
    path.write_text('rotor:\n  name: bad\n  ' + line + '\n')
    with pytest.raises(ParameterError, match=field):
        rotor = load_rotor_file(path)
        rotor.plane_bearing(0, preset('A'))
    proc = _drop_cli(tmp_path, '--rotor', str(path), '--out', str(tmp_path / 'out'))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], proc.stderr
    assert not (tmp_path / 'out').exists()


def test_the_example_rotor_file_is_the_default_rotor():
    assert load_rotor_file(REPO / 'config' / 'rotor_example.yaml') == RotorParameters()


@pytest.fixture(scope='module')
def example_drop_bag(tmp_path_factory, maps):
    """The example drop (``make run``'s: A at the drive end, C at the other, mu 0.3) of 0.6 s, recorded by
    ``bearing-model drop``: its bag and its JSON summary (the simulator's truth)."""
    out = tmp_path_factory.mktemp('example_drop')
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_model', 'drop', '--rotor',
                           str(REPO / 'config' / 'rotor_example.yaml'), '--bearing', 'A', '--nde-bearing', 'C',
                           '--speed', str(SYNC_3000), '--friction', '0.3', '--duration', '0.6', '--out', str(out),
                           '--no-plot', '--json'], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    return Path(summary['recording']), summary


def _replay_cli(*args):
    return subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_replay', *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=300)


def test_the_drop_recording_replays_offline_as_a_node_of_each_input_would(example_drop_bag, tmp_path):
    """``bearing_replay --offline DROP --namespace /drive_end``, from the force and from the position (a drop
    recording holds both): the drive end's touchdown as one event of the life log, still in progress at the end of
    the recording, so ended at its last touch; its whirl named backward, as the simulator's orbit whirls, for most
    of the time the simulator whirled; the orbit's peak penetration (position input only: |r| - c, the chain of
    contact, balls and support) within 10 % of the deepest of the recorded orbit (c cold: the journal's growth is
    microns). ``bearing-events show`` prints those fields."""
    bag, truth = example_drop_bag
    plane = truth['planes']['drive_end']
    assert plane['backward_whirl'] and plane['backward_whirl_time_s'] > 0.2
    from bearing_ros.recording.mcap_reader import open_recording
    _stamps, px, py = open_recording(bag).messages('/drive_end/rotor/position').point_xy()
    # what the position sensors see beyond the clearance circle: the whole chain's deflection (contact, balls and
    # support), not the rotor-race contact's alone (/drop/drive_end/penetration, a fifth of it at the peak here)
    true_depth = np.hypot(px, py) - preset('A').rotor_race_clearance_m
    events = {}
    for source in ('force', 'position'):
        db = tmp_path / f'{source}.sqlite'
        proc = _replay_cli('--offline', bag, '--namespace', '/drive_end', '--contact-source', source,
                           '--out', tmp_path / source, '--no-plot', '--events-db', db)
        assert proc.returncode == 0, proc.stderr
        summary = json.loads((tmp_path / source / 'summary.json').read_text())
        assert summary['namespace'] == '/drive_end' and summary['bearing'] == 'A'
        assert len(summary['events']) == 1, summary['events']
        show = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.bearing_events', 'show', '1', '--db', str(db),
                               '--json'], cwd=REPO, capture_output=True, text=True, timeout=120)
        assert show.returncode == 0, show.stderr
        events[source] = json.loads(show.stdout)
    for source, event in events.items():
        assert event['namespace'] == '/drive_end' and event['whirl_direction'] == 'backward', (source, event)
        assert 0.5 * plane['backward_whirl_time_s'] <= event['backward_whirl_time_s'] <= event['duration_s']
        assert event['end_time_ns'] > event['start_time_ns']
    assert events['force']['peak_penetration_m'] is None
    depth = events['position']['peak_penetration_m']
    assert depth == pytest.approx(float(np.max(true_depth)), rel=0.10), (depth, float(np.max(true_depth)))

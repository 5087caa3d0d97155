"""The `make run` driver (bearing_ros.cli.scenario): a short touchdown through a real bearing_node process."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]


def test_scenario_runs_and_writes_figure(ros_domain, bearing_maps, tmp_path):
    bearing_maps['C']
    out = tmp_path / 'touchdown.png'
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.scenario', '--mode', 'step', '--bearing', 'C',
                           '--contact', '0.3', '--after', '0.2', '--out', str(out)], cwd=REPO, capture_output=True,
                          text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'summary: touchdown of bearing C' in proc.stdout
    assert 'reached sync' in proc.stdout, proc.stdout
    assert 't= ' in proc.stdout and 'risk=' in proc.stdout           # the live status lines
    assert out.is_file() and out.stat().st_size > 10_000
    assert out.with_suffix('.csv').is_file()


def test_stalled_race_stays_error_and_summary_energy_is_the_nodes(ros_domain, bearing_maps, tmp_path):
    """Bearing A stalls under 4 kN: the status line says ERROR for as long as the stall lasts, the summary's
    energies are the node's latest (against the integrated heat-rate topics, within 2 %) and its levels are the
    diagnostics' levels."""
    import csv
    import re

    import numpy as np

    bearing_maps['A']
    out = tmp_path / 'touchdown.png'
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.scenario', '--mode', 'step', '--bearing', 'A',
                           '--contact', '0.6', '--after', '0.3', '--out', str(out), '--no-plot'], cwd=REPO,
                          capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    status = [line for line in proc.stdout.splitlines() if line.startswith('t=')]
    # from 0.2 s after the impact until lift-off the race sits at its stall speed: ERROR, never WARN or OK
    stalled = [line for line in status if 0.4 <= float(re.match(r't=\s*([\d.]+)', line).group(1)) <= 0.78
               and ' contact ' in line]
    assert len(stalled) >= 3, proc.stdout
    assert all(line.endswith('[ERROR]') for line in stalled), '\n'.join(stalled)
    assert 'stalled at' in proc.stdout

    rows = list(csv.reader(open(out.with_suffix('.csv'))))[1:]
    energy = re.search(r'energy ([\d.]+) kJ inside, ([\d.]+) kJ at the contact \(node, t = ([\d.]+) s\)',
                       proc.stdout)
    assert energy, proc.stdout
    inside, contact = float(energy.group(1)), float(energy.group(2))
    # the node's own recording of the run (in the test's log directory): the heat-rate topics integrated over
    # their log times up to the last /diagnostics, which carries the energies the summary printed
    from bearing_ros.recording.mcap_reader import open_recording
    from bearing_ros.recording.topics import resolve
    bags = sorted(Path(os.environ['BEARING_ROS_LOG_DIR']).glob('bearing_*/'))
    assert len(bags) == 1, bags
    rec = open_recording(bags[0])
    last_diag = rec.messages('/diagnostics').log_ns[-1]

    def integral(topic):
        m = rec.messages(resolve('/touchdown', topic))
        t, v = m.log_ns, m.float64()
        keep = t <= last_diag
        t, v = t[keep] * 1e-9, v[keep]
        return float(np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t))) / 1e3

    assert inside > 5.0 and inside == pytest.approx(integral('bearing/heat_rate'), rel=0.02)
    assert contact > 1.0 and contact == pytest.approx(integral('bearing/contact_heat_rate'), rel=0.02)
    levels = [int(v) for name, _t, v in rows if name == 'diagnostics/level']
    names = {0: 'OK', 1: 'WARN', 2: 'ERROR'}
    assert f'worst level {names[max(levels)]}' in proc.stdout and max(levels) == 2
    assert f'last level       {names[levels[-1]]}' in proc.stdout


def test_make_run_drop_feeds_two_nodes_and_reports_both(ros_domain, bearing_maps, tmp_path):
    """The drop mode (the default, `make run`): the simulator publishes into a node in /drive_end (A) and one in
    /non_drive_end (C); the status lines and the summary show both, beside the simulator's truth; the figure, the CSV
    and the recording are written; both nodes received the inputs and ended cleanly."""
    bearing_maps.build('AC')
    out = tmp_path / 'drop.png'
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.scenario', '--levitated', '0.1', '--drop-duration',
                           '0.4', '--out', str(out)], cwd=REPO, capture_output=True, text=True, timeout=300,
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    status = [line for line in proc.stdout.splitlines() if line.startswith('t=')]
    assert status and all('/drive_end A:' in line and '/non_drive_end C:' in line for line in status)
    for head in ('/drive_end (bearing A', '/non_drive_end (bearing C'):
        assert head in proc.stdout, proc.stdout
    assert proc.stdout.count('    simulator ') == 2 and proc.stdout.count('    bearing_node ') == 2
    assert 'exit code 0' in proc.stdout and 'NON-FINITE' not in proc.stdout
    assert out.is_file() and out.stat().st_size > 10_000
    assert out.with_suffix('.csv').is_file()
    bag = tmp_path / 'drop_recording'
    assert (bag / 'metadata.yaml').is_file() and (bag / 'drop_recording_0.mcap').stat().st_size > 0
    inputs = [int(m) for m in re.findall(r'inputs (\d+) \(0 rejected\)', proc.stdout)]
    assert len(inputs) == 2 and min(inputs) > 100, proc.stdout

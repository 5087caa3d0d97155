"""The `make run` driver (bearing_ros.cli.scenario): a short touchdown through a real bearing_node process."""
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[1]


def test_scenario_runs_and_writes_figure(ros_domain, bearing_maps, tmp_path):
    bearing_maps['C']
    out = tmp_path / 'touchdown.png'
    proc = subprocess.run([sys.executable, '-m', 'bearing_ros.cli.scenario', '--bearing', 'C', '--contact', '0.3',
                           '--after', '0.2', '--out', str(out)], cwd=REPO, capture_output=True, text=True,
                          timeout=300, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'summary: touchdown of bearing C' in proc.stdout
    assert 'reached sync' in proc.stdout, proc.stdout
    assert 't= ' in proc.stdout and 'risk=' in proc.stdout           # the live status lines
    assert out.is_file() and out.stat().st_size > 10_000
    assert out.with_suffix('.csv').is_file()

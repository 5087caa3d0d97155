"""ament_flake8 over the package, its tests and benches, with the project's config (setup.cfg [flake8])."""
from pathlib import Path

import pytest
from ament_flake8.main import main_with_errors

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors = main_with_errors(argv=['--config', str(REPO / 'setup.cfg'), str(REPO / 'bearing_ros'),
                                        str(REPO / 'test'), str(REPO / 'bench'), str(REPO / 'docs'),
                                        str(REPO / 'setup.py')])
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)

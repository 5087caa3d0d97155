"""ament_pep257 (pydocstyle) over the package, its tests and benches, with the project's choices.

The ament convention, and: summaries may wrap over two lines and say what a function computes (D205, D400, D415,
D401: docstrings here describe what is computed, not a command), the summary starts on the first line and
multi-line docstrings may close on their last line (D213, D209: the ament convention already drops D212).
"""
from pathlib import Path

import pytest
from ament_pep257.main import main

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=['--add-ignore', 'D205', 'D209', 'D213', 'D400', 'D401', 'D415', '--',
                    str(REPO / 'bearing_ros'), str(REPO / 'test'), str(REPO / 'bench'), str(REPO / 'docs'),
                    str(REPO / 'setup.py')])
    assert rc == 0, 'Found code style errors / warnings'

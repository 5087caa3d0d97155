"""Every console script of setup.py is in the venv's bin/ (make installs the package in editable mode) and answers
--help (exit 0, a usage line), as a new user would call it after `source .venv/bin/activate`."""
from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _console_scripts() -> list[str]:
    tree = ast.parse((REPO / 'setup.py').read_text())
    value = next(n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
                 and any(getattr(t, 'id', '') == 'CONSOLE_SCRIPTS' for t in n.targets))
    return [line.split('=')[0].strip() for line in ast.literal_eval(value)]


@pytest.mark.parametrize('name', _console_scripts())
def test_console_script_is_installed_and_answers_help(name, tmp_path):
    script = Path(sys.prefix) / 'bin' / name
    assert script.is_file(), f'{script} is missing: run make (it installs the package with pip install -e .)'
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}     # as installed, not from the source tree
    proc = subprocess.run([str(script), '--help'], capture_output=True, text=True, timeout=120, cwd=tmp_path,
                          env=env, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'usage:' in proc.stdout.lower()

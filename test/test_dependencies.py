"""setup.py and package.xml declare what bearing_ros imports, and nothing it does not (parsed, not imported)."""
from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: import name -> (pip distribution, rosdep key)
PYTHON_PACKAGES = {'numpy': ('numpy', 'python3-numpy'), 'scipy': ('scipy', 'python3-scipy'),
                   'yaml': ('PyYAML', 'python3-yaml'), 'matplotlib': ('matplotlib', 'python3-matplotlib'),
                   'zstandard': ('zstandard', 'python3-zstandard'), 'numba': ('numba', None),
                   'lz4': ('lz4', None), 'dask': ('dask', 'python3-dask'),
                   'distributed': ('distributed', 'python3-distributed'), 'pyarrow': ('pyarrow', None),
                   'tqdm': ('tqdm', 'python3-tqdm'), 'rosbags': ('rosbags', None)}
#: imported only where they are optional (a fallback exists): declared as extras, not as requirements
OPTIONAL = {'numba', 'lz4'}


def _imports() -> set[str]:
    names = set()
    for path in (REPO / 'bearing_ros').rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names - set(sys.stdlib_module_names) - {'bearing_ros'}


def _setup_lists() -> tuple[set[str], set[str]]:
    tree = ast.parse((REPO / 'setup.py').read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, 'id', '') == 'setup')
    kw = {k.arg: ast.literal_eval(k.value) for k in call.keywords if k.arg in ('install_requires', 'extras_require')}
    extras = {re.split(r'[<>=!]', d)[0] for values in kw['extras_require'].values() for d in values}
    return {re.split(r'[<>=!]', d)[0] for d in kw['install_requires']} - {'setuptools'}, extras


def test_setup_py_requires_what_is_imported():
    imported = _imports()
    unknown = {name for name in imported if name not in PYTHON_PACKAGES and not _is_ros(name)}
    assert not unknown, f'imports with no known distribution: {unknown}'
    required, extras = _setup_lists()
    expected = {PYTHON_PACKAGES[n][0] for n in imported if n in PYTHON_PACKAGES and n not in OPTIONAL}
    assert required == expected
    assert extras == {PYTHON_PACKAGES[n][0] for n in imported if n in OPTIONAL}


def _is_ros(name: str) -> bool:
    return name == 'rclpy' or name.endswith(('_msgs', '_srvs', '_interfaces'))


def test_package_xml_depends_on_what_is_imported():
    root = ET.parse(REPO / 'package.xml').getroot()
    exec_depends = {e.text for e in root.findall('exec_depend')}
    imported = _imports()
    ros = {n for n in imported if _is_ros(n)}
    python = {PYTHON_PACKAGES[n][1] for n in imported if n in PYTHON_PACKAGES and PYTHON_PACKAGES[n][1]}
    assert exec_depends == ros | python

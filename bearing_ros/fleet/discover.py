"""Which recordings and which bearing designs a fleet run covers (ROS-free).

RECORDINGS are ``.mcap`` or ``.db3`` files (any name when given one by one), rosbag2 bag directories (a folder
with ``metadata.yaml``: MCAP or sqlite3 storage), directories searched recursively for both, or globs
(``fleet/**/*.mcap``; quoted, so the shell leaves them alone, or expanded by the shell: either works). A bearing
is a preset letter (A-D) or a params file.
"""
from __future__ import annotations

import glob
import os
from pathlib import Path

GLOB_CHARS = set('*?[')


class FleetArgumentError(ValueError):
    """A bad argument of a fleet run (the CLI's exit status 2)."""


def _is_bag(path: Path) -> bool:
    return path.is_dir() and (path / 'metadata.yaml').is_file()


def _search(directory: Path) -> list[Path]:
    """The recordings under ``directory``: bag directories (not descended into), .mcap and .db3 files, sorted."""
    found: list[Path] = []
    for root, dirs, files in os.walk(directory, followlinks=False):
        here = Path(root)
        if _is_bag(here):
            found.append(here)
            dirs[:] = []
            continue
        dirs.sort()
        found.extend(here / f for f in sorted(files) if f.endswith(('.mcap', '.db3')))
    return found


def find_recordings(items: list[str]) -> list[Path]:
    """The absolute paths of the recordings named by ``items``, in the order given, without repeats.
    FleetArgumentError for a path that does not exist, a glob or a directory that holds no recording."""
    out: list[Path] = []
    seen: set[Path] = set()

    def add(p: Path) -> None:
        p = Path(os.path.abspath(p))
        if p not in seen:
            seen.add(p)
            out.append(p)

    for item in items:
        path = Path(item).expanduser()
        if path.exists():
            candidates = [path]
        elif GLOB_CHARS & set(item):
            candidates = [Path(m) for m in sorted(glob.glob(str(path), recursive=True))]
            if not candidates:
                raise FleetArgumentError(f'{item}: no file matches')
        else:
            raise FleetArgumentError(f'{item}: no such file or directory')
        produced = 0
        for c in candidates:
            for r in (_search(c) if c.is_dir() and not _is_bag(c) else [c]):
                add(r)
                produced += 1
        if not produced:
            raise FleetArgumentError(f'{item}: no recording (.mcap or .db3 file, or rosbag2 bag directory) found')
    if not out:
        raise FleetArgumentError('no recording given')
    return out


def normalize_bearing(spec: str) -> str:
    """The bearing spec as the fleet keys it: a preset letter in upper case, a params file as an absolute path.
    FleetArgumentError for a spec that is neither."""
    from bearing_ros.model.parameters import PRESET_VALUES
    if spec.upper() in PRESET_VALUES:
        return spec.upper()
    path = Path(spec).expanduser()
    if not path.is_file():
        raise FleetArgumentError(f'--bearing {spec}: neither a preset ({", ".join(sorted(PRESET_VALUES))}) '
                                 f'nor a params file')
    return os.path.abspath(path)


def bearing_label(spec: str) -> str:
    """A short name of a (normalised) bearing spec for plots and folder names: the letter, or the file's stem."""
    return spec if os.sep not in spec else Path(spec).stem

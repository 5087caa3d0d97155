"""The retention budget of a log directory (``max_log_bytes``): which recorded parts go when it is over (ROS-free).

The recorded ``.mcap`` parts of the ``bearing_*`` bags in log_dir are summed (other files, such as the events
database, are not counted). While over the budget, the oldest closed part (by start time) that holds no touchdown is
deleted first; when none is left, the oldest closed part that holds one, or whose contents are not known (a killed
part), with a warning. Never deleted: the part being written and the parts of a bag without metadata.yaml (being
recorded by another node, or killed and not recovered yet). Decision 0021.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Callable

from .bag_layout import FILE_PREFIX, bag_contacts, bag_file_times, load_bag_metadata, remove_part_from_bag


@dataclasses.dataclass
class LogPart:
    """One recorded file in log_dir, as the budget sees it (sizes in bytes, times in ns of log time)."""

    path: Path
    size: int
    start_ns: int                 # its first message (the file's mtime when metadata.yaml does not say)
    contact: bool | None          # holds a touchdown; None: not known (a killed part, recovered)
    live: bool = False            # a closed part of the bag this recorder is writing
    deletable: bool = True        # False: its bag has no metadata.yaml (killed and not recovered, or being recorded)
    duration_ns: int = 0
    touchdowns: int | None = None

    @property
    def end_ns(self) -> int:
        """Its last message's log time."""
        return self.start_ns + self.duration_ns


def log_parts(log_dir: str | os.PathLike, current_bag: Path | None = None) -> list[LogPart]:
    """Every ``.mcap`` of the bag directories ``bearing_*`` in log_dir, except ``current_bag``'s."""
    out = []
    root = Path(log_dir)
    if not root.is_dir():
        return out
    for bag in root.glob(f'{FILE_PREFIX}*'):
        if not bag.is_dir() or (current_bag is not None and bag.resolve() == Path(current_bag).resolve()):
            continue
        info = load_bag_metadata(bag)
        contacts = bag_contacts(info) if info else {}
        times = bag_file_times(info or {})
        for f in bag.glob('*.mcap'):
            try:
                st = f.stat()
            except OSError:
                continue
            start, duration = times.get(f.name) or (0, 0)
            contact, touchdowns = contacts.get(f.name, (None, None))
            out.append(LogPart(f, st.st_size, start or st.st_mtime_ns, contact, deletable=info is not None,
                               duration_ns=duration, touchdowns=touchdowns))
    return out


def what_it_held(part: LogPart) -> str:
    """'3 touchdowns', 'touchdowns' (count not known) or 'a killed recording whose touchdowns are not known'."""
    if part.contact is None:
        return 'a killed recording whose touchdowns are not known'
    n = part.touchdowns
    return 'touchdowns' if n is None else f'{n} touchdown' + ('s' if n != 1 else '')


def enforce_log_budget(log_dir: str | os.PathLike, max_bytes: int, current_bag: Path | None = None,
                       current_parts: list[LogPart] = (), open_bytes: int = 0,
                       log: Callable[[str, str], None] | None = None,
                       on_delete: Callable[[LogPart], None] | None = None) -> tuple[list[Path], int]:
    """Keep the recordings in log_dir within ``max_bytes``: while over it, delete the oldest closed part (by start
    time, across the bags of log_dir and the closed parts of the bag being recorded, ``current_parts``) that holds
    no touchdown; when none is left, the oldest closed part that holds one (or whose contents are not known: a
    killed part), logged as a warning (``log(message, level)``). Never deleted: the part being written (counted as
    ``open_bytes``) and the parts of a bag without metadata.yaml (killed and not recovered yet, or being recorded
    by another node). ``on_delete(part)`` is called for every part deleted. Returns (parts deleted, bytes still
    over the budget)."""
    parts = log_parts(log_dir, current_bag) + list(current_parts)
    total = sum(p.size for p in parts) + int(open_bytes)
    deleted: list[Path] = []
    if total <= max_bytes:
        return deleted, 0

    def oldest(candidates):
        return sorted(candidates, key=lambda p: (p.start_ns, str(p.path)))

    idle = oldest(p for p in parts if p.deletable and p.contact is False)
    touchdown = oldest(p for p in parts if p.deletable and p.contact is not False)
    for part in idle + touchdown:
        if total <= max_bytes:
            break
        try:
            if part.live:
                part.path.unlink()
            else:
                remove_part_from_bag(part.path)
        except FileNotFoundError:
            pass
        except OSError as exc:
            if log is not None:
                log(f'recording budget: cannot delete {part.path}: {exc.strerror or exc}', 'error')
            continue
        total -= part.size
        deleted.append(part.path)
        if log is not None:
            if part.contact is False:
                log(f'recording budget: deleted {part.path} ({part.size} bytes, no touchdown)', 'info')
            else:
                log(f'recording budget: deleted {part.path} ({part.size} bytes), which held {what_it_held(part)}: '
                    f'no part without a touchdown was left and log_dir was {total + part.size - max_bytes} bytes '
                    f'over max_log_bytes {max_bytes}; the touchdown events stay in the life log', 'warn')
        if on_delete is not None:
            on_delete(part)
    return deleted, max(total - max_bytes, 0)


def budget_problem(limit: int, touchdown_parts_deleted: int, last_deleted: Path | None, over_bytes: int) -> str | None:
    """The budget's problem for /diagnostics: parts holding touchdowns deleted in this run (the last of them), and
    log_dir still ``over_bytes`` over ``limit`` in what is never deleted; None if neither."""
    words = []
    if touchdown_parts_deleted:
        n = touchdown_parts_deleted
        words.append(f'recording budget: {n} recorded part{"s" if n != 1 else ""} holding touchdowns deleted to '
                     f'keep log_dir within max_log_bytes {limit} (last {last_deleted}); their events stay in the '
                     f'life log')
    if over_bytes:
        words.append(f'recording budget: log_dir is {over_bytes} bytes over max_log_bytes {limit} in the part being '
                     f'written or bags without metadata.yaml (kept)')
    return '; '.join(words) or None

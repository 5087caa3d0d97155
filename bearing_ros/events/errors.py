"""Errors of the life log; sqlite3's errors are translated at the boundary (``raise LifeLogError(...) from None``)."""
from __future__ import annotations


class LifeLogError(Exception):
    """The life log cannot be opened, is not a bearing events database, or a write was refused."""


class LifeLogBusy(LifeLogError):
    """A write found the database locked by another connection (SQLite BUSY / LOCKED) for longer than the log's
    ``busy_timeout_s``: nothing was written; the same write may succeed later."""

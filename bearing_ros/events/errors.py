"""Errors of the life log; sqlite3's errors are translated at the boundary (``raise LifeLogError(...) from None``)."""
from __future__ import annotations


class LifeLogError(Exception):
    """The life log cannot be opened, is not a bearing events database, or a write was refused."""

"""Touchdown events of the auxiliary bearing and its life log (no ROS).

:class:`~bearing_ros.events.log.LifeLog` is the SQLite database of finished touchdowns
(``<log_dir>/bearing_events.sqlite``); the record, :class:`~bearing_ros.monitor.touchdown.TouchdownEvent`, and
:func:`~bearing_ros.monitor.touchdown.finish_event` (the damage rule and the life totals) live in the monitor, which
the offline replay uses too, and are re-exported here. See docs/events.md.
"""
from bearing_ros.monitor.touchdown import FIELD_NAMES, Totals, TouchdownEvent, finish_event, format_value

from .errors import LifeLogBusy, LifeLogError
from .journal import EventJournal
from .log import DEFAULT_FILENAME, SCHEMA_VERSION, Life, LifeLog, default_path

__all__ = ['DEFAULT_FILENAME', 'EventJournal', 'FIELD_NAMES', 'SCHEMA_VERSION', 'Life', 'LifeLog', 'LifeLogBusy',
           'LifeLogError', 'Totals',
           'TouchdownEvent', 'default_path', 'finish_event', 'format_value']

"""Touchdown events of the auxiliary bearing and its life log (no ROS).

:class:`~bearing_ros.events.record.TouchdownEvent` is one finished touchdown; :class:`~bearing_ros.events.log.LifeLog`
the SQLite database holding them (``<log_dir>/bearing_events.sqlite``); :func:`~bearing_ros.events.log.finish_event`
turns what the detector measured into the event, applying the damage rule of :mod:`bearing_ros.monitor.damage` and
the life totals. See docs/events.md.
"""
from .errors import LifeLogError
from .log import (DEFAULT_FILENAME, SCHEMA_VERSION, Life, LifeLog, Totals, default_path, finish_event)
from .record import FIELD_NAMES, TouchdownEvent, format_value

__all__ = ['DEFAULT_FILENAME', 'FIELD_NAMES', 'SCHEMA_VERSION', 'Life', 'LifeLog', 'LifeLogError', 'Totals',
           'TouchdownEvent', 'default_path', 'finish_event', 'format_value']

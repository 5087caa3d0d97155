"""The bearing monitor without ROS: settings, the event loop (input gate, whirl rule, prediction, publish slots,
timers, model stepping) and the diagnostics it reports. ``bearing_node`` and the offline replay both drive it."""
from .diagnostics import (LEVEL_NAMES, diagnostic_message, diagnostic_values, fault_codes, fault_text, finite, fmt,
                          status_name)
from .loop import DIAGNOSTICS, ERROR, FAULT_CODES, OK, PUBLISH, THERMAL, TOUCHDOWN, WARN
from .monitor import Events, Monitor, Replay
from .settings import NODE_PARAMETERS, NodeSettings, bearing_overrides

__all__ = ['DIAGNOSTICS', 'ERROR', 'FAULT_CODES', 'LEVEL_NAMES', 'NODE_PARAMETERS', 'OK', 'PUBLISH', 'THERMAL',
           'TOUCHDOWN', 'WARN', 'Events', 'Monitor', 'NodeSettings', 'Replay', 'bearing_overrides',
           'diagnostic_message', 'diagnostic_values', 'fault_codes', 'fault_text', 'finite', 'fmt', 'status_name']

"""The bearing monitor without ROS: settings, the event loop (input gate, whirl rule, prediction, publish slots,
timers, model stepping) and the diagnostics it reports. ``bearing_node`` and the offline replay both drive it."""
from .diagnostics import (LEVEL_NAMES, diagnostic_message, diagnostic_values, fault_codes, fault_text, finite, fmt,
                          status_name)
from .loop import (CLOCK_RESTARTED, DIAGNOSTICS, ERROR, FAULT_CODES, NEW_RUN, OK, PUBLISH, ROS_CLOCK, STEADY_CLOCK,
                   THERMAL, TOUCHDOWN, WARN)
from .monitor import Events, Monitor, Replay
from .settings import NODE_PARAMETERS, NodeSettings, bearing_overrides

__all__ = ['CLOCK_RESTARTED', 'DIAGNOSTICS', 'ERROR', 'FAULT_CODES', 'LEVEL_NAMES', 'NEW_RUN', 'NODE_PARAMETERS', 'OK',
           'PUBLISH', 'ROS_CLOCK', 'STEADY_CLOCK', 'THERMAL', 'TOUCHDOWN', 'WARN', 'Events', 'Monitor', 'NodeSettings',
           'Replay', 'bearing_overrides',
           'diagnostic_message', 'diagnostic_values', 'fault_codes', 'fault_text', 'finite', 'fmt', 'status_name']

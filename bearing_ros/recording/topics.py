"""The topics of bearing_node (relative to its namespace), as the recorder and the replay see them."""
from __future__ import annotations

CONTACT_FORCE = 'rotor/contact_force'
ROTOR_SPEED = 'rotor/speed'
#: the rotor centre in the bearing plane relative to the bearing centre, m (geometry_msgs/PointStamped; the
#: node's input with contact_source = position)
ROTOR_POSITION = 'rotor/position'
STATE = 'bearing/state'
RACE_SPEED = 'bearing/race_speed'
HEAT_RATE = 'bearing/heat_rate'
CONTACT_HEAT_RATE = 'bearing/contact_heat_rate'
WHIRL_RISK = 'bearing/whirl_risk'
TEMPERATURE_JOURNAL = 'bearing/temperature/journal'
TEMPERATURE_INNER_RACE = 'bearing/temperature/inner_race'
TEMPERATURE_BALLS = 'bearing/temperature/balls'
TEMPERATURE_OUTER_RACE = 'bearing/temperature/outer_race'
INTERNAL_CLEARANCE = 'bearing/internal_clearance'
WHIRL_DETECTED = 'bearing/whirl_detected'
TOUCHDOWN_EVENTS = 'bearing/touchdown_events'
MODEL_VALID = 'bearing/model_valid'
DIAGNOSTICS = '/diagnostics'

WRENCH_STAMPED = 'geometry_msgs/msg/WrenchStamped'
POINT_STAMPED = 'geometry_msgs/msg/PointStamped'
FLOAT64 = 'std_msgs/msg/Float64'
BOOL = 'std_msgs/msg/Bool'
JOINT_STATE = 'sensor_msgs/msg/JointState'
TEMPERATURE = 'sensor_msgs/msg/Temperature'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
DIAGNOSTIC_STATUS = 'diagnostic_msgs/msg/DiagnosticStatus'
CLOCK = 'rosgraph_msgs/msg/Clock'

INPUTS = {CONTACT_FORCE: WRENCH_STAMPED, ROTOR_SPEED: FLOAT64}
#: the inputs a bearing may have in a recording: the contact force or the rotor position (geometry_msgs/PointStamped,
#: m, the node's position input), and the rotor speed
BEARING_INPUTS = {CONTACT_FORCE: WRENCH_STAMPED, ROTOR_POSITION: POINT_STAMPED, ROTOR_SPEED: FLOAT64}
#: the temperature topics (sensor_msgs/Temperature, degrees Celsius as the message defines) in the order of the
#: thermal network's bodies
TEMPERATURES = (TEMPERATURE_JOURNAL, TEMPERATURE_INNER_RACE, TEMPERATURE_BALLS, TEMPERATURE_OUTER_RACE)
#: published at most at publish_rate: the thermal network and the measured whirl
THERMAL_OUTPUTS = {**{t: TEMPERATURE for t in TEMPERATURES}, INTERNAL_CLEARANCE: FLOAT64, WHIRL_DETECTED: BOOL}
OUTPUTS = {STATE: JOINT_STATE, RACE_SPEED: FLOAT64, HEAT_RATE: FLOAT64, CONTACT_HEAT_RATE: FLOAT64,
           WHIRL_RISK: BOOL, **THERMAL_OUTPUTS, TOUCHDOWN_EVENTS: DIAGNOSTIC_STATUS, MODEL_VALID: BOOL}
ALL = {**INPUTS, **OUTPUTS, DIAGNOSTICS: DIAGNOSTIC_ARRAY}
JOINT_NAMES = ('inner_race', 'cage')


def resolve(namespace: str, topic: str) -> str:
    """'/ns/rotor/speed' for a relative topic, the topic itself when absolute."""
    if topic.startswith('/'):
        return topic
    ns = namespace.rstrip('/')
    return f'{ns}/{topic}' if ns else f'/{topic}'


def namespace_dir(namespace: str) -> str:
    """The folder of a namespace's results below an output directory: ``drive_end`` for '/drive_end',
    ``machine/drive_end`` for '/machine/drive_end', ``__root`` for '/' (a ROS name never holds '__')."""
    return namespace.strip('/') or '__root'


def namespace_of(resolved: str, relative: str) -> str:
    """The namespace under which ``relative`` resolved to ``resolved`` ('/' for the root)."""
    suffix = '/' + relative.strip('/')
    if resolved == suffix:
        return '/'
    if resolved.endswith(suffix):
        return resolved[:-len(suffix)] or '/'
    return '/'

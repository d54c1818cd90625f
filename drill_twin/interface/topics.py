"""The twin's topics, each declared once: name, message type, units, QoS, what it carries.

Names are relative (a namespace such as ``/drill`` and remaps apply), except ``/clock`` and
``/diagnostics``. Units are SI (REP 103); header stamps are simulated time. The state topics
derive from the signal table (`drill_twin.model.signals`): ``joint_states`` packs the signals
that name a joint, and each signal that names a topic gets a std_msgs/Float64 convenience topic
(unstamped: every quantity on them also travels stamped, in ``joint_states`` or ``bit/wrench``,
except ``d`` and ``W0``). The README's topic table is written from `TOPICS` (a test checks it).
"""
from __future__ import annotations

from dataclasses import dataclass

from drill_twin.interface import qos as Q
from drill_twin.model.signals import JOINT_NAMES, JOINTS, SCALAR_TOPICS, UNITS, signal

__all__ = ['Topic', 'NAMESPACE', 'JOINT_STATES', 'WRENCH', 'REGIME', 'PARAMS', 'CLOCK',
           'DIAGNOSTICS',
           'SPEED_COMMAND', 'WEIGHT_COMMAND', 'REGIME_STICK', 'REGIME_BACKWARD', 'REGIME_BOUNCE',
           'METRICS_TOPICS', 'STATE_TOPICS', 'TOPICS', 'COMMAND_TOPICS']

NAMESPACE = '/drill'   # the namespace the live twin and batch bags use by default
JOINT_STATES = 'joint_states'
WRENCH = 'bit/wrench'
REGIME = 'bit/regime'
PARAMS = 'params'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
SPEED_COMMAND = 'top_drive/command'
WEIGHT_COMMAND = 'bit/weight_command'
REGIME_STICK, REGIME_BACKWARD, REGIME_BOUNCE = 1, 2, 4   # bits of bit/regime (std_msgs/UInt8)


@dataclass(frozen=True)
class Topic:
    """One topic: its message type, units, offered QoS, a line of description and its rate."""

    type_name: str
    units: str
    qos: object
    description: str
    rate: str = 'every state (`publish_rate`, 100 Hz of simulated time)'


def _joint_units() -> str:
    parts = []
    for joint in JOINT_NAMES:
        units = [UNITS[JOINTS[(joint, f)]] for f in ('position', 'velocity', 'effort')
                 if (joint, f) in JOINTS]
        parts.append(f'{joint}: {", ".join(units)}')
    return '; '.join(parts)


#: windowed stick-slip metrics: topic -> (`WindowMetrics` field, units).
METRICS_TOPICS = {
    'bit/severity': ('severity', '-'),
    'bit/stick_fraction': ('stick_fraction', '-'),
    'bit/backward_fraction': ('backward_fraction', '-'),
    'bit/bounce_fraction': ('bounce_fraction', '-'),
    'bit/angular_speed_mean': ('omega_mean', 'rad/s'),
    'bit/rop_mean': ('rop_mean', 'm/s'),
}

_FLOAT64 = 'std_msgs/msg/Float64'
#: topics published once per state (publish_rate).
STATE_TOPICS: dict[str, Topic] = {
    JOINT_STATES: Topic('sensor_msgs/msg/JointState', _joint_units(), Q.OUTPUT_QOS,
                        'position, velocity, effort of ' + ', '.join(JOINT_NAMES)),
    WRENCH: Topic('geometry_msgs/msg/WrenchStamped', 'N, N m', Q.OUTPUT_QOS,
                  'force.z = W, torque.z = T on the bit (frame bit)'),
    **{topic: Topic(_FLOAT64, UNITS[name], Q.OUTPUT_QOS, signal(name).description)
       for topic, name in SCALAR_TOPICS.items()},
    REGIME: Topic('std_msgs/msg/UInt8', '-', Q.OUTPUT_QOS,
                  'bit flags: 1 stick, 2 backward, 4 bounce'),
}
#: everything the simulator publishes.
TOPICS: dict[str, Topic] = {
    **STATE_TOPICS,
    **{topic: Topic(_FLOAT64, unit, Q.OUTPUT_QOS,
                    f'{field} over the last `severity_window` of simulated time',
                    'every `metrics_period` once the window is full')
       for topic, (field, unit) in METRICS_TOPICS.items()},
    PARAMS: Topic('std_msgs/msg/String', 'SI', Q.PARAMS_QOS,
                  'the running parameters as YAML (`config/paper.yaml` keys), latched',
                  'at start and after every reset'),
    CLOCK: Topic('rosgraph_msgs/msg/Clock', 's', Q.CLOCK_QOS, 'simulated time',
                 'every publish tick'),
    DIAGNOSTICS: Topic('diagnostic_msgs/msg/DiagnosticArray', '-', Q.DIAGNOSTICS_QOS,
                       'status `<node>: stepping`: achieved real-time factor, overruns, jitter, '
                       'CPU, memory, rejected commands', '`stats_period` (1 s wall)'),
}
#: what the simulator subscribes to.
COMMAND_TOPICS: dict[str, Topic] = {
    SPEED_COMMAND: Topic('geometry_msgs/msg/TwistStamped', 'rad/s', Q.COMMAND_QOS,
                         'twist.angular.z = top-drive speed set-point', 'the controller'),
    WEIGHT_COMMAND: Topic(_FLOAT64, 'N', Q.COMMAND_QOS, 'weight-on-bit set-point',
                          'the controller'),
}

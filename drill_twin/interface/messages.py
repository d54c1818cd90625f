"""Pure message builders of the twin (no node, no publisher) and their inverses.

The simulator node publishes what these build and the batch bag writer writes it, so a live run
and a batch run give the same messages from one code path. The JointState packing and unpacking
both come from the signal table (`drill_twin.model.signals.JOINTS`).
"""
from __future__ import annotations

import math
from typing import Any, Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String, UInt8
import yaml

from drill_twin.analysis.regimes import regime_flags
from drill_twin.interface import topics as T
from drill_twin.model.signals import COLUMNS, JOINT_NAMES, JOINTS, SCALAR_TOPICS

__all__ = ['MESSAGE_CLASSES', 'PUBLICATIONS', 'stamp_of', 'seconds_of', 'regime_code',
           'state_messages', 'joint_values', 'metrics_messages', 'params_message',
           'speed_command_msg', 'weight_command_msg', 'diagnostics_msg', 'clock_msg']

_FIELDS = ('position', 'velocity', 'effort')
MESSAGE_CLASSES = {'sensor_msgs/msg/JointState': JointState,
                   'geometry_msgs/msg/WrenchStamped': WrenchStamped,
                   'geometry_msgs/msg/TwistStamped': TwistStamped,
                   'std_msgs/msg/Float64': Float64, 'std_msgs/msg/UInt8': UInt8,
                   'std_msgs/msg/String': String, 'rosgraph_msgs/msg/Clock': Clock}
#: topic -> (message class, offered QoS) of what the simulator publishes from its states (all of
#: `topics.TOPICS` but /diagnostics, which the node publishes about itself).
PUBLICATIONS = {name: (MESSAGE_CLASSES[topic.type_name], topic.qos)
                for name, topic in T.TOPICS.items() if name != T.DIAGNOSTICS}


def stamp_of(t: float) -> Time:
    """builtin_interfaces/Time of simulated time `t` [s] (rounded to the nanosecond)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds_of(stamp: Time) -> float:
    """Seconds [s] of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def clock_msg(t: float) -> Clock:
    """/clock at simulated time `t` [s]."""
    return Clock(clock=stamp_of(t))


def regime_code(state, params) -> int:
    """Return the bit/regime value of a `BitState`: stick 1 | backward 2 | bounce 4.

    The thresholds are those of `params`, the definitions `drill_twin.analysis.regimes`.
    """
    stick, backward, bounce = regime_flags(state.omega, state.W, state.W0,
                                           omega_stick=params.omega_stick,
                                           bounce_W=params.bounce_W)
    return ((T.REGIME_STICK if stick else 0) | (T.REGIME_BACKWARD if backward else 0)
            | (T.REGIME_BOUNCE if bounce else 0))


def state_messages(state, params) -> list[tuple[str, Any]]:
    """Build the messages of one `BitState`: (relative topic, message) per `STATE_TOPICS`.

    Header stamps are the state's simulated time (`stamp_of`); /clock is not among them. The
    regime thresholds come from `params`.

    Raises
    ------
    ValueError
        A field of `state` is not finite (no message of this state is built).
    """
    values = {name: getattr(state, name) for name in COLUMNS}
    if not all(math.isfinite(x) for x in values.values()):
        raise ValueError(f'non-finite state at t = {state.t}: not published')
    stamp = stamp_of(state.t)
    joint = JointState(name=list(JOINT_NAMES),
                       **{f: [values[JOINTS[(j, f)]] for j in JOINT_NAMES] for f in _FIELDS})
    joint.header.stamp = stamp
    wrench = WrenchStamped()
    wrench.header.stamp = stamp
    wrench.header.frame_id = 'bit'
    wrench.wrench.force.z = state.W
    wrench.wrench.torque.z = state.T
    return ([(T.JOINT_STATES, joint), (T.WRENCH, wrench)]
            + [(topic, Float64(data=values[name])) for topic, name in SCALAR_TOPICS.items()]
            + [(T.REGIME, UInt8(data=regime_code(state, params)))])


def joint_values(msg) -> dict[str, float]:
    """Unpack a ``joint_states`` message into signal name -> value (the inverse of the packing).

    Joints are found by name, so a message with other joints or another order still unpacks.
    """
    index = {name: i for i, name in enumerate(msg.name)}
    out = {}
    for (joint, f), name in JOINTS.items():
        seq = getattr(msg, f)
        if joint in index and index[joint] < len(seq):
            out[name] = float(seq[index[joint]])
    return out


def metrics_messages(metrics) -> list[tuple[str, Float64]]:
    """Build the messages of one `WindowMetrics`: (relative topic, Float64) per topic."""
    return [(topic, Float64(data=getattr(metrics, field)))
            for topic, (field, _) in T.METRICS_TOPICS.items()]


def params_message(params) -> String:
    """Build the ``params`` message of a `Params`: ``as_dict()`` as YAML (in field order)."""
    return String(data=yaml.safe_dump(params.as_dict(), sort_keys=False))


def speed_command_msg(speed: float, t: float, frame: str = 'top_drive') -> TwistStamped:
    """Build a top_drive/command: angular.z = top-drive speed [rad/s], stamped at `t` [s]."""
    msg = TwistStamped()
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = frame
    msg.twist.angular.z = float(speed)
    return msg


def weight_command_msg(W0: float) -> Float64:
    """Build a bit/weight_command: weight-on-bit set-point [N]."""
    return Float64(data=float(W0))


def diagnostics_msg(name: str, hardware_id: str, level: int, message: str,
                    values: dict[str, object], stamp: Optional[Time] = None) -> DiagnosticArray:
    """One DiagnosticStatus in a DiagnosticArray (values formatted as strings; NaN as 'n/a')."""
    status = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                              hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=_fmt(v)) for k, v in values.items()])
    arr = DiagnosticArray(status=[status])
    if stamp is not None:
        arr.header.stamp = stamp
    return arr


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else 'n/a'
    return str(value)

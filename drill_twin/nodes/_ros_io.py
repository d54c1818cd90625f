"""The twin's ROS interface in one place: topic names, QoS, and message conversion.

Names are relative (a namespace such as ``/drill`` and remaps apply), except ``/clock`` and
``/diagnostics``. Units are SI (REP 103). Header stamps are simulated time. The README's topic
table is written from this module.
"""
from __future__ import annotations

import math
from typing import Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped, WrenchStamped
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile,
                       QoSReliabilityPolicy)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, UInt8

__all__ = ['OUTPUT_QOS', 'COMMAND_QOS', 'MONITOR_QOS', 'CLOCK_QOS', 'JOINT_NAMES', 'SCALAR_TOPICS',
           'REGIME_STICK', 'REGIME_BACKWARD', 'REGIME_BOUNCE', 'TOPICS', 'StatePublisher',
           'stamp_of', 'seconds_of', 'regime_flags', 'speed_command_msg', 'weight_command_msg',
           'diagnostics_msg', 'spin_node']

# QoS (ros2-mcap.md section 6.3): outputs serve reliable and best-effort subscribers.
OUTPUT_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10,
                        reliability=QoSReliabilityPolicy.RELIABLE,
                        durability=QoSDurabilityPolicy.VOLATILE)
COMMAND_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10,
                         reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.VOLATILE)
# For in-process observers that must not lose samples when their executor falls behind for a
# while (the launcher, the benchmark, tests): a deep reader queue, compatible with OUTPUT_QOS.
MONITOR_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.VOLATILE)
CLOCK_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1,
                       reliability=QoSReliabilityPolicy.BEST_EFFORT)

JOINT_STATES = 'joint_states'
WRENCH = 'bit/wrench'
REGIME = 'bit/regime'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
SPEED_COMMAND = 'top_drive/command'
WEIGHT_COMMAND = 'bit/weight_command'
# JointState: top-drive angle/speed/surface torque; bit angle/speed/torque on bit; the bit's
# axial (prismatic) joint: position U [m], velocity v = ROP [m/s], effort W = weight on bit [N].
JOINT_NAMES = ['top_drive', 'bit', 'bit_axial']
# std_msgs/Float64 per scalar, for plotting: topic -> BitState field.
SCALAR_TOPICS = {
    'bit/angular_speed': 'omega',      # [rad/s]
    'bit/torque': 'T',                 # [N m]
    'bit/depth_of_cut': 'd',           # [m] per blade
    'bit/weight': 'W',                 # [N]
    'bit/rop': 'v',                    # [m/s]
    'bit/position': 'U',               # [m], positive into the rock
    'top_drive/speed': 'theta_dot',    # [rad/s]
    'top_drive/angle': 'theta',        # [rad]
    'top_drive/torque': 'surface_torque',  # [N m]
}
REGIME_STICK, REGIME_BACKWARD, REGIME_BOUNCE = 1, 2, 4   # bits of bit/regime (std_msgs/UInt8)

#: topic -> (type, units) of everything the simulator publishes (for docs and tests).
TOPICS = {
    JOINT_STATES: ('sensor_msgs/msg/JointState', 'rad, rad/s, N m; bit_axial m, m/s, N'),
    WRENCH: ('geometry_msgs/msg/WrenchStamped', 'N, N m'),
    **{name: ('std_msgs/msg/Float64', unit) for name, unit in (
        ('bit/angular_speed', 'rad/s'), ('bit/torque', 'N m'), ('bit/depth_of_cut', 'm'),
        ('bit/weight', 'N'), ('bit/rop', 'm/s'), ('bit/position', 'm'),
        ('top_drive/speed', 'rad/s'), ('top_drive/angle', 'rad'), ('top_drive/torque', 'N m'))},
    REGIME: ('std_msgs/msg/UInt8', 'bit flags: 1 stick, 2 backward, 4 bounce'),
    CLOCK: ('rosgraph_msgs/msg/Clock', 's'),
}


def stamp_of(t: float) -> Time:
    """builtin_interfaces/Time of simulated time `t` [s] (rounded to the nanosecond)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds_of(stamp: Time) -> float:
    """Seconds [s] of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def regime_flags(state) -> int:
    """The bit/regime value of a `BitState`: stick 1 | backward 2 | bounce 4."""
    return ((REGIME_STICK if state.stick else 0) | (REGIME_BACKWARD if state.backward else 0)
            | (REGIME_BOUNCE if state.bounce else 0))


class StatePublisher:
    """All the simulator's state topics and /clock, with their messages allocated once.

    Parameters
    ----------
    node : rclpy.node.Node
        The simulator node (publishers are created on it).
    """

    def __init__(self, node: Node) -> None:
        self._clock_pub = node.create_publisher(Clock, CLOCK, CLOCK_QOS)
        self._joint_pub = node.create_publisher(JointState, JOINT_STATES, OUTPUT_QOS)
        self._wrench_pub = node.create_publisher(WrenchStamped, WRENCH, OUTPUT_QOS)
        self._regime_pub = node.create_publisher(UInt8, REGIME, OUTPUT_QOS)
        self._scalars = [(node.create_publisher(Float64, topic, OUTPUT_QOS), field)
                         for topic, field in SCALAR_TOPICS.items()]
        self._clock, self._joint, self._wrench = Clock(), JointState(), WrenchStamped()
        self._joint.name = list(JOINT_NAMES)
        self._wrench.header.frame_id = 'bit'
        self._float, self._regime = Float64(), UInt8()

    def publish_clock(self, t: float) -> None:
        """Publish /clock at simulated time `t` [s]."""
        self._clock.clock = stamp_of(t)
        self._clock_pub.publish(self._clock)

    def publish(self, state) -> None:
        """Publish /clock and every state topic of one `BitState` (all finite, checked here).

        Raises
        ------
        ValueError
            A field of `state` is not finite (nothing of this state is published).
        """
        values = (state.t, state.omega, state.T, state.d, state.W, state.v, state.U, state.phi,
                  state.theta, state.theta_dot, state.surface_torque)
        if not all(math.isfinite(x) for x in values):
            raise ValueError(f'non-finite state at t = {state.t}: not published')
        stamp = stamp_of(state.t)
        self._clock.clock = stamp
        self._clock_pub.publish(self._clock)
        j = self._joint
        j.header.stamp = stamp
        j.position = [state.theta, state.phi, state.U]
        j.velocity = [state.theta_dot, state.omega, state.v]
        j.effort = [state.surface_torque, state.T, state.W]
        self._joint_pub.publish(j)
        w = self._wrench
        w.header.stamp = stamp
        w.wrench.force.z = state.W
        w.wrench.torque.z = state.T
        self._wrench_pub.publish(w)
        f = self._float
        for pub, field in self._scalars:
            f.data = getattr(state, field)
            pub.publish(f)
        self._regime.data = regime_flags(state)
        self._regime_pub.publish(self._regime)


def speed_command_msg(speed: float, t: float, frame: str = 'top_drive') -> TwistStamped:
    """A top_drive/command: angular.z = top-drive speed [rad/s], stamped at `t` [s]."""
    msg = TwistStamped()
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = frame
    msg.twist.angular.z = float(speed)
    return msg


def weight_command_msg(W0: float) -> Float64:
    """A bit/weight_command: weight-on-bit setpoint [N]."""
    return Float64(data=float(W0))


def diagnostics_msg(name: str, hardware_id: str, level: int, message: str,
                    values: dict[str, object], stamp: Optional[Time] = None) -> DiagnosticArray:
    """One DiagnosticStatus in a DiagnosticArray (values formatted as strings)."""
    status = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                              hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=_fmt(v)) for k, v in values.items()])
    arr = DiagnosticArray(status=[status])
    if stamp is not None:
        arr.header.stamp = stamp
    return arr


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def spin_node(node: Node) -> None:
    """Spin `node` until SIGINT or SIGTERM (rclpy's handlers shut the context down).

    A take that races the shutdown fails inside the executor (RuntimeError from the bindings);
    once the context is down that is the end of the run, not an error.
    """
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if node.context.ok():
            raise

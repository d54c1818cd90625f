"""The twin's ROS interface in one place: topic names, QoS, and message conversion.

Names are relative (a namespace such as ``/drill`` and remaps apply), except ``/clock`` and
``/diagnostics``. Units are SI (REP 103). Header stamps are simulated time. The README's topic
table is written from this module (`TOPICS`).

The messages of a state, of the windowed metrics and of the parameters are built by pure
functions (`state_messages`, `metrics_messages`, `params_message`: no node, no publisher), which
the simulator node publishes (`StatePublisher`) and `drill_twin.bag.batch` writes into a bag, so
a live run and a batch run give the same bytes from one code path.

Per published state (``publish_rate``, RELIABLE KEEP_LAST 10): ``joint_states``, ``bit/wrench``,
the Float64 scalars of `SCALAR_TOPICS` and ``bit/regime``.

Stick-slip over a sliding window (`MetricsWindow`; std_msgs/Float64, RELIABLE KEEP_LAST 10): every
``metrics_period`` seconds of simulated time (sim node parameter, default 1 s), over the published
states of the last ``severity_window`` seconds (`Params` field, default 20 s; the window
[t - severity_window, t] as in `drill_twin.analysis.metrics.sliding_severity`):

- ``bit/severity`` [-]: SSI = (max - min) / (2 mean) of the bit speed
  (`drill_twin.analysis.metrics.severity`);
- ``bit/stick_fraction``, ``bit/backward_fraction``, ``bit/bounce_fraction`` [-]: fractions of
  the window's states in each regime (their flags, `drill_twin.model.simulator.regime_flags`,
  the same as on ``bit/regime``);
- ``bit/angular_speed_mean`` [rad/s], ``bit/rop_mean`` [m/s]: window means of omega and v.

The six are published together, after the state of the same tick, only once the window is full
(from t = severity_window + one metrics period after a start or reset) and only when every value
is finite (SSI is undefined for a mean speed <= 0: that period publishes nothing).

``params`` (std_msgs/String, RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1: latched): the running
simulator's `Params.as_dict()` as YAML, published at start-up and again after every reset.
"""
from __future__ import annotations

import collections
import math
import signal
import sys
import threading
from dataclasses import dataclass
from typing import Any, Callable, Optional

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TwistStamped, WrenchStamped
import numpy as np
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile,
                       QoSReliabilityPolicy)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String, UInt8
import yaml

from drill_twin.errors import ConfigError

__all__ = ['OUTPUT_QOS', 'COMMAND_QOS', 'MONITOR_QOS', 'CLOCK_QOS', 'PARAMS_QOS', 'JOINT_NAMES',
           'SCALAR_TOPICS', 'METRICS_TOPICS', 'PARAMS', 'REGIME_STICK', 'REGIME_BACKWARD',
           'REGIME_BOUNCE', 'STATE_TOPICS', 'TOPICS', 'PUBLICATIONS', 'StatePublisher',
           'WindowMetrics', 'MetricsWindow', 'state_messages', 'metrics_messages',
           'params_message', 'stamp_of', 'seconds_of', 'regime_code', 'speed_command_msg',
           'weight_command_msg', 'diagnostics_msg', 'spin_node', 'run_node',
           'signal_stop_event']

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
# Static configuration, latched: a late subscriber asking for TRANSIENT_LOCAL gets the last one.
PARAMS_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1,
                        reliability=QoSReliabilityPolicy.RELIABLE,
                        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)

JOINT_STATES = 'joint_states'
WRENCH = 'bit/wrench'
REGIME = 'bit/regime'
PARAMS = 'params'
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

# std_msgs/Float64 per windowed metric: topic -> (WindowMetrics field, units).
METRICS_TOPICS = {
    'bit/severity': ('severity', '-'),
    'bit/stick_fraction': ('stick_fraction', '-'),
    'bit/backward_fraction': ('backward_fraction', '-'),
    'bit/bounce_fraction': ('bounce_fraction', '-'),
    'bit/angular_speed_mean': ('omega_mean', 'rad/s'),
    'bit/rop_mean': ('rop_mean', 'm/s'),
}

#: topic -> (type, units) of the topics published once per state (publish_rate).
STATE_TOPICS = {
    JOINT_STATES: ('sensor_msgs/msg/JointState', 'rad, rad/s, N m; bit_axial m, m/s, N'),
    WRENCH: ('geometry_msgs/msg/WrenchStamped', 'N, N m'),
    **{name: ('std_msgs/msg/Float64', unit) for name, unit in (
        ('bit/angular_speed', 'rad/s'), ('bit/torque', 'N m'), ('bit/depth_of_cut', 'm'),
        ('bit/weight', 'N'), ('bit/rop', 'm/s'), ('bit/position', 'm'),
        ('top_drive/speed', 'rad/s'), ('top_drive/angle', 'rad'), ('top_drive/torque', 'N m'))},
    REGIME: ('std_msgs/msg/UInt8', 'bit flags: 1 stick, 2 backward, 4 bounce'),
}
#: topic -> (type, units) of everything the simulator publishes (for docs and tests).
TOPICS = {
    **STATE_TOPICS,
    **{name: ('std_msgs/msg/Float64', unit) for name, (_, unit) in METRICS_TOPICS.items()},
    PARAMS: ('std_msgs/msg/String', 'YAML of Params.as_dict(), SI'),
    CLOCK: ('rosgraph_msgs/msg/Clock', 's'),
}
_CLASSES = {'sensor_msgs/msg/JointState': JointState,
            'geometry_msgs/msg/WrenchStamped': WrenchStamped, 'std_msgs/msg/Float64': Float64,
            'std_msgs/msg/UInt8': UInt8, 'std_msgs/msg/String': String,
            'rosgraph_msgs/msg/Clock': Clock}
#: topic -> (message class, offered QoS) of everything the simulator publishes.
PUBLICATIONS = {topic: (_CLASSES[type_name], {CLOCK: CLOCK_QOS, PARAMS: PARAMS_QOS}.get(
    topic, OUTPUT_QOS)) for topic, (type_name, _) in TOPICS.items()}
_TIME_TOL = 1e-6   # [s] simulated-time tolerance of window edges and the metrics grid


def stamp_of(t: float) -> Time:
    """builtin_interfaces/Time of simulated time `t` [s] (rounded to the nanosecond)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds_of(stamp: Time) -> float:
    """Seconds [s] of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def regime_code(state) -> int:
    """Return the bit/regime value of a `BitState`: stick 1 | backward 2 | bounce 4."""
    return ((REGIME_STICK if state.stick else 0) | (REGIME_BACKWARD if state.backward else 0)
            | (REGIME_BOUNCE if state.bounce else 0))


def state_messages(state) -> list[tuple[str, Any]]:
    """Build the messages of one `BitState`: (relative topic, message) per `STATE_TOPICS`.

    Pure (no node, no publisher): the simulator node publishes them and the batch bag writer
    writes them. Header stamps are the state's simulated time (`stamp_of`); /clock is not among
    them.

    Raises
    ------
    ValueError
        A field of `state` is not finite (no message of this state is built).
    """
    values = (state.t, state.omega, state.T, state.d, state.W, state.v, state.U, state.phi,
              state.theta, state.theta_dot, state.surface_torque)
    if not all(math.isfinite(x) for x in values):
        raise ValueError(f'non-finite state at t = {state.t}: not published')
    stamp = stamp_of(state.t)
    joint = JointState(name=list(JOINT_NAMES),
                       position=[state.theta, state.phi, state.U],
                       velocity=[state.theta_dot, state.omega, state.v],
                       effort=[state.surface_torque, state.T, state.W])
    joint.header.stamp = stamp
    wrench = WrenchStamped()
    wrench.header.stamp = stamp
    wrench.header.frame_id = 'bit'
    wrench.wrench.force.z = state.W
    wrench.wrench.torque.z = state.T
    return ([(JOINT_STATES, joint), (WRENCH, wrench)]
            + [(topic, Float64(data=getattr(state, field)))
               for topic, field in SCALAR_TOPICS.items()]
            + [(REGIME, UInt8(data=regime_code(state)))])


@dataclass(frozen=True)
class WindowMetrics:
    """Stick-slip metrics over the window [t - window, t] of simulated time (SI, all finite).

    Attributes
    ----------
    t : float
        End of the window: the time of the newest state [s].
    window : float
        Time covered, newest minus oldest state [s].
    samples : int
        States in the window [-].
    severity : float
        SSI = (max - min) / (2 mean) of omega [-].
    stick_fraction, backward_fraction, bounce_fraction : float
        Fractions of the states with each regime flag [-].
    omega_mean : float
        Mean bit speed [rad/s].
    rop_mean : float
        Mean rate of penetration [m/s].
    """

    t: float
    window: float
    samples: int
    severity: float
    stick_fraction: float
    backward_fraction: float
    bounce_fraction: float
    omega_mean: float
    rop_mean: float


class MetricsWindow:
    """The states of the last `window` seconds, and their stick-slip metrics every `period`.

    `push` costs O(1) per state (a deque append, plus dropping what left the window); the metrics
    cost O(samples in the window) once per period. Time going backwards (a reset) empties the
    window. Not thread-safe: one thread pushes (the simulator's stepping thread).

    Parameters
    ----------
    window : float
        Window length [s] of simulated time (`Params.severity_window`); > 0.
    period : float
        Metrics period [s] of simulated time; due at the multiples of `period`; > 0.
    """

    def __init__(self, window: float, period: float = 1.0) -> None:
        # imported here, not at module level: the controller imports this module without scipy
        from drill_twin.analysis.metrics import severity
        self._severity = severity
        self.window, self.period = float(window), float(period)
        self._rows: collections.deque = collections.deque()
        self._next = -math.inf

    def clear(self) -> None:
        """Forget every state (the next one starts a new window)."""
        self._rows.clear()
        self._next = -math.inf

    def push(self, state) -> Optional[WindowMetrics]:
        """Add one `BitState`; return the window's metrics when they are due and defined.

        Returns None until the window is full (newest minus oldest state >= `window`), between
        the multiples of `period`, and when a metric is not finite (a mean speed <= 0).
        """
        rows, t = self._rows, state.t
        if rows and t <= rows[-1][0]:
            self.clear()
        rows.append((t, state.omega, state.v, state.stick, state.backward, state.bounce))
        while t - rows[0][0] > self.window + _TIME_TOL:
            rows.popleft()
        if t < self._next - _TIME_TOL:
            return None
        self._next = (math.floor((t + _TIME_TOL) / self.period) + 1) * self.period
        span = t - rows[0][0]
        if span < self.window - _TIME_TOL:
            return None
        table = np.array(rows, dtype=np.float64)
        omega = table[:, 1]
        stick, backward, bounce = table[:, 3:].mean(axis=0)
        out = WindowMetrics(t=t, window=span, samples=len(rows), severity=self._severity(omega),
                            stick_fraction=float(stick), backward_fraction=float(backward),
                            bounce_fraction=float(bounce), omega_mean=float(omega.mean()),
                            rop_mean=float(table[:, 2].mean()))
        if not all(math.isfinite(getattr(out, f)) for f, _ in METRICS_TOPICS.values()):
            return None
        return out


def metrics_messages(metrics: WindowMetrics) -> list[tuple[str, Float64]]:
    """Build the messages of one `WindowMetrics`: (relative topic, Float64) per topic."""
    return [(topic, Float64(data=getattr(metrics, field)))
            for topic, (field, _) in METRICS_TOPICS.items()]


def params_message(params) -> String:
    """Build the ``params`` message of a `Params`: ``as_dict()`` as YAML (in field order)."""
    return String(data=yaml.safe_dump(params.as_dict(), sort_keys=False))


class StatePublisher:
    """The simulator's publishers of `PUBLICATIONS`, fed by the pure message builders above.

    Parameters
    ----------
    node : rclpy.node.Node
        The simulator node (publishers are created on it).
    """

    def __init__(self, node: Node) -> None:
        self._pubs = {topic: node.create_publisher(cls, topic, qos)
                      for topic, (cls, qos) in PUBLICATIONS.items()}
        self._clock = Clock()

    def publish_clock(self, t: float) -> None:
        """Publish /clock at simulated time `t` [s]."""
        self._clock.clock = stamp_of(t)
        self._pubs[CLOCK].publish(self._clock)

    def publish(self, state) -> None:
        """Publish /clock and every state topic of one `BitState` (all finite, checked first).

        Raises
        ------
        ValueError
            A field of `state` is not finite (nothing of this state is published).
        """
        messages = state_messages(state)
        self.publish_clock(state.t)
        for topic, msg in messages:
            self._pubs[topic].publish(msg)

    def publish_metrics(self, metrics: WindowMetrics) -> None:
        """Publish the windowed stick-slip metrics."""
        for topic, msg in metrics_messages(metrics):
            self._pubs[topic].publish(msg)

    def publish_params(self, params) -> None:
        """Publish (latched) the parameters of the running simulator."""
        self._pubs[PARAMS].publish(params_message(params))


def speed_command_msg(speed: float, t: float, frame: str = 'top_drive') -> TwistStamped:
    """Build a top_drive/command: angular.z = top-drive speed [rad/s], stamped at `t` [s]."""
    msg = TwistStamped()
    msg.header.stamp = stamp_of(t)
    msg.header.frame_id = frame
    msg.twist.angular.z = float(speed)
    return msg


def weight_command_msg(W0: float) -> Float64:
    """Build a bit/weight_command: weight-on-bit setpoint [N]."""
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


def run_node(label: str, make_node: Callable[[], Node], args: Optional[list[str]] = None) -> None:
    """Run a node to the end: init rclpy, build it, spin until SIGINT or SIGTERM, tear down.

    A bad configuration (ConfigError, ParameterException) while building is one line on stderr
    and exit code 2; a normal end is exit code 0.
    """
    rclpy.init(args=args)
    try:
        node = make_node()
    except (ConfigError, ParameterException) as exc:
        print(f'{label}: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)
    try:
        spin_node(node)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def signal_stop_event() -> threading.Event:
    """Return an event that SIGINT and SIGTERM set (for nodes that finish work before exiting)."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop

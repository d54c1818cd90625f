"""Pure message builders of the twin (no node, no publisher) and their inverses.

The simulator node publishes what these build and the batch bag writer writes it, so a live run
and a batch run give the same messages from one code path. The JointState packing and unpacking
both come from the signal table (`drill_twin.model.signals.JOINTS`). The state along the string
(`profile_message`, its inverse `profile_values`) and the 3-D schematic (`StringMarkers`) are
built from `Simulator.profile()` (`sampled_profile`).
"""
from __future__ import annotations

import math
from array import array
from typing import Any, Optional

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Quaternion, TwistStamped, Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Float64, Int8, String, UInt8
from visualization_msgs.msg import Marker, MarkerArray
import yaml

from drill_twin.analysis.regimes import regime_flags
from drill_twin.interface import topics as T
from drill_twin.model.signals import COLUMNS, JOINT_NAMES, JOINTS, SCALAR_TOPICS

__all__ = ['MESSAGE_CLASSES', 'PUBLICATIONS', 'stamp_of', 'seconds_of', 'regime_code',
           'state_messages', 'joint_values', 'metrics_messages', 'params_message',
           'speed_command_msg', 'weight_command_msg', 'drive_measurement_msg',
           'drive_measurement_values', 'torque_command_msg', 'torque_command_values',
           'diagnostics_msg', 'writer_readers', 'readers_matched', 'clock_msg',
           'estimate_messages',
           'sampled_profile', 'profile_names', 'profile_message', 'profile_values',
           'stuck_message', 'stuck_values',
           'StringMarkers', 'z_rotation', 'speed_colour', 'STUCK_COLOUR']

_FIELDS = ('position', 'velocity', 'effort')
MESSAGE_CLASSES = {'sensor_msgs/msg/JointState': JointState,
                   'geometry_msgs/msg/WrenchStamped': WrenchStamped,
                   'geometry_msgs/msg/TwistStamped': TwistStamped,
                   'geometry_msgs/msg/Vector3Stamped': Vector3Stamped,
                   'visualization_msgs/msg/MarkerArray': MarkerArray,
                   'std_msgs/msg/Float64': Float64, 'std_msgs/msg/UInt8': UInt8,
                   'std_msgs/msg/Int8': Int8,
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
    wrench = _stamped(WrenchStamped, stamp, 'bit')
    wrench.wrench.force.z = state.W
    wrench.wrench.torque.z = state.T
    cut = _stamped(Vector3Stamped, stamp, 'bit')
    cut.vector.z = state.d
    setpoint = _stamped(WrenchStamped, stamp, 'bit')
    setpoint.wrench.force.z = state.W0
    return ([(T.JOINT_STATES, joint), (T.WRENCH, wrench), (T.DEPTH_OF_CUT, cut),
             (T.WEIGHT_SETPOINT, setpoint), (T.DRIVE_MEASUREMENT, _measurement(stamp, values))]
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
    """Build the messages of one `WindowMetrics`: (relative topic, Float64) per defined metric.

    An undefined metric (NaN: the severity of a window whose mean speed is <= 0) is not sent.
    """
    return [(topic, Float64(data=getattr(metrics, field)))
            for topic, (field, _) in T.METRICS_TOPICS.items()
            if math.isfinite(getattr(metrics, field))]


def params_message(params) -> String:
    """Build the ``params`` message of a `Params`: ``as_dict()`` as YAML (in field order)."""
    return String(data=yaml.safe_dump(params.as_dict(), sort_keys=False))


def _stamped(cls, stamp: Time, frame: str):
    """Return an empty message of stamped type `cls`, its header at `stamp` in `frame`."""
    msg = cls()
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    return msg


def speed_command_msg(speed: float, t: float, frame: str = 'top_drive') -> TwistStamped:
    """Build a top_drive/command: angular.z = top-drive speed [rad/s], stamped at `t` [s]."""
    msg = _stamped(TwistStamped, stamp_of(t), frame)
    msg.twist.angular.z = float(speed)
    return msg


def weight_command_msg(W0: float, t: float, frame: str = 'bit') -> WrenchStamped:
    """Build a bit/weight_command: force.z = weight-on-bit set-point W0 [N], stamped at `t` [s]."""
    msg = _stamped(WrenchStamped, stamp_of(t), frame)
    msg.wrench.force.z = float(W0)
    return msg


def _measurement(stamp: Time, v: dict[str, float]) -> JointState:
    msg = JointState(name=list(T.DRIVE_JOINTS), position=[v['theta']] * 2,
                     velocity=[v['theta_dot']] * 2,
                     effort=[v['motor_torque'], v['surface_torque']])
    msg.header.stamp = stamp
    return msg


def drive_measurement_msg(state, read: Optional[dict[str, float]] = None) -> JointState:
    """Build the top_drive/measurement of a `BitState` (`topics.DRIVE_MEASUREMENT`).

    `read`, when given, replaces the state's values by what the sensors read (keys 'theta',
    'theta_dot', 'motor_torque', 'surface_torque'; the stamp stays the state's).

    Raises
    ------
    ValueError
        A value it carries is not finite.
    """
    values = {k: getattr(state, k) for k in ('theta', 'theta_dot', 'motor_torque',
                                             'surface_torque')}
    values.update(read or {})
    if not all(math.isfinite(x) for x in values.values()):
        raise ValueError(f'non-finite drive measurement at t = {state.t}: not published')
    return _measurement(stamp_of(state.t), values)


def drive_measurement_values(msg) -> Optional[tuple[float, dict[str, float]]]:
    """(t [s], measurement) of a top_drive/measurement, as the drive laws read it.

    The measurement maps 'theta_dot', 'motor_torque' and 'surface_torque' (those the message
    carries; joints found by name); None if it has no top_drive speed.
    """
    index = {name: i for i, name in enumerate(msg.name)}
    motor, sub = (index.get(j) for j in T.DRIVE_JOINTS)
    if motor is None or motor >= len(msg.velocity):
        return None
    out = {'theta_dot': float(msg.velocity[motor])}
    if motor < len(msg.effort):
        out['motor_torque'] = float(msg.effort[motor])
    if sub is not None and sub < len(msg.effort):
        out['surface_torque'] = float(msg.effort[sub])
    return seconds_of(msg.header.stamp), out


def torque_command_msg(tau: float, t: float, W0: Optional[float] = None) -> WrenchStamped:
    """Build a top_drive/torque_command for the period from `t` [s]: torque.z = tau [N m].

    force.z = the weight-on-bit set-point `W0` [N]; NaN (None) leaves it unchanged.
    """
    msg = _stamped(WrenchStamped, stamp_of(t), 'top_drive')
    msg.wrench.torque.z = float(tau)
    msg.wrench.force.z = math.nan if W0 is None else float(W0)
    return msg


def torque_command_values(msg) -> tuple[float, float, Optional[float]]:
    """(t [s], motor torque [N m], W0 [N] or None) of a top_drive/torque_command."""
    W0 = msg.wrench.force.z
    return (seconds_of(msg.header.stamp), float(msg.wrench.torque.z),
            None if math.isnan(W0) else float(W0))


def estimate_messages(est: dict) -> list[tuple[str, Any]]:
    """Build the estimator's messages of one estimate (`estimation.online.OnlineEstimator`).

    (relative topic, message) per `topics.ESTIMATE_TOPICS` but the profile: ``estimate/bit`` and
    ``estimate/std`` stamped at the sample's t, joints `topics.ESTIMATE_JOINTS` (NaN where
    invalid), ``estimate/regime``, and ``estimate/severity`` once it is defined.
    """
    stamp = stamp_of(est['t'])
    joints = list(T.ESTIMATE_JOINTS)
    bit = JointState(name=joints, position=[est['now_phi'], est['hind_phi']],
                     velocity=[est['now_omega'], est['hind_omega']],
                     effort=[est['now_T'], est['hind_T']])
    std = JointState(name=joints, position=[math.nan, math.nan],
                     velocity=[est['now_std_omega'], est['hind_std_omega']],
                     effort=[est['now_std_T'], est['hind_std_T']])
    bit.header.stamp = std.header.stamp = stamp
    out = [(T.ESTIMATE_BIT, bit), (T.ESTIMATE_STD, std),
           (T.ESTIMATE_REGIME, Int8(data=int(est['regime'])))]
    if math.isfinite(est['severity']):
        out.append((T.ESTIMATE_SEVERITY, Float64(data=est['severity'])))
    return out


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


def writer_readers(publishers: dict[str, Any]) -> dict[str, int]:
    """Return the /diagnostics values ``readers <topic>`` of a node's publishers (topic -> writer).

    Each the readers its writer has matched (DDS matching, not the graph's count: a reader
    counted here gets every sample published from now on), for the topics that have any.
    """
    counts = {topic: pub.get_subscription_count() for topic, pub in publishers.items()}
    return {f'readers {topic}': n for topic, n in counts.items() if n > 0}


def readers_matched(values: dict, readers) -> bool:
    """Tell whether a node's /diagnostics `values` say its writers matched `readers`.

    `readers`: a sequence of topics (one reader each) or a mapping topic -> how many, the
    topics as the node names them (`writer_readers`). A client's own match or the graph's count
    may come before the node's writer matched it, and the first samples then never reach it
    (volatile): wait on these instead.
    """
    wanted = readers if isinstance(readers, dict) else dict.fromkeys(readers, 1)
    return bool(values) and all(int(values.get(f'readers {t}', 0)) >= n
                                for t, n in wanted.items())


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else 'n/a'
    return str(value)


# -- the state along the string -----------------------------------------------------------------
def sampled_profile(sim) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """(t [s], x [m], omega [rad/s], tau [N m]) of a `Simulator`'s string now.

    `Simulator.profile()` at the model's own time: with characteristics the grid time, which
    runs up to one wave step (< 1 ms by default) ahead of the outputs' time `sim.t` after a
    `step`; with elements `sim.t`. tau = G J dPhi/dx as the simulator gives it (negative while
    the drive twists the string).
    """
    x, omega, tau = sim.profile()
    t = sim.model_time   # the model's time (the grid's, with a fixed step)
    return t, x, omega, tau


def profile_names(x) -> list[str]:
    """Depth labels of the profile's entries: ``x_<depth in m, 3 decimals>``."""
    return [f'x_{float(v):.3f}' for v in x]


def _depth_joint_state(t: float, x: np.ndarray, names: Optional[list[str]],
                       velocity: Optional[np.ndarray] = None,
                       effort: Optional[np.ndarray] = None) -> JointState:
    """Build a JointState stamped `t` [s], an entry per depth x [m] (position), named `names`."""
    msg = JointState()
    msg.header.stamp = stamp_of(t)
    msg.name = profile_names(x) if names is None else names
    msg.position = array('d', x.tobytes())
    if velocity is not None:
        msg.velocity = array('d', velocity.tobytes())
    if effort is not None:
        msg.effort = array('d', effort.tobytes())
    return msg


def profile_message(t: float, x, omega, tau, names: Optional[list[str]] = None) -> JointState:
    """Build a ``profile`` message: one JointState entry per grid point, stamped at `t` [s].

    position = depth x [m], velocity = omega(x) [rad/s], effort = -tau(x) [N m], the torque
    transmitted down through x (the top drive's torque at x = 0; T0 all along at the nominal
    state). `names` (default `profile_names(x)`) may be passed to save building them each time.

    Raises
    ------
    ValueError
        The arrays differ in length or hold a non-finite value.
    """
    x, omega, tau = (np.asarray(a, dtype=np.float64) for a in (x, omega, tau))
    if not (x.shape == omega.shape == tau.shape and x.ndim == 1):
        raise ValueError(f'profile arrays of shapes {x.shape}, {omega.shape}, {tau.shape}')
    if not (np.isfinite(x).all() and np.isfinite(omega).all() and np.isfinite(tau).all()):
        raise ValueError(f'non-finite profile at t = {t}: not published')
    return _depth_joint_state(t, x, names, velocity=omega, effort=-tau)


def profile_values(msg) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Unpack a ``profile`` message: (t [s], x [m], omega [rad/s], torque down [N m])."""
    return (seconds_of(msg.header.stamp), np.asarray(msg.position, dtype=np.float64),
            np.asarray(msg.velocity, dtype=np.float64), np.asarray(msg.effort, dtype=np.float64))


def stuck_message(t: float, x, stuck, names: Optional[list[str]] = None) -> JointState:
    """Build a ``profile/stuck`` message: position = depth x [m], effort = 1.0 where `stuck`.

    `stuck` is the boolean mask of `Simulator.stuck` at the profile's points x, stamped at `t`
    [s] as the profile; `names` as `profile_message`.

    Raises
    ------
    ValueError
        The arrays differ in length, or x holds a non-finite value.
    """
    x = np.asarray(x, dtype=np.float64)
    flags = np.asarray(stuck, dtype=bool).astype(np.float64)
    if not (x.shape == flags.shape and x.ndim == 1):
        raise ValueError(f'stuck arrays of shapes {x.shape}, {flags.shape}')
    if not np.isfinite(x).all():
        raise ValueError(f'non-finite profile depths at t = {t}: not published')
    return _depth_joint_state(t, x, names, effort=flags)


def stuck_values(msg) -> tuple[float, np.ndarray, np.ndarray]:
    """Unpack a ``profile/stuck`` message: (t [s], x [m], stuck: a boolean mask)."""
    return (seconds_of(msg.header.stamp), np.asarray(msg.position, dtype=np.float64),
            np.asarray(msg.effort, dtype=np.float64) > 0.5)


def z_rotation(angle: float) -> Quaternion:
    """Return the unit quaternion of a rotation by `angle` [rad] about z."""
    half = 0.5 * float(angle)
    return Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))


def speed_colour(omega, omega_red: float) -> np.ndarray:
    """Colour scale of the markers in [0, 1]: 0 (blue) at omega <= 0, 1 (red) at omega_red."""
    return np.clip(np.asarray(omega, dtype=np.float64) / omega_red, 0.0, 1.0)


_LEVELS = 256   # colours of the string's palette
#: the colour of the string's cells beside a stuck point (after the palette's levels)
STUCK_COLOUR = ColorRGBA(r=1.0, g=1.0, b=1.0, a=1.0)


class StringMarkers:
    """The 3-D schematic of the string, built fast for one grid (``markers``).

    Frame ``topics.MARKER_FRAME`` (z up, the top drive at the origin); depth to scale, z = -x;
    widths `topics.MARKER_WIDTH_SCALE` times their size. Markers (namespace, id 0 each):

    * ``string``: LINE_LIST, one segment per grid cell, both vertices coloured by the cell's mean
      angular speed, blue at 0 (or backward) to red at 3 Omega0 (`speed_colour`, 256 levels),
      white (`STUCK_COLOUR`) where a point at either end of the cell is stuck; line width the
      pipe's outer diameter times the width scale;
    * ``bit`` and ``top_drive``: ARROWs along their local x, at z = -(L1 + L2) and z = 0, turned
      about z by the bit angle phi and the top-drive angle theta (`z_rotation`);
    * ``bit_body`` and ``top_drive_body``: CYLINDERs at the same places.

    Parameters
    ----------
    x : array
        Depths of the grid points [m], 0 at the top drive, increasing to L1 + L2.
    params : Params
        Omega0 (the colour scale), r_po and a (the sizes).
    """

    def __init__(self, x, params) -> None:
        self.x = np.asarray(x, dtype=np.float64).copy()
        self.omega_red = 3.0 * float(params.Omega0)
        scale = T.MARKER_WIDTH_SCALE
        pts = [Point(x=0.0, y=0.0, z=-float(v)) for v in self.x]
        self._points = [p for i in range(len(pts) - 1) for p in (pts[i], pts[i + 1])]
        self._palette = [ColorRGBA(r=float(s), g=0.0, b=float(1.0 - s), a=1.0)
                         for s in np.linspace(0.0, 1.0, _LEVELS)] + [STUCK_COLOUR]
        self._width = 2.0 * float(params.r_po) * scale
        self._arrow = 3.0 * float(params.a) * scale
        self._body = 2.0 * float(params.a) * scale
        self.bottom = -float(self.x[-1])

    @property
    def segments(self) -> int:
        """Segments of the string's LINE_LIST: the grid cells."""
        return len(self._points) // 2

    def _marker(self, stamp: Time, ns: str, kind: int, z: float, colour: ColorRGBA,
                orientation: Optional[Quaternion] = None) -> Marker:
        m = Marker(ns=ns, id=0, type=kind, action=Marker.ADD, color=colour)
        m.header.stamp = stamp
        m.header.frame_id = T.MARKER_FRAME
        m.pose.position.z = z
        m.pose.orientation = orientation if orientation is not None else Quaternion(w=1.0)
        return m

    def message(self, t: float, omega, phi: float, theta: float, stuck=None) -> MarkerArray:
        """Build the MarkerArray at `t` [s] of node speeds `omega` [rad/s] and the two angles [rad].

        `stuck` (optional): the boolean mask of the points held still (`Simulator.stuck`); the
        cells beside a stuck point are drawn white.

        Raises
        ------
        ValueError
            `omega` has not one value per grid point, or a value is not finite.
        """
        omega = np.asarray(omega, dtype=np.float64)
        if omega.shape != self.x.shape:
            raise ValueError(f'{omega.size} speeds for {self.x.size} grid points')
        if not (np.isfinite(omega).all() and math.isfinite(phi) and math.isfinite(theta)):
            raise ValueError(f'non-finite marker state at t = {t}: not published')
        stamp = stamp_of(t)
        cells = 0.5 * (omega[1:] + omega[:-1])
        level = np.rint(speed_colour(cells, self.omega_red) * (_LEVELS - 1)).astype(np.intp)
        string = self._marker(stamp, 'string', Marker.LINE_LIST, 0.0, self._palette[0])
        string.scale.x = self._width
        string.points = self._points
        if stuck is not None and np.any(stuck):
            held = np.asarray(stuck, dtype=bool)
            if held.shape != self.x.shape:
                raise ValueError(f'{held.size} stuck flags for {self.x.size} grid points')
            level = np.where(held[1:] | held[:-1], _LEVELS, level)
        palette = self._palette
        string.colors = [palette[k] for k in level for _ in (0, 1)]
        bit = self._marker(stamp, 'bit', Marker.ARROW, self.bottom,
                           ColorRGBA(r=1.0, g=0.85, b=0.0, a=1.0), z_rotation(phi))
        top = self._marker(stamp, 'top_drive', Marker.ARROW, 0.0,
                           ColorRGBA(r=0.2, g=0.9, b=0.2, a=1.0), z_rotation(theta))
        for arrow in (bit, top):
            arrow.scale.x, arrow.scale.y, arrow.scale.z = (self._arrow, 0.15 * self._arrow,
                                                           0.3 * self._arrow)
        grey = ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.8)
        bodies = [self._marker(stamp, f'{ns}_body', Marker.CYLINDER, z, grey)
                  for ns, z in (('bit', self.bottom), ('top_drive', 0.0))]
        for body in bodies:
            body.scale.x = body.scale.y = self._body
            body.scale.z = 0.5 * self._body
        return MarkerArray(markers=[string, bit, top, *bodies])

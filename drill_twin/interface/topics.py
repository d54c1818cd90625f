"""The twin's topics, each declared once: name, message type, units, QoS, what it carries.

Names are relative (a namespace such as ``/drill`` and remaps apply), except ``/clock`` and
``/diagnostics``. Units are SI (REP 103); header stamps are simulated time. The state topics
derive from the signal table (`drill_twin.model.signals`): ``joint_states`` packs the signals
that name a joint, and each signal that names a topic gets a std_msgs/Float64 convenience topic
(unstamped: every quantity on them also travels stamped, in ``joint_states``, ``bit/wrench``,
``bit/depth_of_cut_stamped`` or ``bit/weight_setpoint_stamped``; `STAMPED_HOME` says where).
The state along the string (``profile``) and the 3-D schematic (``markers``) come at
``profile_rate``. A twin run starts at simulated time 0 (and again after every reset), so tools
that read the stamps as dates (``ros2 bag info``, Foxglove) show 1970-01-01. The README's topic
table is written from `TOPICS` (a test checks it).
"""
from __future__ import annotations

from dataclasses import dataclass

from drill_twin.interface import qos as Q
from drill_twin.model.signals import JOINT_NAMES, JOINTS, SCALAR_TOPICS, UNITS, signal

__all__ = ['Topic', 'NAMESPACE', 'JOINT_STATES', 'WRENCH', 'REGIME', 'PARAMS', 'CLOCK',
           'DIAGNOSTICS', 'DEPTH_OF_CUT', 'WEIGHT_SETPOINT', 'PROFILE', 'PROFILE_STUCK', 'MARKERS',
           'MARKER_FRAME',
           'MARKER_WIDTH_SCALE', 'VIEW_FRAMES', 'STAMPED_HOME', 'PROFILE_TOPICS',
           'SPEED_COMMAND', 'WEIGHT_COMMAND', 'DRIVE_MEASUREMENT', 'TORQUE_COMMAND',
           'DRIVE_JOINTS', 'REGIME_STICK', 'REGIME_BACKWARD', 'REGIME_BOUNCE',
           'METRICS_TOPICS', 'STATE_TOPICS', 'TOPICS', 'COMMAND_TOPICS', 'ESTIMATE_BIT',
           'ESTIMATE_STD', 'ESTIMATE_REGIME', 'ESTIMATE_SEVERITY', 'ESTIMATE_PROFILE',
           'ESTIMATE_JOINTS', 'ESTIMATE_TOPICS']

NAMESPACE = '/drill'   # the namespace the live twin and batch bags use by default
JOINT_STATES = 'joint_states'
WRENCH = 'bit/wrench'
REGIME = 'bit/regime'
PARAMS = 'params'
CLOCK = '/clock'
DIAGNOSTICS = '/diagnostics'
SPEED_COMMAND = 'top_drive/command'
WEIGHT_COMMAND = 'bit/weight_command'
#: sensor_msgs/JointState: what a drive controller measures at the surface (`DRIVE_JOINTS`)
DRIVE_MEASUREMENT = 'top_drive/measurement'
#: geometry_msgs/WrenchStamped into the simulator: torque.z = motor torque for one control period
TORQUE_COMMAND = 'top_drive/torque_command'
#: the joints of DRIVE_MEASUREMENT: the motor (its torque) and the torque sub (the string's)
DRIVE_JOINTS = ('top_drive', 'torque_sub')
DEPTH_OF_CUT = 'bit/depth_of_cut_stamped'      # geometry_msgs/Vector3Stamped, vector.z = d
WEIGHT_SETPOINT = 'bit/weight_setpoint_stamped'   # geometry_msgs/WrenchStamped, force.z = W0
PROFILE = 'profile'     # sensor_msgs/JointState, one entry per grid point along the string
MARKERS = 'markers'     # visualization_msgs/MarkerArray, the 3-D schematic
PROFILE_STUCK = 'profile/stuck'   # sensor_msgs/JointState, effort 1 where a grid point is held
MARKER_FRAME = 'drill'  # the markers' frame: z up, the top drive at the origin
#: the view's Foxglove channel (not a ROS topic): foxglove.FrameTransforms of frames top_drive and
#: bit under MARKER_FRAME, so Foxglove's 3-D panel needs no tf
VIEW_FRAMES = 'frames'
#: the markers draw depth to scale (z = -x) and widths this many times their size (visible)
MARKER_WIDTH_SCALE = 100.0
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


#: signal -> where it also travels stamped (the Float64 topics are unstamped convenience copies).
STAMPED_HOME: dict[str, str] = {
    **{name: f'`{JOINT_STATES}` {joint} {field}' for (joint, field), name in JOINTS.items()},
    'T': f'`{JOINT_STATES}` bit effort, `{WRENCH}` torque.z',
    'W': f'`{JOINT_STATES}` bit_axial effort, `{WRENCH}` force.z',
    'd': f'`{DEPTH_OF_CUT}` vector.z',
    'W0': f'`{WEIGHT_SETPOINT}` force.z',
    'motor_torque': f'`{DRIVE_MEASUREMENT}` top_drive effort',
}


def _scalar(name: str) -> str:
    home = STAMPED_HOME.get(name)
    return (f'{signal(name).description}; unstamped convenience topic'
            + (f', stamped in {home}' if home else ''))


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
    DEPTH_OF_CUT: Topic('geometry_msgs/msg/Vector3Stamped', 'm', Q.OUTPUT_QOS,
                        'vector.z = d, depth of cut per blade along the bit axis (frame bit); '
                        'Vector3Stamped: a stamped length along an axis, with no sensor '
                        'semantics (sensor_msgs/Range would claim a ranging sensor)'),
    WEIGHT_SETPOINT: Topic('geometry_msgs/msg/WrenchStamped', 'N', Q.OUTPUT_QOS,
                           'force.z = W0, the weight-on-bit set-point in force (frame bit); '
                           f'the type of `{WRENCH}` and `{WEIGHT_COMMAND}`, so W and W0 plot '
                           'by the same field'),
    **{topic: Topic(_FLOAT64, UNITS[name], Q.OUTPUT_QOS, _scalar(name))
       for topic, name in SCALAR_TOPICS.items()},
    REGIME: Topic('std_msgs/msg/UInt8', '-', Q.OUTPUT_QOS,
                  'bit flags: 1 stick, 2 backward, 4 bounce'),
    DRIVE_MEASUREMENT: Topic(
        'sensor_msgs/msg/JointState', 'rad, rad/s, N m', Q.OUTPUT_QOS,
        'the surface measurements a drive controller reads, stamped t_k: joint top_drive '
        '(position theta, velocity omega_TD, effort = the motor torque held over the period '
        'that ended at t_k) and torque_sub (the same shaft; effort = the string torque at the '
        'top, as a torque sub measures it); with the inertia drive a controller answers each '
        f'one on `{TORQUE_COMMAND}`, stamped t_k',
        'every `measurement_rate` (100 Hz of simulated time; with the ideal drive a whole '
        'number of publish ticks) through the sensors of the `measurement_*` keys (noise, '
        'quantum, delay, seeded); with the inertia drive (`top_drive: inertia`) every control '
        'period (`control_period`)'),
}
_PROFILE_RATE = '`profile_rate` (20 Hz of simulated time; 0 = off)'
#: the state along the string, published every 1 / `profile_rate` of simulated time.
PROFILE_TOPICS: dict[str, Topic] = {
    PROFILE: Topic('sensor_msgs/msg/JointState', 'm, rad/s, N m', Q.OUTPUT_QOS,
                   'the string at every grid point of the torsion scheme, top (x = 0) to bit '
                   '(x = L1 + L2): name depth label (x_<metres>), position = depth x, velocity = '
                   'angular speed omega(x), effort = torque transmitted down through x, -G J '
                   'dPhi/dx (T0 all along at the nominal state; the top drive\'s torque at x = 0). '
                   'JointState: a stamped set of named position/velocity/effort triples, plotted '
                   'by index in Foxglove', _PROFILE_RATE),
    PROFILE_STUCK: Topic('sensor_msgs/msg/JointState', 'm, -', Q.OUTPUT_QOS,
                         f'which points of `{PROFILE}` are stuck, stamped as it: the same names '
                         'and position = depth x, effort = 1 where side friction holds the point '
                         'still (omega = 0 exactly; a `well:` with mu_s > 0), 0 where it turns '
                         '(all 0 without side friction); velocity empty', _PROFILE_RATE),
    MARKERS: Topic('visualization_msgs/msg/MarkerArray', 'm', Q.OUTPUT_QOS,
                   f'3-D schematic in frame `{MARKER_FRAME}` (z up, no tf needed): the string '
                   'from z = 0 down to -(L1 + L2) to scale in depth, widths x'
                   f'{MARKER_WIDTH_SCALE:g}, one LINE_LIST segment per grid cell coloured by '
                   'its angular speed (blue 0 to red 3 Omega0; white where a point of it is '
                   f'stuck, `{PROFILE_STUCK}`); arrows turning with the bit '
                   'angle phi and the top-drive angle theta about z', _PROFILE_RATE),
}
#: everything the simulator publishes.
TOPICS: dict[str, Topic] = {
    **STATE_TOPICS,
    **PROFILE_TOPICS,
    **{topic: Topic(_FLOAT64, unit, Q.OUTPUT_QOS,
                    f'{field} over the last `severity_window` of simulated time',
                    'every `metrics_period` once the window is full')
       for topic, (field, unit) in METRICS_TOPICS.items()},
    PARAMS: Topic('std_msgs/msg/String', 'SI', Q.PARAMS_QOS,
                  'the running parameters as YAML (`config/paper.yaml` keys), latched',
                  'at start and after every reset'),
    CLOCK: Topic('rosgraph_msgs/msg/Clock', 's', Q.CLOCK_QOS,
                 'simulated time, from 0 at the start and after every reset (so tools that read '
                 'stamps as dates show 1970-01-01)', 'every publish tick'),
    DIAGNOSTICS: Topic('diagnostic_msgs/msg/DiagnosticArray', '-', Q.DIAGNOSTICS_QOS,
                       'status `<node name>: stepping` (`sim: stepping`), hardware_id `none`, '
                       'stamped by the node\'s clock, as diagnostic_updater writes it: model, '
                       'achieved real-time factor, overruns, jitter, CPU, memory, commands '
                       'accepted and rejected, the last speed command filed '
                       '(`speed_command_last`, also while paused), per topic the readers its '
                       'writer has matched (`readers <topic>`: DDS\'s match, which decides '
                       'whether the first samples arrive; `live` and the tests resume the sim '
                       'once these show it); with the inertia drive the drive loop (control '
                       'periods, missed '
                       'periods, command latency p50/p99; WARN on a missed one)',
                       '`stats_period` (1 s wall)'),
}
#: what the simulator subscribes to.
COMMAND_TOPICS: dict[str, Topic] = {
    SPEED_COMMAND: Topic('geometry_msgs/msg/TwistStamped', 'rad/s', Q.COMMAND_QOS,
                         'twist.angular.z = top-drive speed set-point', 'the controller'),
    WEIGHT_COMMAND: Topic('geometry_msgs/msg/WrenchStamped', 'N', Q.COMMAND_QOS,
                          'force.z = weight-on-bit set-point W0 (frame bit)', 'the controller'),
    TORQUE_COMMAND: Topic('geometry_msgs/msg/WrenchStamped', 'N m, N', Q.COMMAND_QOS,
                          'the drive command for the control period starting at its stamp t_k '
                          '(frame top_drive): torque.z = motor torque (clipped to tau_min .. '
                          'tau_max), force.z = weight-on-bit set-point W0, NaN = unchanged; '
                          'used with the inertia drive (`top_drive: inertia`)',
                          f'a drive controller, once per `{DRIVE_MEASUREMENT}`'),
}


# -- the estimator node (``ros2 run drill_twin estimator``): the bit from the measurement alone --
ESTIMATE_BIT = 'estimate/bit'
ESTIMATE_STD = 'estimate/std'
ESTIMATE_REGIME = 'estimate/regime'
ESTIMATE_SEVERITY = 'estimate/severity'
ESTIMATE_PROFILE = 'estimate/profile'
#: the joints of ESTIMATE_BIT and ESTIMATE_STD: the nowcast (the bit at the stamp t) and the
#: hindcast (the bit at t - lag, lag = T + the measurement's delay: /diagnostics `lag`)
ESTIMATE_JOINTS = ('bit_nowcast', 'bit_hindcast')
_PER_SAMPLE = f'every `{DRIVE_MEASUREMENT}` sample the estimator takes (`max_rate`, 100 Hz)'
#: what the estimator node publishes (besides /diagnostics), from `DRIVE_MEASUREMENT` alone.
ESTIMATE_TOPICS: dict[str, Topic] = {
    ESTIMATE_BIT: Topic('sensor_msgs/msg/JointState', 'rad, rad/s, N m', Q.OUTPUT_QOS,
                        'the bit estimated from the surface, stamped t (the sample\'s stamp): '
                        'joint bit_nowcast = the bit at t, joint bit_hindcast = the bit at '
                        't - lag (lag = T + measurement_delay, T the travel time down the '
                        'string); position = bit angle (the estimated speed integrated from the '
                        'top-drive angle less the static twist), velocity = bit speed, effort = '
                        'torque on bit; NaN where the estimate is invalid (its first 2 T, a bad '
                        'sample and 2 T after it)', _PER_SAMPLE),
    ESTIMATE_STD: Topic('sensor_msgs/msg/JointState', 'rad/s, N m', Q.OUTPUT_QOS,
                        'standard deviations of `estimate/bit`, same stamp and joints: velocity '
                        '= std of the bit speed, effort = std of the torque (the ensemble\'s '
                        'spread in quadrature with the sensor noise; the hindcast: the noise '
                        'alone); position NaN', _PER_SAMPLE),
    ESTIMATE_REGIME: Topic('std_msgs/msg/Int8', '-', Q.OUTPUT_QOS,
                           'the nowcast\'s regime: 0 cutting, 1 stick, 2 backward (the bits of '
                           f'`{REGIME}`), -1 invalid', _PER_SAMPLE),
    ESTIMATE_SEVERITY: Topic('std_msgs/msg/Float64', '-', Q.OUTPUT_QOS,
                             'sliding stick-slip severity (max - min) / (2 mean) of the '
                             'nowcast bit speed over the last `severity_window`; unstamped',
                             f'{_PER_SAMPLE}, once the window is full of valid estimates'),
    ESTIMATE_PROFILE: Topic('sensor_msgs/msg/JointState', 'm, rad/s, N m', Q.OUTPUT_QOS,
                            f'the string as `{PROFILE}` gives it (same joints and fields), '
                            'hindcast: stamped with the time it describes, t - lag',
                            '`profile_rate` (20 Hz of simulated time; 0 = off)'),
}

"""The sim node's own parameters (besides the `Params` keys), declared once with the model's `Spec`.

Pure (no rclpy): the launcher checks a run against these before starting any node, and the node
derives its ROS parameter descriptors from them.
"""
import math
from typing import Any, Mapping

from drill_twin.control.drive import SensorChannel, SensorConfig
from drill_twin.model.params import Spec
from drill_twin.model.simulator import STARTS

__all__ = ['SIM_NODE_SPECS', 'SIM_READ_ONLY_SPECS', 'MEASUREMENT_SPECS', 'ESTIMATOR_SPECS',
           'state_stride',
           'measurement_stride', 'measurement_sensors', 'measurement_noise']

#: name -> (default, Spec) of the node's live and at-reset parameters.
SIM_NODE_SPECS: dict = {
    'start': ('paper', Spec('choice', '', 'initial state: paper (eqs 17-19) | nominal (the '
                            'steady solution)', choices=STARTS)),
    'real_time_factor': (1.0, Spec('float', '-', '1 real time, 2 twice as fast, 0 as fast as '
                                   'possible', 0.0, 1000.0, live=True)),
    'publish_rate': (100.0, Spec('float', 'Hz', 'state topics and /clock, per simulated second',
                                 1.0, 1000.0, live=True)),
    'duration': (0.0, Spec('float', 's', 'stop stepping at this simulated time, 0 = never',
                           0.0, 1.0e9, live=True)),
    'command_timeout': (1.0, Spec('float', 's', 'warn once when no command arrived for this '
                                  'long (wall)', 0.01, 3600.0, live=True)),
    'max_catch_up': (0.1, Spec('float', 's', 'largest backlog caught up without sleeping (wall)',
                               0.0, 60.0, live=True)),
    'profile_rate': (20.0, Spec('float', 'Hz', 'the string (profile, profile/stuck, markers), per '
                                'simulated second; 0 = off', 0.0, 100.0, live=True)),
    'control_period': (0.002, Spec('float', 's', 'the drive loop with the inertia drive '
                                   '(top_drive: inertia): a measurement and a torque command per '
                                   'period; characteristics: the nearest whole number of wave '
                                   'steps', 1e-3, 1e-2)),
    'metrics_period': (1.0, Spec('float', 's', 'windowed stick-slip metrics (bit/severity ...), '
                                 'every this much simulated time', 0.01, 3600.0, live=True)),
}
#: name -> (default, Spec) of the read-only ones (set at start-up only).
SIM_READ_ONLY_SPECS: dict = {
    'start_paused': (False, Spec('choice', '', 'start paused (resume with the pause service)')),
    'stats_period': (1.0, Spec('float', 's', '/diagnostics period (wall)', 0.1, 3600.0)),
    'lockstep': (False, Spec('choice', '', 'inertia drive: step each control period only once '
                             'the torque command stamped for it arrived (deterministic at any '
                             'real-time factor); false = free-running, the newest command holds')),
    'lockstep_timeout': (1.0, Spec('float', 's', 'lockstep: wait this long (wall) for a '
                                   "period's command, then warn, hold the last one and step",
                                   0.01, 3600.0)),
    'ack_topic': ('', Spec('text', '', "flow control: step only while this rosgraph_msgs/Clock "
                           "topic (a recorder's ~/ack) acknowledges the states published; '' = "
                           'off')),
    'ack_ticks': (5, Spec('int', '-', 'flow control: publish ticks the sim may run ahead of the '
                          'last acknowledgement', 1, 1000)),
    'ack_timeout': (5.0, Spec('float', 's', 'flow control: without an acknowledgement for this '
                              'long (wall), warn and step on', 0.1, 3600.0)),
}
#: name -> (default, Spec) of the surface measurement (``top_drive/measurement``) as a rig's
#: sensors read it (`control.drive.Sensors`); read-only, so one run has one sensor. The estimator
#: node takes the same keys (its noise figures and latency follow from them).
MEASUREMENT_SPECS: dict = {
    'measurement_rate': (100.0, Spec('float', 'Hz', 'top_drive/measurement per simulated second '
                                     'with the ideal top drive (every whole number of publish '
                                     'ticks nearest it: at most publish_rate); with the drive '
                                     'loop every control period', 1.0, 1000.0)),
    'measurement_speed_noise': (0.0, Spec('float', 'rad/s', 'measurement: std of the Gaussian '
                                          'noise on the top-drive speed', 0.0, 100.0)),
    'measurement_speed_quantum': (0.0, Spec('float', 'rad/s', 'measurement: quantisation step '
                                            'of the top-drive speed, 0 = none', 0.0, 100.0)),
    'measurement_torque_noise': (0.0, Spec('float', 'N m', 'measurement: std of the Gaussian '
                                           'noise on both torque readings', 0.0, 1.0e7)),
    'measurement_torque_quantum': (0.0, Spec('float', 'N m', 'measurement: quantisation step of '
                                             'both torque readings, 0 = none', 0.0, 1.0e7)),
    'measurement_delay': (0.0, Spec('float', 's', 'measurement: latency of the readings (angle '
                                    'too), whole measurement periods (rounded)', 0.0, 1.0)),
    'measurement_seed': (0, Spec('int', '-', 'measurement: seed of the noise (same seed, same '
                                 'readings)', 0, 2 ** 31 - 1)),
}
SIM_READ_ONLY_SPECS.update(MEASUREMENT_SPECS)
#: name -> (default, Spec) of the estimator node's own keys (read-only; besides the `Params` keys
#: and `MEASUREMENT_SPECS`, which give it the string, the latency and the noise).
ESTIMATOR_SPECS: dict = {
    'max_rate': (100.0, Spec('float', 'Hz', 'estimator: the most measurements per simulated '
                             'second it takes (a faster feed, e.g. a 500 Hz drive loop, is thinned '
                             'evenly)',
                             1.0, 1000.0)),
    'members': (4, Spec('int', '-', 'estimator: ensemble members besides the given model (the '
                        "nowcast's std), 0 = none", 0, 64)),
    'ensemble_every': (10, Spec('int', '-', 'estimator: the members predict every this many '
                                'samples', 1, 1000)),
    'estimate_profile_rate': (20.0, Spec('float', 'Hz', 'estimator: estimate/profile per simulated '
                                         'second, 0 = off', 0.0, 100.0)),
    'estimate_stats_period': (1.0, Spec('float', 's', "estimator: its /diagnostics period (wall)",
                                        0.1, 3600.0)),
}


def state_stride(publish_rate: float, control_period: float) -> int:
    """Control periods per published state with the drive loop: round(1 / (rate Ts)), >= 1.

    `publish_rate` [Hz], `control_period` [s]; the states then come at 1 / (stride Ts).
    """
    return max(1, int(round(1.0 / (publish_rate * control_period))))


def measurement_stride(publish_rate: float, measurement_rate: float) -> int:
    """Publish ticks per measurement with the ideal drive: round(publish_rate / rate), >= 1.

    `publish_rate`, `measurement_rate` [Hz]; the measurements then come at publish_rate / stride.
    """
    return max(1, int(round(publish_rate / measurement_rate)))


def measurement_sensors(cfg: Mapping[str, Any], period: float) -> SensorConfig:
    """Return the `SensorConfig` of the ``measurement_*`` keys of `cfg`, samples `period` [s] apart.

    The delay becomes the nearest whole number of periods.
    """
    speed = SensorChannel(cfg['measurement_speed_noise'], cfg['measurement_speed_quantum'])
    torque = SensorChannel(cfg['measurement_torque_noise'], cfg['measurement_torque_quantum'])
    return SensorConfig(theta_dot=speed, motor_torque=torque, surface_torque=torque,
                        delay_periods=int(round(cfg['measurement_delay'] / period)),
                        seed=int(cfg['measurement_seed']))


def measurement_noise(cfg: Mapping[str, Any]) -> tuple[float, float]:
    """(torque std [N m], speed std [rad/s]) of the readings: noise and quantum (q / sqrt 12)."""
    def std(noise: float, quantum: float) -> float:
        return math.hypot(noise, quantum / math.sqrt(12.0))
    return (std(cfg['measurement_torque_noise'], cfg['measurement_torque_quantum']),
            std(cfg['measurement_speed_noise'], cfg['measurement_speed_quantum']))

"""The truth and rig-like surface data, in-process: the twin and the drive's sensor model.

`rig_data` runs the twin (`model.simulator.Simulator`, the paper's imposed top-drive speed, or
any `Params`) and reads its surface as a rig would: at `rate` samples per second, through the
closed-loop laws' sensor model (`control.drive.Sensors`: Gaussian noise, quantisation and a delay
of whole sample periods, seeded) and its rate of penetration (the block's speed: the bit's axial
speed with Gaussian noise, as delayed). The defaults are the issue's rig: 100 Hz, torque noise
1 % of the nominal torque T0, speed quantised to 0.1 rpm, 20 ms delay; ROP noise 5 % of V0.
`downhole_speed` adds a downhole memory tool's bit speed on the same stamps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drill_twin.control.drive import SensorChannel, SensorConfig, Sensors
from drill_twin.errors import ConfigError
from drill_twin.estimation.stream import SurfaceStream
from drill_twin.model.params import Params
from drill_twin.model.simulator import Simulator, Trajectory

__all__ = ['RigSensors', 'rig_data', 'downhole_speed', 'RPM']

RPM = 2.0 * math.pi / 60.0   # [rad/s] per rpm
_TRUTH_PERIOD = 1e-3         # [s] the truth's sampling


@dataclass(frozen=True)
class RigSensors:
    """A rig's surface acquisition (SI units but where named).

    Attributes
    ----------
    rate : float
        Samples per second [Hz].
    torque_noise : float
        Std of both torque readings as a fraction of T0 [-].
    speed_quantum_rpm : float
        Speed quantisation step [rpm].
    delay : float
        Latency [s], a whole number of sample periods.
    seed : int
        Noise seed.
    rop_noise : float
        Std of the rate of penetration (the block's speed) as a fraction of V0 [-].
    """

    rate: float = 100.0
    torque_noise: float = 0.01
    speed_quantum_rpm: float = 0.1
    delay: float = 0.02
    seed: int = 0
    rop_noise: float = 0.05

    def config(self, p: Params) -> SensorConfig:
        """Return the `SensorConfig` of these sensors for `p` (T0 sets the torque noise)."""
        periods = self.delay * self.rate
        if abs(periods - round(periods)) > 1e-6:
            raise ConfigError('delay', self.delay, f'a whole number of sample periods '
                              f'1 / {self.rate:g} Hz')
        torque = SensorChannel(noise=self.torque_noise * p.derived.T0)
        return SensorConfig(theta_dot=SensorChannel(quantum=self.speed_quantum_rpm * RPM),
                            motor_torque=torque, surface_torque=torque,
                            delay_periods=int(round(periods)), seed=self.seed)

    def noise(self, p: Params) -> tuple[float, float]:
        """(torque std [N m], speed std [rad/s]: quantum / sqrt(12)) the estimator is told."""
        return self.torque_noise * p.derived.T0, self.speed_quantum_rpm * RPM / math.sqrt(12.0)


def rig_data(p: Params, duration: float, sensors: RigSensors = RigSensors(),
             start: str = 'paper', perturbation: float = 0.0
             ) -> tuple[Trajectory, SurfaceStream]:
    """(truth every 1 ms, the surface stream as the rig reads it) of `duration` [s] of the twin.

    Sample k is stamped k / rate (k >= 1) and holds the sensors' reading of the state at
    k / rate - delay (the delay line starts full of the first reading).
    """
    truth = Simulator(p, start, perturbation).run(duration, _TRUTH_PERIOD)
    every = 1.0 / sensors.rate / _TRUTH_PERIOD
    if abs(every - round(every)) > 1e-9 or round(every) < 1:
        raise ConfigError('rate', sensors.rate, f'a divisor of {1 / _TRUTH_PERIOD:g} Hz')
    idx = np.arange(int(round(every)) - 1, truth.data.shape[0], int(round(every)))
    sens = Sensors(sensors.config(p))
    n = idx.size
    w, ts, tm, th = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    delay_n = sens.config.delay_periods
    theta = truth['theta'][idx]
    for k, i in enumerate(idx):
        r = sens.measure({'theta_dot': truth['theta_dot'][i],
                          'motor_torque': truth['motor_torque'][i],
                          'surface_torque': truth['surface_torque'][i]})
        w[k], tm[k], ts[k] = r['theta_dot'], r['motor_torque'], r['surface_torque']
        th[k] = theta[max(k - delay_n, 0)]
    rop = truth['v'][idx][np.maximum(np.arange(n) - delay_n, 0)] + np.random.default_rng(
        [sensors.seed, 1]).normal(0.0, sensors.rop_noise * p.derived.V0, n)
    stream = SurfaceStream(t=truth.t[idx], theta_dot=w, surface_torque=ts, motor_torque=tm,
                           theta=th, rop=rop, source='twin surface')
    return truth, stream


def downhole_speed(truth: Trajectory, stream: SurfaceStream, sensors: RigSensors, p: Params,
                   noise: float) -> np.ndarray:
    """Return a downhole memory tool's bit speed [rad/s] on the stamps of `rig_data`'s `stream`.

    The truth's bit speed at the instant each surface reading holds (its stamp less the delay:
    the memory log aligned to the surface log, as a rig aligns them after the run) plus Gaussian
    noise of std `noise` Omega0 (seeded with the sensors' seed).
    """
    at = np.searchsorted(truth.t, stream.t - 1e-9)
    delay_n = sensors.config(p).delay_periods
    held = at[np.maximum(np.arange(at.size) - delay_n, 0)]
    rng = np.random.default_rng([sensors.seed, 2])
    return truth['omega'][held] + rng.normal(0.0, noise * p.Omega0, at.size)

"""The top drive's sampled controller: what it measures, what it commands, its motor and sensors.

A drive law (`drill_twin.control.laws`) runs once per control period ``Ts`` (1-10 ms): the solver
samples the surface at ``t_k = k Ts``, calls ``law.update(t_k, measurement)`` and holds the motor
torque it returns over ``[t_k, t_k + Ts)`` (zero-order hold; `ZeroOrderHold` does that bookkeeping).
The law sees only what a rig's drive sees, SI units, keyed by the names of the signal table:

    'theta_dot'       top-drive speed omega_TD [rad/s]                          (required)
    'motor_torque'    motor torque tau_m applied over the period that just ended [N m]
                      (the VFD's figure; without it the law uses its own last command)
    'surface_torque'  string torque at the top, the torque the top drive delivers into the
                      string [N m] (a torque sub; optional, Z-Torque may use it, impedance
                      matching needs it). Drive dynamics: J_TD d(omega_TD)/dt = tau_m - this.

`Sensors` corrupts those readings as YAML says: additive Gaussian noise (a seeded numpy
Generator: one seed, one run), a quantisation step, and a delay of whole control periods.
`MotorLimits` bounds the torque (tau_min <= tau_m <= tau_max) and the speed.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, fields
from typing import Any, Mapping, Optional

import numpy as np

from drill_twin.control.base import SurfaceCommand
from drill_twin.errors import ConfigError
from drill_twin.model.params import check_as, check_number, yaml_number

__all__ = ['OMEGA', 'MOTOR_TORQUE', 'STRING_TORQUE', 'MEASURED', 'DriveCommand', 'MotorLimits',
           'SensorChannel', 'SensorConfig', 'Sensors', 'LowPass', 'HighPass', 'filter_tau',
           'FILTER_CONVENTIONS', 'ZeroOrderHold', 'J_TD_DEFAULT']

OMEGA = 'theta_dot'              # top-drive speed [rad/s]
MOTOR_TORQUE = 'motor_torque'    # motor torque applied over the last period [N m]
STRING_TORQUE = 'surface_torque'  # torque the top drive delivers into the string [N m]
MEASURED = (OMEGA, MOTOR_TORQUE, STRING_TORQUE)
_UNIT = {OMEGA: 'rad/s', MOTOR_TORQUE: 'N m', STRING_TORQUE: 'N m'}

#: Top-drive inertia [kg m^2] (Aarsnes & Shor 2018; NORCE's default), anchors section 2.
J_TD_DEFAULT = 2900.0

#: How a filter "time" T is read: 'corner_period' (NORCE, e^(-2 pi dt / T): the corner frequency
#: is 1/T Hz, the time constant T / 2 pi) or 'time_constant' (e^(-dt / T), corner 1/(2 pi T) Hz).
FILTER_CONVENTIONS = ('corner_period', 'time_constant')


def check_keys(where: str, raw: Any, allowed: tuple[str, ...]) -> Mapping[str, Any]:
    """Return `raw` if it is a mapping whose keys all lie in `allowed`; ConfigError otherwise."""
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise ConfigError(where, raw, 'a mapping with keys ' + ', '.join(allowed))
    for key in raw:
        if key not in allowed:
            prefix = f'{where}.' if where else ''
            raise ConfigError(f'{prefix}{key}', raw[key], 'one of ' + ', '.join(allowed))
    return raw


def from_mapping(cls, raw: Any, where: str):
    """Build the frozen dataclass `cls` from a mapping of its field names (validated by cls)."""
    names = tuple(f.name for f in fields(cls) if f.init)
    raw = check_keys(where, raw, names)
    return cls(**dict(raw))


@dataclass(frozen=True)
class DriveCommand(SurfaceCommand):
    """What a drive law returns each control period; None leaves that input as it is.

    A `SurfaceCommand`, so the node and the solvers read the torque laws and the open-loop
    schedules alike: torque laws set `motor_torque` and leave `top_drive_speed` None (the speed
    is then the drive's, not imposed); `ImpedanceMatching` sets `top_drive_speed` (an ideal
    speed source, an upper bound) and, for a solver that can apply it implicitly at every step,
    the matched-damper boundary ``omega_TD = reference_speed - tau_s / damping``. `W0` passes
    the schedule's weight on bit through.

    Attributes
    ----------
    motor_torque : float or None
        Motor torque to hold over the next period [N m], inside the motor limits.
    setpoint : float or None
        The driller's speed set-point the law used [rad/s].
    saturated : bool
        The law asked more than the motor (torque or speed) limits gave.
    reference_speed : float or None
        Speed of the ideal damper's far end [rad/s] (impedance matching only).
    damping : float or None
        The ideal damper's impedance Z_p / k [N m s/rad] (impedance matching only).
    """

    motor_torque: Optional[float] = None
    setpoint: Optional[float] = None
    saturated: bool = False
    reference_speed: Optional[float] = None
    damping: Optional[float] = None


@dataclass(frozen=True)
class MotorLimits:
    """Torque and speed limits of the top-drive motor.

    Defaults (+-60 kN m) are wide enough not to bind in normal drilling on this string
    (T0 = 11.5 kN m). Many real drives cannot brake: their torque lies in [0, tau_max] (NORCE
    clips so); set ``tau_min: 0`` for them. A 4-quadrant (regenerative) drive brakes.

    Attributes
    ----------
    tau_min, tau_max : float
        Motor torque range [N m], tau_min < tau_max.
    speed_max : float
        Speed limit [rad/s]: the set-point is clipped to +-speed_max, and beyond it the motor
        gives no torque that would speed the drive up further.
    """

    tau_min: float = -60e3
    tau_max: float = 60e3
    speed_max: float = 60.0

    def __post_init__(self) -> None:
        lo = check_as('tau_min', 'limits.tau_min', self.tau_min)
        hi = check_as('tau_max', 'limits.tau_max', self.tau_max)
        if hi <= lo:
            raise ConfigError('limits.tau_max', hi, f'> tau_min = {lo:g} N m')
        object.__setattr__(self, 'tau_min', lo)
        object.__setattr__(self, 'tau_max', hi)
        object.__setattr__(self, 'speed_max', check_as('top_drive_speed_max', 'limits.speed_max',
                                                       self.speed_max))

    @property
    def brakes(self) -> bool:
        """Whether the motor can give a negative (braking) torque."""
        return self.tau_min < 0.0

    @classmethod
    def from_dict(cls, raw: Any) -> 'MotorLimits':
        """Build from ``{tau_min, tau_max, speed_max}`` (each optional)."""
        return from_mapping(cls, raw, 'limits')


@dataclass(frozen=True)
class SensorChannel:
    """How one measured signal is corrupted.

    Attributes
    ----------
    noise : float
        Standard deviation of additive Gaussian noise [signal unit], >= 0.
    quantum : float
        Quantisation step [signal unit]: the reading is rounded to a multiple of it; 0 = none.
    """

    noise: float = 0.0
    quantum: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'noise', check_number('noise', self.noise, '', 0.0, 1e9))
        object.__setattr__(self, 'quantum', check_number('quantum', self.quantum, '', 0.0, 1e9))


@dataclass(frozen=True)
class SensorConfig:
    """The surface sensors: one `SensorChannel` per measured signal, a delay, a seed.

    YAML form (every key optional)::

        sensors:
          seed: 7                   # numpy Generator seed: same seed, same run
          delay_periods: 1          # every reading is this many control periods old
          theta_dot: {noise: 0.01, quantum: 0.001}      # [rad/s]
          motor_torque: {noise: 50.0, quantum: 10.0}    # [N m]
          surface_torque: {noise: 100.0}                # [N m]
    """

    theta_dot: SensorChannel = field(default_factory=SensorChannel)
    motor_torque: SensorChannel = field(default_factory=SensorChannel)
    surface_torque: SensorChannel = field(default_factory=SensorChannel)
    delay_periods: int = 0
    seed: Optional[int] = 0

    def __post_init__(self) -> None:
        d = yaml_number(self.delay_periods)
        if isinstance(d, bool) or not isinstance(d, (int, float)) or d != int(d) or not (
                0 <= d <= 1000):
            raise ConfigError('sensors.delay_periods', self.delay_periods,
                              'an integer in [0, 1000] (control periods)')
        object.__setattr__(self, 'delay_periods', int(d))
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(
                self.seed, int) or self.seed < 0):
            raise ConfigError('sensors.seed', self.seed, 'an integer >= 0 or null')

    @property
    def ideal(self) -> bool:
        """No noise, no quantisation, no delay."""
        return self.delay_periods == 0 and all(
            c.noise == 0.0 and c.quantum == 0.0 for c in self.channels().values())

    def channels(self) -> dict[str, SensorChannel]:
        """Signal name -> its channel, in the order noise is drawn."""
        return {name: getattr(self, name) for name in MEASURED}

    @classmethod
    def from_dict(cls, raw: Any) -> 'SensorConfig':
        """Build from the YAML mapping of the class docstring."""
        raw = check_keys('sensors', raw, MEASURED + ('delay_periods', 'seed'))
        kw: dict[str, Any] = {k: raw[k] for k in ('delay_periods', 'seed') if k in raw}
        for name in MEASURED:
            if name in raw:
                sub = check_keys(f'sensors.{name}', raw[name], ('noise', 'quantum'))
                try:
                    kw[name] = SensorChannel(**dict(sub))
                except ConfigError as exc:
                    raise ConfigError(f'sensors.{name}.{exc.key}', exc.value,
                                      exc.allowed + f' {_UNIT[name]}') from None
        return cls(**kw)


class Sensors:
    """Runtime of a `SensorConfig`: noise, then quantisation, then the delay line.

    Noise is drawn for each configured channel present in the reading, in the order of
    `MEASURED`, once per call, from ``numpy.random.default_rng(seed)``; `reset` restarts the
    generator, so a run is reproducible from the seed. The delay line starts full of the first
    reading (the drive was at rest in that state before t = 0).
    """

    def __init__(self, config: Optional[SensorConfig] = None) -> None:
        self.config = config or SensorConfig()
        self.reset()

    def reset(self) -> None:
        """Restart the noise generator from the seed and empty the delay line."""
        self._rng = np.random.default_rng(self.config.seed)
        self._line: deque = deque(maxlen=self.config.delay_periods + 1)

    def measure(self, true: Mapping[str, float]) -> dict[str, float]:
        """Return what the sensors read this period, given the true values (one call a period)."""
        out: dict[str, float] = {}
        for name, ch in self.config.channels().items():
            if name not in true or true[name] is None:
                continue
            v = float(true[name])
            if ch.noise > 0.0:
                v += ch.noise * float(self._rng.standard_normal())
            if ch.quantum > 0.0:
                v = ch.quantum * round(v / ch.quantum)
            out[name] = v
        if not self._line:
            for _ in range(self.config.delay_periods):
                self._line.append(out)
        self._line.append(out)
        return self._line[0]


# -- filters ----------------------------------------------------------------------------------
def filter_tau(T: float, convention: str = 'corner_period') -> float:
    """Return the time constant [s] of a filter whose "time" is `T` [s] under `convention`."""
    if convention == 'corner_period':
        return T / (2.0 * math.pi)
    if convention == 'time_constant':
        return T
    raise ConfigError('filter_convention', convention, ' | '.join(FILTER_CONVENTIONS))


class LowPass:
    """First-order low-pass, NORCE's discrete form y <- a y + (1 - a) x, a = e^(-Ts/tau).

    Exact for a held input (step invariant); continuous equivalent 1 / (1 + s tau). T = 0 passes
    the input through.
    """

    def __init__(self, T: float, Ts: float, convention: str = 'corner_period') -> None:
        self.tau, self.Ts = filter_tau(T, convention), Ts
        self.a = math.exp(-Ts / self.tau) if self.tau > 0.0 else 0.0
        self.y = 0.0

    def reset(self, y: float = 0.0) -> None:
        """Set the output (the filter's state)."""
        self.y = y

    def __call__(self, x: float) -> float:
        """Filter one sample."""
        self.y = self.a * self.y + (1.0 - self.a) * x
        return self.y

    def response(self, s, sampled: bool = False):
        """Transfer function at `s` [1/s]: 1 / (1 + s tau), or the discrete one at z = e^(s Ts)."""
        if sampled:
            return (1.0 - self.a) / (1.0 - self.a * np.exp(-s * self.Ts))
        return 1.0 / (1.0 + s * self.tau)


class HighPass:
    """First-order high-pass, NORCE's discrete form y <- b (y + x - x_prev), b = tau / (Ts + tau).

    Continuous equivalent s tau / (1 + s tau): it removes the mean. T = 0 means no filter: the
    output is then the input less the input at `reset` (the value when the law took over).
    """

    def __init__(self, T: float, Ts: float, convention: str = 'corner_period') -> None:
        self.tau, self.Ts = filter_tau(T, convention), Ts
        self.b = self.tau / (Ts + self.tau) if self.tau > 0.0 else 1.0
        self.y, self.x_prev, self.x_ref = 0.0, 0.0, 0.0

    def reset(self, x: float, y: float = 0.0) -> None:
        """Set the last input and the output (a constant input `x` from before: output 0)."""
        self.x_prev, self.x_ref, self.y = x, x, y

    def __call__(self, x: float) -> float:
        """Filter one sample."""
        if self.tau > 0.0:
            self.y = self.b * (self.y + x - self.x_prev)
        else:
            self.y = x - self.x_ref
        self.x_prev = x
        return self.y

    def response(self, s, sampled: bool = False):
        """Transfer function at `s` [1/s]: s tau / (1 + s tau) (1 without a filter), or discrete."""
        if self.tau == 0.0:
            return 1.0 + 0.0 * s
        if sampled:
            zi = np.exp(-s * self.Ts)
            return self.b * (1.0 - zi) / (1.0 - self.b * zi)
        return s * self.tau / (1.0 + s * self.tau)


# -- zero-order hold ----------------------------------------------------------------------------
class ZeroOrderHold:
    """Zero-order hold of a sampled law inside a solver that steps finer than the control period.

    ``command(t, measurement)`` calls ``law.update`` at the first solver time at or past each
    sample instant k Ts (k = 0, 1, ...) and returns the held `DriveCommand` otherwise. A solver
    whose step divides Ts calls the law exactly at k Ts.
    """

    def __init__(self, law, period: Optional[float] = None) -> None:
        self.law = law
        self.period = float(period if period is not None else law.period)
        self.reset()

    def reset(self) -> None:
        """Restart: the next `command` samples."""
        self.law.reset()
        self._k = 0
        self.held: Optional[DriveCommand] = None

    def due(self, t: float) -> bool:
        """Whether the law runs at solver time `t` [s]."""
        return t >= self._k * self.period - 1e-9 * self.period

    def command(self, t: float, measurement: Mapping[str, float]) -> DriveCommand:
        """Return the command to apply from solver time `t` [s] on."""
        if self.held is None or self.due(t):
            self.held = self.law.update(t, measurement)
            self._k = max(self._k + 1, int(math.floor(t / self.period + 1e-9)) + 1)
        return self.held

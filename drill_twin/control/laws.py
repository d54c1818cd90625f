"""Top-drive control laws: stiff PI, SoftTorque, Z-Torque, ideal impedance matching.

Each law is a pure sampled controller (`drill_twin.control.drive` explains the measurement
names, the zero-order hold and the sensors): call ``update(t, measurement)`` once per control
period ``Ts``; it returns a `DriveCommand`. Equations and published default tunings after
anchors section 2 (NORCE Simulator4nDOF ``TopdriveController.cs``), SI units:

    stiff PI       tau_m = Kp e + Ki int e dt,  e = omega_sp - omega_TD;  Kp = 50 Z_p, Ki = 5 J_TD
    SoftTorque     tau_m = Kp e + Ki int e dt + J_c d(omega_TD)/dt;       Kp = 4 Z_p,
                   Ki = (2 pi f_t)^2 (J_TD - J_c), J_c = k_J J_TD, f_t = 0.2 Hz, k_J = 0
    Z-Torque       stiff PI on e = omega_sp - omega_hat - k tau0_hat / Z_p, k = 0.25, with
                   tau0_hat = LP(HP(tau_VFD - J_TD domega/dt)) the estimated string torque
    impedance      omega_TD = omega_sp - k HP(tau_0) / Z_p  (a *speed* command: an upper bound)

Choices, stated once:

* Filters follow NORCE: a filter "time" T is a corner period (corner 1/T Hz, time constant
  T / 2 pi; the low-pass coefficient is e^(-2 pi Ts / T)). ``filter_convention: time_constant``
  reads T as the time constant instead.
* Anti-windup by conditional integration (clamping): the integrator stops while the motor is at a
  limit and the error pushes further into it. It needs no tuning (back-calculation needs a
  tracking time per law, and these laws' Ki span 4.6e3 to 2.4e4), keeps the exact steady state
  and adds no state to the published laws. ``anti_windup: none`` is NORCE's behaviour.
* Bumpless start: at the first update the integrator takes the measured motor torque (else the
  measured string torque, else 0) and the filters their steady values, so a law that takes over
  a drive in the nominal state holds tau_m = T0 exactly (a fixed point).
* A reading that is missing its speed or is not finite is rejected: the last command is held
  and `rejected` counts it; no state changes. The torque command is always finite and inside the
  motor limits; the set-point is clipped to +-speed_max, and above speed_max the motor gives no
  torque that speeds it up.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Union

import numpy as np

from drill_twin.control.base import ControlLaw
from drill_twin.control.drive import (FILTER_CONVENTIONS, J_TD_DEFAULT, MOTOR_TORQUE, OMEGA,
                                      STRING_TORQUE, DriveCommand, HighPass, LowPass,
                                      MotorLimits, SensorConfig, Sensors, check_keys,
                                      from_mapping)
from drill_twin.control.impedance import pipe_impedance, two_inertia_first_mode
from drill_twin.control.schedule import Schedule
from drill_twin.errors import ConfigError
from drill_twin.model.params import check_as, check_number

__all__ = ['DriveConfig', 'StiffPITuning', 'SoftTorqueTuning', 'ZTorqueTuning',
           'ImpedanceMatchingTuning', 'StiffPI', 'SoftTorque', 'ZTorque', 'ImpedanceMatching',
           'LAWS', 'TORQUE_LAWS', 'ANTI_WINDUP', 'Z_P_PAPER', 'OMEGA0_PAPER', 'drive_law_from_dict']

#: Z_p of the paper's pipe at alpha = 1, J1 sqrt(G rho) [N m s/rad] (`pipe_impedance`).
Z_P_PAPER = 298.5722555193111
ANTI_WINDUP = ('clamp', 'none')
_I_MAX = 1e12           # integrator bound [N m] (a numerical guard, not an anti-windup)
#: The paper's top-drive speed [rad/s] (137.7 rpm), the default set-point.
OMEGA0_PAPER = 14.42


@dataclass(frozen=True)
class DriveConfig:
    """What every drive law shares: the drive, the pipe it looks into, the period, the hardware.

    Attributes
    ----------
    J_TD : float
        Top-drive inertia [kg m^2] (2900, Aarsnes & Shor 2018).
    Z_p : float
        Drill-pipe torsional impedance [N m s/rad]; `for_params` computes it.
    period : float
        Control period Ts [s], in [1e-3, 1e-2].
    limits : MotorLimits
    sensors : SensorConfig
    anti_windup : {'clamp', 'none'}
    filter_convention : {'corner_period', 'time_constant'}
    """

    J_TD: float = J_TD_DEFAULT
    Z_p: float = Z_P_PAPER
    period: float = 1e-3
    limits: MotorLimits = field(default_factory=MotorLimits)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    anti_windup: str = 'clamp'
    filter_convention: str = 'corner_period'

    def __post_init__(self) -> None:
        object.__setattr__(self, 'J_TD', check_as('J_TD', 'J_TD', self.J_TD))
        object.__setattr__(self, 'Z_p', check_number('Z_p', self.Z_p, 'N m s/rad', 0.0, 1e8,
                                                     low_open=True))
        object.__setattr__(self, 'period', check_number('period', self.period, 's', 1e-3, 1e-2))
        if self.anti_windup not in ANTI_WINDUP:
            raise ConfigError('anti_windup', self.anti_windup, ' | '.join(ANTI_WINDUP))
        if self.filter_convention not in FILTER_CONVENTIONS:
            raise ConfigError('filter_convention', self.filter_convention,
                              ' | '.join(FILTER_CONVENTIONS))
        if not isinstance(self.limits, MotorLimits):
            raise ConfigError('limits', self.limits, 'a MotorLimits')
        if not isinstance(self.sensors, SensorConfig):
            raise ConfigError('sensors', self.sensors, 'a SensorConfig')

    @classmethod
    def for_params(cls, params, **kw: Any) -> 'DriveConfig':
        """Return the config with Z_p = J1 sqrt(G rho alpha) of `params`; `kw` sets the rest."""
        return cls(Z_p=pipe_impedance(params), **kw)

    def replace(self, **kw: Any) -> 'DriveConfig':
        """Return a copy with some fields changed (validated again)."""
        from dataclasses import replace
        return replace(self, **kw)


# -- tunings --------------------------------------------------------------------------------
def _factor(key: str, value: Any, low: float = 0.0, high: float = 1e6, open_: bool = True):
    return check_number(key, value, '', low, high, low_open=open_)


@dataclass(frozen=True)
class StiffPITuning:
    """Stiff PI speed loop: Kp = Kp_factor Z_p [N m s/rad], Ki = Ki_factor J_TD [N m/rad]."""

    Kp_factor: float = 50.0
    Ki_factor: float = 5.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'Kp_factor', _factor('tuning.Kp_factor', self.Kp_factor))
        object.__setattr__(self, 'Ki_factor', _factor('tuning.Ki_factor', self.Ki_factor,
                                                      open_=False))

    def gains(self, drive: DriveConfig) -> tuple[float, float, float]:
        """(Kp, Ki, J_c) for `drive`."""
        return self.Kp_factor * drive.Z_p, self.Ki_factor * drive.J_TD, 0.0


@dataclass(frozen=True)
class SoftTorqueTuning:
    """SoftTorque: Kp = Kp_factor Z_p, Ki = (2 pi f_t)^2 (J_TD - J_c), J_c = k_J J_TD.

    At f_t the PI's integral cancels the compensated inertia, so the drive presents Z_TD = Kp
    there: r = (Kp_factor - 1) / (Kp_factor + 1) = 0.6 for the default 4. The published f_t is
    0.2 Hz; `at_first_mode` puts it at the string's first mode.
    """

    Kp_factor: float = 4.0
    f_t: float = 0.2
    k_J: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'Kp_factor', _factor('tuning.Kp_factor', self.Kp_factor))
        object.__setattr__(self, 'f_t', check_number('tuning.f_t', self.f_t, 'Hz', 0.0, 100.0,
                                                     low_open=True))
        object.__setattr__(self, 'k_J', check_number('tuning.k_J', self.k_J, '', 0.0, 1.0))
        if self.k_J >= 1.0:
            raise ConfigError('tuning.k_J', self.k_J, 'a number in [0, 1) (J_c < J_TD)')

    @classmethod
    def at_first_mode(cls, J_TD: float, k_series: float, I: float,  # noqa: E741
                      **kw: Any) -> 'SoftTorqueTuning':
        """Return the tuning with f_t at the two-inertia first mode (`two_inertia_first_mode`)."""
        return cls(f_t=two_inertia_first_mode(J_TD, k_series, I), **kw)

    def gains(self, drive: DriveConfig) -> tuple[float, float, float]:
        """(Kp, Ki, J_c) for `drive`."""
        J_c = self.k_J * drive.J_TD
        return (self.Kp_factor * drive.Z_p, (2 * math.pi * self.f_t) ** 2 * (drive.J_TD - J_c),
                J_c)


@dataclass(frozen=True)
class ZTorqueTuning:
    """Z-Torque (Dwars 2015; NORCE defaults): a stiff PI on a torque-corrected speed error.

    Attributes
    ----------
    Kp_factor, Ki_factor : float
        Kp = Kp_factor Z_p, Ki = Ki_factor J_TD (the stiff loop's).
    k : float
        Torque feedback gain in [0, 1] (1: a matched damper in the stiff limit).
    encoder, vfd, acceleration, low_pass, high_pass : float
        Filter times [s] (see ``filter_convention``): speed (encoder), motor torque (VFD),
        acceleration, and the low-pass and high-pass on the estimated string torque; 0 = none
        (for the high-pass: the torque less its value when the law took over).
    inertia_correction : float
        The estimate uses inertia_correction J_TD (1 = the exact inertia).
    use_string_torque : bool
        Feed back the measured string torque (a torque sub) instead of the estimate.
    """

    Kp_factor: float = 50.0
    Ki_factor: float = 5.0
    k: float = 0.25
    encoder: float = 0.002
    vfd: float = 0.005
    acceleration: float = 0.005
    low_pass: float = 0.005
    high_pass: float = 20.0
    inertia_correction: float = 1.0
    use_string_torque: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, 'Kp_factor', _factor('tuning.Kp_factor', self.Kp_factor))
        object.__setattr__(self, 'Ki_factor', _factor('tuning.Ki_factor', self.Ki_factor,
                                                      open_=False))
        object.__setattr__(self, 'k', check_number('tuning.k', self.k, '', 0.0, 1.0))
        for name in ('encoder', 'vfd', 'acceleration', 'low_pass', 'high_pass'):
            object.__setattr__(self, name, check_number(f'tuning.{name}', getattr(self, name),
                                                        's', 0.0, 1e4))
        object.__setattr__(self, 'inertia_correction', check_number(
            'tuning.inertia_correction', self.inertia_correction, '', 0.0, 2.0))
        if not isinstance(self.use_string_torque, bool):
            raise ConfigError('tuning.use_string_torque', self.use_string_torque, 'true | false')

    def gains(self, drive: DriveConfig) -> tuple[float, float, float]:
        """(Kp, Ki, J_c) for `drive`."""
        return self.Kp_factor * drive.Z_p, self.Ki_factor * drive.J_TD, 0.0


@dataclass(frozen=True)
class ImpedanceMatchingTuning:
    """Ideal impedance matching: omega_TD = omega_sp - k HP(tau_0) / Z_p, tau_0 measured.

    The high-pass (time `high_pass` [s], default 20 s as Z-Torque's; 0 = the torque less its
    value at take-over) keeps the mean torque T0 from shifting the mean speed by T0 / Z_p
    (38.6 rad/s here, more than Omega0).
    """

    k: float = 1.0
    high_pass: float = 20.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'k', check_number('tuning.k', self.k, '', 0.0, 10.0,
                                                   low_open=True))
        object.__setattr__(self, 'high_pass', check_number('tuning.high_pass', self.high_pass,
                                                           's', 0.0, 1e4))


# -- the laws -------------------------------------------------------------------------------
Setpoint = Union[float, ControlLaw]


def _setpoint_law(setpoint: Setpoint) -> ControlLaw:
    if isinstance(setpoint, (int, float)) and not isinstance(setpoint, bool):
        return Schedule.constant(float(setpoint))
    if hasattr(setpoint, 'update') and hasattr(setpoint, 'reset'):
        return setpoint
    raise ConfigError('setpoint', setpoint, 'a speed [rad/s] or a Schedule')


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


class _DriveLaw:
    """Common machinery: set-point, sensors, rejection of bad readings, the commands' record."""

    name = ''
    tuning_type: type = object

    def __init__(self, tuning=None, drive: Optional[DriveConfig] = None,
                 setpoint: Setpoint = OMEGA0_PAPER) -> None:
        self.tuning = self.tuning_type() if tuning is None else tuning
        if not isinstance(self.tuning, self.tuning_type):
            raise ConfigError('tuning', tuning, f'a {self.tuning_type.__name__}')
        self.drive = drive or DriveConfig()
        self.period = self.drive.period
        self.limits = self.drive.limits
        self.setpoint = _setpoint_law(setpoint)
        self.sensors = Sensors(self.drive.sensors)
        self.reset()

    def reset(self) -> None:
        """Forget all history: the next `update` is the first (bumpless start)."""
        self.sensors.reset()
        self.setpoint.reset()
        self.started = False
        self.last: Optional[DriveCommand] = None
        self.rejected = 0

    def _reference(self, t: float) -> tuple[float, Optional[float]]:
        cmd = self.setpoint.update(t)
        sp = cmd.top_drive_speed
        if sp is None or not _finite(sp):
            raise ConfigError('setpoint', sp, 'a finite speed [rad/s] at every time')
        vmax = self.limits.speed_max
        return min(max(float(sp), -vmax), vmax), cmd.W0

    def _accept(self, measurement: Optional[Mapping[str, float]],
                need: tuple[str, ...]) -> Optional[dict[str, float]]:
        """Return the sensors' reading, or None (rejected) if a value given is not finite."""
        if measurement is None:
            return None
        for key in need:
            if not _finite(measurement.get(key)):
                return None
        for key in (MOTOR_TORQUE, STRING_TORQUE):
            v = measurement.get(key)
            if v is not None and not _finite(v):
                return None
        return self.sensors.measure(measurement)

    def _hold(self, sp: float, W0: Optional[float]) -> DriveCommand:
        self.rejected += 1
        if self.last is not None:
            return self.last
        return self._command(sp, W0, 0.0, False)

    def _command(self, sp, W0, value, saturated) -> DriveCommand:
        raise NotImplementedError

    def impedance(self, s, sampled: bool = False):
        """Linearised Z_TD(s) [N m s/rad] (`drill_twin.control.impedance`)."""
        raise NotImplementedError

    def _sampled(self, s):
        """(z^-1, ZOH delay e^(-s Ts / 2)) at `s` for the sampled-data approximation."""
        return np.exp(-s * self.period), np.exp(-0.5 * s * self.period)

    def __repr__(self) -> str:
        return f'{type(self).__name__}({self.tuning!r}, {self.drive!r})'


class _PILaw(_DriveLaw):
    """A PI on a law-specific error, with the motor limits and conditional integration."""

    def __init__(self, tuning=None, drive: Optional[DriveConfig] = None,
                 setpoint: Setpoint = OMEGA0_PAPER) -> None:
        super().__init__(tuning, drive, setpoint)
        self.Kp, self.Ki, self.J_c = self.tuning.gains(self.drive)

    def reset(self) -> None:
        """Forget all history: the next `update` is the first (bumpless start)."""
        super().reset()
        self.integral = 0.0          # Ki int e dt [N m]
        self.omega_prev = 0.0        # last measured speed [rad/s]
        self.tau_prev = 0.0          # last command [N m]

    def _command(self, sp, W0, value, saturated) -> DriveCommand:
        lim = self.limits
        tau = min(max(value, lim.tau_min), lim.tau_max)
        return DriveCommand(None, W0, motor_torque=tau, setpoint=sp, saturated=saturated)

    def _start(self, m: dict[str, float]) -> None:
        self.integral = m.get(MOTOR_TORQUE, m.get(STRING_TORQUE, 0.0))
        self.omega_prev = m[OMEGA]
        self.tau_prev = self.integral

    def _error(self, sp: float, m: dict[str, float]) -> tuple[float, float]:
        """(e, extra torque) for this period; subclasses add their filters here."""
        return sp - m[OMEGA], 0.0

    def update(self, t: float, measurement: Optional[Mapping[str, float]] = None
               ) -> DriveCommand:
        """Motor torque command for the period starting at `t` [s] from this `measurement`."""
        sp, W0 = self._reference(t)
        m = self._accept(measurement, (OMEGA,))
        if m is None:
            return self._hold(sp, W0)
        if not self.started:
            self._start(m)
            self.started = True
        m = {MOTOR_TORQUE: self.tau_prev, **m}
        e, extra = self._error(sp, m)
        u = self.Kp * e + self.integral + extra
        lim, w = self.limits, m[OMEGA]
        wanted = u
        if w >= lim.speed_max:
            u = min(u, 0.0)
        elif w <= -lim.speed_max:
            u = max(u, 0.0)
        if math.isnan(u):    # only from absurd readings (inf - inf): hold the last torque
            u = wanted = self.tau_prev
        tau = min(max(u, lim.tau_min), lim.tau_max)
        saturated = tau != wanted
        if not (self.drive.anti_windup == 'clamp' and saturated and (wanted - tau) * e > 0.0):
            # bounded far beyond any motor, so even 'none' never overflows to inf
            self.integral = min(max(self.integral + self.Ki * self.period * e, -_I_MAX), _I_MAX)
        self.omega_prev, self.tau_prev = w, tau
        self.last = DriveCommand(None, W0, motor_torque=tau, setpoint=sp, saturated=saturated)
        return self.last

    def impedance(self, s, sampled: bool = False):
        """(J_TD - J_c) s + Kp + Ki / s [N m s/rad] at complex `s` [1/s].

        `sampled`: the law as coded, J_TD s + e^(-s Ts/2) D(z), z = e^(s Ts), with
        D = Kp + Ki Ts / (z - 1) - J_c (1 - 1/z) / Ts (forward-Euler integral, backward-difference
        acceleration, zero-order hold as a half-period delay); valid well below 1 / (2 Ts).
        """
        J = self.drive.J_TD
        if not sampled:
            return (J - self.J_c) * s + self.Kp + self.Ki / s
        zi, hold = self._sampled(s)
        Ts = self.period
        D = self.Kp + self.Ki * Ts * zi / (1.0 - zi) - self.J_c * (1.0 - zi) / Ts
        return J * s + hold * D


class StiffPI(_PILaw):
    """The stiff PI speed loop (the default drive): |r| ~ 0.96 at the first mode."""

    name = 'stiff_pi'
    tuning_type = StiffPITuning


class SoftTorque(_PILaw):
    """SoftTorque / SoftSpeed: a tuned PI with inertia compensation J_c d(omega)/dt."""

    name = 'soft_torque'
    tuning_type = SoftTorqueTuning

    def _error(self, sp: float, m: dict[str, float]) -> tuple[float, float]:
        w = m[OMEGA]
        return sp - w, self.J_c * (w - self.omega_prev) / self.period


class ZTorque(_PILaw):
    """Z-Torque: stiff PI on omega_sp - omega_hat - k tau0_hat / Z_p (NORCE's filter chain)."""

    name = 'z_torque'
    tuning_type = ZTorqueTuning

    def __init__(self, tuning=None, drive: Optional[DriveConfig] = None,
                 setpoint: Setpoint = OMEGA0_PAPER) -> None:
        tu = ZTorqueTuning() if tuning is None else tuning
        d = drive or DriveConfig()
        Ts, conv = d.period, d.filter_convention
        if isinstance(tu, ZTorqueTuning):
            self.f_enc, self.f_vfd = LowPass(tu.encoder, Ts, conv), LowPass(tu.vfd, Ts, conv)
            self.f_acc, self.f_lp = (LowPass(tu.acceleration, Ts, conv),
                                     LowPass(tu.low_pass, Ts, conv))
            self.f_hp = HighPass(tu.high_pass, Ts, conv)
        super().__init__(tu, d, setpoint)

    def _start(self, m: dict[str, float]) -> None:
        super()._start(m)
        tau0 = self._tau0_source(m, first=True)
        self.f_enc.reset(m[OMEGA])
        self.f_vfd.reset(m.get(MOTOR_TORQUE, self.integral))
        self.f_acc.reset(0.0)
        self.f_hp.reset(tau0)
        self.f_lp.reset(0.0)

    def _tau0_source(self, m: dict[str, float], first: bool = False) -> float:
        if self.tuning.use_string_torque:
            if STRING_TORQUE not in m:
                raise ConfigError('measurement', sorted(m), f'{STRING_TORQUE!r} '
                                  '(use_string_torque needs a measured string torque)')
            return m[STRING_TORQUE]
        if first:
            return m.get(MOTOR_TORQUE, self.integral)
        return self.tau_vfd - self.tuning.inertia_correction * self.drive.J_TD * self.acc

    def _error(self, sp: float, m: dict[str, float]) -> tuple[float, float]:
        w = m[OMEGA]
        self.omega_hat = self.f_enc(w)
        self.tau_vfd = self.f_vfd(m[MOTOR_TORQUE])
        self.acc = self.f_acc((w - self.omega_prev) / self.period)
        self.tau0_hat = self._tau0_source(m)
        self.tau0_feedback = self.f_lp(self.f_hp(self.tau0_hat))
        return sp - self.omega_hat - self.tuning.k * self.tau0_feedback / self.drive.Z_p, 0.0

    def impedance(self, s, sampled: bool = False):
        """Z_TD(s) of the linearised loop with its filters (continuous equivalents).

        With omega_hat = F_enc omega, tau0_hat = F_vfd tau_m - c J s F_acc omega and
        H = k F_hp F_lp / Z_p: Z_TD = J s + C (F_enc - c H J s F_acc) / (1 + C H F_vfd),
        C = Kp + Ki / s; without filters (Js + C) / (1 + k C / Z_p) -> Z_p / k for a stiff C.
        With ``use_string_torque``: Z_TD = (J s + C F_enc) / (1 + C H).

        `sampled`: the same with the discrete filters, C = Kp + Ki Ts / (z - 1), s -> (1 - 1/z) /
        Ts in the acceleration, the measured motor torque one period old (1/z) and the hold as a
        half-period delay (string torque measured: J s + hold C F_enc over 1 + hold C H).
        """
        tu, J = self.tuning, self.drive.J_TD
        if sampled:
            zi, hold = self._sampled(s)
            C = self.Kp + self.Ki * self.period * zi / (1.0 - zi)
            d_dt, old = (1.0 - zi) / self.period, zi
        else:
            hold, C, d_dt, old = 1.0, self.Kp + self.Ki / s, s, 1.0
        H = (tu.k * self.f_hp.response(s, sampled) * self.f_lp.response(s, sampled)
             / self.drive.Z_p)
        enc = self.f_enc.response(s, sampled)
        if tu.use_string_torque:
            return (J * s + hold * C * enc) / (1.0 + hold * C * H)
        c = tu.inertia_correction
        num = enc - c * H * J * d_dt * self.f_acc.response(s, sampled)
        return J * s + hold * C * num / (1.0 + C * H * self.f_vfd.response(s, sampled) * old)


class ImpedanceMatching(_DriveLaw):
    """Ideal impedance matching: a speed command omega_sp - k HP(tau_0) / Z_p, not a torque.

    An upper bound on what a drive could do: it assumes the speed follows the command exactly
    (an ideal speed source) and it needs the measured string torque ('surface_torque'). It
    returns both forms of the same law, `DriveCommand`:

    * sampled: ``top_drive_speed`` from the torque measured at t_k, held over the period. Against
      a string whose torque follows the imposed speed at once (no inertia between them: the top
      of the wave equation) this loop has a pole at z = -k: k = 1 never settles (a mode at the
      Nyquist frequency); use k < 1 or the implicit form.
    * implicit: the matched damper ``omega_TD = reference_speed - tau_s / damping`` with
      damping = Z_p / k and reference_speed = omega_sp + k LP(tau_0) / Z_p (LP = 1 - HP, the
      slow part the high-pass removes): a solver solves it with its top boundary at every step
      (with the up-going invariant alpha: omega_TD = (damping ref + Z_p alpha) / (damping + Z_p)).
    """

    name = 'impedance_matching'
    tuning_type = ImpedanceMatchingTuning

    def __init__(self, tuning=None, drive: Optional[DriveConfig] = None,
                 setpoint: Setpoint = OMEGA0_PAPER) -> None:
        tu = ImpedanceMatchingTuning() if tuning is None else tuning
        d = drive or DriveConfig()
        if isinstance(tu, ImpedanceMatchingTuning):
            self.f_hp = HighPass(tu.high_pass, d.period, d.filter_convention)
        super().__init__(tu, d, setpoint)

    def _command(self, sp, W0, value, saturated) -> DriveCommand:
        return DriveCommand(sp, W0, setpoint=sp, reference_speed=sp,
                            damping=self.drive.Z_p / self.tuning.k)

    def update(self, t: float, measurement: Optional[Mapping[str, float]] = None
               ) -> DriveCommand:
        """Speed command for the period starting at `t` [s] from the measured string torque."""
        sp, W0 = self._reference(t)
        m = self._accept(measurement, (STRING_TORQUE,))
        if m is None:
            return self._hold(sp, W0)
        tau = m[STRING_TORQUE]
        if not self.started:
            self.f_hp.reset(tau)
            self.started = True
        k, Z_p, vmax = self.tuning.k, self.drive.Z_p, self.limits.speed_max
        fast = self.f_hp(tau)
        w = sp - k * fast / Z_p
        wc = min(max(w, -vmax), vmax)
        ref = sp + k * (tau - fast) / Z_p
        self.last = DriveCommand(wc, W0, setpoint=sp, saturated=wc != w, reference_speed=ref,
                                 damping=Z_p / k)
        return self.last

    def impedance(self, s, sampled: bool = False):
        """Z_p / (k HP(s)) [N m s/rad]: Z_p / k without the high-pass (r = 0 at k = 1).

        The implicit (matched-damper) form, which a solver applies at each of its steps: the
        same with `sampled` (only the slow reference is sampled).
        """
        return self.drive.Z_p / (self.tuning.k * self.f_hp.response(s))


LAWS: dict[str, type] = {cls.name: cls for cls in (StiffPI, SoftTorque, ZTorque,
                                                   ImpedanceMatching)}
#: the laws that send a motor torque (a separate controller can run them; impedance matching is
#: an implicit boundary the solver applies at each of its steps)
TORQUE_LAWS: tuple[str, ...] = tuple(name for name, cls in LAWS.items()
                                     if not issubclass(cls, ImpedanceMatching))
_DRIVE_KEYS = ('law', 'J_TD', 'Z_p', 'period', 'limits', 'sensors', 'anti_windup',
               'filter_convention', 'tuning', 'setpoint')


def drive_law_from_dict(raw: Any, params=None, setpoint: Optional[Setpoint] = None):
    """Build a drive law from its YAML mapping; ConfigError names the key of a bad value.

    ::

        law: soft_torque            # stiff_pi | soft_torque | z_torque | impedance_matching
        period: 0.001               # control period Ts [s], 1e-3 .. 1e-2
        J_TD: 2900.0                # [kg m^2]
        Z_p: 298.57                 # [N m s/rad]; default J1 sqrt(G rho alpha) of `params`
        anti_windup: clamp          # clamp | none
        filter_convention: corner_period   # corner_period (NORCE) | time_constant
        limits: {tau_min: 0.0, tau_max: 60.0e+3, speed_max: 60.0}   # [N m, N m, rad/s]
        sensors: {seed: 1, delay_periods: 1, theta_dot: {noise: 0.01, quantum: 0.001}}
        tuning: {Kp_factor: 4.0, f_t: first_mode}   # the law's tuning fields
        setpoint: 14.42             # [rad/s], or a schedule mapping (control/schedule.py)

    SoftTorque's ``f_t: first_mode`` is the two-inertia first mode of J_TD, the series
    stiffness and I of `params`. Without `setpoint` here or as argument, params.Omega0.
    """
    raw = check_keys('', raw, _DRIVE_KEYS)
    name = raw.get('law')
    if name not in LAWS:
        raise ConfigError('law', name, ' | '.join(LAWS))
    cls = LAWS[name]
    scalars = ('J_TD', 'Z_p', 'period', 'anti_windup', 'filter_convention')
    kw: dict[str, Any] = {k: raw[k] for k in scalars if k in raw}
    if 'Z_p' not in kw and params is not None:
        kw['Z_p'] = pipe_impedance(params)
    kw['limits'] = MotorLimits.from_dict(raw.get('limits'))
    kw['sensors'] = SensorConfig.from_dict(raw.get('sensors'))
    drive = DriveConfig(**kw)
    tuning_raw = dict(check_keys('tuning', raw.get('tuning'),
                                 tuple(f for f in cls.tuning_type.__dataclass_fields__)))
    if cls is SoftTorque and tuning_raw.get('f_t') == 'first_mode':
        if params is None:
            raise ConfigError('tuning.f_t', 'first_mode', 'a frequency [Hz] (first_mode needs '
                              'the string parameters)')
        tuning_raw['f_t'] = two_inertia_first_mode(drive.J_TD, params.derived.k_series,
                                                   params.I)
    tuning = from_mapping(cls.tuning_type, tuning_raw, 'tuning')
    if 'setpoint' in raw:
        sp = raw['setpoint']
        setpoint = (Schedule.from_dict(sp, 'setpoint') if isinstance(sp, Mapping)
                    else check_number('setpoint', sp, 'rad/s'))
    elif setpoint is None:
        if params is None:
            raise ConfigError('setpoint', None, 'a speed [rad/s] or a schedule (no params)')
        setpoint = params.Omega0
    return cls(tuning, drive, setpoint)

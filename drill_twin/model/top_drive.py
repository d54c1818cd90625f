"""The closed loop in batch: a sampled drive law on the simulator's top drive (zero-order hold).

`ControlledRun` runs a law of `drill_twin.control.laws` (any object with ``period``, ``reset()``
and ``update(t, measurement)`` returning a `DriveCommand`-like object) on a `Simulator` whose
drive is the inertia (``top_drive: inertia``). At each sample t_k = k Ts it reads the surface,

    {'theta_dot': omega_TD, 'motor_torque': the torque applied over the period that just ended
     (the simulator's held torque at t_0: T0 at a nominal start), 'surface_torque': tau_s},

calls ``law.update(t_k, measurement)`` and holds ``cmd.motor_torque`` over [t_k, t_k + Ts)
(`Simulator.set_motor_torque`, which clips it to the motor's limits). A law that returns no
torque (impedance matching) gives the matched damper omega_TD = (D ref + Z_p alpha_in) / (D + Z_p)
instead (`Simulator.set_damper` with ``cmd.reference_speed`` and ``cmd.damping``), solved with
the top boundary at every solver step. `reset` resets the simulator and the law together.

With characteristics the model exists only at its grid times (dt = dx / c, 0.9947 ms at the
default grid and alpha = 1), so the control period must be a whole number of grid steps: the
law then samples grid states and its torque acts over exactly Ts (`grid_period` gives the
nearest such period; a period that is not one is refused). A period straddling grid steps would
apply each torque over 1 or 2 grid steps and hand the law interpolated states: a jitter that
the stiff inner loop of Z-Torque (torque feedback through J_TD d(omega)/dt) turns into a
chattering limit cycle. The element solver steps Ts in equal sub-steps: any period.

The model layer imports no law: the measurement keys are the signal names the laws read
(`drill_twin.control.drive`: OMEGA, MOTOR_TORQUE, STRING_TORQUE).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np

from drill_twin.errors import ConfigError
from drill_twin.model.signals import COLUMNS, column
from drill_twin.model.params import Params
from drill_twin.model.schemes import scheme_class
from drill_twin.model.simulator import Simulator, Trajectory

__all__ = ['ControlledRun', 'ControlledTrajectory', 'grid_period', 'control_period']

_C_MOTOR = column('motor_torque')
_PROGRESS_EVERY = 1.0   # [s] of simulated time between progress calls


def grid_period(sim: Simulator, period: float, low: float = 1e-3) -> float:
    """Return the control period nearest `period` [s] that `sim` samples exactly, >= `low` [s].

    A scheme with a fixed step: a whole number n >= 1 of its steps (n dt >= low); else `period`.
    """
    return _whole_steps(sim.max_step, period, low) if sim.fixed_step else float(period)


def control_period(params: Params, period: float, low: float = 1e-3) -> float:
    """`grid_period` of a simulator of `params`, without building one (no kernel is loaded)."""
    scheme = scheme_class(params)
    if not scheme.fixed_step:
        return float(period)
    return _whole_steps(scheme.step_for(params), period, low)


def _whole_steps(dt: float, period: float, low: float) -> float:
    n = max(1, int(round(period / dt)))
    while n * dt < low * (1.0 - 1e-12):
        n += 1
    return n * dt


@dataclass(frozen=True)
class ControlledTrajectory(Trajectory):
    """A `Trajectory` sampled once per control period, with the loop's own record.

    Row k holds the outputs at t_(k+1) = (k + 1) Ts, its 'motor_torque' the torque held over
    [t_k, t_(k+1)); `demanded` the torque the law asked for that period [N m] (NaN for the
    damper form) and `saturated` whether the law or the simulator's limits cut it (the damper:
    whether the drive's speed reached top_drive_speed_max).
    """

    demanded: np.ndarray = None
    saturated: np.ndarray = None
    law_name: str = ''


class ControlledRun:
    """A `Simulator` with a sampled drive law in the loop (module docstring).

    Parameters
    ----------
    sim : Simulator
        Its ``params.top_drive`` must be 'inertia' for a torque law (the damper form runs on
        either).
    law : drive law, optional
        ``period`` [s] (the control period Ts), ``reset()``, ``update(t, measurement)``. None:
        the commands come from outside, one per `command_step` (the simulator node's drive
        loop); then `period` is required.
    period : float, optional
        Overrides ``law.period`` [s].
    """

    def __init__(self, sim: Simulator, law: Any = None, period: Optional[float] = None) -> None:
        self.sim, self.law = sim, law
        if law is None and period is None:
            raise ConfigError('period', None, 'a control period [s] (no law gives one)')
        self.period = float(law.period if period is None else period)
        if not (math.isfinite(self.period) and self.period > 0.0):
            raise ConfigError('period', period, 'a control period > 0 s')
        self._grid_steps = 0
        if sim.fixed_step:
            steps = self.period / sim.max_step
            if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
                raise ConfigError('period', self.period, 'a whole number of wave steps of '
                                  f'{sim.max_step:.6g} s (the characteristics exist at grid '
                                  f'times only), e.g. {grid_period(sim, self.period):.9g} s')
            self._grid_steps = int(round(steps))
        self._start_loop()

    def _start_loop(self) -> None:
        if self.law is not None:
            self.law.reset()
        self.k = 0
        self.applied = self.sim.motor_torque
        self.last_command = None

    def reset(self, params=None, start: Optional[str] = None, perturbation: float = 0.0) -> None:
        """Reset the simulator (`Simulator.reset`) and the law: t = 0, the next period samples."""
        self.sim.reset(params, start, perturbation)
        self._start_loop()

    def measurement(self) -> dict[str, float]:
        """Return what the drive measures now: its speed, the last applied torque, tau_s."""
        s = self.sim.state()
        return {'theta_dot': s.theta_dot, 'motor_torque': self.applied,
                'surface_torque': s.surface_torque}

    def period_step(self) -> tuple[Any, float, bool]:
        """Run one control period: sample, command, hold, step; (state, demanded, saturated)."""
        return self.command_step(self.law.update(self.k * self.period, self.measurement()))

    def command_step(self, cmd: Any) -> tuple[Any, float, bool]:
        """Hold `cmd` over the next control period and step; (state, demanded, saturated).

        `cmd` is what a law returns (``motor_torque``, ``W0``, ``saturated``, and for the
        damper form ``reference_speed`` and ``damping``), computed here or by an external
        controller (the simulator node in lockstep): both run this one code path.
        """
        sim = self.sim
        self.last_command = cmd
        if cmd.motor_torque is None:
            sim.set_damper(cmd.reference_speed, cmd.damping)
            demanded, saturated = math.nan, False
            self.applied = math.nan
        else:
            demanded = float(cmd.motor_torque)
            self.applied = sim.set_motor_torque(demanded)
            saturated = bool(cmd.saturated) or self.applied != demanded
        if cmd.W0 is not None and cmd.W0 != sim.command.W0:
            sim.set_command(W0=cmd.W0)
        state = sim.step_grid(self._grid_steps) if self._grid_steps else sim.step(self.period)
        self.k += 1
        if cmd.motor_torque is None:   # the damper: an ideal speed source, saturated at the limit
            self.applied = state.motor_torque
            saturated = abs(state.theta_dot) >= sim.params.top_drive_speed_max
        return state, demanded, saturated

    def run(self, duration: float, progress: Optional[Callable[[float, float], None]] = None,
            on_period: Optional[Callable[['ControlledRun'], None]] = None
            ) -> ControlledTrajectory:
        """Run `duration` [s] (whole control periods); one output row per period.

        `on_period(self)` is called before each period (e.g. to change the command); `progress`
        about once per simulated second.
        """
        if self.law is None:
            raise ConfigError('law', None, 'a drive law (command_step runs external commands)')
        if not (math.isfinite(duration) and duration > 0.0):
            raise ConfigError('duration', duration, 'a finite time > 0 s')
        n = int(round(duration / self.period))
        if n < 1:
            raise ConfigError('duration', duration, f'>= one control period {self.period:g} s')
        data = np.empty((n, len(COLUMNS)))
        demanded, saturated = np.empty(n), np.zeros(n, dtype=bool)
        every = max(1, int(_PROGRESS_EVERY / self.period))
        for i in range(n):
            if on_period is not None:
                on_period(self)
            state, demanded[i], saturated[i] = self.period_step()
            row = data[i]
            row[:] = self.sim._last_row[0]    # the state reached (= `state`, without unpacking)
            if not math.isnan(demanded[i]):
                row[_C_MOTOR] = self.applied
            if progress is not None and (i + 1) % every == 0:
                progress((i + 1) * self.period, duration)
        return ControlledTrajectory(data=data, params=self.sim.params, start=self.sim.start,
                                    demanded=demanded, saturated=saturated,
                                    law_name=getattr(self.law, 'name', type(self.law).__name__))

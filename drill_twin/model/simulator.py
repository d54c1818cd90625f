"""One stepping API over M1 and M2: state, commands, `step`, `run`, outputs.

The same `Simulator` serves batch runs (`run`) and the real-time node (`step`); both advance one
torsion scheme (`schemes.TorsionScheme`, picked by `schemes.scheme_class`: M2's
``torsion_scheme``, characteristics by default, elements for M1) and ask it only through that
interface. Time is float seconds of simulated time; everything is SI.

A scheme with a fixed step (`TorsionScheme.fixed_step`: the characteristics' wave grid, dt = dx /
c) has states only at grid times. `step(duration)` keeps the time asked for so far, advances the
grid to the first grid time at or after it, and returns the outputs interpolated linearly in time
between the two grid states around it, stamped with the time asked; `run` samples the same way at
multiples of `sample_period`. So outputs come at exactly the times asked (repeated `step(0.01)`
calls 0.01 s apart, as the live node publishes them; `run(100, 1e-3)` 100 000 rows), from a model
that stays on its grid (at most one step, < 1 ms, ahead of the outputs). At the default grid (dt =
0.9947 ms) the offset of a 1 ms sample from the grid times before it cycles through the whole step
every 185 samples (median 0.25 ms): most samples are interpolated between two grid states, which
shortens one-step spikes and so moves regime fractions (the stick fraction reads ~1 % of the
time lower than on the grid states); statistics are read on grid times (`control_period` gives
a whole number of steps: `drill-twin bench`, the convergence study of `bench.waves`).

The top drive (`top_drive`): 'ideal' imposes the commanded speed (the paper's Theta = Omega0 t);
'inertia' makes the top a rotating inertia J_TD driven by a motor torque that `set_motor_torque`
holds until the next call (zero-order hold), J_TD omega_TD' = tau_m - tau_s, with tau_s the
string's torque at the top (`characteristics.top_inertia`, implicit; the element chain's node 0
by symplectic Euler). `set_damper` makes the top the matched damper of impedance matching
(omega_TD = reference - tau_s / damping, solved with the top boundary at every step) until the
next `set_motor_torque`. `ControlledRun` closes the loop with a law of `drill_twin.control`,
sampled at its control period.
"""
from __future__ import annotations

import math
from dataclasses import astuple, dataclass
from typing import Callable

import numpy as np

from drill_twin.errors import ConfigError, ModelError
from drill_twin.model.bit_rock import contact, law_vector
from drill_twin.model.cutting import SCHEMES, depth_of_cut, surface_ahead, surface_slope
from drill_twin.model.params import Command, Params, check_command
from drill_twin.model.schemes import (STARTS, TOP_DAMPER, TOP_INERTIA, TOP_SPEED,
                                      TorsionScheme, scheme_class)
from drill_twin.model.schemes.characteristics import interpolate_rows
from drill_twin.model.signals import COLUMNS, BitState, column

__all__ = ['Simulator', 'Trajectory', 'BitState', 'Command', 'STARTS', 'MAX_STEPS']

MAX_STEPS = 10 ** 10      # a run of more physics steps is refused before it starts
_CHUNK_STEPS = 100_000    # physics steps per kernel call at most: Ctrl-C and checks between calls
_PROGRESS_EVERY = 1.0     # [s] of simulated time between progress calls in `run`
_PLAUSIBLE = {'omega': 1e4, 'v': 100.0, 'U': 1e5}   # |value| beyond these is no drilling [SI]
#: [m] the bit below the rock surface its blades meet: deeper than any cutter (PDC cutters are
#: 8-19 mm) means the bit is pushed into the rock without cutting it, where the law has no meaning
MAX_INDENTATION = 0.05
_WAVE_CHUNK = 10.0        # [s] of simulated time per interpolation block of `run` (no progress)
_GRID_TOL = 1e-9          # fixed step: a time within this many steps of a grid time is it


@dataclass(frozen=True)
class Trajectory:
    """Sampled outputs of a run: `traj['omega']` etc. (names in `signals.SIGNALS`), SI units."""

    data: np.ndarray       # (samples, len(COLUMNS))
    params: Params
    start: str

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, column(name)]

    @property
    def t(self) -> np.ndarray:
        return self['t']

    def signals(self) -> dict[str, np.ndarray]:
        """All outputs by name."""
        return {name: self[name] for name in COLUMNS}


class Simulator:
    """Model M1 or M2 (per `params.model`) with its state, stepped by a compiled kernel.

    Parameters
    ----------
    params : Params
        All parameters; `params.model` selects M1 or M2, `params.dt` the largest step [s].
    start : {'paper', 'nominal'}
        'paper': the initial conditions (17)-(19), untwisted with a speed excess dOmega0 Omega0;
        'nominal': the exact nominal solution (10)-(16), pre-twisted, a fixed point of the model.
    perturbation : float
        Relative change of the bit speed and axial speed at the start (to probe stability) [-].
    """

    def __init__(self, params: Params, start: str = 'paper', perturbation: float = 0.0) -> None:
        self.reset(params, start, perturbation)

    # -- set-up ---------------------------------------------------------------------------------
    def reset(self, params: Params | None = None, start: str | None = None,
              perturbation: float = 0.0) -> None:
        """Start again at t = 0 (optionally with new parameters or another start)."""
        if params is not None:
            self.params = params
        if start is not None:
            if start not in STARTS:
                raise ConfigError('start', start, ' | '.join(STARTS))
            self.start = start
        if not math.isfinite(perturbation):
            raise ConfigError('perturbation', perturbation, 'a finite number')
        p, d = self.params, self.params.derived
        self._law = law_vector(p)
        self._cutting = SCHEMES[p.cutting_scheme]
        self.scheme: TorsionScheme = scheme_class(p)(p, self.start, perturbation)
        self.fixed_step = self.scheme.fixed_step
        self.max_step = self.scheme.max_step
        self._top_mode = TOP_INERTIA if p.top_drive == 'inertia' else TOP_SPEED
        # the held motor torque: the string torque of the start (T0 nominal, 0 untwisted)
        self._tau_m = d.T0 if self.start == 'nominal' else 0.0
        self._reference, self._damping = p.Omega0, 0.0
        self._command = Command(p.Omega0, p.W0)
        self._last_row = np.empty((1, len(COLUMNS)))
        self._no_rows = np.empty((0, len(COLUMNS)))
        self._t_target = 0.0   # simulated time `step` has been asked for so far
        self._last = self._advance(0, 0.0)  # outputs of the initial state (no step taken)
        self._prev_row = self._last_row.copy()   # characteristics: the grid state before

    @property
    def t(self) -> float:
        """Simulated time [s] of the outputs (`state`).

        With a fixed step the model's own grid time may be up to one step ahead after `step`.
        """
        return float(self._last.t) if self.fixed_step else float(self.scheme.axial[0])

    @property
    def model_time(self) -> float:
        """The model's own time [s]: the grid's with a fixed step (up to a step ahead of `t`)."""
        return float(self.scheme.axial[0])

    @property
    def command(self) -> Command:
        """The command in force."""
        return self._command

    def set_command(self, top_drive_speed: float | None = None, W0: float | None = None) -> None:
        """Change the top-drive speed [rad/s] and/or the weight on bit [N] from now on.

        The speed is imposed by the ideal drive only; with ``top_drive: inertia`` it is kept (and
        checked) but the motor torque (`set_motor_torque`) drives the top.
        """
        speed = self._command.top_drive_speed if top_drive_speed is None else top_drive_speed
        weight = self._command.W0 if W0 is None else W0
        self._command = check_command(self.params, speed, weight)

    @property
    def top_drive(self) -> str:
        """'ideal' (speed imposed), 'inertia' (motor torque held) or 'damper' (set_damper)."""
        return {TOP_SPEED: 'ideal', TOP_INERTIA: 'inertia', TOP_DAMPER: 'damper'}[self._top_mode]

    @property
    def motor_torque(self) -> float:
        """The motor torque held now [N m] (inertia drive; `state().motor_torque` in any mode)."""
        return self._tau_m

    def set_motor_torque(self, tau: float) -> float:
        """Hold the motor torque `tau` [N m] from now on (inertia drive); return the torque applied.

        The torque is clipped to [tau_min, tau_max]; at or beyond the speed limit
        (|theta_dot| >= top_drive_speed_max) the motor gives no torque that would speed the drive
        up further. After `set_damper` this makes the top an inertia again. ConfigError with the
        ideal drive (the speed is imposed there) or a torque that is not a finite number.
        """
        p = self.params
        if p.top_drive != 'inertia':
            raise ConfigError('top_drive', p.top_drive, "inertia (a motor torque needs the drive's"
                              ' inertia; the ideal drive imposes the speed)')
        if isinstance(tau, bool) or not isinstance(tau, (int, float, np.floating)) or not \
                math.isfinite(tau):
            raise ConfigError('motor_torque', tau, 'a finite torque [N m]')
        tau = min(max(float(tau), p.tau_min), p.tau_max)
        w = self._last.theta_dot
        if w >= p.top_drive_speed_max:
            tau = min(tau, 0.0)
        elif w <= -p.top_drive_speed_max:
            tau = max(tau, 0.0)
        self._tau_m = tau
        self._top_mode = TOP_INERTIA
        return tau

    def set_damper(self, reference_speed: float, damping: float) -> None:
        """Make the top a matched damper omega_TD = reference_speed - tau_s / damping from now on.

        Impedance matching's implicit form (`control.laws.ImpedanceMatching`): an ideal speed
        source that the top boundary solves at every step; reference_speed [rad/s] is the far end
        of the damper, not the drive's speed (it carries the mean torque: Omega0 + T0 k / Z_p,
        far above Omega0 at small alpha), so it is not clipped; damping [N m s/rad] must be > 0.
        Any drive mode.
        """
        for key, value in (('reference_speed', reference_speed), ('damping', damping)):
            if value is None or not math.isfinite(value):
                raise ConfigError(key, value, 'a finite number')
        if damping <= 0.0:
            raise ConfigError('damping', damping, 'an impedance > 0 N m s/rad')
        self._reference = float(reference_speed)
        self._damping = float(damping)
        self.scheme.set_damping(self._damping)
        self._top_mode = TOP_DAMPER

    def energy(self) -> dict[str, float]:
        """Return the mechanical energy now [J] by part.

        'top_drive' (1/2 J_TD omega_TD^2; 0 for an ideal drive), 'string' (kinetic + elastic of
        pipe, BHA and the bit's inertia: `TorsionScheme.string_energy`), 'axial' (1/2 M v^2).
        """
        scheme = self.scheme
        om_top, v = scheme.top_speed(), scheme.axial[2]
        top = 0.0 if self.params.top_drive == 'ideal' else 0.5 * scheme.top_inertia * om_top ** 2
        return {'top_drive': float(top), 'string': float(scheme.string_energy()),
                'axial': float(0.5 * self.params.M * v ** 2)}

    # -- stepping -------------------------------------------------------------------------------
    def _advance(self, n_steps: int, dt: float, out: np.ndarray | None = None,
                 out_every: int = 0) -> BitState:
        out = self._no_rows if out is None else out
        mode = self._top_mode
        top = (self._command.top_drive_speed if mode == TOP_SPEED else
               self._tau_m if mode == TOP_INERTIA else self._reference)
        done = self.scheme.advance(n_steps, dt, mode, top, self._command.W0, out, out_every,
                                   self._last_row)
        return self._checked_state(done, n_steps, dt)

    def _checked_state(self, done: int, n_steps: int, dt: float) -> BitState:
        """Return the state in `_last_row` after an advance of `done` of `n_steps`; check it."""
        state = BitState(*self._last_row[0])
        if done < n_steps:
            bad = [name for name in ('omega', 'v', 'U', 'T', 'W')
                   if not math.isfinite(getattr(state, name))]
            if bad:
                raise ModelError(state.t, bad[0], 'is no longer finite; the run ends here (reduce '
                                 'dt, or check the parameters and the command)')
            raise ModelError(state.t, 'omega', f'= {state.omega:.6g} rad/s turns the bit a whole '
                             f'blade sector in one step of {dt:.3g} s; the run ends here '
                             '(reduce dt)')
        for name, bound in _PLAUSIBLE.items():
            if abs(getattr(state, name)) > bound:
                raise ModelError(state.t, name, f'= {getattr(state, name):.4g} '
                                 f'{"rad/s" if name == "omega" else "m/s" if name == "v" else "m"}'
                                 f' is beyond any drilling (|{name}| <= {bound:g}); the run ends '
                                 'here (check the parameters)')
        surf, cut = self.scheme.rock_surface()
        depth = state.U - surface_ahead(self._cutting, surf, cut, self.params.derived.sector,
                                        state.phi)
        if depth > MAX_INDENTATION:
            raise ModelError(state.t, 'U', f'puts the bit {depth * 1e3:.0f} mm below the rock '
                             'its blades meet, deeper than any cutter: the bit is pushed into '
                             'the rock without cutting it (W0 above what the wearflats bear at '
                             'this speed; the bit-rock law has no meaning there); the run ends '
                             'here')
        return state

    def _advance_chunked(self, n_steps: int, dt: float, out: np.ndarray | None = None,
                         out_every: int = 0) -> BitState:
        """`_advance` in calls of at most about `_CHUNK_STEPS` steps (whole output rows each)."""
        per_call = max(1, _CHUNK_STEPS // out_every) * out_every if out_every else _CHUNK_STEPS
        done, row = 0, 0
        state = self._last
        while done < n_steps:
            steps = min(per_call, n_steps - done)
            rows = steps // out_every if out_every else 0
            chunk = None if out is None else out[row:row + rows]
            state = self._advance(steps, dt, chunk, out_every)
            done, row = done + steps, row + rows
        return state

    def state(self) -> BitState:
        """Return the outputs now (after the last step)."""
        return self._last

    def step(self, duration: float) -> BitState:
        """Advance by `duration` [s] in equal steps of at most `max_step`; return the outputs.

        With a fixed step the grid advances to the first grid time at or after the time asked
        for so far, and the outputs are interpolated to that time (module docstring).
        """
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ConfigError('duration', duration, 'a finite time >= 0 s')
        if self.fixed_step:
            return self._step_grid_interpolated(duration)
        n = math.ceil(duration / self.max_step - 1e-9)
        _check_steps(n, duration, self.max_step)
        if n > 0:
            self._last = self._advance_chunked(n, duration / n)
        self._t_target = float(self.scheme.axial[0])
        return self._last

    def _step_grid_interpolated(self, duration: float) -> BitState:
        dt = self.max_step
        self._t_target += duration
        target = self._t_target
        n = max(0, math.ceil((target - float(self.scheme.axial[0])) / dt - _GRID_TOL))
        _check_steps(n, duration, dt)
        if n > 1:
            self._advance_chunked(n - 1, dt)
        if n > 0:
            self._prev_row[:] = self._last_row   # the grid state before the last step
            self._advance(1, dt)
        grid = np.concatenate((self._prev_row, self._last_row))
        row = np.empty((1, len(COLUMNS)))
        interpolate_rows(grid, np.array([target]), _GRID_TOL, row)
        self._last = BitState(*row[0])
        return self._last

    def follow_speed(self, speeds: np.ndarray, h: float) -> np.ndarray:
        """Impose the top-drive speed ``speeds[k]`` [rad/s] over the k-th step of `h` [s].

        Returns the output rows at the steps' ends (len(speeds) x the columns of
        `signals.SIGNALS`), equal bit for bit to ``set_command(top_drive_speed=speeds[k])``
        then ``step(h)`` per k, in one compiled call where the scheme offers one
        (`TorsionScheme.follow_speed`; a replay of a log's speed), else by that loop. The ideal
        drive only; a speed outside the limits is refused before any step, as `set_command`
        refuses it; ModelError where the loop would raise it.
        """
        if self._top_mode != TOP_SPEED:
            raise ConfigError('top_drive', self.top_drive, 'ideal (follow_speed imposes the speed)')
        if not (math.isfinite(h) and h > 0.0):
            raise ConfigError('duration', h, 'a finite time > 0 s')
        speeds = np.ascontiguousarray(speeds, dtype=np.float64)
        limit, W0 = self.params.top_drive_speed_max, self._command.W0
        for bad in speeds[~(np.abs(speeds) <= limit)]:
            check_command(self.params, float(bad), W0)   # raises: not finite or beyond the limit
        rows = np.empty((speeds.size, len(COLUMNS)))
        got = None
        if self.fixed_step and speeds.size and h < _CHUNK_STEPS * self.max_step:
            _check_steps(math.ceil(h / self.max_step) + 1, h, self.max_step)
            limits = np.full(len(COLUMNS), math.inf)
            for name, bound in _PLAUSIBLE.items():
                limits[column(name)] = bound
            got = self.scheme.follow_speed(speeds, h, self._t_target, _GRID_TOL, W0, limits,
                                           MAX_INDENTATION, self._prev_row, self._last_row, rows)
        if got is None:
            for k, speed in enumerate(speeds):
                self.set_command(top_drive_speed=float(speed))
                rows[k] = astuple(self.step(h))
            return rows
        k, self._t_target, asked, done = got
        self._command = Command(float(speeds[min(k, speeds.size - 1)]), W0)
        if k < speeds.size:
            self._checked_state(done, asked, self.max_step)   # raises the loop's ModelError
            raise RuntimeError(f'follow_speed stopped at sample {k} on a state that passes')
        self._last = BitState(*rows[-1])
        return rows

    def step_grid(self, n_steps: int) -> BitState:
        """Advance exactly `n_steps` steps of a fixed-step scheme; return the grid state reached.

        No interpolation and no accumulated time: the outputs are the grid state at
        (steps taken) dt, and `step` continues from that time. A control loop sampling every
        n wave steps uses this (`top_drive.ControlledRun`): summing a period in floating point
        would drift off the grid after ~10^6 steps (`_GRID_TOL`) and shift the samples by a step.
        """
        if not self.fixed_step:
            raise ConfigError('torsion_scheme', self.params.torsion_scheme,
                              'a scheme with a fixed step (step_grid steps its grid)')
        n = int(n_steps)
        if n < 0:
            raise ConfigError('n_steps', n_steps, 'an integer >= 0')
        _check_steps(n, n * self.max_step, self.max_step)
        if n > 1:
            self._advance_chunked(n - 1, self.max_step)
        if n > 0:
            self._prev_row[:] = self._last_row
            self._advance(1, self.max_step)
        self._t_target = float(self.scheme.axial[0])
        self._last = BitState(*self._last_row[0])
        return self._last

    def _run_grid(self, rows: np.ndarray, sample_period: float) -> None:
        """Fill `rows` with the outputs at the next len(rows) sample times.

        Those are the times `step` would reach with steps of `sample_period`; each row comes
        from the grid states around its time, as in `step`.
        """
        dt = self.max_step
        targets = np.empty(len(rows))
        t = self._t_target
        for i in range(len(rows)):   # accumulated as `step` accumulates them
            t += sample_period
            targets[i] = t
        self._t_target = t
        n = max(0, math.ceil((t - float(self.scheme.axial[0])) / dt - _GRID_TOL))
        grid = np.empty((n + 2, len(COLUMNS)))
        grid[0], grid[1] = self._prev_row[0], self._last_row[0]
        if n > 0:
            self._advance_chunked(n, dt, grid[2:], 1)
        # the first grid state at or after each target (as `step` advances to it), and the one
        # before it
        interpolate_rows(grid, targets, _GRID_TOL, rows)
        self._prev_row[0], self._last_row[0] = grid[-2], grid[-1]
        self._last = BitState(*rows[-1])

    def run(self, duration: float, sample_period: float = 1e-3,
            progress: Callable[[float, float], None] | None = None) -> Trajectory:
        """Advance by `duration` [s], sampling the outputs every `sample_period` [s].

        `progress(t_done, duration)` is called about once per simulated second.
        """
        for key, value in (('duration', duration), ('sample_period', sample_period)):
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(key, value, 'a finite time > 0 s')
        per_sample = max(1, math.ceil(sample_period / self.max_step - 1e-9))
        # fixed: the grid's step, outputs interpolated to the sample times; else samples on steps
        dt = self.max_step if self.fixed_step else sample_period / per_sample
        samples = int(round(duration / sample_period))
        if samples < 1:
            raise ConfigError('sample_period', sample_period, f'<= duration = {duration:g} s')
        _check_steps(samples * per_sample, duration, dt)
        try:
            data = np.empty((samples, len(COLUMNS)))
        except (MemoryError, ValueError):
            raise ConfigError('duration', duration, f'fewer samples than {samples:.3g} (one every '
                              f'{sample_period:g} s do not fit in memory): shorten the run or '
                              'sample less often') from None
        every = _PROGRESS_EVERY if progress is not None or not self.fixed_step else _WAVE_CHUNK
        chunk = max(1, int(every / sample_period))
        for start in range(0, samples, chunk):
            rows = data[start:start + chunk]
            if self.fixed_step:
                self._run_grid(rows, sample_period)
            else:
                self._last = self._advance_chunked(len(rows) * per_sample, dt, rows, per_sample)
            if progress is not None:
                progress((start + len(rows)) * sample_period, duration)
        if not self.fixed_step:
            self._t_target = float(self.scheme.axial[0])
        return Trajectory(data=data, params=self.params, start=self.start)

    # -- checks ---------------------------------------------------------------------------------
    @property
    def node_inertia(self) -> np.ndarray:
        """Inertia lumped at the scheme's nodes below the top that `rates` balances [kg m^2]."""
        return self.scheme.node_inertia

    def profile(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x [m], omega [rad/s], tau [N m]) along the string at its nodes now, x down, 0 at top.

        tau = G J dPhi/dx (negative while the string is twisted by the drive: -tau(0) is the
        surface torque); `TorsionScheme.profile`.
        """
        return self.scheme.profile()

    def stuck(self) -> np.ndarray:
        """Boolean mask at the `profile` nodes: where side friction holds the string still now.

        `TorsionScheme.stuck` (all False without side friction).
        """
        return self.scheme.stuck()

    @property
    def own_drive(self) -> bool:
        """Tell whether the scheme runs the drive law itself (a well's ``drive:``).

        With the inertia drive `set_motor_torque` then holds a torque the scheme does not use.
        """
        return self.scheme.own_drive

    def rates(self) -> dict[str, np.ndarray | float]:
        """Time derivatives of the state now (the continuous model, not the step).

        'omega_dot' (nodes below the top) [rad/s^2]: `TorsionScheme.node_torques` over
        `node_inertia`; 'v_dot' [m/s^2]; and 'd_dot' [m/s]: the rate of the depth of cut, v minus
        the slope of the uncut surface the blade meets times omega.
        """
        scheme = self.scheme
        _, U, v = scheme.axial[:3]
        phi, om_bit = scheme.bit_angle, scheme.profile()[1][-1]
        surf, cut = scheme.rock_surface()
        sector = self.params.derived.sector
        d = depth_of_cut(self._cutting, surf, cut, sector, phi, om_bit, U)
        W, T = contact(d, om_bit, v, self._law)[:2]
        slope = surface_slope(self._cutting, surf, cut, sector, phi)
        return {'omega_dot': scheme.node_torques(T) / scheme.node_inertia,
                'v_dot': (self._command.W0 - W) / self.params.M,
                'd_dot': v - slope * om_bit}


def _check_steps(n_steps: int, duration: float, dt: float) -> None:
    """Refuse a run of more than `MAX_STEPS` physics steps before it starts."""
    if n_steps > MAX_STEPS:
        raise ConfigError('duration', duration, f'a run of at most {MAX_STEPS:.0e} physics steps '
                          f'(this one needs {n_steps:.3g} steps of {dt:.3g} s): shorten it or '
                          'raise dt')

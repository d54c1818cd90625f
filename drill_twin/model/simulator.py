"""One stepping API over M1 and M2: state, commands, `step`, `run`, outputs.

The same `Simulator` serves batch runs (`run`) and the real-time node (`step`); both call one
compiled driver: M1 and M2 with `torsion_scheme: elements` the element kernel (`kernel.advance`),
M2 with `torsion_scheme: characteristics` (the default) the exact delay lines of
`characteristics.advance_waves`. Time is float seconds of simulated time; everything is SI.

With characteristics the step is the wave grid's dt = dx / c (fixed; `max_step`), and the model's
states exist only at grid times. `step(duration)` keeps the time asked for so far, advances the
grid to the first grid time at or after it, and returns the outputs interpolated linearly in time
between the two grid states around it, stamped with the time asked; `run` samples the same way at
multiples of `sample_period`. So outputs come at exactly the times asked (repeated `step(0.01)`
calls 0.01 s apart, as the live node publishes them; `run(100, 1e-3)` 100 000 rows), from a model
that stays on its grid (at most one step, < 1 ms, ahead of the outputs). At the default grid
(dt = 0.995 ms) a 1 ms sample lies within 0.005 ms of a grid time, so the samples are the grid
states almost everywhere; the convergence study (`waves_bench`) samples the grid states
themselves.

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
from dataclasses import dataclass
from typing import Callable

import numpy as np

from drill_twin.errors import ConfigError, ModelError
from drill_twin.model import characteristics as waves
from drill_twin.model import kernel
from drill_twin.model.bit_rock import contact, law_vector
from drill_twin.model.kernel import TOP_DAMPER, TOP_INERTIA, TOP_SPEED
from drill_twin.model.cutting import (SCHEMES, depth_of_cut, initial_surface, surface_ahead,
                                      surface_slope)
from drill_twin.model.params import Command, Params, check_command
from drill_twin.model.signals import COLUMNS, BitState, column
from drill_twin.model.torsion import build_chain

__all__ = ['Simulator', 'Trajectory', 'BitState', 'Command', 'STARTS', 'MAX_STEPS',
           'uses_characteristics']

STARTS = ('paper', 'nominal')
MAX_STEPS = 10 ** 10      # a run of more physics steps is refused before it starts
_STABILITY_MARGIN = 0.9   # keep the step this far below the explicit stability limit
_CHUNK_STEPS = 100_000    # physics steps per kernel call at most: Ctrl-C and checks between calls
_PROGRESS_EVERY = 1.0     # [s] of simulated time between progress calls in `run`
_PLAUSIBLE = {'omega': 1e4, 'v': 100.0, 'U': 1e5}   # |value| beyond these is no drilling [SI]
#: [m] the bit below the rock surface its blades meet: deeper than any cutter (PDC cutters are
#: 8-19 mm) means the bit is pushed into the rock without cutting it, where the law has no meaning
MAX_INDENTATION = 0.05
_WAVE_CHUNK = 10.0        # [s] of simulated time per interpolation block of `run` (no progress)
_GRID_TOL = 1e-9          # characteristics: a time within this many steps of a grid time is it


def uses_characteristics(p: Params) -> bool:
    """Whether `p` is stepped by the characteristics (M2 with torsion_scheme characteristics)."""
    return p.model == 'M2' and p.torsion_scheme == 'characteristics'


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
        self._scheme = SCHEMES[p.cutting_scheme]
        self.waves = uses_characteristics(p)
        self._top_mode = TOP_INERTIA if p.top_drive == 'inertia' else TOP_SPEED
        # the held motor torque: the string torque of the start (T0 nominal, 0 untwisted)
        self._tau_m = d.T0 if self.start == 'nominal' else 0.0
        self._reference, self._damping = p.Omega0, 0.0
        if self.waves:
            self.chain = None
            self.grid = waves.build_grid(p, p.wave_dt, p.bit_substeps)
            self._wave = waves.initial_state(p, self.grid, self.start, perturbation)
            self._coef = self.grid.coefficients(p.J_TD)
            self._J_top = p.J_TD
            self._ax = self._wave.ax
            self.max_step = self.grid.dt
        else:
            self.grid = None
            self.chain = build_chain(p)
            self.max_step = min(p.dt, _STABILITY_MARGIN * self.chain.stable_step())
            n = self.chain.n
            if self.start == 'nominal':
                self._phi = self.chain.nominal_twist(d.T0)
                self._om = np.full(n + 1, p.Omega0)
            else:  # (18), (19): untwisted, speed rising linearly with depth to (1 + dOmega0) Omega0
                self._phi = np.zeros(n + 1)
                self._om = p.Omega0 * (1.0 + p.dOmega0 * self.chain.x / (p.L1 + p.L2))
            self._om[n] *= 1.0 + perturbation
            self._ax = np.array([0.0, 0.0, d.V0 * (1.0 + perturbation), d.d0, p.W0, d.T0])
            self._surf, self._cut = initial_surface(self._scheme, p.N2, d.sector, self._phi[n],
                                                    0.0, d.d0)
            self._mass, self._kel = self.chain.mass, self.chain.stiffness
            self._J_top = p.J_TD + self.chain.mass[0]   # the drive and half the first element
        self._command = Command(p.Omega0, p.W0)
        self._last_row = np.empty((1, len(COLUMNS)))
        self._no_rows = np.empty((0, len(COLUMNS)))
        self._t_target = 0.0   # simulated time `step` has been asked for so far
        self._last = self._advance(0, 0.0)  # outputs of the initial state (no step taken)
        self._prev_row = self._last_row.copy()   # characteristics: the grid state before

    @property
    def t(self) -> float:
        """Simulated time [s] of the outputs (`state`).

        With characteristics the model's own grid time may be up to one step ahead after `step`.
        """
        return float(self._last.t) if self.waves else float(self._ax[0])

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
        if self.waves:
            self._coef[waves.K_DAMP] = self._damping
        self._top_mode = TOP_DAMPER

    def energy(self) -> dict[str, float]:
        """Return the mechanical energy now [J] by part.

        'top_drive' (1/2 J_TD omega_TD^2; 0 for an ideal drive), 'string' (kinetic + elastic of
        pipe, BHA and the bit's inertia), 'axial' (1/2 M v^2).

        Characteristics: the exact grid energy (`characteristics.string_energy`) plus
        1/2 I2 omega_b^2. Elements: sum 1/2 m_i omega_i^2 over nodes 1..n plus sum 1/2 k_e
        (Phi_e-1 - Phi_e)^2 (M1: the bit inertia and the spring).
        """
        if self.waves:
            w = self._wave
            om_top, om_b, v = w.bnd[waves.B_OMEGA_TOP], w.bnd[waves.B_OMEGA_BIT], w.ax[2]
            string = waves.string_energy(w) + 0.5 * self.grid.I2 * om_b ** 2
        else:
            om_top, v = self._om[0], self._ax[2]
            dphi = self._phi[:-1] - self._phi[1:]
            string = float(0.5 * np.sum(self._mass[1:] * self._om[1:] ** 2)
                           + 0.5 * np.sum(self._kel[1:] * dphi ** 2))
        top = 0.0 if self.params.top_drive == 'ideal' else 0.5 * self._J_top * om_top ** 2
        return {'top_drive': float(top), 'string': float(string),
                'axial': float(0.5 * self.params.M * v ** 2)}

    # -- stepping -------------------------------------------------------------------------------
    def _advance(self, n_steps: int, dt: float, out: np.ndarray | None = None,
                 out_every: int = 0) -> BitState:
        out = self._no_rows if out is None else out
        mode = self._top_mode
        top = (self._command.top_drive_speed if mode == TOP_SPEED else
               self._tau_m if mode == TOP_INERTIA else self._reference)
        if self.waves:
            w = self._wave
            done = waves.advance_waves(w.down_p, w.up_p, w.down_c, w.up_c, w.head, w.bnd, w.ax,
                                       w.surf, w.cut, self._law, self._scheme,
                                       self.params.derived.sector, self.params.M, self._coef,
                                       mode, top, self._command.W0, n_steps, out_every, out,
                                       self._last_row)
        else:
            done = kernel.advance(self._phi, self._om, self._mass, self._kel, self._ax,
                                  self._surf, self._cut, self._law, self._scheme,
                                  self.params.derived.sector, self.params.M,
                                  top, self._command.W0, dt, n_steps, out_every, out,
                                  self._last_row, mode, self._J_top, self._damping)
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
        surf, cut = (self._wave.surf, self._wave.cut) if self.waves else (self._surf, self._cut)
        depth = state.U - surface_ahead(self._scheme, surf, cut, self.params.derived.sector,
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

        With characteristics the step is fixed: the grid advances to the first grid time at or
        after the time asked for so far, and the outputs are interpolated to that time (module
        docstring).
        """
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ConfigError('duration', duration, 'a finite time >= 0 s')
        if self.waves:
            return self._step_waves(duration)
        n = math.ceil(duration / self.max_step - 1e-9)
        _check_steps(n, duration, self.max_step)
        if n > 0:
            self._last = self._advance_chunked(n, duration / n)
        self._t_target = float(self._ax[0])
        return self._last

    def _step_waves(self, duration: float) -> BitState:
        dt = self.max_step
        self._t_target += duration
        target = self._t_target
        n = max(0, math.ceil((target - float(self._ax[0])) / dt - _GRID_TOL))
        _check_steps(n, duration, dt)
        if n > 1:
            self._advance_chunked(n - 1, dt)
        if n > 0:
            self._prev_row[:] = self._last_row   # the grid state before the last step
            self._advance(1, dt)
        grid = np.concatenate((self._prev_row, self._last_row))
        row = np.empty((1, len(COLUMNS)))
        waves.interpolate_rows(grid, np.array([target]), _GRID_TOL, row)
        self._last = BitState(*row[0])
        return self._last

    def step_grid(self, n_steps: int) -> BitState:
        """Characteristics: advance exactly `n_steps` wave steps; return the grid state reached.

        No interpolation and no accumulated time: the outputs are the grid state at
        (steps taken) dt, and `step` continues from that time. A control loop sampling every
        n wave steps uses this (`top_drive.ControlledRun`): summing a period in floating point
        would drift off the grid after ~10^6 steps (`_GRID_TOL`) and shift the samples by a step.
        """
        if not self.waves:
            raise ConfigError('torsion_scheme', self.params.torsion_scheme,
                              'characteristics (step_grid steps the wave grid)')
        n = int(n_steps)
        if n < 0:
            raise ConfigError('n_steps', n_steps, 'an integer >= 0')
        _check_steps(n, n * self.max_step, self.max_step)
        if n > 1:
            self._advance_chunked(n - 1, self.max_step)
        if n > 0:
            self._prev_row[:] = self._last_row
            self._advance(1, self.max_step)
        self._t_target = float(self._ax[0])
        self._last = BitState(*self._last_row[0])
        return self._last

    def _run_waves(self, rows: np.ndarray, sample_period: float) -> None:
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
        n = max(0, math.ceil((t - float(self._ax[0])) / dt - _GRID_TOL))
        grid = np.empty((n + 2, len(COLUMNS)))
        grid[0], grid[1] = self._prev_row[0], self._last_row[0]
        if n > 0:
            self._advance_chunked(n, dt, grid[2:], 1)
        # the first grid state at or after each target (as `step` advances to it), and the one
        # before it
        waves.interpolate_rows(grid, targets, _GRID_TOL, rows)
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
        if self.waves:   # the grid's step; outputs interpolated to the sample times
            per_sample = max(1, math.ceil(sample_period / self.max_step - 1e-9))
            dt = self.max_step
        else:
            per_sample = max(1, math.ceil(sample_period / self.max_step - 1e-9))
            dt = sample_period / per_sample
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
        every = _PROGRESS_EVERY if progress is not None or not self.waves else _WAVE_CHUNK
        chunk = max(1, int(every / sample_period))
        for start in range(0, samples, chunk):
            rows = data[start:start + chunk]
            if self.waves:
                self._run_waves(rows, sample_period)
            else:
                self._last = self._advance_chunked(len(rows) * per_sample, dt, rows, per_sample)
            if progress is not None:
                progress((start + len(rows)) * sample_period, duration)
        if not self.waves:
            self._t_target = float(self._ax[0])
        return Trajectory(data=data, params=self.params, start=self.start)

    # -- checks ---------------------------------------------------------------------------------
    @property
    def node_inertia(self) -> np.ndarray:
        """Inertia lumped at the nodes 1..n that `rates` balances [kg m^2].

        Elements: the chain's node masses. Characteristics: alpha rho J dx at the grid nodes (the
        joint node half of each section), alpha rho J2 dx / 2 + I2 at the bit.
        """
        if not self.waves:
            return self.chain.mass[1:]
        p, g = self.params, self.grid
        J = np.where(g.x[1:] < p.L1, p.derived.J1, p.derived.J2)
        m = p.alpha * p.rho * J * g.dx
        m[g.n_pipe - 1] = p.alpha * p.rho * (p.derived.J1 + p.derived.J2) * g.dx / 2
        m[-1] = p.alpha * p.rho * p.derived.J2 * g.dx / 2 + g.I2
        return m

    def profile(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x [m], omega [rad/s], tau [N m]) along the string at its nodes now, x down, 0 at top.

        tau = G J dPhi/dx (negative while the string is twisted by the drive: -tau(0) is the
        surface torque). Characteristics: the grid nodes, exact values. Elements: the chain's
        nodes, tau the mean of the two elements' torques at a node (the end element's at the
        ends).
        """
        if self.waves:
            return waves.profile(self._wave)
        element = self._kel[1:] * (self._phi[1:] - self._phi[:-1])
        tau = np.concatenate(([element[0]], 0.5 * (element[:-1] + element[1:]), [element[-1]]))
        return self.chain.x.copy(), self._om.copy(), tau

    def rates(self) -> dict[str, np.ndarray | float]:
        """Time derivatives of the state now (the continuous model, not the step).

        'omega_dot' (nodes 1..n) [rad/s^2], 'v_dot' [m/s^2], and 'd_dot' [m/s]: the rate of the
        depth of cut, v minus the slope of the uncut surface the blade meets times omega.
        Characteristics: 'omega_dot' is the torque balance of `node_inertia` at the grid nodes,
        (tau_i+1 - tau_i-1) / 2 (central differences of the exact nodal torques) and
        -T - (tau_N-1 + tau_N) / 2 at the bit.
        """
        if self.waves:
            w = self._wave
            x, om, tau = waves.profile(w)
            U, v, phi = w.ax[1], w.ax[2], w.bnd[waves.B_PHI]
            surf, cut = w.surf, w.cut
            torque = np.empty(x.size - 1)
            torque[:-1] = 0.5 * (tau[2:] - tau[:-2])
        else:
            n, phi_n, om, kel = self.chain.n, self._phi, self._om, self._kel
            U, v, phi = self._ax[1], self._ax[2], phi_n[n]
            surf, cut = self._surf, self._cut
        sector = self.params.derived.sector
        d = depth_of_cut(self._scheme, surf, cut, sector, phi, om[-1], U)
        W, T = contact(d, om[-1], v, self._law)[:2]
        if self.waves:
            torque[-1] = -T - 0.5 * (tau[-2] + tau[-1])
        else:
            k = np.append(kel, 0.0)
            torque_in = k[1:n + 1] * (phi_n[:n] - phi_n[1:])
            torque_out = np.append(k[2:n + 1] * (phi_n[1:n] - phi_n[2:]), T)
            torque = torque_in - torque_out
        slope = surface_slope(self._scheme, surf, cut, sector, phi)
        return {'omega_dot': torque / self.node_inertia,
                'v_dot': (self._command.W0 - W) / self.params.M,
                'd_dot': v - slope * om[-1]}


def _check_steps(n_steps: int, duration: float, dt: float) -> None:
    """Refuse a run of more than `MAX_STEPS` physics steps before it starts."""
    if n_steps > MAX_STEPS:
        raise ConfigError('duration', duration, f'a run of at most {MAX_STEPS:.0e} physics steps '
                          f'(this one needs {n_steps:.3g} steps of {dt:.3g} s): shorten it or '
                          'raise dt')

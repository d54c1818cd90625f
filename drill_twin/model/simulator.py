"""One stepping API over M1 and M2: state, commands, `step`, `run`, outputs.

The same `Simulator` serves batch runs (`run`) and the real-time node (`step`); both call the one
compiled kernel. Time is float seconds of simulated time; everything is SI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from drill_twin.errors import ConfigError, ModelError
from drill_twin.model import kernel
from drill_twin.model.bit_rock import contact, law_vector
from drill_twin.model.cutting import SCHEMES, depth_of_cut, initial_surface, surface_slope
from drill_twin.model.params import Command, Params, check_command
from drill_twin.model.signals import COLUMNS, BitState, column
from drill_twin.model.torsion import build_chain

__all__ = ['Simulator', 'Trajectory', 'BitState', 'Command', 'STARTS', 'MAX_STEPS']

STARTS = ('paper', 'nominal')
MAX_STEPS = 10 ** 10      # a run of more physics steps is refused before it starts
_STABILITY_MARGIN = 0.9   # keep the step this far below the explicit stability limit
_CHUNK_STEPS = 100_000    # physics steps per kernel call at most: Ctrl-C and checks between calls
_PROGRESS_EVERY = 1.0     # [s] of simulated time between progress calls in `run`
_PLAUSIBLE = {'omega': 1e4, 'v': 100.0, 'U': 1e5}   # |value| beyond these is no drilling [SI]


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
        self.chain = build_chain(p)
        self._law = law_vector(p)
        self._scheme = SCHEMES[p.cutting_scheme]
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
        self._surf, self._cut = initial_surface(self._scheme, p.N2, d.sector, self._phi[n], 0.0,
                                                d.d0)
        self._mass, self._kel = self.chain.mass, self.chain.stiffness
        self._command = Command(p.Omega0, p.W0)
        self._last_row = np.empty((1, len(COLUMNS)))
        self._no_rows = np.empty((0, len(COLUMNS)))
        self._last = self._advance(0, 0.0)  # outputs of the initial state (no step taken)

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return float(self._ax[0])

    @property
    def command(self) -> Command:
        """The command in force."""
        return self._command

    def set_command(self, top_drive_speed: float | None = None, W0: float | None = None) -> None:
        """Change the top-drive speed [rad/s] and/or the weight on bit [N] from now on."""
        speed = self._command.top_drive_speed if top_drive_speed is None else top_drive_speed
        weight = self._command.W0 if W0 is None else W0
        self._command = check_command(self.params, speed, weight)

    # -- stepping -------------------------------------------------------------------------------
    def _advance(self, n_steps: int, dt: float, out: np.ndarray | None = None,
                 out_every: int = 0) -> BitState:
        out = self._no_rows if out is None else out
        done = kernel.advance(self._phi, self._om, self._mass, self._kel, self._ax, self._surf,
                              self._cut, self._law, self._scheme, self.params.derived.sector,
                              self.params.M, self._command.top_drive_speed, self._command.W0, dt,
                              n_steps, out_every, out, self._last_row)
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
        """Advance by `duration` [s] in equal steps of at most `max_step`; return the outputs."""
        if not (math.isfinite(duration) and duration >= 0.0):
            raise ConfigError('duration', duration, 'a finite time >= 0 s')
        n = math.ceil(duration / self.max_step - 1e-9)
        _check_steps(n, duration, self.max_step)
        if n > 0:
            self._last = self._advance_chunked(n, duration / n)
        return self._last

    def run(self, duration: float, sample_period: float = 1e-3,
            progress: Callable[[float, float], None] | None = None) -> Trajectory:
        """Advance by `duration` [s], sampling the outputs every `sample_period` [s].

        `progress(t_done, duration)` is called about once per simulated second.
        """
        for key, value in (('duration', duration), ('sample_period', sample_period)):
            if not (math.isfinite(value) and value > 0.0):
                raise ConfigError(key, value, 'a finite time > 0 s')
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
        chunk = max(1, int(_PROGRESS_EVERY / sample_period))
        for start in range(0, samples, chunk):
            rows = data[start:start + chunk]
            self._last = self._advance_chunked(len(rows) * per_sample, dt, rows, per_sample)
            if progress is not None:
                progress((start + len(rows)) * sample_period, duration)
        return Trajectory(data=data, params=self.params, start=self.start)

    # -- checks ---------------------------------------------------------------------------------
    def rates(self) -> dict[str, np.ndarray | float]:
        """Time derivatives of the state now (the continuous model, not the step).

        'omega_dot' (nodes 1..n) [rad/s^2], 'v_dot' [m/s^2], and 'd_dot' [m/s]: the rate of the
        depth of cut, v minus the slope of the uncut surface the blade meets times omega.
        """
        n, phi, om, kel, mass = self.chain.n, self._phi, self._om, self._kel, self._mass
        t, U, v = self._ax[:3]
        d = depth_of_cut(self._scheme, self._surf, self._cut, self.params.derived.sector,
                         phi[n], om[n], U)
        W, T = contact(d, om[n], v, self._law)[:2]
        k = np.append(kel, 0.0)
        torque_in = k[1:n + 1] * (phi[:n] - phi[1:])
        torque_out = np.append(k[2:n + 1] * (phi[1:n] - phi[2:]), T)
        slope = surface_slope(self._scheme, self._surf, self._cut, self.params.derived.sector,
                              phi[n])
        return {'omega_dot': (torque_in - torque_out) / mass[1:],
                'v_dot': (self._command.W0 - W) / self.params.M,
                'd_dot': v - slope * om[n]}


def _check_steps(n_steps: int, duration: float, dt: float) -> None:
    """Refuse a run of more than `MAX_STEPS` physics steps before it starts."""
    if n_steps > MAX_STEPS:
        raise ConfigError('duration', duration, f'a run of at most {MAX_STEPS:.0e} physics steps '
                          f'(this one needs {n_steps:.3g} steps of {dt:.3g} s): shorten it or '
                          'raise dt')

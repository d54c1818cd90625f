"""The estimator for a real well (params with ``well:``): the marching hindcast, a replay nowcast.

* **hindcast**: `well_march.WellMarch` on the twin's own grid of the well (exact where every node
  above the bit turns, to the interpolation of the samples onto the grid; NaN where a stuck
  point hides the bit, and for the march's start-up);
* **nowcast**: the twin's own well **replayed** on the measured top speed: the scheme
  (`well_characteristics.WellCharacteristics`) stepped from the well's configured start at the
  first reading (from t = 0 to it if the stamps are the twin's: 0 < t < T), its top node given
  the measured speed at each grid step (the interior then evolves as the real string's would,
  exactly so on the grid for the true model: the top's emitted wave is 2 omega_TD - a whatever
  drives it), then stepped on over the readings' latency to the stamp t (a copy, the top speed
  held at the newest reading's). Its std: the RMS residual of the replayed bit against the
  hindcast wherever the hindcast is defined (averaged exponentially over `severity_window`), in
  quadrature with the hindcast's noise std; Omega0 until the hindcast has been seen once (the
  replay unverified). A stretch after a restart (bad data) does not start from the configured
  start: there the nowcast is the hindcast held over the lag, its std the RMS change of the
  hindcast over a lag (Omega0 until N such changes are seen);
* **hindcast noise std**: `estimator.hindcast_std`'s four-tap formula with the impedances of the
  top and bottom sections (exact for two sections without losses, an estimate otherwise);
* a node is taken stuck where its reconstructed speed is within max(3 std, 1 % Omega0) of zero.

`WellStream` is the per-sample form (for `streaming.StreamEstimator`): over a clean stream it
gives the numbers of `estimate_well_segment` (the same march fed in pieces, the same recurrences).
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from drill_twin.estimation.well_march import WellMarch, well_grid
from drill_twin.model._jit import njit
from drill_twin.model.params import Params
from drill_twin.model.schemes.base import TOP_SPEED
from drill_twin.model.schemes.well_characteristics import advance_well
from drill_twin.model.signals import COLUMNS

_NO_ROWS = np.empty((0, len(COLUMNS)))

__all__ = ['well_lag', 'well_hindcast_std', 'stick_tolerance', 'estimate_well_segment',
           'WellStream', 'STICK_FLOOR', 'well_compliance']

#: [-] a node turning slower than this fraction of Omega0 (or 3 hindcast std) counts as stuck
STICK_FLOOR = 0.01


@njit
def _replay_run(commands, down, up, om, Zu, Zd, Fs, Fd, D, inv_A, bnd, ax, surf, cut, law,
                scheme, sector, M, coef, W0, out, last, om_bit, T_bit):
    """Step the well one grid step per top speed of `commands` (`advance_well`, TOP_SPEED).

    Writes the bit's speed and torque after each step to om_bit, T_bit; returns the steps done.
    """
    N = om.shape[0] - 1
    for k in range(commands.shape[0]):
        if advance_well(down, up, om, Zu, Zd, Fs, Fd, D, inv_A, bnd, ax, surf, cut, law, scheme,
                        sector, M, coef, TOP_SPEED, commands[k], W0, 1, 0, out, last) < 1:
            for j in range(k, commands.shape[0]):
                om_bit[j] = np.nan
                T_bit[j] = np.nan
            return k
        om_bit[k] = om[N]
        T_bit[k] = ax[5]
    return commands.shape[0]


def _replay(scheme, commands: np.ndarray, W0: float) -> tuple[np.ndarray, np.ndarray]:
    """(bit speed, torque) after each step of `scheme` on the top speeds `commands`."""
    g, p = scheme.grid, scheme.params
    om_bit, T_bit = np.empty(commands.size), np.empty(commands.size)
    _replay_run(np.ascontiguousarray(commands, dtype=np.float64), scheme.down, scheme.up,
                scheme.om, g.Z_up, g.Z_down, g.F_s, scheme.F_d, g.D, scheme.inv_A, scheme.bnd,
                scheme.ax, scheme.surf, scheme.cut, scheme.law, scheme.cutting,
                p.derived.sector, p.M, scheme.coef, W0, _NO_ROWS, np.empty((1, len(COLUMNS))),
                om_bit, T_bit)
    return om_bit, T_bit


def well_lag(p: Params) -> float:
    """Return the travel time to the bit on the well's grid, N dt [s]."""
    g = well_grid(p)
    return g.n * g.dt


def well_compliance(p: Params) -> float:
    """Return the string's compliance sum dx / (G J) = sum dt / Z over the cells [rad / N m]."""
    g = well_grid(p)
    return float(np.sum(g.dt / g.Z_down[:-1]))


def well_hindcast_std(p: Params, torque_noise: float, speed_noise: float) -> tuple[float, float]:
    """Std of the hindcast bit speed [rad/s] and torque [N m] from white noise (docstring)."""
    g = well_grid(p)
    Zt, Zb = g.Z_down[0], g.Z_up[-1]
    s2 = speed_noise ** 2 + (torque_noise / Zt) ** 2
    r = Zt / Zb
    return 0.5 * math.sqrt((1 + r * r) * s2), 0.5 * Zb * math.sqrt((1 + r * r) * s2)


def stick_tolerance(p: Params, std_w: float) -> float:
    """Speeds within this of zero [rad/s] count as stuck (max(3 std, STICK_FLOOR Omega0))."""
    return max(3.0 * std_w, STICK_FLOOR * p.Omega0)


class _Held:
    """The held nowcast's spread: an exponential RMS of the bit's change over one lag."""

    def __init__(self, N: int, h: float, window: float) -> None:
        self.N, self.k = N, min(1.0, h / window)
        self.var, self.weight, self.count = 0.0, 0.0, 0

    def feed(self, c: float) -> None:
        """Take one change of the bit speed over a lag [rad/s] (NaN: skipped)."""
        if math.isfinite(c):
            k = self.k
            self.var += k * (c * c - self.var)
            self.weight += k * (1.0 - self.weight)
            self.count += 1

    @property
    def rms(self) -> float:
        """The RMS change [rad/s]; NaN before N changes."""
        if self.count < self.N or self.weight <= 0.0:
            return math.nan
        return math.sqrt(self.var / self.weight)


def estimate_well_segment(t: np.ndarray, theta_dot: np.ndarray, surface_torque: np.ndarray,
                          p: Params, config, replay: bool = True) -> dict:
    """`estimator.estimate_segment` for a well (module docstring): the dict of per-sample arrays.

    `replay`: the stretch starts at the well's configured start (the stream's first stretch).
    """
    ws = WellStream(p, config, replay=replay)
    n = t.size
    keys = ('t_hind', 'hind_omega', 'hind_T', 'hind_std_omega', 'hind_std_T', 'now_omega',
            'now_T', 'now_std_omega', 'now_std_T')
    out = {k: np.full(n, np.nan) for k in keys}
    out['hidden'] = np.zeros(n, dtype=bool)
    for i in range(n):   # the march is fed in pieces: the same numbers as one piece
        r = ws.update(float(t[i]), float(theta_dot[i]), float(surface_torque[i]))
        for k in keys:
            out[k][i] = r[k]
        out['hidden'][i] = r['hidden']
    return out


class WellStream:
    """The well's estimate sample by sample over one clean stretch (module docstring)."""

    def __init__(self, p: Params, config, profile: bool = False, replay: bool = True) -> None:
        self.params, self.config = p, config
        self.replay = None
        if replay:
            from drill_twin.model.schemes.well_characteristics import WellCharacteristics
            self.replay = WellCharacteristics(p)
            self._W0 = float(p.W0)   # on bottom the replayed bit cuts under the given weight
            self._ahead = WellCharacteristics(p) if config.delay > 0.0 else None
        self.std_w, self.std_T = well_hindcast_std(p, config.torque_noise, config.speed_noise)
        self.march = WellMarch(p, stick_tolerance(p, self.std_w), profile=profile)
        self.grid = self.march.grid
        self.N = self.march.n
        self.lag = self.N * self.grid.dt + config.delay
        self.tau0: Optional[float] = None
        self.last: Optional[tuple[float, float, float]] = None
        self.steps = 0
        cap = 2 * self.N + 2
        self._om = np.full(cap, np.nan)    # the bit's speeds at the last 2N + 2 steps (ring)
        self._T = np.full(cap, np.nan)
        self._hid = np.zeros(cap, dtype=bool)
        self._held = _Held(self.N, self.grid.dt, p.severity_window)
        self._rep_om = np.full(cap, np.nan)     # the replayed bit at the last 2N + 2 steps
        self._resid = _Held(1, self.grid.dt, p.severity_window)
        self._rep_now = (math.nan, math.nan)    # the replayed bit (omega, T) at the newest step

    def _feed(self, w: np.ndarray, s: np.ndarray) -> None:
        om, T, hid = self.march.feed(w, s)
        N, cap = self.N, self._om.size
        rep = self.replay
        if rep is not None:
            rom = np.empty(w.size)
            start = 1 if self.steps == 0 else 0   # step 0: the replay's start itself
            if start:
                rom[0] = rep.om[-1]
            rT = np.full(w.size, float(rep.ax[5]))
            rom[start:], rT[start:] = _replay(rep, w[start:], self._W0)
            self._rep_now = (float(rom[-1]), float(rT[-1]))
            self._rep_om[(self.steps + np.arange(w.size)) % cap] = rom
        for q in range(w.size):
            j = self.steps + q - N     # the bit's step of this top step
            if j < 0:
                continue
            i = j % cap
            self._om[i], self._T[i], self._hid[i] = om[q], T[q], hid[q]
            if rep is not None:
                self._resid.feed(om[q] - self._rep_om[i])
            if j >= N:
                self._held.feed(om[q] - self._om[(j - N) % cap])
        self.steps += w.size

    def _predict(self, t: float, theta_dot: float) -> tuple[float, float]:
        """Return the replayed bit (omega, T) stepped on from the newest grid step to stamp `t`.

        The readings are `delay` old: a copy of the replay takes the whole steps up to t with
        the top speed held at the newest reading's.
        """
        rep, sc, h = self.replay, self._ahead, self.grid.dt
        k = int(round((t - (self.tau0 + (self.steps - 1) * h)) / h))
        if k <= 0:
            return self._rep_now
        for name in ('down', 'up', 'om', 'bnd', 'ax', 'surf', 'cut'):
            getattr(sc, name)[:] = getattr(rep, name)
        om, T = _replay(sc, np.full(k, float(theta_dot)), self._W0)
        return float(om[-1]), float(T[-1])

    def _start_replay(self, tau: float, theta_dot: float) -> None:
        """Step the replay from the start at t = 0 to the first reading at `tau` [s].

        A stream stamped in the twin's time (0 <= tau < T) began at the configured start at
        t = 0: the replay takes the round(tau / dt) steps before the first reading, the top speed
        linear from the start's to the reading's. Otherwise the start is taken at `tau`.
        """
        rep, h = self.replay, self.grid.dt
        if rep is None or not 0.0 < tau < self.N * h:
            return
        k = int(round(tau / h))
        w0 = float(rep.om[0])
        if k > 0:
            _replay(rep, w0 + (theta_dot - w0) * np.arange(1, k + 1) / k, self._W0)

    def update(self, t: float, theta_dot: float, surface_torque: float) -> dict:
        """Take one clean sample (the caller checks the stream); its estimate."""
        h = self.grid.dt
        tau = t - self.config.delay
        if self.tau0 is None:
            self.tau0 = tau
            self._start_replay(tau, theta_dot)
            self._feed(np.array([theta_dot]), np.array([surface_torque]))
        else:
            j0 = self.steps
            j1 = int(np.floor((tau - self.tau0) / h + 1e-9)) + 1
            if j1 > j0:
                x = self.tau0 + h * np.arange(j0, j1)
                xp = np.array([self.last[0], tau])
                self._feed(np.interp(x, xp, np.array([self.last[1], theta_dot])),
                           np.interp(x, xp, np.array([self.last[2], surface_torque])))
        self.last = (tau, theta_dot, surface_torque)
        nan = math.nan
        out = {'t_hind': nan, 'hind_omega': nan, 'hind_T': nan, 'hind_std_omega': nan,
               'hind_std_T': nan, 'now_omega': nan, 'now_T': nan, 'now_std_omega': nan,
               'now_std_T': nan, 'hidden': False}
        m = self.steps - 1 - self.N
        if m < 0:
            return out
        i = m % self._om.size
        w, T = float(self._om[i]), float(self._T[i])
        out['t_hind'] = self.tau0 + m * h
        out['hidden'] = bool(self._hid[i])
        if math.isfinite(w):
            out['hind_omega'], out['hind_std_omega'] = w, self.std_w
        if math.isfinite(T):
            out['hind_T'], out['hind_std_T'] = T, self.std_T
        if self.replay is not None:
            spread = self._resid.rms
            if not math.isfinite(spread):   # unverified: the hindcast not seen yet
                spread = self.params.Omega0
            wn, Tn = self._predict(t, theta_dot) if self._ahead is not None else self._rep_now
            if math.isfinite(wn):
                out['now_omega'] = wn
                out['now_std_omega'] = math.hypot(spread, self.std_w)
                out['now_T'], out['now_std_T'] = Tn, self.std_T
        elif math.isfinite(w):   # the hindcast held over the lag
            spread = self._held.rms
            if not math.isfinite(spread):   # uncalibrated: the bit's change over T unknown
                spread = self.params.Omega0
            out['now_omega'] = w
            out['now_std_omega'] = math.hypot(spread, self.std_w)
            if math.isfinite(T):
                out['now_T'], out['now_std_T'] = T, self.std_T
        return out

    def profile(self) -> Optional[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
        """(t [s], x [m], omega [rad/s], tau [N m]) at the newest hindcast time.

        None while any node of it is unknown (a stuck point hides the string below it, or the
        march's start-up): a profile is given whole or not at all.
        """
        got = self.march.profile()
        if got is None or self.tau0 is None:
            return None
        m, x, om, tau = got
        if not (np.isfinite(om).all() and np.isfinite(tau).all()):
            return None
        return self.tau0 + m * self.grid.dt, x, om, tau

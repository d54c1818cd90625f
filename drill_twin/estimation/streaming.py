"""The estimator one sample at a time (for a node): the same numbers as `estimator.estimate`.

`StreamEstimator.update(t, theta_dot, surface_torque)` takes each surface sample as it arrives
and returns the estimate of that sample (`estimator.Estimate`'s fields, scalars). A sample that
is not finite, not later than the last, or off the stretch's step by more than
`stream.RATE_TOLERANCE` restarts the stretch (and the estimate is invalid for 2 T, as in batch);
`notes` collects one line per restart. The grid, the hindcast and the shadow bits are those of
`estimator.estimate_segment`, extended by each sample: over a clean stream the two agree (a test).
The stretch's arrays grow with it (about 40 kB per second of data at alpha = 1).
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from drill_twin.estimation import _kernel as K
from drill_twin.estimation.estimator import (NUDGE_FLOOR, NUDGE_WINDOW, REGIME_CODES,
                                             EstimatorConfig, _Member, check_delay,
                                             hindcast_std)
from drill_twin.estimation.hindcast import profile_at, string_grid
from drill_twin.estimation.stream import RATE_TOLERANCE
from drill_twin.model.params import Params

__all__ = ['StreamEstimator']


class _Grow:
    """A float64 array that grows at its end (amortised doubling)."""

    def __init__(self) -> None:
        self.data, self.n = np.empty(1024), 0

    def extend(self, values: np.ndarray) -> None:
        need = self.n + values.size
        if need > self.data.size:
            bigger = np.empty(max(need, 2 * self.data.size))
            bigger[:self.n] = self.data[:self.n]
            self.data = bigger
        self.data[self.n:need] = values
        self.n = need

    @property
    def view(self) -> np.ndarray:
        return self.data[:self.n]


class StreamEstimator:
    """Estimate the bit sample by sample (module docstring)."""

    def __init__(self, p: Params, config: EstimatorConfig = EstimatorConfig()) -> None:
        self.params, self.config = p, config
        self.notes: list[str] = []
        self.is_well = p.well is not None
        if self.is_well:   # the marching hindcast and the held nowcast (`well_estimator`)
            from drill_twin.estimation.well_estimator import well_compliance
            check_delay(config, None, p)
            self.grid = None
            self.compliance = well_compliance(p)
            self._restart()
            self.lag = self._ws.lag
            return
        self.grid = g = string_grid(p)
        check_delay(config, g)
        #: the string's compliance [rad / N m]: L1 / G J1 + L2 / G J2 (G J = Z c, L = n dx)
        self.compliance = g.dt * (g.n_pipe / g.Z_pipe + g.n_bha / g.Z_bha)
        self.lag = (g.n_pipe + g.n_bha) * g.dt + config.delay
        self.std_w, self.std_T = hindcast_std(g, config.torque_noise, config.speed_noise)
        self.gate = max(self.std_w, NUDGE_FLOOR * p.Omega0)
        self.smooth = max(1.0, NUDGE_WINDOW / g.dt)
        self.horizon = g.n_pipe + g.n_bha + int(math.ceil(config.delay / g.dt)) + 2
        self.member_params = config.member_params(p)
        self._restart()

    def _restart(self) -> None:
        self.tau0: Optional[float] = None
        self.last: Optional[tuple[float, float, float]] = None   # (tau, up0, down0)
        self.step: Optional[float] = None
        self.k = 0
        if self.is_well:   # the replay from the configured start in the first stretch only
            from drill_twin.estimation.well_estimator import WellStream
            first = not hasattr(self, '_ws')
            self._ws = WellStream(self.params, self.config, profile=True, replay=first)
            return
        self.a, self.b = _Grow(), _Grow()       # up_0, down_0 on the grid from step 0
        self.downJ = _Grow()                    # BHA down-going at the joint from step n1
        self.down, self.omega, self.T = _Grow(), _Grow(), _Grow()   # the bit from `first`
        self.members = None
        self._spread = (0.0, 0.0)

    def _invalid(self, t: float) -> dict:
        nan = math.nan
        return {'t': t, 'valid': False, 't_hind': nan, 'hind_omega': nan, 'hind_T': nan,
                'hind_std_omega': nan, 'hind_std_T': nan, 'now_omega': nan, 'now_T': nan,
                'now_std_omega': nan, 'now_std_T': nan, 'regime': REGIME_CODES['invalid']}

    def update(self, t: float, theta_dot: float, surface_torque: float) -> dict:
        """Take one sample (stamp [s], speed [rad/s], string torque [N m]); its estimate."""
        g, cfg = self.grid, self.config
        h = g.dt if g is not None else 0.0
        if not all(math.isfinite(x) for x in (t, theta_dot, surface_torque)):
            self.notes.append(f'sample at t = {t}: not finite: estimate restarted')
            self._restart()
            return self._invalid(t)
        tau = t - cfg.delay
        if self.is_well:
            up, down = theta_dot, surface_torque
        else:
            q = surface_torque / g.Z_pipe
            up, down = theta_dot - q, theta_dot + q
        if self.last is not None:
            dt = tau - self.last[0]
            if dt <= 0.0 or (self.step is not None
                             and abs(dt - self.step) > RATE_TOLERANCE * self.step):
                self.notes.append(f'sample at t = {t:.6f} s: stamp step {dt:.6g} s off the '
                                  f'stretch\'s {self.step}: estimate restarted')
                self._restart()
            elif self.step is None:
                self.step = dt
        if self.is_well:
            self.last = (tau, up, down)
            return self._well(t, theta_dot, surface_torque)
        if self.tau0 is None:
            self.tau0 = tau
            self.a.extend(np.array([up]))
            self.b.extend(np.array([down]))
        else:
            j0 = self.a.n
            j1 = int(np.floor((tau - self.tau0) / h + 1e-9)) + 1
            if j1 > j0:
                x = self.tau0 + h * np.arange(j0, j1)
                xp = np.array([self.last[0], tau])
                self.a.extend(np.interp(x, xp, np.array([self.last[1], up])))
                self.b.extend(np.interp(x, xp, np.array([self.last[2], down])))
        self.last = (tau, up, down)
        self._extend_hindcast()
        out = self._estimate(t)
        self.k += 1
        return out

    def _well(self, t: float, theta_dot: float, surface_torque: float) -> dict:
        """Return the well's estimate of one clean sample (`well_estimator.WellStream`)."""
        r = self._ws.update(t, theta_dot, surface_torque)
        self.k += 1
        out = self._invalid(t)
        out.update({k: r[k] for k in ('t_hind', 'hind_omega', 'hind_T', 'hind_std_omega',
                                      'hind_std_T', 'now_omega', 'now_T', 'now_std_omega',
                                      'now_std_T')})
        out['hidden'] = r['hidden']
        if math.isfinite(out['now_omega']):   # the hindcast may be hidden (NaN) meanwhile
            p = self.params
            wb = out['now_omega']
            out['valid'] = True
            out['regime'] = (REGIME_CODES['backward'] if wb < -p.omega_stick else
                             REGIME_CODES['stick'] if abs(wb) <= p.omega_stick else
                             REGIME_CODES['cutting'])
        return out

    def _extend_hindcast(self) -> None:
        g = self.grid
        n1, n2, Zp, Zc = g.n_pipe, g.n_bha, g.Z_pipe, g.Z_bha
        a, b = self.a.view, self.b.view
        # the joint at steps s = n1 + downJ.n ... a.n - 1 - n1
        s = np.arange(n1 + self.downJ.n, a.size - n1)
        if s.size:
            up1, down1 = a[s + n1], b[s - n1]
            omega = 0.5 * (up1 + down1)
            tau_z = 0.5 * Zp / Zc * (up1 - down1)
            self.downJ.extend(omega - tau_z)
        # the bit at steps i = first + down.n ... (needs up_J at i + n2)
        first = n1 + n2
        i = np.arange(first + self.down.n, a.size - n1 - n2)
        if i.size:
            sj = i + n2        # joint step of the up-going wave
            up1, down1 = a[sj + n1], b[sj - n1]
            up_b = 0.5 * (up1 + down1) + 0.5 * Zp / Zc * (up1 - down1)
            down_b = self.downJ.view[i - n2 - n1]
            omega = 0.5 * (up_b + down_b)
            T = 0.5 * Zc * (down_b - up_b)
            self.down.extend(down_b)
            self.omega.extend(omega)
            self.T.extend(T)

    def _estimate(self, t: float) -> dict:
        g, cfg, p = self.grid, self.config, self.params
        h, n1, n2 = g.dt, g.n_pipe, g.n_bha
        first = n1 + n2
        J = self.a.n - 1
        m = J - n1 - n2
        out = self._invalid(t)
        if m < first + 2 or self.omega.n == 0:
            return out
        if self.members is None:
            members = [_Member(q, float(self.omega.view[0])) for q in self.member_params]
            self.members = members
            self.S = np.vstack([mb.s for mb in members])
            self.SURF = np.vstack([mb.surf for mb in members])
            self.CUT = np.vstack([mb.cut for mb in members])
            self.LAW = np.vstack([mb.law for mb in members])
            self.W0 = np.array([mb.W0 for mb in members])
            self.at = np.full(len(members), first - 1)
            self.alive = np.ones(len(members), dtype=np.bool_)
            self.resid = np.zeros(len(members))
        omega = self.omega.view
        T_bit = self.T.view
        if g.I2 > 0.0 and omega.size > 2:
            i = m - first
            rate = (3.0 * omega[i] - 4.0 * omega[i - 1] + omega[i - 2]) / (2.0 * h)
            hind_T = T_bit[i] - g.I2 * rate
        else:
            hind_T = T_bit[m - first]
        now_om = np.empty((1, len(self.members)))
        now_T = np.empty((1, len(self.members)))
        q = (t - self.tau0) / h
        mb0 = self.members[0]
        K.run_segment(np.array([m]), np.array([q]), first, self.down.view, omega,
                      self.downJ.view, self.b.view, n1, n2, h, g.Z_bha, g.Z_pipe, g.I2,
                      cfg.nudge, self.gate, self.smooth, self.S, self.SURF, self.CUT, self.LAW,
                      self.W0, p.M, mb0.scheme, mb0.sector, self.horizon, cfg.ensemble_every,
                      now_om, now_T, self.at, self.alive, self.resid, self.k)
        w = now_om[0]
        good = np.isfinite(w)
        if good.sum() > 1:
            self._spread = (float(np.std(w[good])), float(np.std(now_T[0][good])))
        spread = self._spread
        out.update(t_hind=self.tau0 + m * h, hind_omega=float(omega[m - first]),
                   hind_T=float(hind_T), hind_std_omega=self.std_w, hind_std_T=self.std_T,
                   now_omega=float(w[0]), now_T=float(now_T[0][0]))
        if math.isfinite(out['now_omega']):
            out['now_std_omega'] = math.hypot(spread[0], self.std_w)
            out['now_std_T'] = math.hypot(spread[1], self.std_T)
            out['valid'] = True
            wb = out['now_omega']
            stick = abs(wb) <= p.omega_stick
            out['regime'] = (REGIME_CODES['backward'] if wb < -p.omega_stick else
                             REGIME_CODES['stick'] if stick else REGIME_CODES['cutting'])
        return out

    def profile(self) -> Optional[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
        """(t [s], x [m], omega [rad/s], tau [N m]) of the string at the newest hindcast time.

        `hindcast.profile_at` over the last stretch (the twin's ``profile`` T behind the newest
        sample); None until the stretch holds the history it needs (T + 2 L2 / c).
        """
        if self.is_well:
            return self._ws.profile()
        g = self.grid
        n1, n2 = g.n_pipe, g.n_bha
        m = self.a.n - 1 - n1 - n2           # the newest hindcast step
        lo = m - n1 - 2 * n2
        if self.tau0 is None or lo < 0:
            return None
        x, omega, tau = profile_at(self.a.view[lo:], self.b.view[lo:], g, m - lo)
        return self.tau0 + m * g.dt, x, omega, tau

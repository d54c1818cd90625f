"""Fit the paper's string on bottom to a log's statistics: the simulated method of moments.

On bottom at alpha = 1 the string's stick-slip is chaotic: two runs that start a millionth
apart part within seconds, so a fit of the torque's time series is ill-posed (its cost is noise
in the parameters). What a log of drilling fixes is its statistics, and those the twin
reproduces: the mean surface torque [N m] and, where the log has the rig's rate of penetration
(the block's speed, a ``rop`` column), the mean ROP [m/s]. In steady drilling the bit-rock law
ties them to the parameters as T = a/2 (W0/zeta - W_f (1/zeta - mu gamma)), W_f = sigma1 a l nb
the wearflat's weight, and ROP proportional to (W0 - W_f) / eps1, so that the mean torque fixes
one combination of W0 and sigma1 and the mean ROP another with eps1; stick-slip only adds a
percent (docs/calibration.md has the figures).

The model's statistics `model_statistics` of a parameter set: the twin holds the log's mean
top-drive speed (the paper's ideal drive) from the paper's start, settles `settle` seconds (the
transient a rig's string went through before the log), then is averaged over the log's length;
an evaluation is the mean of `runs` such runs with different start perturbations (different
draws of the stick-slip). The log's statistics scatter about the model's by the spread of a
single log-length window, Sigma, measured from `spread` single runs at the fit (plus the
sensors' noise on a mean, sigma^2 / samples).

Fit (`calibrate_on_bottom`): Gauss-Newton on s(theta) = s_log with a regression Jacobian: at the
current point the twin is run at theta and theta +- h e_j (h = `step` of each value), a linear
model is fitted to those means by least squares (it averages their chaotic noise), Sigma is
pooled from the runs' scatter about each point's mean (the spread there: it changes with the
keys, as the stick-slip's attractor does), and the generalised least-squares step (weight
Sigma^-1) is taken, at most a quarter of each value. It stops when every step is within the
noise of a mean of `runs` runs (2 std / sqrt(runs)); a last step is taken from the mean of the
`spread` runs at the fit. The 95 % interval is the delta method's: cov = (J^T Sigma^-1 J)^-1
(1 + 1 / spread), the last term for the noise of that mean; value +- 1.96 std. A key whose
interval's half-width exceeds half its value is "not identifiable from this log"; keys beyond
the statistics' number are refused.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from drill_twin.calibration.fit import Z95, Calibration, fitted_params
from drill_twin.calibration.keys import FitKey
from drill_twin.errors import ConfigError
from drill_twin.model.params import Params
from drill_twin.model.signals import column
from drill_twin.model.simulator import Simulator

__all__ = ['OnBottomLog', 'STATISTICS', 'log_statistics', 'model_statistics',
           'calibrate_on_bottom', 'MIN_LOG']

#: the shortest on-bottom log [s]: over a hundred stick-slip periods (6.1 Hz on the paper's string)
MIN_LOG = 20.0
#: the statistics: name, unit (each log gives the first, and the second with a rop column)
STATISTICS = (('mean surface torque', 'N m'), ('mean ROP', 'm/s'))
_PERIOD = 0.01     # [s] the twin's output sampling for the means
#: seconds of the fitted twin's surface torque kept for the figure [s]
SAMPLE = 2.0
_PERTURBATION = 1e-3


@dataclass(frozen=True, eq=False)
class OnBottomLog:
    """A clean on-bottom surface log (SI): stamps [s], speed [rad/s], torque [N m], ROP [m/s].

    `rop` is None where the log has no rate of penetration; the noises are the sensors' std.
    """

    t: np.ndarray
    theta_dot: np.ndarray
    surface_torque: np.ndarray
    torque_noise: float
    rop: Optional[np.ndarray] = None
    rop_noise: float = 0.0
    name: str = 'log'

    @property
    def duration(self) -> float:
        """Span of the stamps [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def speed(self) -> float:
        """Mean top-drive speed [rad/s], which the twin holds."""
        return float(np.mean(self.theta_dot))


def log_statistics(log: OnBottomLog) -> tuple[np.ndarray, np.ndarray]:
    """(statistics, their variance from the sensors' noise on a mean) of one log."""
    n = log.t.size
    s = [float(np.mean(log.surface_torque))]
    v = [log.torque_noise ** 2 / n]
    if log.rop is not None:
        s.append(float(np.mean(log.rop)))
        v.append(log.rop_noise ** 2 / n)
    return np.array(s), np.array(v)


def _drilling(p: Params, log: OnBottomLog, settle: float, length: float, perturbation: float):
    """(t from the end of settling [s], the trajectory's rows after it) of `p` drilling as `log`.

    The ideal drive holds the log's mean speed from the paper's start, start perturbation
    `perturbation` [-]; `settle` [s] of it are cut off, `length` [s] kept.
    """
    q = p.replace(Omega0=log.speed, top_drive='ideal')
    tr = Simulator(q, 'paper', perturbation).run(settle + length, _PERIOD)
    keep = tr.t > settle + 0.5 * _PERIOD
    return tr.t[keep] - settle, tr.data[keep]


def model_statistics(p: Params, log: OnBottomLog, settle: float, first: int, runs: int
                     ) -> np.ndarray:
    """Statistics of `runs` runs of `p` (rows; start perturbations (first + i) 1e-3) for `log`."""
    rows = []
    for i in range(runs):
        _, data = _drilling(p, log, settle, log.duration, _PERTURBATION * (first + i))
        row = [float(np.mean(data[:, column('surface_torque')]))]
        if log.rop is not None:
            row.append(float(np.mean(data[:, column('v')])))
        rows.append(row)
    return np.array(rows)


def _feasible(p: Params, keys: list[FitKey], x) -> Optional[Params]:
    try:
        return fitted_params(p, keys, x)
    except ConfigError:    # e.g. W0 below the wearflat's weight sigma1 a l nb
        return None


def _inverse(info: np.ndarray) -> Optional[np.ndarray]:
    """Return the inverse of an information matrix, or None where it is singular (a flat key)."""
    try:
        if np.linalg.cond(info) > 1e12:
            return None
        return np.linalg.inv(info)
    except np.linalg.LinAlgError:
        return None


def _step_into(p: Params, keys: list[FitKey], x: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Return x + delta within the bounds, halved (up to 6 times) into the schema's feasible set."""
    lo, hi = [k.low for k in keys], [k.high for k in keys]
    for _ in range(6):
        y = np.clip(x + delta, lo, hi)
        if _feasible(p, keys, y) is not None:
            return y
        delta = 0.5 * delta
    return x


def calibrate_on_bottom(p: Params, logs: list[OnBottomLog], keys: list[FitKey],
                        runs: int = 8, spread: int = 16, step: float = 0.05,
                        iterations: int = 8, settle: Optional[float] = None,
                        progress: Optional[Callable[[dict], None]] = None) -> Calibration:
    """Fit `keys` of the paper string `p` to the logs' statistics (module docstring).

    ConfigError (one line) for more keys than statistics or a log shorter than `MIN_LOG`.
    Ctrl-C returns the point reached so far, not converged.
    """
    settle = p.settle_time if settle is None else settle
    obs = [log_statistics(g) for g in logs]
    m = sum(s.size for s, _ in obs)
    if len(keys) > m:
        have = 'a mean surface torque' + (' and a mean ROP' if m > len(logs) else '')
        raise ConfigError('--fit', ','.join(k.name for k in keys),
                          f'at most {m} key(s): on bottom the fit matches statistics, and '
                          f'{"these logs give" if len(logs) > 1 else "this log gives"} {m} '
                          f'({have} per log; a rop column adds the ROP)')
    for g in logs:
        if g.duration < MIN_LOG:
            raise ConfigError('log', g.name, f'at least {MIN_LOG:g} s of drilling (it has '
                              f'{g.duration:.2f} s)')
    target = np.concatenate([s for s, _ in obs])
    sensor_var = np.concatenate([v for _, v in obs])
    kn = len(keys)
    state = {'runs': 0, 'phase': 'fit', 't0': time.monotonic(), 'done': 0,
             'of': spread + iterations * (2 * kn + 1) * runs}

    def stats(q: Params, first: int, count: int) -> np.ndarray:
        """(count, m) statistics of all logs: run `count` times each."""
        cols = [model_statistics(q, g, settle, first, count) for g in logs]
        state['runs'] += count
        state['done'] += count
        if progress is not None:
            progress({'runs': state['runs'], 'best_cost': state.get('cost', math.nan),
                      'phase': state['phase'], 'done': state['done'], 'of': state['of'],
                      'elapsed': time.monotonic() - state['t0']})
        return np.hstack(cols)

    floor = (1e-6 * np.abs(target)) ** 2       # a periodic attractor: no spread at all
    # the logs are independent draws: no covariance between two logs' statistics (the model's
    # runs for two logs share their perturbations, so their scatter would say otherwise)
    owner = np.concatenate([np.full(s.size, i) for i, (s, _) in enumerate(obs)])
    same_log = (owner[:, None] == owner[None, :]).astype(float)

    def spread_cov(q: Params) -> tuple[np.ndarray, np.ndarray]:
        """(mean, Sigma) of single log-length windows at `q`: `spread` runs, the sensors added."""
        rows = stats(q, 100, spread)
        cov = np.atleast_2d(np.cov(rows, rowvar=False)) * same_log + np.diag(sensor_var)
        return rows.mean(axis=0), cov + np.diag(floor)

    def regression(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(model mean at x, J, Sigma) from runs at x and x +- h e_j.

        J by least squares over the points' means; Sigma pooled from each point's scatter about
        its mean (the spread here, which may differ from the start's: stick-slip's attractor
        changes with the keys).
        """
        points, values, scatter = [], [], []
        for j in range(-1, kn):
            for sign in ((0.0,) if j < 0 else (-1.0, 1.0)):
                y = x.copy()
                if j >= 0:
                    y[j] = np.clip(y[j] + sign * step * abs(x[j]), keys[j].low, keys[j].high)
                q = _feasible(p, keys, y)
                if q is None:
                    continue
                rows = stats(q, 0, runs)
                points.append(y - x)
                values.append(rows.mean(axis=0))
                scatter.append(rows - rows.mean(axis=0))
        A = np.hstack([np.ones((len(points), 1)), np.array(points)])
        coef, *_ = np.linalg.lstsq(A, np.array(values), rcond=None)
        dev = np.vstack(scatter)
        pooled = dev.T @ dev / max(1, dev.shape[0] - len(points))
        return coef[0], coef[1:].T, pooled * same_log + np.diag(sensor_var) + np.diag(floor)

    x = np.array([k.value(p) for k in keys], dtype=float)
    start = x.copy()
    converged, reason, J = False, '', None
    try:
        for it in range(iterations):
            mean, J, sigma = regression(x)
            W = np.linalg.inv(sigma)
            r = target - mean
            state['cost'] = float(r @ W @ r)
            cov_theta = _inverse(J.T @ W @ J)
            if cov_theta is None:
                reason = ('flat: the statistics do not move with ' +
                          ', '.join(k.name for k in keys) + ' (not identifiable from this log)')
                break
            delta = cov_theta @ (J.T @ W @ r)
            sd = np.sqrt(np.clip(np.diag(cov_theta), 0.0, None))
            # a mean of `runs` runs is noisy by Sigma / runs: its step by sd / sqrt(runs)
            if np.all(np.abs(delta) <= 2.0 * sd / math.sqrt(runs)):
                converged, reason = True, (f'the last step was within the noise of '
                                           f'{runs} runs (iteration {it + 1})')
                break
            x = _step_into(p, keys, x, np.clip(delta, -0.25 * np.abs(x), 0.25 * np.abs(x)))
        else:
            reason = f'not converged after {iterations} Gauss-Newton iterations'
        state['phase'] = 'intervals'
        # the last step from the mean of `spread` runs, the model's mean at the fit the linear
        # prediction from there: the point's noise is then sd / sqrt(spread)
        mean_fit, sigma = spread_cov(fitted_params(p, keys, x))
        W = np.linalg.inv(sigma)
        cov_theta = _inverse(J.T @ W @ J)
        if cov_theta is not None:
            y = _step_into(p, keys, x, cov_theta @ (J.T @ W @ (target - mean_fit)))
            mean_fit, x = mean_fit + J @ (y - x), y
    except KeyboardInterrupt:
        converged, reason = False, 'interrupted (Ctrl-C): the point reached so far'
        mean_fit = sigma = None
    return _result(p, logs, keys, start, x, J, mean_fit, sigma, target, spread, settle,
                   converged, reason, state)


def _result(p, logs, keys, start, x, J, mean_fit, sigma, target, spread, settle, converged,
            reason, state) -> Calibration:
    kn = len(keys)
    nan = [math.nan] * kn
    std, low, high, corr = list(nan), list(nan), list(nan), [list(nan) for _ in range(kn)]
    ident, notes = [False] * kn, []
    cost = chi2 = rms = math.nan
    if J is not None and sigma is not None:
        W = np.linalg.inv(sigma)
        cov = _inverse(J.T @ W @ J)
        cov = np.full((kn, kn), math.inf) if cov is None else cov * (1.0 + 1.0 / spread)
        sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        r = target - mean_fit
        cost = float(r @ W @ r)
        chi2 = cost / max(1, r.size - kn)
        rms = float(np.sqrt(np.mean((r / np.sqrt(np.diag(sigma))) ** 2)))
        for j, k in enumerate(keys):
            std[j] = float(sd[j])
            low[j] = float(max(k.low, x[j] - Z95 * sd[j]))
            high[j] = float(min(k.high, x[j] + Z95 * sd[j]))
            for i in range(kn):
                ok = 0 < sd[i] * sd[j] < math.inf
                corr[j][i] = float(cov[j, i] / (sd[j] * sd[i])) if ok else math.nan
            ident[j] = bool(Z95 * sd[j] <= 0.5 * abs(x[j]))
            if not ident[j]:
                notes.append(f'{k.name}: not identifiable from this log (its 95 % interval '
                             f'{low[j]:.4g} .. {high[j]:.4g} {k.unit})')
    traces = []
    if mean_fit is not None:
        i, q = 0, _feasible(p, keys, x) or p
        for g in logs:
            n = 1 if g.rop is None else 2
            # one run at the fit over the log's first SAMPLE seconds: the same stick-slip, not
            # the same phase (chaos)
            sample_t, sample = _drilling(q, g, settle, min(SAMPLE, g.duration), 0.0)
            traces.append({'name': g.name, 'log': target[i:i + n].tolist(),
                           'model': mean_fit[i:i + n].tolist(),
                           'spread': np.sqrt(np.diag(sigma))[i:i + n].tolist(),
                           'statistics': [s for s, _ in STATISTICS[:n]],
                           'units': [u for _, u in STATISTICS[:n]],
                           'sample_t': sample_t,
                           'sample_torque': sample[:, column('surface_torque')]})
            i += n
    return Calibration(
        keys=[k.name for k in keys], units=[k.unit for k in keys], start=[float(v) for v in start],
        values=[float(v) for v in x], std=std, low95=low, high95=high, correlation=corr,
        identifiable=ident, notes=notes, cost=cost, chi2_dof=chi2, rho=0.0, rms=rms,
        runs=state['runs'], converged=converged, reason=reason,
        elapsed=time.monotonic() - state['t0'], window=float(min(g.duration for g in logs)),
        block=0, logs=[g.name for g in logs],
        interval_method='delta method: regression Jacobian, the spread of single windows',
        traces=traces, method='statistics')

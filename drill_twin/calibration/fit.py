"""Fit the twin to logged off-bottom start-ups: bounded least squares on the surface torque.

Method (docs/calibration.md says why). Each log's top-drive speed theta_dot is imposed on the
twin's top (the ideal drive: between samples k-1 and k the mean of their speeds), from the
config's start state (a start-up from rest) at the log's first sample, and the twin's surface
torque is compared with the logged one over the first `window` seconds. The residual is taken on
block means of `block` samples: (mean model - mean log) / (sigma / sqrt(block)), sigma the
torque sensor's noise [N m], so that the cost is chi-square for white noise and smoother than
the sample-by-sample one. It stays rough: the set-valued friction switches node by node at grid
steps and the start-up's brief stick-slip amplifies it, so that a 0.1 % change of mu_s can move
the cost by hundreds, and it has a long valley (mu_s against c_v: both set the torque the string
carries once turning). Hence a global stage first: scipy's differential evolution (a Sobol start
population, fixed seed) in a box around the config's values, then lmfit's bounded trust-region
least squares (scipy ``least_squares``, ``trf``) from its best, with finite differences of
`diff_step` (relative, 3 %: larger than that roughness).

Uncertainty: the Jacobian J of the residuals at the fit (central differences), the covariance
pinv(J^T J) s^2 with s^2 = max(chi2/dof, 1) (1 + rho) / (1 - rho), rho the lag-one
autocorrelation of the residuals (> 0 where the model's error, not the sensor's noise, is
left: an AR(1) count of independent blocks), gives the correlation between keys and a first
95 % interval, value +- 1.96 std. On this jagged cost that local interval is over-confident
(the fit sits in one narrow dip; the truth's cost is a chi-square draw away), so the interval
is widened to the 95 % goodness-of-fit region (`_region_limit`): the points whose cost is
under the chi-square quantile of the blocks (AR(1)-corrected, scaled by max(chi2/dof, 1)), a
test inversion that holds the truth in 95 % of logs however rough the cost. Its extent is
sampled by runs along the covariance's principal axes out to its edge (`_explore`) and by a
short emcee run uniform on it (`_mcmc`); each key's interval is the range of all runs inside
it (an inner bound of its projection), clipped to the bounds. A key is "not identifiable from
this log" if a `diff_step` change of it moves the cost by less than 1 (flat: no information),
or if its 95 % interval's half-width exceeds half its value or a quarter of its bounds' span.

A log with a downhole memory tool's bit speed (`Log.omega`, on the log's stamps) adds its block
means to the residual the same way, (mean model - mean log) / (sigma_omega / sqrt(block)), the
twin's bit speed against the logged one: a second channel that tells the damping (which slows
the string where it turns) from the friction (which holds it until it breaks loose).
"""
from __future__ import annotations

import math
import time
from dataclasses import astuple, dataclass, field
from typing import Callable, Optional

import numpy as np

from drill_twin.calibration.keys import FitKey
from drill_twin.errors import ConfigError
from drill_twin.model.params import Params
from drill_twin.model.signals import COLUMNS, column
from drill_twin.model.simulator import Simulator

__all__ = ['Log', 'Calibration', 'calibrate', 'replay', 'fitted_params', 'MIN_WINDOW']

#: the shortest fit window [s]
MIN_WINDOW = 1.0
Z95 = 1.959963984540054    # the standard normal's 97.5 % quantile: a 95 % interval's half, in std
_SURFACE, _OMEGA = column('surface_torque'), column('omega')


class _Stop(Exception):
    """Raised inside the residual to end the fit (run budget)."""


@dataclass(frozen=True, eq=False)
class Log:
    """A clean, evenly sampled surface log (SI): stamps [s], speed [rad/s], torque [N m].

    `torque_noise` is the torque sensor's std [N m]; `name` names the log in messages.
    `omega` [rad/s], if given, is a downhole memory tool's bit speed at the same stamps, with
    the std `omega_noise` [rad/s]: the fit then matches it too.
    """

    t: np.ndarray
    theta_dot: np.ndarray
    surface_torque: np.ndarray
    torque_noise: float
    name: str = 'log'
    omega: Optional[np.ndarray] = None
    omega_noise: float = 0.0

    @property
    def step(self) -> float:
        """Sample period [s]."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))


@dataclass
class Calibration:
    """What `calibrate` found (SI; per key in the order of `keys`)."""

    keys: list[str]
    units: list[str]
    start: list[float]
    values: list[float]
    std: list[float]
    low95: list[float]
    high95: list[float]
    correlation: list[list[float]]
    identifiable: list[bool]
    notes: list[str]
    cost: float
    chi2_dof: float
    rho: float
    rms: float
    runs: int
    converged: bool
    reason: str
    elapsed: float
    window: float
    block: int
    logs: list[str]
    interval_method: str = 'covariance'
    traces: list[dict] = field(default_factory=list, repr=False)
    method: str = 'replay'    # replay: off-bottom start-ups; statistics: on bottom
    #: every run's cost and key values, one row each: (cost, value of key 0, key 1, ...)
    evaluated: Optional[np.ndarray] = field(default=None, repr=False)
    #: the cost under which a run lies in the 95 % goodness-of-fit region (NaN: none found)
    region_limit: float = math.nan
    #: the downhole bit speed's residual RMS [rad/s] over the logs that have one (NaN: none)
    omega_rms: float = math.nan


def fitted_params(p: Params, keys: list[FitKey], values) -> Params:
    """`p` with the keys set to `values` (validated by the schema)."""
    return p.replace(**{k.name: float(v) for k, v in zip(keys, values)})


def replay_rows(p: Params, log: Log, samples: int) -> np.ndarray:
    """Return the twin's outputs (the columns of `signals.SIGNALS`) at the log's first `samples`.

    The log's top-drive speed imposed; `p` as given but the ideal drive; the twin starts in its
    start state at t[0].
    """
    q = p if p.top_drive == 'ideal' else p.replace(top_drive='ideal')
    sim = Simulator(q, 'paper')
    rows = np.empty((samples, len(COLUMNS)))
    rows[0] = astuple(sim.state())
    w = log.theta_dot[:samples]
    rows[1:] = sim.follow_speed(0.5 * (w[:-1] + w[1:]), log.step)
    return rows


def replay(p: Params, log: Log, samples: int) -> np.ndarray:
    """Return the twin's surface torque [N m] at the log's first `samples` samples, speed imposed.

    `p` as given but the ideal drive; the twin starts in its start state at t[0].
    """
    return replay_rows(p, log, samples)[:, _SURFACE]


def _blocks(x: np.ndarray, block: int) -> np.ndarray:
    n = (x.size // block) * block
    return x[:n].reshape(-1, block).mean(axis=1)


def _misfits(rows: np.ndarray, channels, block: int) -> list[np.ndarray]:
    """Each channel's block residuals (model - log) / std of a replay's output `rows`."""
    return [(_blocks(rows[:, c], block) - y) / s for c, y, s in channels]


def _channels(g: Log, n: int, block: int) -> list[tuple[int, np.ndarray, float]]:
    """(output column, the log's block means, their std) per channel the fit matches of `g`."""
    out = [(_SURFACE, _blocks(g.surface_torque[:n], block), g.torque_noise / math.sqrt(block))]
    if g.omega is not None:
        out.append((_OMEGA, _blocks(g.omega[:n], block), g.omega_noise / math.sqrt(block)))
    return out


def calibrate(p: Params, logs: list[Log], keys: list[FitKey], window: float = 10.0,
              block: int = 25, max_runs: int = 1500, diff_step: float = 0.03,
              popsize: int = 10, generations: int = 25, box: float = 2.0,
              mcmc_steps: int = 40, seed: int = 0,
              progress: Optional[Callable[[dict], None]] = None) -> Calibration:
    """Fit `keys` of `p` to `logs` (module docstring); Ctrl-C returns the best point so far.

    Stages: a differential evolution (scipy, `popsize` x keys members, Sobol start, seed
    `seed`, at most `generations` generations) in the box [start / box, start * box] (the start
    is the config's value, the box within the bounds), least squares (lmfit) from its best
    within the bounds, the Jacobian, then `mcmc_steps` steps of an emcee ensemble (0:
    covariance intervals only). `max_runs` bounds the search and the fit: beyond it the fit
    stops, not converged. ConfigError (one line) for a log too short for the keys.
    """
    import lmfit
    fastest = max(float(np.max(np.abs(g.theta_dot))) for g in logs)
    if p.top_drive_speed_max < fastest:
        raise ConfigError('top_drive_speed_max', p.top_drive_speed_max,
                          f'above the logs\' fastest top-drive speed {fastest:.4g} rad/s')
    spans = []
    for g in logs:
        n = int(min(g.t.size, math.floor(window / g.step + 1e-9) + 1))
        if (n - 1) * g.step < MIN_WINDOW or n // block < len(keys) + 2:
            raise ConfigError('log', g.name, f'at least {MIN_WINDOW:g} s and {len(keys) + 2} '
                              f'blocks of {block} samples to fit {len(keys)} key(s) (it has '
                              f'{g.t.size} samples, {(g.t.size - 1) * g.step:.2f} s)')
        spans.append(n)
    channels = [_channels(g, n, block) for g, n in zip(logs, spans)]
    start = [k.value(p) for k in keys]
    kn = len(keys)
    members = popsize * kn
    state = {'runs': 0, 'best': math.inf, 'best_x': list(start), 'phase': 'search',
             'of': members * (generations + 1), 'done': 0, 't0': time.monotonic(),
             'evals': []}

    def residual(x) -> np.ndarray:
        if state['phase'] in ('search', 'fit') and state['runs'] >= max_runs:
            raise _Stop
        q = fitted_params(p, keys, x)
        r = np.concatenate([part for g, n, chans in zip(logs, spans, channels)
                            for part in _misfits(replay_rows(q, g, n), chans, block)])
        state['runs'] += 1
        state['done'] += 1
        c = float(r @ r)
        state['evals'].append((c, [float(v) for v in x]))
        if c < state['best'] and state['phase'] in ('search', 'fit'):
            state['best'], state['best_x'] = c, [float(v) for v in x]
        if progress is not None:
            progress({'runs': state['runs'], 'best_cost': state['best'], 'phase': state['phase'],
                      'done': state['done'], 'of': state['of'],
                      'elapsed': time.monotonic() - state['t0']})
        return r

    def phase(name: str, of: int) -> None:
        state['phase'], state['done'], state['of'] = name, 0, of

    out = dict(jac=None, samples=None, converged=False, reason='')
    try:
        x = _search(residual, keys, start, popsize, generations, box, seed)
        phase('fit', 0)
        params = lmfit.Parameters()
        for i, (k, v) in enumerate(zip(keys, x)):
            params.add(f'k{i}', value=v, min=k.low, max=k.high)
        scale = [abs(v) if v != 0.0 else 1e-3 * (k.high - k.low) for k, v in zip(keys, x)]
        res = lmfit.minimize(lambda ps: residual([ps[f'k{i}'].value for i in range(kn)]),
                             params, method='least_squares', diff_step=diff_step,
                             x_scale=scale, max_nfev=max_runs)
        out['converged'], out['reason'] = bool(res.success), str(res.message)
    except _Stop:
        out['reason'] = f'stopped after {max_runs} runs (--max-runs) before the fit converged'
    except KeyboardInterrupt:
        out['reason'] = 'interrupted (Ctrl-C) during the ' + state['phase'] + \
            ': the best point so far'
    x = list(state['best_x'])   # the lowest cost evaluated (the fit's point, to round-off)
    if not out['reason'].startswith('interrupted'):
        try:
            phase('intervals', 2 * kn + 1)
            out['jac'] = _jacobian(residual, keys, x, diff_step)
            chi2, rho, s2 = _noise_scale(*out['jac'], kn)
            cov = np.linalg.pinv(out['jac'][1].T @ out['jac'][1]) * s2
            limit = _region_limit(out['jac'][0].size, chi2, rho)
            phase('region', 2 * (len(_MULTIPLES) + _BISECTIONS) * kn)
            _explore(residual, keys, x, cov, limit)
            if mcmc_steps > 0:
                walkers = max(8, 2 * kn + 2)
                phase('mcmc', walkers * mcmc_steps)
                region = [x] + [v for c, v in state['evals'] if c <= limit and v != x]
                out['samples'] = _mcmc(residual, keys, x, region, limit, walkers, mcmc_steps,
                                       seed)
        except KeyboardInterrupt:
            out['converged'] = False
            out['reason'] = 'interrupted (Ctrl-C) during the ' + state['phase'] + \
                ': the fitted point, ' + ('no' if out['jac'] is None else 'covariance') + \
                ' intervals'
    return _result(p, logs, keys, spans, start, x, out, state, window, block, diff_step,
                   residual)


def _search(residual, keys: list[FitKey], start, popsize: int, generations: int, box: float,
            seed: int) -> list[float]:
    """Return the best point of a differential evolution (scipy) in the box, or the start.

    The box: per key [start / box, start * box] within its bounds (the bounds if the start is
    0 or the box leaves none of them). `popsize` x keys members start on a scrambled Sobol
    design; `generations` 0: the start only. The cost is rough on the scale of 0.1 % of mu_s
    (module docstring) and has long valleys (mu_s against c_v): a population search finds the
    valley's floor where a gradient fit from one start stops on a ridge.
    """
    from scipy.optimize import differential_evolution
    if generations <= 0:
        return list(start)
    bounds = []
    for k, v in zip(keys, start):
        a, b = (v / box, v * box) if v > 0 else (v * box, v / box) if v < 0 else (k.low, k.high)
        a, b = max(a, k.low), min(b, k.high)
        if not a < b:
            a, b = k.low, k.high
        bounds.append((a, b))

    def cost(x) -> float:
        r = residual(x)
        return float(r @ r)
    res = differential_evolution(cost, bounds, popsize=popsize, maxiter=generations,
                                 seed=seed, polish=False, tol=1e-3, init='sobol')
    return [float(v) for v in res.x]


def _jacobian(residual, keys: list[FitKey], x, diff_step: float):
    """(r at x, J) by central differences of `diff_step` (one-sided at a bound)."""
    x = np.asarray(x, dtype=float)
    r0 = residual(x)
    J = np.empty((r0.size, x.size))
    for j, k in enumerate(keys):
        h = _step(k, x[j], diff_step)
        lo, hi = max(x[j] - h, k.low), min(x[j] + h, k.high)
        xa, xb = x.copy(), x.copy()
        xa[j], xb[j] = lo, hi
        ra = r0 if lo == x[j] else residual(xa)
        rb = r0 if hi == x[j] else residual(xb)
        J[:, j] = (rb - ra) / (hi - lo)
    return r0, J


def _step(k: FitKey, v: float, diff_step: float) -> float:
    return diff_step * max(abs(v), 1e-3 * (k.high - k.low))


def _noise_scale(r0: np.ndarray, J: np.ndarray, kn: int) -> tuple[float, float, float]:
    """(chi2 / dof, rho, s^2 = max(chi2 / dof, 1) (1 + rho) / (1 - rho)) of the residuals."""
    m = r0.size
    chi2 = float(r0 @ r0) / max(1, m - kn)
    rho = float(np.corrcoef(r0[:-1], r0[1:])[0, 1]) if m > 3 else 0.0
    rho = min(max(rho if math.isfinite(rho) else 0.0, 0.0), 0.95)
    return chi2, rho, max(chi2, 1.0) * (1.0 + rho) / (1.0 - rho)


#: multiples of a principal standard deviation that `_explore` tries on each side
_MULTIPLES = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0)
#: bisections of the edge between the last multiple inside the region and the next outside
_BISECTIONS = 4


def _explore(residual, keys: list[FitKey], x, cov, limit: float) -> None:
    """Run the twin along the covariance's principal axes from the fit, out to the region's edge.

    On each side of each axis, `_MULTIPLES` of its standard deviation (within the bounds),
    until two in a row cost more than `limit`, then `_BISECTIONS` bisections of the edge
    between the last multiple inside and the next one outside: the runs (recorded by
    `residual`) sample the goodness-of-fit region along its valley, which a local covariance of a
    jagged minimum under-states by orders of magnitude.
    """
    lo = np.array([k.low for k in keys])
    hi = np.array([k.high for k in keys])
    x = np.asarray(x, dtype=float)
    values, vectors = np.linalg.eigh(0.5 * (cov + cov.T))
    floor = np.array([_step(k, v, 0.001) for k, v in zip(keys, x)])
    for lam, vec in zip(values, vectors.T):
        d = vec * math.sqrt(max(float(lam), 0.0))
        if not np.all(np.isfinite(d)) or np.all(np.abs(d) < floor * 1e-3):
            d = vec * floor
        for sign in (1.0, -1.0):
            outside, m_in, m_out = 0, 0.0, None
            for m in _MULTIPLES:
                y = np.clip(x + sign * m * d, lo, hi)
                r = residual(y)
                if float(r @ r) > limit:
                    outside += 1
                    m_out = m if m_out is None or outside == 1 else m_out
                else:
                    outside, m_in, m_out = 0, m, None
                if outside == 2 or np.any(y == lo) or np.any(y == hi):
                    break
            for _ in range(_BISECTIONS if m_out is not None else 0):
                m = 0.5 * (m_in + m_out)      # the edge between the last run in and the next out
                r = residual(np.clip(x + sign * m * d, lo, hi))
                m_in, m_out = (m, m_out) if float(r @ r) <= limit else (m_in, m)


def _region_limit(m: int, chi2_dof: float, rho: float) -> float:
    """Return the cost below which a point is not rejected at 95 % by a goodness-of-fit test.

    At the true parameters the cost is a sum of `m` squared block residuals of variance
    max(chi2/dof, 1) (the sensor's, or the fit's if larger) with lag-one autocorrelation
    `rho`: about (m / m_eff) chi2(m_eff), m_eff = m (1 - rho) / (1 + rho). The region of
    points under its 95 % quantile holds the truth in 95 % of logs whatever the cost's
    roughness (a test inversion, not a local quadratic model of the cost).
    """
    from scipy.stats import chi2
    m_eff = max(1.0, m * (1.0 - rho) / (1.0 + rho))
    return float(max(chi2_dof, 1.0) * chi2.ppf(0.95, m_eff) * m / m_eff)


def _mcmc(residual, keys: list[FitKey], x, region: list, limit: float, walkers: int,
          steps: int, seed: int):
    """Sample the goodness-of-fit region with emcee: uniform inside (cost <= `limit`), 0 out.

    The walkers start on distinct runs of the region found so far (`region`: points, the fit
    first; copies of the fit, nudged by 1e-6 relative, where there are fewer); the stretch move
    spreads them over the region, along its valleys. All samples, the first steps too, are
    points of the region (`residual` records them).
    """
    import emcee
    lo = np.array([k.low for k in keys])
    hi = np.array([k.high for k in keys])

    def log_prob(v):
        if np.any(v < lo) or np.any(v > hi):
            return -np.inf
        r = residual(v)
        return 0.0 if float(r @ r) <= limit else -np.inf

    rng = np.random.default_rng(seed)
    x = np.asarray(x, dtype=float)
    pts = np.unique(np.asarray(region if len(region) else [x], dtype=float), axis=0)
    if len(pts) >= walkers:
        p0 = pts[rng.permutation(len(pts))[:walkers]]
    else:
        # copies of the fit, nudged: a nudged point of the region's edge may lie outside it,
        # and a walker started outside (log_prob -inf) never moves (emcee: -inf - -inf)
        copies = x * (1.0 + 1e-6 * rng.standard_normal((walkers - len(pts), x.size)))
        p0 = np.clip(np.vstack([pts, copies]), lo, hi)
    sampler = emcee.EnsembleSampler(walkers, pts.shape[1], log_prob)
    sampler.random_state = np.random.RandomState(seed).get_state()
    sampler.run_mcmc(p0, steps, progress=False, skip_initial_state_check=True)
    return sampler.get_chain(flat=True)


def _result(p, logs, keys, spans, start, x, out, state, window, block, diff_step,
            residual) -> Calibration:
    kn = len(keys)
    x = list(x)
    nan = [math.nan] * kn
    std, low, high, corr = list(nan), list(nan), list(nan), [list(nan) for _ in range(kn)]
    ident, notes, flats = [False] * kn, [], [False] * kn
    rho, method, limit = math.nan, 'none', math.nan
    if out['jac'] is not None:
        r0, J = out['jac']
        cost = float(r0 @ r0)
        chi2, rho, s2 = _noise_scale(r0, J, kn)
        cov = np.linalg.pinv(J.T @ J) * s2
        sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        samples = out['samples']
        method = 'covariance and the goodness-of-fit region (' + \
            ('principal axes' if samples is None else 'principal axes and emcee') + ')'
        # the runs inside the 95 % goodness-of-fit region (`_region_limit`): each key's range
        # over them, an inner bound of the region's projection, which the local covariance
        # misses where the cost is rough or its valley long
        limit = _region_limit(r0.size, chi2, rho)
        near = np.array([v for c, v in state['evals'] if c <= limit], dtype=float)
        for j, k in enumerate(keys):
            flat = float(np.sum((J[:, j] * _step(k, x[j], diff_step)) ** 2)) < 1.0
            flats[j] = flat
            std[j] = math.nan if flat else float(sd[j])
            if flat:
                low[j], high[j] = k.low, k.high
            else:
                low[j] = float(max(k.low, x[j] - Z95 * sd[j]))
                high[j] = float(min(k.high, x[j] + Z95 * sd[j]))
                if near.size:
                    low[j] = min(low[j], float(near[:, j].min()))
                    high[j] = max(high[j], float(near[:, j].max()))
            half = 0.5 * (high[j] - low[j])
            wide = half > 0.5 * abs(x[j]) or half > 0.25 * (k.high - k.low)
            ident[j] = not (flat or wide)
            for i in range(kn):
                ok = sd[j] > 0 and sd[i] > 0 and not flat
                corr[j][i] = float(cov[j, i] / (sd[j] * sd[i])) if ok else math.nan
            if flat:
                notes.append(f'{k.name}: not identifiable from this log (flat: a '
                             f'{100 * diff_step:g} % change moves the cost by less than 1); '
                             f'left at the config\'s value {start[j]:.6g}')
            elif wide:
                others = [i for i in range(kn) if i != j and math.isfinite(corr[j][i])]
                partner = max(others, key=lambda i: abs(corr[j][i]), default=None)
                with_ = '' if partner is None else \
                    f', correlation {corr[j][partner]:+.2f} with {keys[partner].name}'
                notes.append(f'{k.name}: not identifiable from this log (its 95 % interval '
                             f'{low[j]:.4g} .. {high[j]:.4g} {k.unit}{with_})')
    else:
        r0 = residual(x)
        cost = float(r0 @ r0)
        chi2 = cost / max(1, r0.size - kn)
    for j in range(kn):
        if flats[j]:
            x[j] = start[j]   # flat: the search's value means nothing; keep the config's
    q = fitted_params(p, keys, x)
    traces, sq, count, sq_omega, count_omega = [], 0.0, 0, 0.0, 0
    for g, n in zip(logs, spans):
        rows = replay_rows(q, g, n)
        model = rows[:, _SURFACE]
        d = model - g.surface_torque[:n]
        sq += float(d @ d)
        count += n
        trace = {'name': g.name, 't': g.t[:n], 'theta_dot': g.theta_dot[:n],
                 'log': g.surface_torque[:n], 'model': model}
        if g.omega is not None:
            trace['omega_log'], trace['omega_model'] = g.omega[:n], rows[:, _OMEGA]
            d = rows[:, _OMEGA] - g.omega[:n]
            sq_omega += float(d @ d)
            count_omega += n
        traces.append(trace)
    return Calibration(
        keys=[k.name for k in keys], units=[k.unit for k in keys], start=list(start),
        values=[float(v) for v in x], std=std, low95=low, high95=high, correlation=corr,
        identifiable=ident, notes=notes, cost=cost, chi2_dof=chi2, rho=rho,
        rms=math.sqrt(sq / max(1, count)), runs=state['runs'], converged=out['converged'],
        reason=out['reason'], elapsed=time.monotonic() - state['t0'], window=window,
        block=block, logs=[g.name for g in logs], interval_method=method, traces=traces,
        evaluated=np.array([[c, *v] for c, v in state['evals']], dtype=float).reshape(-1, kn + 1),
        region_limit=limit,
        omega_rms=math.sqrt(sq_omega / count_omega) if count_omega else math.nan)

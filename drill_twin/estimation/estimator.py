"""The virtual downhole sensor: hindcast by the wave field, nowcast through the delay, ensemble.

Per surface sample stamped t_k (the reading itself `delay` [s] older, a known latency):

* **hindcast**: the bit at t_k - delay - T (T = (L1 + L2) / c) from the measured invariants
  (`hindcast.bit_hindcast`), exact for the lossless string up to the interpolation of the samples
  onto the wave grid;
* **nowcast**: the bit at t_k, predicted over the delay by the twin's bit model (its law, solver
  and cutting: `_kernel`) from a *shadow bit*: the model's bit driven by the measured down-going
  wave at the bit (the hindcast's incoming invariant), so that its axial state and rock surface
  follow the real ones where the driven bit forgets its start, and whose speed is nudged towards
  the hindcast's where the two part by more than the noise (a wrong model); fed with the
  down-going wave that is already known from the surface for 2 L2 / c and, beyond, formed at
  the joint from the pipe's known down-going wave and the predicted bit's own reflection;
* **uncertainty**: an ensemble over the unknown bit-rock parameters and W0 (eps1, sigma1,
  sigma2, mu, W0 scaled by factors drawn uniformly in 1 +- `spread`, seeded; member 0 is the
  given model and gives the point nowcast); std = the members' spread, in quadrature with the
  sensor noise propagated linearly through the hindcast (`hindcast_std`);
* **regime** (`analysis.regimes.regime_flags`: stuck |omega| <= omega_stick, backward below
  -omega_stick; no bounce: the weight is not observed) and the sliding severity SSI
  (`analysis.metrics.sliding_severity`) of the nowcast bit speed.

SI units; times float seconds.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from drill_twin.analysis.metrics import sliding_severity
from drill_twin.analysis.regimes import regime_flags
from drill_twin.errors import ConfigError
from drill_twin.estimation import _kernel as K
from drill_twin.estimation.hindcast import (bit_hindcast, resample, string_grid,
                                            surface_invariants)
from drill_twin.model.bit_rock import law_vector
from drill_twin.model.params import check_number
from drill_twin.model.cutting import SCHEMES, initial_surface
from drill_twin.model.params import Params

__all__ = ['EstimatorConfig', 'Estimate', 'estimate', 'estimate_segment', 'hindcast_std',
           'travel_time',
           'classify', 'severity_of', 'REGIME_CODES',
           'MISMATCH_KEYS']

#: [s] the shadow's residual to the hindcast is smoothed over this long before it is judged
NUDGE_WINDOW = 0.05
#: [-] the nudge's noise gate is at least this fraction of Omega0 (noise-free data still carry
#: the interpolation's error)
NUDGE_FLOOR = 0.05
#: the bit-rock parameters (and W0) the ensemble perturbs
MISMATCH_KEYS = ('eps1', 'sigma1', 'sigma2', 'mu', 'W0')
#: regime codes of `Estimate.regime` (as bit/regime: 0 cutting, 1 stick, 2 backward; -1 invalid)
REGIME_CODES = {'cutting': 0, 'stick': 1, 'backward': 2, 'invalid': -1}


def _number(key, value, low, high):
    return check_number(key, value, low=low, high=high)


@dataclass(frozen=True)
class EstimatorConfig:
    """How the estimator runs (SI units).

    Attributes
    ----------
    delay : float
        Known latency of the readings [s]: a sample stamped t_k was taken at t_k - delay.
    members : int
        Ensemble members besides the given model (0: no ensemble, std from the noise only).
    spread : float
        Members scale `MISMATCH_KEYS` by factors uniform in [1 - spread, 1 + spread] [-].
    seed : int
        Seed of the members' factors.
    torque_noise : float
        Std of the torque reading [N m] (for the hindcast's std).
    speed_noise : float
        Std of the speed reading [rad/s] (a quantum q gives q / sqrt(12)).
    ensemble_every : int
        The members beside the given model predict every this many samples (their spread is
        held in between); the given model predicts at every sample.
    nudge : float
        Shadow bit: after each step its speed moves up to this fraction of the way to the
        hindcast's, where their residual (smoothed over `NUDGE_WINDOW`) stands out of the
        hindcast's noise (gain 0 below one hindcast std, full above two); 0: the model's bit on
        the measured incoming wave alone.
    """

    delay: float = 0.0
    members: int = 4
    spread: float = 0.2
    seed: int = 0
    torque_noise: float = 0.0
    speed_noise: float = 0.0
    nudge: float = 0.05
    ensemble_every: int = 10

    def __post_init__(self) -> None:
        object.__setattr__(self, 'delay', _number('delay', self.delay, 0.0, 1.0))
        object.__setattr__(self, 'spread', _number('spread', self.spread, 0.0, 0.5))
        object.__setattr__(self, 'torque_noise', _number('torque_noise', self.torque_noise,
                                                         0.0, 1e7))
        object.__setattr__(self, 'speed_noise', _number('speed_noise', self.speed_noise, 0.0,
                                                        100.0))
        object.__setattr__(self, 'nudge', _number('nudge', self.nudge, 0.0, 1.0))
        if isinstance(self.members, bool) or not isinstance(self.members, int) or \
                not 0 <= self.members <= 64:
            raise ConfigError('members', self.members, 'an integer in [0, 64]')
        if isinstance(self.ensemble_every, bool) or not isinstance(self.ensemble_every, int) \
                or not 1 <= self.ensemble_every <= 1000:
            raise ConfigError('ensemble_every', self.ensemble_every, 'an integer in [1, 1000]')
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError('seed', self.seed, 'an integer >= 0')

    def member_params(self, p: Params) -> list[Params]:
        """Return the ensemble: `p` itself, then `members` perturbed copies (valid ones only)."""
        rng = np.random.default_rng(self.seed)
        out = [p]
        tries = 0
        while len(out) < self.members + 1 and tries < 100 * (self.members + 1):
            tries += 1
            f = 1.0 + self.spread * rng.uniform(-1.0, 1.0, len(MISMATCH_KEYS))
            try:
                out.append(p.replace(**{k: getattr(p, k) * x
                                        for k, x in zip(MISMATCH_KEYS, f)}))
            except ConfigError:   # e.g. W0 below the wearflats' weight: draw again
                continue
        return out


@dataclass(frozen=True, eq=False)
class Estimate:
    """The estimate per input sample (NaN where invalid), SI units.

    Attributes
    ----------
    t : numpy.ndarray
        Sample stamps [s] (the nowcast's time).
    valid : numpy.ndarray of bool
        Both estimates exist and come from good data (with a well: the nowcast exists; the
        hindcast may be hidden by a stuck point there, NaN).
    t_hind : numpy.ndarray
        The time the hindcast describes, t - delay - T [s].
    hind_omega, hind_T, hind_std_omega, hind_std_T : numpy.ndarray
        Hindcast bit speed [rad/s], torque on bit [N m] and their std.
    now_omega, now_T, now_std_omega, now_std_T : numpy.ndarray
        Nowcast bit speed [rad/s], torque [N m] and their std.
    regime, hind_regime : numpy.ndarray of int8
        `REGIME_CODES` of the nowcast and of the hindcast.
    severity, hind_severity : numpy.ndarray
        Sliding SSI over `severity_window` of the nowcast / hindcast speed [-].
    lag : float
        T + delay [s]: how far the hindcast lies behind the stamps.
    notes : list of str
        One line per problem found in the input (see `stream.check_stream`).
    """

    t: np.ndarray
    valid: np.ndarray
    t_hind: np.ndarray
    hind_omega: np.ndarray
    hind_T: np.ndarray
    hind_std_omega: np.ndarray
    hind_std_T: np.ndarray
    now_omega: np.ndarray
    now_T: np.ndarray
    now_std_omega: np.ndarray
    now_std_T: np.ndarray
    regime: np.ndarray
    hind_regime: np.ndarray
    severity: np.ndarray
    hind_severity: np.ndarray
    lag: float
    notes: list = field(default_factory=list)


def hindcast_std(grid, torque_noise: float, speed_noise: float) -> tuple[float, float]:
    """Std of the hindcast bit speed [rad/s] and torque [N m] from white sensor noise.

    The bit speed is (1/4)[(1 + r) up_0(t) + (1 - r) down_0(t - 2 T1) + (1 - r) up_0(t - 2 T2)
    + (1 + r) down_0(t - 2 T) ] with r = Z_p / Z_c, four independent samples, each invariant
    carrying sigma_w^2 + (sigma_tau / Z_p)^2: var omega = (1 + r^2) s^2 / 4 and var T =
    Z_c^2 (1 + r^2) s^2 / 4 (interpolation onto the grid only lowers it; not counted).
    """
    s2 = speed_noise ** 2 + (torque_noise / grid.Z_pipe) ** 2
    r = grid.Z_pipe / grid.Z_bha
    return 0.5 * math.sqrt((1 + r * r) * s2), 0.5 * grid.Z_bha * math.sqrt((1 + r * r) * s2)


class _Member:
    """One model of the ensemble: its law, W0 and shadow bit."""

    def __init__(self, p: Params, omega0: float) -> None:
        d = p.derived
        self.law, self.W0, self.M = law_vector(p), p.W0, p.M
        self.scheme, self.sector = SCHEMES[p.cutting_scheme], d.sector
        self.surf, self.cut = initial_surface(self.scheme, p.N2, d.sector, 0.0, 0.0, d.d0)
        self.s = K.new_state(omega0, d.V0, 0.0, 0.0, d.d0, p.W0, d.T0)
        self.ok = True


def estimate_segment(t: np.ndarray, theta_dot: np.ndarray, surface_torque: np.ndarray,
                     p: Params, config: EstimatorConfig = EstimatorConfig(),
                     first: bool = True) -> dict:
    """Estimate over one clean stretch of samples (increasing stamps, finite values).

    Returns a dict of the per-sample arrays of `Estimate` (without t, notes, lag). With a well
    (`p.well`) the marching hindcast and the nowcast of `well_estimator` (and 'hidden': where a
    stuck point hides the bit); `first`: the stretch starts the stream (the well's replay starts
    from its configured start there).
    """
    if p.well is not None:
        from drill_twin.estimation.well_estimator import estimate_well_segment
        check_delay(config, None, p)
        return estimate_well_segment(np.asarray(t, dtype=np.float64), theta_dot,
                                     surface_torque, p, config, replay=first)
    grid = string_grid(p)
    h, n1, n2 = grid.dt, grid.n_pipe, grid.n_bha
    Zp, Zc, I2 = grid.Z_pipe, grid.Z_bha, grid.I2
    check_delay(config, grid)
    t = np.asarray(t, dtype=np.float64)
    n = t.size
    out = {k: np.full(n, np.nan) for k in ('t_hind', 'hind_omega', 'hind_T', 'hind_std_omega',
                                           'hind_std_T', 'now_omega', 'now_T', 'now_std_omega',
                                           'now_std_T')}
    tau = t - config.delay
    up0, down0 = surface_invariants(theta_dot, surface_torque, Zp)
    a, b = resample(tau, up0, tau[0], h), resample(tau, down0, tau[0], h)
    H = bit_hindcast(a, b, grid)
    first = H.first
    downJ = H.down_joint
    std_w, std_T = hindcast_std(grid, config.torque_noise, config.speed_noise)
    params = config.member_params(p)
    omega0 = float(H.omega[0]) if H.omega.size else p.Omega0
    members = [_Member(q, omega0) for q in params]
    S = np.vstack([mb.s for mb in members])
    SURF = np.vstack([mb.surf for mb in members])
    CUT = np.vstack([mb.cut for mb in members])
    LAW = np.vstack([mb.law for mb in members])
    W0 = np.array([mb.W0 for mb in members])
    horizon = n1 + n2 + int(math.ceil(config.delay / h)) + 2
    J_all = np.floor((tau - tau[0]) / h + 1e-9).astype(np.int64)
    m_all = J_all - n1 - n2                       # the newest bit step the hindcast gives
    q_all = (t - tau[0]) / h                      # the stamps on the grid (fractional steps)
    now_om = np.empty((n, len(members)))
    now_T = np.empty((n, len(members)))
    smooth = max(1.0, NUDGE_WINDOW / h)
    gate = max(std_w, NUDGE_FLOOR * p.Omega0)
    K.run_segment(m_all, q_all, first, H.down, H.omega, downJ, b, n1, n2, h, Zc, Zp, I2,
                  config.nudge, gate, smooth, S, SURF, CUT, LAW, W0, p.M, members[0].scheme,
                  members[0].sector, horizon, config.ensemble_every, now_om, now_T,
                  np.full(len(members), first - 1), np.ones(len(members), dtype=np.bool_),
                  np.zeros(len(members)), 0)
    has = m_all >= first + 2
    idx = np.clip(m_all - first, 0, max(H.omega.size - 1, 0))
    out['t_hind'][has] = tau[0] + m_all[has] * h
    if H.omega.size:
        out['hind_omega'][has], out['hind_T'][has] = H.omega[idx[has]], H.T[idx[has]]
    out['hind_std_omega'][has], out['hind_std_T'][has] = std_w, std_T
    out['now_omega'], out['now_T'] = now_om[:, 0].copy(), now_T[:, 0].copy()
    with warnings.catch_warnings():   # a row without two finite members has no spread
        warnings.simplefilter('ignore', RuntimeWarning)
        good = np.isfinite(now_om)
        count = good.sum(axis=1)
        spread_w = _held(np.where(count > 1, np.nanstd(now_om, axis=1), np.nan))
        spread_T = _held(np.where(count > 1, np.nanstd(now_T, axis=1), np.nan))
    out['now_std_omega'] = np.where(np.isfinite(out['now_omega']),
                                    np.hypot(np.nan_to_num(spread_w), std_w), np.nan)
    out['now_std_T'] = np.where(np.isfinite(out['now_T']),
                                np.hypot(np.nan_to_num(spread_T), std_T), np.nan)
    return out


def travel_time(p: Params) -> float:
    """Return the travel time T down the string on the estimator's grid [s] (a well's own)."""
    if p.well is not None:
        from drill_twin.estimation.well_estimator import well_lag
        return well_lag(p)
    g = string_grid(p)
    return (g.n_pipe + g.n_bha) * g.dt


def check_delay(config: EstimatorConfig, grid, p: Params | None = None) -> None:
    """Refuse a latency at or above the travel time T (ConfigError).

    The prediction reads the surface's down-going wave T before the stamp, which must have been
    measured by then. `grid` the two-section grid, or None and the parameters `p`.
    """
    T = travel_time(p) if grid is None else (grid.n_pipe + grid.n_bha) * grid.dt
    if config.delay >= T:
        raise ConfigError('delay', config.delay, f'a latency below the travel time to the bit '
                          f'T = {T:.4f} s')


def _held(x: np.ndarray) -> np.ndarray:
    """`x` with each NaN replaced by the last finite value before it (0 before any)."""
    idx = np.where(np.isfinite(x), np.arange(x.size), 0)
    np.maximum.accumulate(idx, out=idx)
    out = x[idx]
    return np.where(np.isfinite(out), out, 0.0)


def classify(omega: np.ndarray, p: Params) -> np.ndarray:
    """`REGIME_CODES` of bit speeds [rad/s] (NaN: invalid)."""
    w = np.asarray(omega, dtype=np.float64)
    ok = np.isfinite(w)
    stick, back, _ = regime_flags(np.where(ok, w, 0.0), 1.0, 0.0, omega_stick=p.omega_stick,
                                  bounce_W=0.0)
    code = np.where(back, 2, np.where(stick, 1, 0)).astype(np.int8)
    code[~ok] = -1
    return code


def severity_of(t: np.ndarray, omega: np.ndarray, window: float) -> np.ndarray:
    """Sliding SSI [-] of `omega` over `window` [s], per stretch of finite, evenly stamped data.

    NaN until a stretch has lasted the window, and outside the stretches.
    """
    t = np.asarray(t, dtype=np.float64)
    w = np.asarray(omega, dtype=np.float64)
    out = np.full(w.size, np.nan)
    if w.size < 3:
        return out
    ok = np.isfinite(w) & np.isfinite(t)
    steps = np.diff(t)
    usual = float(np.median(steps[np.isfinite(steps)])) if np.isfinite(steps).any() else 0.0
    even = np.concatenate(([False], np.abs(steps - usual) <= 1e-4 * abs(usual)))
    # a stretch runs while the data are finite and each step is the usual one
    starts = np.flatnonzero(ok & ~(np.concatenate(([False], ok[:-1])) & even))
    for lo in starts:
        hi = lo + 1
        while hi < w.size and ok[hi] and even[hi]:
            hi += 1
        if hi - lo >= 3 and t[hi - 1] - t[lo] >= window:
            out[lo:hi] = sliding_severity(t[lo:hi], w[lo:hi], window)
    return out


def estimate(stream, p: Params, config: EstimatorConfig = EstimatorConfig()) -> Estimate:
    """Estimate the bit over a `stream.SurfaceStream`: each clean stretch on its own.

    Samples in no clean stretch, and the first two travel times T of each stretch (the
    hindcast's history), are invalid (NaN, regime -1); `Estimate.notes` says why.
    """
    from drill_twin.estimation.stream import check_stream
    n = stream.t.size
    lag = travel_time(p) + config.delay
    segments, notes = check_stream(stream)
    keys = ('t_hind', 'hind_omega', 'hind_T', 'hind_std_omega', 'hind_std_T', 'now_omega',
            'now_T', 'now_std_omega', 'now_std_T')
    arrays = {k: np.full(n, np.nan) for k in keys}
    hidden = 0
    for a, b in segments:
        part = estimate_segment(stream.t[a:b], stream.theta_dot[a:b], stream.surface_torque[a:b],
                                p, config, first=a == 0)
        for k in keys:
            arrays[k][a:b] = part[k]
        hidden += int(np.count_nonzero(part.get('hidden', ())))
    if hidden:
        notes.append(f'{stream.source}: side friction holds the string above the bit: the '
                     f'hindcast is hidden by a stuck point (invalid) in {hidden} of {n} samples '
                     f'({100.0 * hidden / max(n, 1):.1f} %)')
    if not segments or not np.isfinite(arrays['now_omega']).any():
        notes.append(f'{stream.source}: no stretch of clean samples lasts the two-way travel time '
                     f'2 T = {2 * (lag - config.delay):.3f} s the hindcast needs: no estimate')
    valid = np.isfinite(arrays['now_omega'])
    if p.well is None:
        valid &= np.isfinite(arrays['hind_omega'])
    window = p.severity_window
    return Estimate(t=stream.t.copy(), valid=valid, **arrays,
                    regime=classify(arrays['now_omega'], p),
                    hind_regime=classify(arrays['hind_omega'], p),
                    severity=severity_of(stream.t, arrays['now_omega'], window),
                    hind_severity=severity_of(stream.t, arrays['hind_omega'], window),
                    lag=lag, notes=notes)

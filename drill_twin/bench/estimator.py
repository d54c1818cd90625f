"""The virtual downhole sensor against the twin (``drill-twin bench-estimator``): figures.

The twin is the truth; the estimator reads only the surface, as a rig gives it
(`estimation.rig.RigSensors`: 100 Hz, torque noise 1 % of T0, 0.1 rpm speed quantum, 20 ms
delay, known to the estimator), with either the true model or a twin whose parameters are off by
20 % (the estimator keeps its case's config). Cases (`CASES`, each its config, overrides and
mismatches):

* the paper's M2 (alpha = 1, stick-slip at 6.1 Hz, the fifth mode) and first-mode stick-slip, M2
  at alpha = 0.05 (0.43 Hz), both from the paper's start, config/paper.yaml; mismatches of the
  bit-rock parameters and W0: 'mismatch A' eps1 x 1.2, sigma1 and sigma2 x 0.8, mu x 1.2,
  W0 x 0.8, 'mismatch B' the opposite signs;
* the Well B start-up (config/well_b.yaml: off bottom, from rest, its inertia drive and PI), where
  the bit-rock keys do not act: the side friction mu_s x 1.2 and x 0.8 and the damping c_v x 1.2
  of the twin's well instead. Its estimator is the well's (`well_estimator`: the marching
  hindcast, NaN where a stuck point hides the bit, and the replay nowcast); the hindcast is
  scored where it exists, its coverage (the share of scored samples with an estimate) beside it.

Scored over t > `SETTLE` (`estimation.score`), for the nowcast, the hindcast and the baselines
'bit speed = surface speed' and the lumped two-inertia observer (for a well its lumped k and I
come from the config's L1, L2 and radii keys, as for the paper's string: it is reported as it
comes). Cost: simulated seconds per wall second of each estimator alone (the hindcast's: the
lossless `hindcast`, or for a well the well march `march_hindcast`).
"""
from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

__all__ = ['CASES', 'MISMATCHES', 'WELL_MISMATCHES', 'SETTLE', 'Case', 'run_bench',
           'format_table', 'add_arguments']

SETTLE = 10.0      # [s] scoring starts here (the paper start's transient and the shadow's start)
DURATION = 60.0    # [s] simulated per case
#: the twin's bit-rock parameters and W0 against the estimator's: name -> factors
MISMATCHES = {'true model': {},
              'mismatch A (+-20 %)': {'eps1': 1.2, 'sigma1': 0.8, 'sigma2': 0.8, 'mu': 1.2,
                                      'W0': 0.8},
              'mismatch B (-+20 %)': {'eps1': 0.8, 'sigma1': 1.2, 'sigma2': 1.2, 'mu': 0.8,
                                      'W0': 1.2}}
#: off bottom the bit-rock keys do not act: the twin's well against the estimator's
#: ('well.KEY': a key of the `well:` mapping)
WELL_MISMATCHES = {'true model': {},
                   'mu_s x 1.2': {'well.mu_s': 1.2},
                   'mu_s x 0.8': {'well.mu_s': 0.8},
                   'c_v x 1.2': {'well.c_v': 1.2}}
ESTIMATES = ('nowcast', 'hindcast', 'surface speed', 'two-inertia observer')


@dataclass(frozen=True)
class Case:
    """One scenario: its config (a file of the config directory), overrides and mismatches."""

    config: str = 'paper.yaml'
    overrides: dict = field(default_factory=dict)
    mismatches: dict = field(default_factory=lambda: dict(MISMATCHES))
    span: float = 1.0          # [s] the figure's window
    quick: bool = False        # in ``--quick`` (its true model)


#: the scenarios: name -> Case
CASES = {'M2 alpha = 1 (paper, 6.1 Hz)': Case(quick=True),
         'M2 alpha = 0.05 (first mode, 0.43 Hz)': Case(overrides={'alpha': 0.05}, span=6.0,
                                                       quick=True),
         'Well B start-up (off bottom, from rest)': Case(
             'well_b.yaml', mismatches=dict(WELL_MISMATCHES), span=10.0, quick=True)}


@dataclass
class CaseResult:
    """The figures of one case: per estimate a `Score` dict plus its cost [x real time]."""

    case: str
    model: str
    rate: float
    scores: dict = field(default_factory=dict)
    figure: Optional[str] = None


def config_path(case: Case) -> Path:
    """Return the path of the case's config (beside the default config/paper.yaml)."""
    from drill_twin.model.params import default_config_path
    return default_config_path().parent / case.config


def mismatched(p, factors: dict):
    """Return `p` with each key scaled by its factor ('well.KEY' scales the well's KEY)."""
    flat = {k: getattr(p, k) * f for k, f in factors.items() if not k.startswith('well.')}
    well = {k[5:]: f for k, f in factors.items() if k.startswith('well.')}
    if well:
        raw = dict(p.well.raw)
        for k, f in well.items():
            raw[k] = float(raw.get(k, 0.0)) * f
        flat['well'] = raw
    return p.replace(**flat) if flat else p


def _run_case(name: str, case: Case, mismatch: str, factors: dict, duration: float,
              out: Optional[Path], rate: float = 100.0, members: int = 4) -> CaseResult:
    import numpy as np

    from drill_twin.estimation.baselines import TwoInertiaObserver, surface_speed
    from drill_twin.estimation.estimator import EstimatorConfig, estimate
    from drill_twin.estimation.hindcast import hindcast
    from drill_twin.estimation.rig import RigSensors, rig_data
    from drill_twin.estimation.score import score
    from drill_twin.model.params import load_params

    p = load_params(config_path(case), overrides=case.overrides)
    truth_p = mismatched(p, factors)
    sensors = RigSensors(rate=rate)
    truth, stream = rig_data(truth_p, duration, sensors)
    tn, wn = sensors.noise(p)
    cfg = EstimatorConfig(delay=sensors.delay, members=members, torque_noise=tn, speed_noise=wn)
    t0 = time.perf_counter()
    est = estimate(stream, p, cfg)
    cost_now = duration / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    if p.well is None:
        hindcast(stream.t - sensors.delay, stream.theta_dot, stream.surface_torque, p)
    else:   # the well's own hindcast, at the estimator's stick tolerance
        from drill_twin.estimation.well_estimator import stick_tolerance, well_hindcast_std
        from drill_twin.estimation.well_march import march_hindcast
        march_hindcast(stream.t - sensors.delay, stream.theta_dot, stream.surface_torque, p,
                       stick_tolerance(p, well_hindcast_std(p, tn, wn)[0]))
    cost_hind = duration / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    obs = TwoInertiaObserver(p, 1.0 / rate, tn).run(stream.theta_dot, stream.surface_torque)[0]
    cost_obs = duration / (time.perf_counter() - t0)
    surf = surface_speed(stream.theta_dot)
    about = stream.t - sensors.delay   # the baselines show the reading's own time
    kw = dict(omega_nominal=p.Omega0, omega_stick=p.omega_stick, settle=SETTLE,
              window=p.severity_window)
    res = CaseResult(name, mismatch, rate)
    scored = stream.t > SETTLE
    for label, t_about, w, cost in (('nowcast', stream.t, est.now_omega, cost_now),
                                    ('hindcast', est.t_hind, est.hind_omega, cost_hind),
                                    ('surface speed', about, surf, math.inf),
                                    ('two-inertia observer', about, obs, cost_obs)):
        s = score(stream.t, t_about, w, truth.t, truth['omega'], **kw).as_dict()
        s['cost_x_real_time'] = cost
        s['coverage'] = float(np.mean(np.isfinite(w[scored]))) if scored.any() else math.nan
        res.scores[label] = s
    ok = est.valid & (stream.t > SETTLE)
    err = est.now_omega[ok] - np.interp(stream.t[ok], truth.t, truth['omega'])
    std = est.now_std_omega[ok]
    res.scores['nowcast']['within_2_std'] = float(np.mean(np.abs(err) <= 2.0 * std))
    if out is not None:
        res.figure = str(_figure(out, name, mismatch, rate, truth, stream, est, obs, case.span))
    return res


def _figure(out, name, mismatch, rate, truth, stream, est, obs, width):
    from drill_twin.analysis.plots import new_figure, save_figure
    start = min(30.0, float(truth.t[-1]) - width)
    span = (start, start + width)
    fig, (ax,) = new_figure(1)
    m = (truth.t >= span[0]) & (truth.t <= span[1])
    ax.plot(truth.t[m], truth['omega'][m], 'k-', lw=1.6, label='truth (the twin\'s bit)')
    k = (stream.t >= span[0]) & (stream.t <= span[1])
    ax.plot(stream.t[k], est.now_omega[k], '-', color='tab:red', lw=1.1, label='nowcast')
    lo = est.now_omega - 2 * est.now_std_omega
    hi = est.now_omega + 2 * est.now_std_omega
    ax.fill_between(stream.t[k], lo[k], hi[k], color='tab:red', alpha=0.15, lw=0,
                    label='nowcast +- 2 std')
    kh = (est.t_hind >= span[0]) & (est.t_hind <= span[1])
    ax.plot(est.t_hind[kh], est.hind_omega[kh], '-', color='tab:blue', lw=0.9,
            label='hindcast (at its time t - T)')
    ax.plot(stream.t[k], obs[k], '--', color='tab:green', lw=0.9, label='two-inertia observer')
    ax.plot(stream.t[k], stream.theta_dot[k], ':', color='tab:gray', lw=1.0,
            label='surface speed')
    ax.set_xlim(*span)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('bit speed [rad/s]')
    ax.set_title(f'{name}, {mismatch}, rig {rate:g} Hz')
    ax.legend(loc='upper right', fontsize=7, ncol=2)
    slug = ''.join(c if c.isalnum() else '_' for c in f'{name}_{mismatch}_{rate:g}').lower()
    path = Path(out) / f'estimator_{slug}.png'
    save_figure(fig, path)
    return path


def run_bench(duration: float = DURATION, out: Optional[str] = None, quick: bool = False,
              progress=None) -> list[CaseResult]:
    """Every case with each of its mismatches at the rig's 100 Hz, and the paper's at 1 kHz.

    `quick`: the true model of the cases marked quick (all three), at 100 Hz.
    """
    outdir = Path(out) if out else None
    if outdir is not None:
        outdir.mkdir(parents=True, exist_ok=True)
    runs = []
    for i, (name, case) in enumerate(CASES.items()):
        if quick:
            if case.quick:
                runs.append((name, case, 'true model', {}, 100.0))
            continue
        runs += [(name, case, m, f, 100.0) for m, f in case.mismatches.items()]
        if i == 1:   # the paper's at 1 kHz after the paper string's cases
            first, paper = next(iter(CASES.items()))
            runs.append((first, paper, 'true model', {}, 1000.0))
    results = []
    for name, case, mismatch, factors, rate in runs:
        if progress:
            progress(f'{name}, {mismatch}, {rate:g} Hz')
        dur = duration if rate <= 100.0 else min(duration, 20.0)
        results.append(_run_case(name, case, mismatch, factors, dur, outdir, rate,
                                 members=4 if rate <= 100.0 else 0))
    return results


def _f(x, spec):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return '–' if not (isinstance(x, float) and x == math.inf) else 'inf'
    return format(x, spec)


def format_table(results: list[CaseResult]) -> str:
    """Return the Markdown table of the figures (coverage: scored samples with an estimate)."""
    lines = ['| case | twin vs estimator | estimate | RMS % Omega0 | coverage % | '
             'stick precision | recall | onset delay median / p95 s | missed onsets | '
             'severity error | cost x real time |', '|' + '---|' * 11]
    for r in results:
        for i, label in enumerate(ESTIMATES):
            s = r.scores[label]
            case = f'{r.case}, {r.rate:g} Hz' if i == 0 else ''
            model = r.model if i == 0 else ''
            lines.append(
                f'| {case} | {model} | {label} | {_f(s["rms_pct"], ".2f")} | '
                f'{_f(100.0 * s["coverage"], ".1f")} | '
                f'{_f(s["precision"], ".3f")} | {_f(s["recall"], ".3f")} | '
                f'{_f(s["onset_median"], ".3f")} / {_f(s["onset_p95"], ".3f")} | '
                f'{s["missed"]} of {s["onsets"]} | {_f(s["severity_error"], ".3f")} | '
                f'{_f(s["cost_x_real_time"], ".0f")} |')
    return '\n'.join(lines)


def _cmd(args: argparse.Namespace) -> int:
    import sys

    def progress(text):
        if not args.json:
            print(f'bench-estimator: {text} ...', file=sys.stderr, flush=True)
    results = run_bench(args.duration, args.out, args.quick, progress)
    if args.json:
        from drill_twin.pipeline.batch import json_ready
        print(json.dumps(json_ready([{'case': r.case, 'model': r.model, 'rate': r.rate,
                                      'figure': r.figure, 'scores': r.scores}
                                     for r in results]), indent=2))
    else:
        print(format_table(results))
        for r in results:
            s = r.scores['nowcast']
            print(f'{r.case}, {r.model}, {r.rate:g} Hz: nowcast error within 2 std '
                  f'{100 * s.get("within_2_std", math.nan):.1f} % of samples; figure '
                  f'{r.figure}')
    return 0


def add_arguments(sp: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``drill-twin bench-estimator`` to parser `sp`."""
    sp.set_defaults(func=_cmd)
    sp.add_argument('--duration', type=float, default=DURATION,
                    help=f'simulated time per case [s] (default {DURATION:g})')
    sp.add_argument('--out', default='out/bench_estimator',
                    help='figures here (default out/bench_estimator)')
    sp.add_argument('--quick', action='store_true',
                    help='the true model of each case only, at 100 Hz')
    sp.add_argument('--json', action='store_true', help='print JSON instead of the table')
    return sp

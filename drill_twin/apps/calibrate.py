"""Fit the twin to recorded surface logs (``drill-twin calibrate LOG ...``), with 95 % intervals.

Input: rig CSVs or bags, read as ``drill-twin estimate`` reads them (`apps.estimate.read_input`:
``t [s]``, ``theta_dot [rad/s | rpm]``, ``surface_torque [N m | kN m]``, ``rop [m/s | m/h |
ft/h]``, or a bag's ``top_drive/measurement``). Off bottom (``--config`` a well, a parameter
file with a ``well:`` whose bit is off bottom) each log is a start-up from rest, replayed
(`calibration.fit`); on bottom (``--config`` the paper's string) each log is drilling at a
steady top-drive speed, matched by its statistics (`calibration.on_bottom`). Several logs fit
one parameter set (docs/calibration.md). Outputs in ``--out`` (default
out/calibrate_<first log's stem>): calibration.yaml (the config with the fitted values, a
parameter file every command takes), calibration.json (values, intervals, correlation,
residuals, cost, runs, converged, why it stopped), calibration.png (logged and fitted surface
torque, the logged speed, the residuals) and, off bottom, region.png (the runs inside the 95 %
goodness-of-fit region, pair by pair: what the log tells apart).

Bad input (a log without the columns, with units that cannot be read, too short, with gaps or
NaN; a key that is not a parameter or is structural; bounds outside the schema): one line,
exit 2, nothing written. A fit that does not converge (or reaches ``--max-runs``): exit 1, its
best point written with the reason; Ctrl-C: the best point so far written, exit 130.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Optional

from drill_twin.errors import ConfigError

__all__ = ['add_arguments', 'run_calibrate', 'read_logs', 'write_outputs', 'format_result']


def _clean_stream(path: str, with_downhole: bool = False):
    """Return the surface stream of a log, refused (ConfigError) unless one clean stretch.

    Returns (stream, with `with_downhole` the downhole bit speed [rad/s] on its stamps, if the
    log has one, else None).
    """
    from drill_twin.apps.estimate import read_input
    from drill_twin.estimation.stream import check_stream
    stream, truth = read_input(path)
    segments, notes = check_stream(stream)
    if notes or len(segments) != 1 or segments[0] != (0, stream.t.size):
        why = notes[0].split(': ', 1)[-1] if notes else 'not one clean stretch'
        raise ConfigError('log', path, f'a log without gaps, NaN or rate changes (the fit '
                          f'reads every sample; cut it to a clean stretch): {why}')
    if not with_downhole:
        return stream, None
    return stream, None if truth is None else _downhole_on(stream.t, *truth, path)


def _downhole_on(t, t_omega, omega, path: str):
    """Return the downhole bit speed `omega` (at `t_omega`) on the stamps `t`, or refuse it."""
    import numpy as np
    tol = 1e-6 * (t[-1] - t[0])
    finite = np.isfinite(t_omega) & np.isfinite(omega)
    if not (np.all(finite) and t_omega.size > 1 and t_omega[0] <= t[0] + tol
            and t_omega[-1] >= t[-1] - tol):
        raise ConfigError('log', path, 'a downhole omega without gaps or NaN over the whole '
                          'log for --downhole')
    return np.interp(t, t_omega, omega)


def _noise(x, given: Optional[float], option: str, unit: str, path: str) -> float:
    """`given`, else the white noise's std estimated from `x` (`noise_level`); > 0 or refused."""
    from drill_twin.apps.estimate import noise_level
    sigma = noise_level(x) if given is None else given
    if not (math.isfinite(sigma) and sigma > 0.0):
        raise ConfigError(option, given if given is not None else
                          f'{sigma:g} (estimated from {path})', f'a noise > 0 {unit} (give '
                          f'{option})')
    return float(sigma)


def read_logs(paths: list[str], torque_noise: Optional[float] = None, start_limit: float = 0.5,
              omega_noise: Optional[float] = None, downhole: bool = False):
    """Return the logs as `calibration.Log`s (clean, evenly sampled), or ConfigError (one line).

    Each log's torque noise [N m] is `torque_noise` or estimated from it (`noise_level`). A log
    must start at rest: |theta_dot| <= `start_limit` [rad/s] at its first sample. With
    `downhole`, each log's downhole bit speed (a CSV's omega column, a bag's bit speed) is read
    too (refused without one), its noise [rad/s] `omega_noise` or estimated.
    """
    import numpy as np
    from drill_twin.calibration import Log
    logs = []
    for path in paths:
        stream, omega = _clean_stream(path, with_downhole=downhole)
        if downhole and omega is None:
            raise ConfigError('log', path, 'a downhole bit speed for --downhole (a CSV column '
                              'omega [rad/s | rpm], a bag\'s joint_states bit)')
        if abs(stream.theta_dot[0]) > start_limit:
            raise ConfigError('log', path, f'a start-up from rest (|theta_dot| <= '
                              f'{start_limit:g} rad/s at the first sample; it is '
                              f'{stream.theta_dot[0]:.4g} rad/s)')
        sigma = _noise(stream.surface_torque, torque_noise, '--torque-noise', 'N m', path)
        omega_sigma = 0.0 if omega is None else \
            _noise(omega, omega_noise, '--omega-noise', 'rad/s', path)
        logs.append(Log(np.asarray(stream.t), np.asarray(stream.theta_dot),
                        np.asarray(stream.surface_torque), sigma, str(path), omega,
                        omega_sigma))
    return logs


#: an on-bottom log's top-drive speed may vary by this fraction of its mean (std) at most
STEADY = 0.1


def read_on_bottom_logs(paths: list[str], torque_noise: Optional[float] = None,
                        rop_noise: Optional[float] = None):
    """Return the logs as `calibration.OnBottomLog`s, or ConfigError (one line).

    Each log is drilling at a steady top-drive speed (std <= `STEADY` of a mean > 0.5 rad/s:
    the twin holds the mean); its ``rop`` column, if any, must be finite throughout.
    """
    import numpy as np
    from drill_twin.calibration import OnBottomLog
    logs = []
    for path in paths:
        stream, _ = _clean_stream(path)
        mean, std = float(np.mean(stream.theta_dot)), float(np.std(stream.theta_dot))
        if not (mean > 0.5 and std <= STEADY * mean):
            raise ConfigError('log', path, f'drilling at a steady top-drive speed (mean > 0.5 '
                              f'rad/s, std <= {100 * STEADY:g} % of it: the twin holds the mean; '
                              f'it has mean {mean:.4g} rad/s, std {std:.3g} rad/s)')
        rop_sigma = None
        if stream.rop is not None:
            if not np.all(np.isfinite(stream.rop)):
                raise ConfigError('log', path, 'a rop column without gaps or NaN')
            rop_sigma = _noise(stream.rop, rop_noise, '--rop-noise', 'm/s', path)
        sigma = _noise(stream.surface_torque, torque_noise, '--torque-noise', 'N m', path)
        logs.append(OnBottomLog(stream.t, stream.theta_dot, stream.surface_torque, sigma,
                                stream.rop, rop_sigma or 0.0, str(path)))
    return logs


def _on_bottom(p) -> bool:
    """Tell the paper's string on bottom (True) from a well off bottom (False); else refused."""
    if p.well is None:
        return True
    if p.well.bit != 'off_bottom':
        raise ConfigError('--config', 'a well with the bit on bottom',
                          'a well with bit: off_bottom (config/well_b.yaml: start-ups) or the '
                          'paper\'s string without a well: (config/paper.yaml: drilling); a '
                          'well on bottom is not calibrated yet')
    return False


def _out_dir(out: Optional[str], logs: list[str]) -> Path:
    path = Path(out) if out else Path('out') / f'calibrate_{Path(logs[0]).stem}'
    if path.exists() and not path.is_dir():
        raise ConfigError('--out', str(path), 'a directory (this is a file)')
    return path


class _Progress:
    """A progress line on stderr: a line every 5 s (every 0.5 s redrawn on a terminal)."""

    def __init__(self, expected: int, enabled: bool = True) -> None:
        self.expected, self.enabled = expected, enabled
        self.tty = sys.stderr.isatty()
        self.last = time.monotonic()

    def __call__(self, s: dict) -> None:
        now = time.monotonic()
        if not self.enabled or now - self.last < (0.5 if self.tty else 5.0):
            return
        self.last = now
        per = s['elapsed'] / max(1, s['runs'])
        left = max(0, self.expected - s['runs']) * per
        of = f' {s["done"]}/{s["of"]}' if s['of'] else ''
        line = (f'calibrate: {s["phase"]}{of}, {s["runs"]} runs, best cost '
                f'{s["best_cost"]:.6g}, {per:.2f} s per run, ETA ~{left:.0f} s')
        sys.stderr.write(('\r' + line + '   ') if self.tty else line + '\n')
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            sys.stderr.write('\n')


def write_outputs(result, p_fit, config: str, outdir: Path, logs) -> dict:
    """Write calibration.yaml, .json, .png (and region.png off bottom) in `outdir`; their paths."""
    import yaml
    outdir.mkdir(parents=True, exist_ok=True)
    files = {'yaml': outdir / 'calibration.yaml', 'json': outdir / 'calibration.json',
             'figure': outdir / 'calibration.png'}
    head = (f'# drill-twin calibrate: {config} with {", ".join(result.keys)} fitted to '
            f'{", ".join(result.logs)}\n# ({"converged" if result.converged else "NOT converged"}'
            f': {result.reason.rstrip(".")}; calibration.json has the intervals)\n')
    raw = p_fit.as_dict()
    text = head + yaml.safe_dump(raw, sort_keys=False, default_flow_style=None, width=100)
    files['yaml'].write_text(text, encoding='utf-8')
    if result.method == 'statistics':
        _figure_on_bottom(files['figure'], result, logs)
    else:
        _figure(files['figure'], result)
        if _region_figure(outdir / 'region.png', result):
            files['region'] = outdir / 'region.png'
    files['json'].write_text(json.dumps(as_dict(result, logs, files), indent=2) + '\n',
                             encoding='utf-8')
    return {k: str(v) for k, v in files.items()}


def as_dict(result, logs, files=None) -> dict:
    """JSON-ready summary of a `Calibration` (NaN as None)."""
    from drill_twin.pipeline.batch import json_ready
    keys = {}
    for i, k in enumerate(result.keys):
        keys[k] = {'value': result.values[i], 'unit': result.units[i], 'start': result.start[i],
                   'std': result.std[i], 'low95': result.low95[i], 'high95': result.high95[i],
                   'identifiable': result.identifiable[i]}
    on_bottom = result.method == 'statistics'
    logs_out = []
    for g in logs:
        entry = {'name': g.name, 'samples': int(g.t.size), 'torque_noise': g.torque_noise}
        if getattr(g, 'omega', None) is not None:
            entry['omega_noise'] = g.omega_noise
        if getattr(g, 'rop', None) is not None:
            entry['rop_noise'] = g.rop_noise
        logs_out.append(entry)
    extra = {'statistics': [{k: v for k, v in tr.items() if not k.startswith('sample_')}
                            for tr in result.traces]} if on_bottom else {}
    return json_ready({
        'method': 'on bottom: the statistics of drilling (simulated method of moments)'
        if on_bottom else 'off bottom: the start-ups replayed (least squares on the torque)',
        'keys': keys, 'correlation': {'keys': result.keys, 'matrix': result.correlation},
        'notes': result.notes, 'interval_method': result.interval_method,
        'cost': result.cost, 'chi2_dof': result.chi2_dof, 'residual_autocorrelation': result.rho,
        'residual_rms': result.rms,
        'residual_rms_unit': 'spreads of one window' if on_bottom else 'N m', 'runs': result.runs,
        'converged': result.converged, 'reason': result.reason, 'elapsed_s': result.elapsed,
        'window_s': result.window, 'block_samples': result.block, **extra,
        'logs': logs_out, 'files': {k: str(v) for k, v in (files or {}).items()}})


def _figure(path: Path, result) -> None:
    from drill_twin.analysis.plots import new_figure, save_figure
    downhole = any('omega_log' in tr for tr in result.traces)
    fig, axes = new_figure(4 if downhole else 3, (8.0, 9.0 if downhole else 7.0))
    a, b, c = axes[0], axes[1], axes[-1]
    for tr in result.traces:
        a.plot(tr['t'], tr['log'] / 1e3, '-', lw=0.6, color='tab:gray', label='logged')
        a.plot(tr['t'], tr['model'] / 1e3, '-', lw=0.9, color='tab:red', label='fitted twin')
        b.plot(tr['t'], tr['theta_dot'], '-', lw=0.8, color='tab:blue',
               label='logged (imposed on the twin)')
        c.plot(tr['t'], (tr['log'] - tr['model']) / 1e3, '-', lw=0.5, color='k')
        if 'omega_log' in tr:
            axes[2].plot(tr['t'], tr['omega_log'], '-', lw=0.6, color='tab:gray',
                         label='logged downhole')
            axes[2].plot(tr['t'], tr['omega_model'], '-', lw=0.9, color='tab:red',
                         label='fitted twin')
    if downhole:
        axes[2].set_ylabel('bit speed [rad/s]')
        handles, labels = axes[2].get_legend_handles_labels()
        axes[2].legend(handles[:2], labels[:2], loc='lower right', fontsize=7)
    a.set_ylabel('surface torque [kN m]')
    b.set_ylabel('top-drive speed [rad/s]')
    c.set_ylabel('logged - fitted [kN m]')
    c.set_xlabel('t [s]')
    handles, labels = a.get_legend_handles_labels()
    a.legend(handles[:2], labels[:2], loc='lower right', fontsize=7)
    handles, labels = b.get_legend_handles_labels()
    b.legend(handles[:1], labels[:1], loc='lower right', fontsize=7)
    fit = ', '.join(f'{k} = {v:.4g}' for k, v in zip(result.keys, result.values))
    a.set_title(f'calibration: {fit} (residual RMS {result.rms:.0f} N m)', fontsize=9)
    save_figure(fig, path)


def _region_figure(path: Path, result) -> bool:
    """Plot what the log tells apart: the runs inside the 95 % goodness-of-fit region.

    Two keys or more: each pair's runs inside the region (a round cloud: told apart; a thin
    diagonal: only a combination is fixed), the fit and the 95 % intervals, titled with the
    correlation at the fit (the covariance's) and that of the runs shown (the region's shape,
    which a jagged cost makes differ; the runs are not a uniform sample). One key: every run's
    cost against it near the fit, with the region's limit (a flat profile: not identifiable).
    False (nothing written) without a region (no intervals: Ctrl-C before them, or on bottom).
    """
    import numpy as np
    from drill_twin.analysis.plots import new_figure, new_grid, save_figure
    ev, limit = result.evaluated, result.region_limit
    if ev is None or not math.isfinite(limit) or not ev.size:
        return False
    kn = len(result.keys)
    label = [f'{k} [{u}]' for k, u in zip(result.keys, result.units)]
    if kn == 1:
        fig, (ax,) = new_figure(1, (6.5, 3.8))
        lo, hi, x = result.low95[0], result.high95[0], result.values[0]
        span = max(hi - lo, 1e-3 * abs(x), 1e-12)
        near = ev[(ev[:, 1] >= lo - 2 * span) & (ev[:, 1] <= hi + 2 * span)]
        ax.plot(near[:, 1], near[:, 0], '.', ms=3, color='tab:blue', label='runs')
        ax.axhline(limit, color='tab:red', lw=1.0, ls='--',
                   label=f'95 % goodness-of-fit region: cost <= {limit:.4g}')
        ax.axvspan(lo, hi, color='tab:red', alpha=0.12, lw=0, label='95 % interval')
        ax.set_yscale('log')
        ax.set_xlabel(label[0])
        ax.set_ylabel('cost (chi-square of the blocks)')
        ax.legend(loc='upper right', fontsize=7)
        ax.set_title(f'{result.keys[0]}: the cost near the fit', fontsize=9)
        return bool(save_figure(fig, path))
    inside = ev[ev[:, 0] <= limit]
    fig, axes = new_grid(kn - 1, kn - 1, (2.9 * (kn - 1) + 1.2, 2.6 * (kn - 1) + 0.8))
    for i in range(1, kn):          # rows: y = key i; columns: x = key j < i
        for j in range(kn - 1):
            ax = axes[i - 1, j]
            if j >= i:
                ax.set_visible(False)
                continue
            ax.plot(inside[:, 1 + j], inside[:, 1 + i], '.', ms=2.5, alpha=0.5,
                    color='tab:blue', label=f'{len(inside)} runs in the 95 % region')
            ax.add_patch(_interval_box(result, j, i))
            ax.plot(result.values[j], result.values[i], '+', ms=10, mew=1.5, color='tab:red',
                    label='fit; its 95 % intervals')
            spread = (len(inside) > 2 and np.ptp(inside[:, 1 + j]) > 0
                      and np.ptp(inside[:, 1 + i]) > 0)
            of_runs = np.corrcoef(inside[:, 1 + j], inside[:, 1 + i])[0, 1] if spread \
                else math.nan
            ax.set_title(f'correlation {result.correlation[i][j]:+.2f} at the fit, '
                         f'{of_runs:+.2f} of these runs', fontsize=8)
            if i == kn - 1:
                ax.set_xlabel(label[j])
            if j == 0:
                ax.set_ylabel(label[i])
            ax.tick_params(labelsize=7)
    axes[0, 0].legend(loc='best', fontsize=6)
    fig.suptitle('what the log tells apart: runs inside the 95 % goodness-of-fit region',
                 fontsize=9)
    return bool(save_figure(fig, path))


def _interval_box(result, j: int, i: int):
    """Return the rectangle of keys j (x) and i (y) 95 % intervals (a matplotlib patch)."""
    from matplotlib.patches import Rectangle
    x0, x1, y0, y1 = result.low95[j], result.high95[j], result.low95[i], result.high95[i]
    return Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls='--', lw=0.8, color='tab:red')


def _figure_on_bottom(path: Path, result, logs) -> None:
    """Plot a sample of the logged and fitted torque, and each statistic's running mean."""
    import numpy as np
    from drill_twin.analysis.plots import new_figure, save_figure
    has_rop = any(g.rop is not None for g in logs)
    fig, axes = new_figure(3 if has_rop else 2, (8.0, 7.5 if has_rop else 5.5), sharex=False)
    if has_rop:
        axes[2].sharex(axes[1])
    scale, units = (1e-3, 3600.0), ('kN m', 'm/h')
    for k, (g, tr) in enumerate(zip(logs, result.traces)):
        first = k == 0
        keep = g.t - g.t[0] <= tr['sample_t'][-1]
        axes[0].plot(g.t[keep] - g.t[0], g.surface_torque[keep] / 1e3, '-', lw=0.6,
                     color='tab:gray', label='logged' if first else None)
        axes[0].plot(tr['sample_t'], tr['sample_torque'] / 1e3, '-', lw=0.8, color='tab:red',
                     label='fitted twin (one run; chaos: not the same phase)' if first else None)
        for i, x in enumerate((g.surface_torque, g.rop)):
            if x is None:
                continue
            ax = axes[1 + i]
            running = np.cumsum(x) / np.arange(1, x.size + 1)
            ax.plot(g.t - g.t[0], running * scale[i], '-', lw=1.0, color='k',
                    label='logged: running mean' if first else None)
            m, sd = tr['model'][i] * scale[i], tr['spread'][i] * scale[i]
            ax.axhspan(m - 1.96 * sd, m + 1.96 * sd, color='tab:red', alpha=0.2, lw=0,
                       label='fitted twin: mean, 95 % of one log\'s' if first else None)
            ax.axhline(m, color='tab:red', lw=1.0, ls='--')
            ax.set_ylabel(f'{tr["statistics"][i]} [{units[i]}]')
            ax.set_ylim(m - 12 * sd, m + 12 * sd)
    axes[0].set_ylabel('surface torque [kN m]')
    axes[0].set_xlabel('t from the log\'s start [s]')
    axes[-1].set_xlabel('t from the log\'s start [s]')
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:   # none where Ctrl-C came before the fit's point
            ax.legend(loc='lower right', fontsize=7)
    fit = ', '.join(f'{k} = {v:.4g}' for k, v in zip(result.keys, result.values))
    axes[0].set_title(f'calibration on bottom: {fit}', fontsize=9)
    save_figure(fig, path)


def format_result(result, files: dict) -> str:
    """Text summary: one line per key, the correlation, the fit's figures, the files."""
    out = [f'{"key":14s} {"start":>10s} {"fitted":>11s} {"95 % interval":>25s}  identifiable']
    for i, k in enumerate(result.keys):
        interval = f'{result.low95[i]:.5g} .. {result.high95[i]:.5g}'
        out.append(f'{k:14s} {result.start[i]:10.5g} {result.values[i]:11.5g} {interval:>25s}  '
                   f'{"yes" if result.identifiable[i] else "NO"}')
    if len(result.keys) > 1:
        out.append('correlation: ' + '; '.join(
            f'{result.keys[i]} / {result.keys[j]} {result.correlation[i][j]:+.2f}'
            for i in range(len(result.keys)) for j in range(i + 1, len(result.keys))))
    out.extend(result.notes)
    state = f'{"converged" if result.converged else "NOT converged"}: {result.reason}'
    if result.method == 'statistics':
        for tr in result.traces:
            out.append(f'{tr["name"]}: ' + '; '.join(
                f'{s} logged {a:.5g}, twin {b:.5g} +- {c:.3g} {u}' for s, a, b, c, u in
                zip(tr['statistics'], tr['log'], tr['model'], tr['spread'], tr['units'])))
        out.append(f'{result.runs} runs in {result.elapsed:.1f} s; cost {result.cost:.4g} '
                   f'(chi-square of the statistics); {state}')
    else:
        downhole = sum('omega_log' in tr for tr in result.traces)
        also = (f' (with the downhole bit speed of {downhole} log(s): its RMS '
                f'{result.omega_rms:.3g} rad/s)') if downhole else ''
        out.append(f'{result.runs} runs in {result.elapsed:.1f} s; cost {result.cost:.6g}, '
                   f'chi2/dof {result.chi2_dof:.3g}, residual RMS {result.rms:.1f} N m over the '
                   f'first {result.window:g} s{also}; {state}')
    out.append('written: ' + ', '.join(files.values()))
    return '\n'.join(out)


def run_calibrate(args: argparse.Namespace) -> int:
    """Run the command: check everything, fit, write; return the exit code (module docstring)."""
    from drill_twin.calibration import (calibrate, calibrate_on_bottom, fit_keys, fitted_params,
                                        parse_bounds)
    from drill_twin.model.params import load_params
    if args.window <= 0 or not math.isfinite(args.window):
        raise ConfigError('--window', args.window, 'a time > 0 s')
    for key, value, low in (('--block', args.block, 1), ('--max-runs', args.max_runs, 10),
                            ('--generations', args.generations, 0),
                            ('--mcmc-steps', args.mcmc_steps, 0)):
        if value < low:
            raise ConfigError(key, value, f'an integer >= {low}')
    for key, value, unit in (('--torque-noise', args.torque_noise, 'a torque > 0 N m'),
                             ('--omega-noise', args.omega_noise, 'a speed > 0 rad/s')):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ConfigError(key, value, unit)
    p = load_params(args.config)
    on_bottom = _on_bottom(p)
    keys = fit_keys(args.fit, parse_bounds(args.bounds))
    for k in keys:
        v = k.value(p)
        if not k.low <= v <= k.high:
            raise ConfigError('--bounds', f'{k.name}={k.low:g}:{k.high:g}', f'bounds around '
                              f'the config\'s value {v:g} (the fit starts there)')
    outdir = _out_dir(args.out, args.logs)
    if on_bottom:
        for key, value, low in (('--runs', args.runs, 2), ('--spread', args.spread, 4)):
            if value < low:
                raise ConfigError(key, value, f'an integer >= {low}')
        if args.settle is not None and not (math.isfinite(args.settle) and args.settle >= 0):
            raise ConfigError('--settle', args.settle, 'a time >= 0 s')
        logs = read_on_bottom_logs(args.logs, args.torque_noise, args.rop_noise)
        expected = 2 * args.spread + 4 * (2 * len(keys) + 1) * args.runs
    else:
        logs = read_logs(args.logs, args.torque_noise, omega_noise=args.omega_noise,
                         downhole=args.downhole)
        walkers = max(8, 2 * len(keys) + 2)
        members = 1 << max(0, math.ceil(math.log2(10 * len(keys))))   # scipy's Sobol population
        expected = min(args.max_runs, members * (args.generations + 1) + 40) + 2 * len(keys) \
            + 1 + walkers * args.mcmc_steps
    progress = _Progress(expected, not args.json)
    try:
        if on_bottom:
            result = calibrate_on_bottom(p, logs, keys, runs=args.runs, spread=args.spread,
                                         settle=args.settle, progress=progress)
        else:
            result = calibrate(p, logs, keys, window=args.window, block=args.block,
                               max_runs=args.max_runs, generations=args.generations,
                               mcmc_steps=args.mcmc_steps, progress=progress)
    finally:
        progress.close()
    p_fit = fitted_params(p, keys, result.values)
    files = write_outputs(result, p_fit, args.config, outdir, logs)
    if args.json:
        print(json.dumps(as_dict(result, logs, files), indent=2))
    else:
        print(format_result(result, files))
    if result.reason.startswith('interrupted'):
        print('drill-twin calibrate: interrupted: the best point so far is written',
              file=sys.stderr)
        return 130
    if not result.converged:
        print(f'drill-twin calibrate: the fit did not converge ({result.reason}); its best '
              'point is written', file=sys.stderr)
        return 1
    return 0


def add_arguments(sp: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``drill-twin calibrate`` to parser `sp`."""
    from drill_twin.calibration import fittable
    sp.set_defaults(func=run_calibrate)
    sp.add_argument('logs', nargs='+', metavar='LOG', help='rig CSVs (t [s], theta_dot [rad/s | '
                    'rpm], surface_torque [N m | kN m], on bottom optionally rop [m/s | m/h | '
                    'ft/h]) or bags with top_drive/measurement: off-bottom start-ups from rest '
                    'of one well, or drilling of the paper\'s string at a steady speed')
    sp.add_argument('--config', required=True, metavar='WELL.yaml',
                    help='a well off bottom (a parameter file with a well:, e.g. '
                    'config/well_b.yaml): start-ups; the paper\'s string (config/paper.yaml): '
                    'drilling; the fit starts from its values')
    sp.add_argument('--fit', required=True, metavar='KEY[,KEY...]',
                    help='keys to fit: ' + ', '.join(fittable()) + ' (well keys also plainly: '
                    'mu_s)')
    sp.add_argument('--bounds', action='append', metavar='KEY=LO:HI', default=[],
                    help='narrow a key\'s bounds (default: the schema\'s range); repeat per key')
    sp.add_argument('--out', metavar='DIR', help='output directory (default '
                    'out/calibrate_<first log\'s stem>)')
    sp.add_argument('--torque-noise', type=float, metavar='N_M', help='std of the torque '
                    'reading [N m] (default: estimated from each log)')
    sp.add_argument('--omega-noise', type=float, metavar='RAD_S', help='off bottom: std of a '
                    'downhole bit-speed log [rad/s] (default: estimated from each log)')
    sp.add_argument('--downhole', action='store_true', help='off bottom: fit each log\'s '
                    'downhole bit speed (omega) too: it pins c_v, but the intervals of the '
                    'friction keys come out over-confident (docs/calibration.md)')
    sp.add_argument('--window', type=float, default=10.0, help='off bottom: fit the first this '
                    'many seconds of each log [s] (default 10)')
    sp.add_argument('--block', type=int, default=25, help='off bottom: samples per block mean '
                    'of the residual (default 25: 0.25 s at 100 Hz)')
    sp.add_argument('--generations', type=int, default=25, help='off bottom: generations of the '
                    'global search (differential evolution, 10 members per key; default 25; 0: '
                    'least squares from the config\'s values only)')
    sp.add_argument('--max-runs', type=int, default=1500, help='off bottom: runs of the twin for '
                    'the search and the fit at most (default 1500); beyond: not converged, exit 1')
    sp.add_argument('--mcmc-steps', type=int, default=40, help='off bottom: emcee steps for the '
                    'intervals (default 40; 0: the covariance only)')
    sp.add_argument('--runs', type=int, default=8, help='on bottom: runs of the twin per '
                    'evaluation of the statistics (default 8)')
    sp.add_argument('--spread', type=int, default=16, help='on bottom: single runs that measure '
                    'the statistics\' spread over one log (default 16)')
    sp.add_argument('--settle', type=float, metavar='S', help='on bottom: the twin\'s time to '
                    'settle into drilling before the log\'s length is averaged [s] (default: '
                    'the config\'s settle_time)')
    sp.add_argument('--rop-noise', type=float, metavar='M_S', help='on bottom: std of the rop '
                    'reading [m/s] (default: estimated from each log)')
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    return sp

"""Fit the twin to recorded surface logs (``drill-twin calibrate LOG ...``), with 95 % intervals.

Input: rig CSVs or bags, read as ``drill-twin estimate`` reads them (`apps.estimate.read_input`:
``t [s]``, ``theta_dot [rad/s | rpm]``, ``surface_torque [N m | kN m]``, or a bag's
``top_drive/measurement``), each an off-bottom start-up from rest of the well of ``--config``
(a parameter file with a ``well:``). Several logs fit one parameter set. The fit is
`drill_twin.calibration` (docs/calibration.md). Outputs in ``--out`` (default
out/calibrate_<first log's stem>): calibration.yaml (the config with the fitted values, a
parameter file every command takes), calibration.json (values, intervals, correlation,
residuals, cost, runs, converged, why it stopped), calibration.png (logged and fitted surface
torque, the logged speed, the residuals).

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


def read_logs(paths: list[str], torque_noise: Optional[float] = None, start_limit: float = 0.5):
    """Return the logs as `calibration.Log`s (clean, evenly sampled), or ConfigError (one line).

    Each log's torque noise [N m] is `torque_noise` or estimated from it (`noise_level`). A log
    must start at rest: |theta_dot| <= `start_limit` [rad/s] at its first sample.
    """
    import numpy as np
    from drill_twin.apps.estimate import noise_level, read_input
    from drill_twin.calibration import Log
    from drill_twin.estimation.stream import check_stream
    logs = []
    for path in paths:
        stream, _ = read_input(path)
        segments, notes = check_stream(stream)
        if notes or len(segments) != 1 or segments[0] != (0, stream.t.size):
            why = notes[0].split(': ', 1)[-1] if notes else 'not one clean stretch'
            raise ConfigError('log', path, f'a log without gaps, NaN or rate changes (the twin '
                              f'replays it from its first sample; cut it to a clean stretch): '
                              f'{why}')
        if abs(stream.theta_dot[0]) > start_limit:
            raise ConfigError('log', path, f'a start-up from rest (|theta_dot| <= '
                              f'{start_limit:g} rad/s at the first sample; it is '
                              f'{stream.theta_dot[0]:.4g} rad/s)')
        sigma = noise_level(stream.surface_torque) if torque_noise is None else torque_noise
        if not (math.isfinite(sigma) and sigma > 0.0):
            raise ConfigError('--torque-noise', torque_noise if torque_noise is not None else
                              f'{sigma:g} (estimated from {path})',
                              'a torque noise > 0 N m (give --torque-noise)')
        logs.append(Log(np.asarray(stream.t), np.asarray(stream.theta_dot),
                        np.asarray(stream.surface_torque), float(sigma), str(path)))
    return logs


def _check_config(p) -> None:
    if p.well is None or p.well.bit != 'off_bottom':
        raise ConfigError('--config', 'a config without a well: off bottom',
                          'a well with bit: off_bottom (config/well_b.yaml): calibrate fits '
                          'off-bottom start-ups; on-bottom stick-slip is not done yet')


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
    """Write calibration.yaml, calibration.json and calibration.png in `outdir`; their paths."""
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
    files['json'].write_text(json.dumps(as_dict(result, logs, files), indent=2) + '\n',
                             encoding='utf-8')
    _figure(files['figure'], result)
    return {k: str(v) for k, v in files.items()}


def as_dict(result, logs, files=None) -> dict:
    """JSON-ready summary of a `Calibration` (NaN as None)."""
    from drill_twin.pipeline.batch import json_ready
    keys = {}
    for i, k in enumerate(result.keys):
        keys[k] = {'value': result.values[i], 'unit': result.units[i], 'start': result.start[i],
                   'std': result.std[i], 'low95': result.low95[i], 'high95': result.high95[i],
                   'identifiable': result.identifiable[i]}
    return json_ready({
        'keys': keys, 'correlation': {'keys': result.keys, 'matrix': result.correlation},
        'notes': result.notes, 'interval_method': result.interval_method,
        'cost': result.cost, 'chi2_dof': result.chi2_dof, 'residual_autocorrelation': result.rho,
        'residual_rms': result.rms, 'residual_rms_unit': 'N m', 'runs': result.runs,
        'converged': result.converged, 'reason': result.reason, 'elapsed_s': result.elapsed,
        'window_s': result.window, 'block_samples': result.block,
        'logs': [{'name': g.name, 'samples': int(g.t.size), 'torque_noise': g.torque_noise}
                 for g in logs],
        'files': {k: str(v) for k, v in (files or {}).items()}})


def _figure(path: Path, result) -> None:
    from drill_twin.analysis.plots import new_figure, save_figure
    fig, (a, b, c) = new_figure(3, (8.0, 7.0))
    for tr in result.traces:
        a.plot(tr['t'], tr['log'] / 1e3, '-', lw=0.6, color='tab:gray', label='logged')
        a.plot(tr['t'], tr['model'] / 1e3, '-', lw=0.9, color='tab:red', label='fitted twin')
        b.plot(tr['t'], tr['theta_dot'], '-', lw=0.8, color='tab:blue',
               label='logged (imposed on the twin)')
        c.plot(tr['t'], (tr['log'] - tr['model']) / 1e3, '-', lw=0.5, color='k')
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
    out.append(f'{result.runs} runs in {result.elapsed:.1f} s; cost {result.cost:.6g}, chi2/dof '
               f'{result.chi2_dof:.3g}, residual RMS {result.rms:.1f} N m over the first '
               f'{result.window:g} s; {"converged" if result.converged else "NOT converged"}: '
               f'{result.reason}')
    out.append('written: ' + ', '.join(files.values()))
    return '\n'.join(out)


def run_calibrate(args: argparse.Namespace) -> int:
    """Run the command: check everything, fit, write; return the exit code (module docstring)."""
    from drill_twin.calibration import calibrate, fit_keys, fitted_params, parse_bounds
    from drill_twin.model.params import load_params
    if args.window <= 0 or not math.isfinite(args.window):
        raise ConfigError('--window', args.window, 'a time > 0 s')
    for key, value, low in (('--block', args.block, 1), ('--max-runs', args.max_runs, 10),
                            ('--generations', args.generations, 0),
                            ('--mcmc-steps', args.mcmc_steps, 0)):
        if value < low:
            raise ConfigError(key, value, f'an integer >= {low}')
    if args.torque_noise is not None and not (math.isfinite(args.torque_noise)
                                              and args.torque_noise > 0):
        raise ConfigError('--torque-noise', args.torque_noise, 'a torque > 0 N m')
    p = load_params(args.config)
    _check_config(p)
    keys = fit_keys(args.fit, parse_bounds(args.bounds))
    for k in keys:
        v = k.value(p)
        if not k.low <= v <= k.high:
            raise ConfigError('--bounds', f'{k.name}={k.low:g}:{k.high:g}', f'bounds around '
                              f'the config\'s value {v:g} (the fit starts there)')
    outdir = _out_dir(args.out, args.logs)
    logs = read_logs(args.logs, args.torque_noise)
    walkers = max(8, 2 * len(keys) + 2)
    members = 1 << max(0, math.ceil(math.log2(10 * len(keys))))   # scipy's Sobol population
    expected = min(args.max_runs, members * (args.generations + 1) + 40) + 2 * len(keys) + 1 \
        + walkers * args.mcmc_steps
    progress = _Progress(expected, not args.json)
    try:
        result = calibrate(p, logs, keys, window=args.window, block=args.block,
                           max_runs=args.max_runs, generations=args.generations,
                           mcmc_steps=args.mcmc_steps,
                           progress=progress)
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
                    'rpm], surface_torque [N m | kN m]) or bags with top_drive/measurement: '
                    'off-bottom start-ups from rest of one well')
    sp.add_argument('--config', required=True, metavar='WELL.yaml',
                    help='the well: a parameter file with a well: (e.g. config/well_b.yaml); '
                    'the fit starts from its values')
    sp.add_argument('--fit', required=True, metavar='KEY[,KEY...]',
                    help='keys to fit: ' + ', '.join(fittable()) + ' (well keys also plainly: '
                    'mu_s)')
    sp.add_argument('--bounds', action='append', metavar='KEY=LO:HI', default=[],
                    help='narrow a key\'s bounds (default: the schema\'s range); repeat per key')
    sp.add_argument('--out', metavar='DIR', help='output directory (default '
                    'out/calibrate_<first log\'s stem>)')
    sp.add_argument('--window', type=float, default=10.0, help='fit the first this many '
                    'seconds of each log [s] (default 10)')
    sp.add_argument('--block', type=int, default=25, help='samples per block mean of the '
                    'residual (default 25: 0.25 s at 100 Hz)')
    sp.add_argument('--torque-noise', type=float, metavar='N_M', help='std of the torque '
                    'reading [N m] (default: estimated from each log)')
    sp.add_argument('--generations', type=int, default=25, help='generations of the global '
                    'search (differential evolution, 10 members per key; default 25; 0: least '
                    'squares from the config\'s values only)')
    sp.add_argument('--max-runs', type=int, default=1500, help='runs of the twin for the search '
                    'and the fit at most (default 1500); beyond: not converged, exit 1')
    sp.add_argument('--mcmc-steps', type=int, default=40, help='emcee steps for the intervals '
                    '(default 40; 0: the covariance only)')
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    return sp

"""Calibration on synthetic logs (``drill-twin bench-calibrate``): recovery, coverage, cost.

N seeded Well B start-ups (config/well_b.yaml: the inertia top drive and its PI from rest) made
by the twin with mu_s, ratio and c_v away from the config's (`TRUTH`), read through the rig
sensor model (`estimation.rig.RigSensors`: 100 Hz, torque noise 1 % of T0, 0.1 rpm speed
quantum, 20 ms delay; seed = log index), each fitted alone by `drill-twin calibrate`'s core from
the config's values, the torque noise estimated from the log as the command does. Prints per key
the truth, the mean fit, the largest |error| [%], how many 95 % intervals cover the truth, and
the wall time per fit. ``--write-logs DIR`` also writes the logs as rig CSVs (the docs' commands
fit them); ``--plot FILE`` draws each log's error and 95 % interval per key (`plot_recovery`).

``--on-bottom``: the paper's string drilling (config/paper.yaml), one case per key of
`ON_BOTTOM_TRUTH` (that key away from the paper's value, the others at it): N seeded logs of
``--duration`` seconds of drilling (after the string settled for the config's settle_time), read
through the same sensors plus the ROP (5 % of V0 noise), each key fitted alone from the paper's
value by `calibration.on_bottom` (the mean surface torque and the mean ROP).

A process pool of ``--workers`` (default 2) fits logs side by side: the time per fit is then
that of a loaded machine.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Optional

__all__ = ['TRUTH', 'ON_BOTTOM_TRUTH', 'make_log', 'make_downhole_log', 'make_on_bottom_log',
           'write_csv', 'run_bench', 'run_bench_on_bottom', 'format_table', 'plot_recovery',
           'add_arguments']

CONFIG = 'config/well_b.yaml'
#: the synthetic logs' true values (the config has 0.3, 0.65, 0.0833)
TRUTH = {'well.mu_s': 0.33, 'well.ratio': 0.6, 'well.c_v': 0.12}
ON_BOTTOM_CONFIG = 'config/paper.yaml'
#: on bottom, one case per key (the paper has 0.252 GPa, 0.252 GPa, 172 kN): +10 %, -5 %, +5 %
ON_BOTTOM_TRUTH = {'eps1': 0.2772e9, 'sigma1': 0.2394e9, 'W0': 180.6e3}


def make_log(seed: int, duration: float, truth: dict = TRUTH, config: str = CONFIG):
    """(SurfaceStream, true Params) of one synthetic start-up read by the rig's sensors."""
    stream, p, _ = make_downhole_log(seed, duration, 0.0, truth, config)
    return stream, p


def make_downhole_log(seed: int, duration: float, noise: float, truth: dict = TRUTH,
                      config: str = CONFIG):
    """(SurfaceStream, true Params, the memory tool's bit speed [rad/s] or None) of a start-up.

    `noise` > 0: a downhole memory tool's bit speed on the same stamps, its noise std `noise`
    Omega0 (`estimation.rig.downhole_speed`); 0: none (the surface alone, as `make_log`).
    """
    from drill_twin.estimation.rig import RigSensors, downhole_speed, rig_data
    from drill_twin.model.params import load_params
    p = load_params(config, truth)
    sensors = RigSensors(seed=seed)
    traj, stream = rig_data(p, duration, sensors)
    omega = downhole_speed(traj, stream, sensors, p, noise) if noise > 0 else None
    return stream, p, omega


def make_on_bottom_log(seed: int, key: str, duration: float, config: str = ON_BOTTOM_CONFIG):
    """(SurfaceStream of `duration` s of drilling, true Params): `key` at `ON_BOTTOM_TRUTH`.

    The truth settles for its settle_time first (cut off; its start perturbation (50 + seed)
    1e-3, none of the fit's); stamps then start at the first sample after it.
    """
    from drill_twin.estimation.rig import RigSensors, rig_data
    from drill_twin.estimation.stream import SurfaceStream
    from drill_twin.model.params import load_params
    p = load_params(config, {key: ON_BOTTOM_TRUTH[key]})
    _, s = rig_data(p, p.settle_time + duration, RigSensors(seed=seed), 'paper',
                    1e-3 * (50 + seed))
    keep = s.t > p.settle_time + 1e-9
    cut = {name: getattr(s, name)[keep] for name in ('t', 'theta_dot', 'surface_torque',
                                                     'motor_torque', 'theta', 'rop')}
    return SurfaceStream(**cut, source=f'seed {seed}'), p


def write_csv(path: Path, stream, omega=None) -> Path:
    """Write a surface stream (and a downhole `omega` [rad/s]) as a rig CSV `calibrate` reads."""
    import numpy as np
    cols = [stream.t, stream.theta_dot, stream.motor_torque, stream.surface_torque]
    header = 't [s],theta_dot [rad/s],motor_torque [N m],surface_torque [N m]'
    if stream.rop is not None:
        cols.append(stream.rop)
        header += ',rop [m/s]'
    if omega is not None:
        cols.append(omega)
        header += ',omega [rad/s]'
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, np.column_stack(cols), delimiter=',', fmt='%.9g', comments='',
               header=header)
    return path


def _one(seed: int, keys_text: str, duration: float, window: float, mcmc_steps: int,
         logs_dir: Optional[str], downhole: float = 0.0) -> dict:
    from drill_twin.apps.estimate import noise_level
    from drill_twin.calibration import Log, calibrate, fit_keys
    from drill_twin.model.params import load_params
    stream, truth, omega = make_downhole_log(seed, duration, downhole)
    if logs_dir:
        write_csv(Path(logs_dir) / f'well_b_startup_{seed:02d}.csv', stream, omega)
    log = Log(stream.t, stream.theta_dot, stream.surface_torque,
              noise_level(stream.surface_torque), f'seed {seed}', omega,
              noise_level(omega) if omega is not None else 0.0)
    keys = fit_keys(keys_text)
    base = load_params(CONFIG)
    t0 = time.perf_counter()
    c = calibrate(base, [log], keys, window=window, mcmc_steps=mcmc_steps)
    return _row(seed, c, [k.value(truth) for k in keys], time.perf_counter() - t0, log)


def _row(seed: int, c, truth: list[float], wall: float, log, **more) -> dict:
    """One log's row of the table: the fit `c` against the true values, its wall time [s]."""
    return {'seed': seed, **more, 'keys': c.keys, 'truth': truth, 'values': c.values,
            'low95': c.low95, 'high95': c.high95, 'identifiable': c.identifiable,
            'converged': c.converged, 'chi2_dof': c.chi2_dof, 'runs': c.runs, 'wall': wall,
            'noise': log.torque_noise}


def _one_on_bottom(seed: int, key: str, duration: float, use_rop: bool,
                   logs_dir: Optional[str]) -> dict:
    from drill_twin.apps.estimate import noise_level
    from drill_twin.calibration import OnBottomLog, calibrate_on_bottom, fit_keys
    from drill_twin.model.params import load_params
    stream, truth = make_on_bottom_log(seed, key, duration)
    if logs_dir:
        write_csv(Path(logs_dir) / f'paper_{key}_{seed:02d}.csv', stream)
    rop = stream.rop if use_rop else None
    log = OnBottomLog(stream.t, stream.theta_dot, stream.surface_torque,
                      noise_level(stream.surface_torque), rop,
                      noise_level(rop) if use_rop else 0.0, f'seed {seed}')
    keys = fit_keys(key)
    t0 = time.perf_counter()
    c = calibrate_on_bottom(load_params(ON_BOTTOM_CONFIG), [log], keys)
    return _row(seed, c, [k.value(truth) for k in keys], time.perf_counter() - t0, log,
                case=key)


def _one_task(task: tuple) -> dict:
    """Run `_one` (or `_one_on_bottom`) on one task's arguments (a pool's picklable entry)."""
    return _one_on_bottom(*task[1:]) if task[0] == 'on_bottom' else _one(*task)


def _map(args: list, workers: int, progress) -> list[dict]:
    """`_one_task` over `args`, in this process or on a pool of `workers` (at most 2)."""
    from drill_twin.pipeline.pool import pooled_map
    rows: list[dict] = []
    if workers <= 1:
        for a in args:
            rows.append(_one_task(a))
            if progress:
                progress(len(rows), len(args))
    else:
        # the workers die with this process; SIGTERM is Ctrl-C (exit 130, no worker left)
        pooled_map(_one_task, args, min(workers, 2), rows, progress)
    return rows


def _table(rows: list[dict]) -> list[dict]:
    """Per fitted key (per case on bottom): truth, mean fit, errors, coverage, half-width."""
    table = []
    for case in dict.fromkeys(r.get('case') for r in rows):
        group = [r for r in rows if r.get('case') == case]
        for j, name in enumerate(group[0]['keys']):
            truth = group[0]['truth'][j]
            vals = [r['values'][j] for r in group]
            err = [abs(v - truth) / abs(truth) * 100 for v in vals]
            half = [(r['high95'][j] - r['low95'][j]) / 2 / abs(truth) * 100 for r in group]
            table.append({'key': name, 'truth': truth, 'mean': sum(vals) / len(vals),
                          'max_error_pct': max(err), 'mean_error_pct': sum(err) / len(err),
                          'within_5pct': sum(e <= 5.0 for e in err),
                          'covered': sum(r['low95'][j] <= truth <= r['high95'][j]
                                         for r in group),
                          'logs': len(group),
                          'median_half_width_pct': sorted(half)[len(half) // 2],
                          'identifiable': sum(r['identifiable'][j] for r in group)})
    return table


def _summary(rows: list[dict], t0: float) -> dict:
    walls = [r['wall'] for r in rows]
    return {'table': _table(rows), 'rows': rows,
            'wall_per_fit_mean_s': sum(walls) / len(walls), 'wall_per_fit_max_s': max(walls),
            'converged': sum(r['converged'] for r in rows),
            'runs_per_fit_mean': sum(r['runs'] for r in rows) / len(rows),
            'elapsed_s': time.perf_counter() - t0}


def run_bench(logs: int = 20, keys: str = 'mu_s,ratio,c_v', window: float = 10.0,
              mcmc_steps: int = 40, workers: int = 2, logs_dir: Optional[str] = None,
              progress=None, downhole: float = 0.0) -> dict:
    """Fit `logs` seeded synthetic logs; the per-key table and the per-log rows.

    `downhole` > 0: each log also has a memory tool's bit speed, noise std `downhole` Omega0.
    """
    t0 = time.perf_counter()
    args = [(seed, keys, window + 0.5, window, mcmc_steps, logs_dir, downhole)
            for seed in range(logs)]
    rows = _map(args, workers, progress)
    return {'config': CONFIG, 'truth': TRUTH, 'window_s': window, 'mcmc_steps': mcmc_steps,
            'downhole_noise': downhole, 'workers': min(workers, 2), **_summary(rows, t0)}


def run_bench_on_bottom(logs: int = 20, keys: str = 'eps1,sigma1,W0', duration: float = 100.0,
                        use_rop: bool = True, workers: int = 2, logs_dir: Optional[str] = None,
                        progress=None) -> dict:
    """On bottom: per key of `keys` (a case each), `logs` seeded logs, the key fitted alone."""
    cases = [k.strip() for k in keys.split(',') if k.strip()]
    t0 = time.perf_counter()
    args = [('on_bottom', seed, key, duration, use_rop, logs_dir) for key in cases
            for seed in range(logs)]
    rows = _map(args, workers, progress)
    return {'config': ON_BOTTOM_CONFIG, 'truth': {k: ON_BOTTOM_TRUTH[k] for k in cases},
            'duration_s': duration, 'rop': use_rop, 'workers': min(workers, 2),
            **_summary(rows, t0)}


def format_table(b: dict) -> str:
    """Return the recovery table as text."""
    truth = ', '.join(f'{k} = {v:g}' for k, v in b['truth'].items())
    if 'duration_s' in b:
        head = (f'{b["table"][0]["logs"]} synthetic on-bottom logs per key of the paper\'s string '
                f'({b["config"]}; truth {truth}, one key changed per case), {b["duration_s"]:g} '
                f's of drilling each, each key fitted alone to the mean surface torque'
                + (' and the mean ROP' if b['rop'] else ''))
    else:
        head = (f'{len(b["rows"])} synthetic Well B start-ups ({b["config"]}, truth {truth}), '
                f'fitted over the first {b["window_s"]:g} s, {b["mcmc_steps"]} emcee steps'
                + (f', with a downhole bit speed (noise {100 * b["downhole_noise"]:g} % of '
                   'Omega0)' if b.get('downhole_noise') else ''))
    out = [head,
           f'{"key":12s} {"truth":>8s} {"mean fit":>10s} {"max |err|":>10s} {"mean |err|":>11s}'
           f' {"within 5 %":>11s} {"95 % covers":>12s} {"median half-width":>18s}'
           f' {"identifiable":>13s}']
    for r in b['table']:
        out.append(f'{r["key"]:12s} {r["truth"]:8.4g} {r["mean"]:10.5g} '
                   f'{r["max_error_pct"]:9.2f}% {r["mean_error_pct"]:10.2f}% '
                   f'{r["within_5pct"]:4d} of {r["logs"]:<3d}'
                   f'{r["covered"]:5d} of {r["logs"]:<3d} {r["median_half_width_pct"]:17.2f}%'
                   f' {r["identifiable"]:6d} of {r["logs"]:<3d}')
    out.append(f'converged {b["converged"]} of {len(b["rows"])}; {b["runs_per_fit_mean"]:.0f} '
               f'runs per fit; wall time per fit {b["wall_per_fit_mean_s"]:.1f} s mean, '
               f'{b["wall_per_fit_max_s"]:.1f} s max ({b["workers"]} fit(s) side by side); '
               f'{b["elapsed_s"]:.0f} s in all')
    return '\n'.join(out)


def plot_recovery(b: dict, path) -> Path:
    """Plot each log's fitted value and 95 % interval per key, relative to the truth [%].

    One panel per key (per case on bottom): the logs' errors with their intervals as bars (red
    where the interval misses the truth), the +-5 % band of the issue's target shaded.
    """
    import numpy as np
    from matplotlib.ticker import MaxNLocator

    from drill_twin.analysis.plots import new_figure, save_figure
    table = b['table']
    fig, axes = new_figure(len(table), (8.0, 1.9 * len(table) + 0.6), sharex=True)
    for ax, entry in zip(axes, table):
        rows = [r for r in b['rows'] if entry['key'] in r['keys']
                and r['truth'][r['keys'].index(entry['key'])] == entry['truth']]
        j = rows[0]['keys'].index(entry['key'])
        truth = entry['truth']
        seed = np.array([r['seed'] for r in rows])
        rel = lambda x: 100.0 * (np.array(x, dtype=float) - truth) / abs(truth)  # noqa: E731
        val = rel([r['values'][j] for r in rows])
        lo, hi = rel([r['low95'][j] for r in rows]), rel([r['high95'][j] for r in rows])
        miss = (lo > 0) | (hi < 0)
        ax.axhspan(-5.0, 5.0, color='tab:green', alpha=0.12, lw=0, label='within 5 %')
        ax.axhline(0.0, color='k', lw=0.6)
        for sel, color, label in ((~miss, 'tab:blue', '95 % interval covers the truth'),
                                  (miss, 'tab:red', 'misses it')):
            if sel.any():
                ax.errorbar(seed[sel], val[sel], yerr=[val[sel] - lo[sel], hi[sel] - val[sel]],
                            fmt='o', ms=3.5, lw=1.0, capsize=2, color=color, label=label)
        ax.set_ylabel(f'{entry["key"]}\nfit - truth [%]')
        ax.set_title(f'{entry["key"]} (truth {truth:.4g}): within 5 % in '
                     f'{entry["within_5pct"]} of {entry["logs"]}, covered in '
                     f'{entry["covered"]} of {entry["logs"]}', fontsize=8)
        ax.legend(loc='upper right', fontsize=6, ncol=3)
        low, high = ax.get_ylim()
        ax.set_ylim(min(low, -7.0), max(high, 7.0))
    axes[-1].xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[-1].set_xlabel('log (seed)')
    return save_figure(fig, path)


def _cmd(args: argparse.Namespace) -> int:
    import sys

    from drill_twin.calibration import fit_keys
    from drill_twin.errors import ConfigError
    keys = args.fit or ('eps1,sigma1,W0' if args.on_bottom else 'mu_s,ratio,c_v')
    if args.on_bottom:
        for k in keys.split(','):
            if k.strip() not in ON_BOTTOM_TRUTH:
                raise ConfigError('--fit', k, 'on bottom a case each of: ' +
                                  ', '.join(ON_BOTTOM_TRUTH))
        if not (math.isfinite(args.duration) and args.duration >= 20.0):
            raise ConfigError('--duration', args.duration, 'a time >= 20 s')
    else:
        fit_keys(keys)    # refused before anything runs
    if args.logs < 1:
        raise ConfigError('--logs', args.logs, 'an integer >= 1')
    if not (math.isfinite(args.window) and args.window >= 2.0):
        raise ConfigError('--window', args.window, 'a time >= 2 s')
    if not (math.isfinite(args.downhole) and 0.0 <= args.downhole <= 1.0) or \
            (args.on_bottom and args.downhole):
        raise ConfigError('--downhole', args.downhole, 'a noise std in [0, 1] of Omega0, off '
                          'bottom only')

    def progress(done: int, total: int) -> None:
        if not args.json:
            print(f'bench-calibrate: {done} of {total} logs fitted', file=sys.stderr, flush=True)
    if args.on_bottom:
        b = run_bench_on_bottom(args.logs, keys, args.duration, not args.no_rop, args.workers,
                                args.write_logs, progress)
    else:
        b = run_bench(args.logs, keys, args.window, args.mcmc_steps, args.workers,
                      args.write_logs, progress, args.downhole)
    from drill_twin.pipeline.batch import json_ready
    if args.plot:
        b['figure'] = str(plot_recovery(b, args.plot))
    print(json.dumps(json_ready(b), indent=2) if args.json else format_table(b))
    if args.plot and not args.json:
        print(f'figure: {b["figure"]}')
    return 0


def add_arguments(sp: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``drill-twin bench-calibrate`` to parser `sp`."""
    sp.set_defaults(func=_cmd)
    sp.add_argument('--logs', type=int, default=20, help='seeded synthetic logs (default 20)')
    sp.add_argument('--fit', help='keys to fit (default mu_s,ratio,c_v; on bottom the cases, '
                    'each key alone: eps1,sigma1,W0)')
    sp.add_argument('--window', type=float, default=10.0, help='fit window [s] (default 10)')
    sp.add_argument('--on-bottom', action='store_true', help='the paper\'s string drilling: a '
                    'case per key, fitted to the log\'s statistics')
    sp.add_argument('--duration', type=float, default=100.0, help='on bottom: seconds of '
                    'drilling per log (default 100)')
    sp.add_argument('--no-rop', action='store_true', help='on bottom: the surface torque only '
                    '(no ROP column)')
    sp.add_argument('--mcmc-steps', type=int, default=40, help='emcee steps (default 40)')
    sp.add_argument('--downhole', type=float, default=0.0, metavar='FRACTION',
                    help='off bottom: each log also has a downhole memory tool\'s bit speed, '
                    'its noise std this fraction of Omega0 (default 0: the surface alone)')
    sp.add_argument('--workers', type=int, default=2, help='fits side by side (1 or 2; '
                    'default 2)')
    sp.add_argument('--write-logs', metavar='DIR', help='also write the logs as rig CSVs here')
    sp.add_argument('--plot', metavar='FILE', help='also draw each log\'s error and 95 %% '
                    'interval per key (PNG)')
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    return sp

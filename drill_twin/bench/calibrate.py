"""Calibration on synthetic logs (``drill-twin bench-calibrate``): recovery, coverage, cost.

N seeded Well B start-ups (config/well_b.yaml: the inertia top drive and its PI from rest) made
by the twin with mu_s, ratio and c_v away from the config's (`TRUTH`), read through the rig
sensor model (`estimation.rig.RigSensors`: 100 Hz, torque noise 1 % of T0, 0.1 rpm speed
quantum, 20 ms delay; seed = log index), each fitted alone by `drill-twin calibrate`'s core from
the config's values, the torque noise estimated from the log as the command does. Prints per key
the truth, the mean fit, the largest |error| [%], how many 95 % intervals cover the truth, and
the wall time per fit. ``--write-logs DIR`` also writes the logs as rig CSVs (the docs' commands
fit them). A process pool of ``--workers`` (default 2) fits logs side by side: the time per fit
is then that of a loaded machine.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Optional

__all__ = ['TRUTH', 'make_log', 'write_csv', 'run_bench', 'format_table', 'add_arguments']

CONFIG = 'config/well_b.yaml'
#: the synthetic logs' true values (the config has 0.3, 0.65, 0.0833)
TRUTH = {'well.mu_s': 0.33, 'well.ratio': 0.6, 'well.c_v': 0.12}


def make_log(seed: int, duration: float, truth: dict = TRUTH, config: str = CONFIG):
    """(SurfaceStream, true Params) of one synthetic start-up read by the rig's sensors."""
    from drill_twin.estimation.rig import RigSensors, rig_data
    from drill_twin.model.params import load_params
    p = load_params(config, truth)
    _, stream = rig_data(p, duration, RigSensors(seed=seed))
    return stream, p


def write_csv(path: Path, stream) -> Path:
    """Write a surface stream as a rig CSV (the columns `drill-twin calibrate` reads)."""
    import numpy as np
    cols = [stream.t, stream.theta_dot, stream.motor_torque, stream.surface_torque]
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, np.column_stack(cols), delimiter=',', fmt='%.9g', comments='',
               header='t [s],theta_dot [rad/s],motor_torque [N m],surface_torque [N m]')
    return path


def _one(seed: int, keys_text: str, duration: float, window: float, mcmc_steps: int,
         logs_dir: Optional[str]) -> dict:
    from drill_twin.apps.estimate import noise_level
    from drill_twin.calibration import Log, calibrate, fit_keys
    from drill_twin.model.params import load_params
    stream, truth = make_log(seed, duration)
    if logs_dir:
        write_csv(Path(logs_dir) / f'well_b_startup_{seed:02d}.csv', stream)
    log = Log(stream.t, stream.theta_dot, stream.surface_torque,
              noise_level(stream.surface_torque), f'seed {seed}')
    keys = fit_keys(keys_text)
    base = load_params(CONFIG)
    t0 = time.perf_counter()
    c = calibrate(base, [log], keys, window=window, mcmc_steps=mcmc_steps)
    wall = time.perf_counter() - t0
    true = [k.value(truth) for k in keys]
    return {'seed': seed, 'keys': c.keys, 'truth': true, 'values': c.values, 'low95': c.low95,
            'high95': c.high95, 'identifiable': c.identifiable, 'converged': c.converged,
            'chi2_dof': c.chi2_dof, 'runs': c.runs, 'wall': wall, 'noise': log.torque_noise}


def _one_task(task: tuple) -> dict:
    """Run `_one` on one task's arguments (a pool's picklable entry)."""
    return _one(*task)


def run_bench(logs: int = 20, keys: str = 'mu_s,ratio,c_v', window: float = 10.0,
              mcmc_steps: int = 40, workers: int = 2, logs_dir: Optional[str] = None,
              progress=None) -> dict:
    """Fit `logs` seeded synthetic logs; the per-key table and the per-log rows."""
    from drill_twin.pipeline.pool import pooled_map
    duration = window + 0.5
    t0 = time.perf_counter()
    rows = []
    args = [(seed, keys, duration, window, mcmc_steps, logs_dir) for seed in range(logs)]
    if workers <= 1:
        for a in args:
            rows.append(_one(*a))
            if progress:
                progress(len(rows), logs)
    else:
        # the workers die with this process; SIGTERM is Ctrl-C (exit 130, no worker left)
        pooled_map(_one_task, args, min(workers, 2), rows, progress)
    table = []
    for j, name in enumerate(rows[0]['keys']):
        truth = rows[0]['truth'][j]
        vals = [r['values'][j] for r in rows]
        err = [abs(v - truth) / abs(truth) * 100 for v in vals]
        cover = sum(r['low95'][j] <= truth <= r['high95'][j] for r in rows)
        half = [(r['high95'][j] - r['low95'][j]) / 2 / abs(truth) * 100 for r in rows]
        table.append({'key': name, 'truth': truth, 'mean': sum(vals) / len(vals),
                      'max_error_pct': max(err), 'mean_error_pct': sum(err) / len(err),
                      'within_5pct': sum(e <= 5.0 for e in err),
                      'covered': cover, 'logs': len(rows),
                      'median_half_width_pct': sorted(half)[len(half) // 2],
                      'identifiable': sum(r['identifiable'][j] for r in rows)})
    walls = [r['wall'] for r in rows]
    return {'config': CONFIG, 'truth': TRUTH, 'window_s': window, 'mcmc_steps': mcmc_steps,
            'workers': min(workers, 2), 'table': table, 'rows': rows,
            'wall_per_fit_mean_s': sum(walls) / len(walls), 'wall_per_fit_max_s': max(walls),
            'converged': sum(r['converged'] for r in rows),
            'runs_per_fit_mean': sum(r['runs'] for r in rows) / len(rows),
            'elapsed_s': time.perf_counter() - t0}


def format_table(b: dict) -> str:
    """Return the recovery table as text."""
    out = [f'{len(b["rows"])} synthetic Well B start-ups ({b["config"]}, truth '
           + ', '.join(f'{k} = {v:g}' for k, v in b['truth'].items())
           + f'), fitted over the first {b["window_s"]:g} s, {b["mcmc_steps"]} emcee steps',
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


def _cmd(args: argparse.Namespace) -> int:
    import sys

    from drill_twin.calibration import fit_keys
    from drill_twin.errors import ConfigError
    fit_keys(args.fit)    # refused before anything runs
    if args.logs < 1:
        raise ConfigError('--logs', args.logs, 'an integer >= 1')
    if not (math.isfinite(args.window) and args.window >= 2.0):
        raise ConfigError('--window', args.window, 'a time >= 2 s')

    def progress(done: int, total: int) -> None:
        if not args.json:
            print(f'bench-calibrate: {done} of {total} logs fitted', file=sys.stderr, flush=True)
    b = run_bench(args.logs, args.fit, args.window, args.mcmc_steps, args.workers,
                  args.write_logs, progress)
    from drill_twin.pipeline.batch import json_ready
    print(json.dumps(json_ready(b), indent=2) if args.json else format_table(b))
    return 0


def add_arguments(sp: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``drill-twin bench-calibrate`` to parser `sp`."""
    sp.set_defaults(func=_cmd)
    sp.add_argument('--logs', type=int, default=20, help='seeded synthetic logs (default 20)')
    sp.add_argument('--fit', default='mu_s,ratio,c_v', help='keys to fit (default '
                    'mu_s,ratio,c_v)')
    sp.add_argument('--window', type=float, default=10.0, help='fit window [s] (default 10)')
    sp.add_argument('--mcmc-steps', type=int, default=40, help='emcee steps (default 40)')
    sp.add_argument('--workers', type=int, default=2, help='fits side by side (1 or 2; '
                    'default 2)')
    sp.add_argument('--write-logs', metavar='DIR', help='also write the logs as rig CSVs here')
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    return sp

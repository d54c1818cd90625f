"""Benchmark of the sweep engines: ``python -m drill_twin.bench.sweep [--points 100] [--json]``.

A sweep of `points` points (W0 x Omega0, one run each) of `duration` s of M2 (alpha = 1) from the
paper state, on a local pool of 1 worker, of 2 workers and on a 2-worker Dask LocalCluster
(127.0.0.1). For each: throughput (runs/s and simulated s per wall s, over the compute phase, i.e.
from the first task sent to the last result), the start-up (workers started, kernel loaded), the
busy fraction (sum of the runs' own wall times over workers x compute time: what is lost to
sending tasks, journalling and the tail), and the per-task overhead measured apart, with tasks
that hold no run. Scaling efficiency = throughput(2) / (2 throughput(1)).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

from drill_twin.apps.sweep.driver import run_sweep
from drill_twin.apps.sweep.engines import DaskEngine, PoolEngine
from drill_twin.apps.sweep.spec import parse_spec
from drill_twin.pipeline.batch import json_ready
from drill_twin.apps.sweep.table import TABLE

__all__ = ['bench_spec', 'bench_engine', 'task_overhead', 'main']


def bench_spec(points: int, duration: float, model: str = 'M2') -> dict:
    """Return a spec mapping: a W0 x Omega0 grid of about `points` points, one run each."""
    n = max(1, round(math.sqrt(points)))
    m = max(1, math.ceil(points / n))
    return {'name': f'bench {n}x{m} {model}', 'set': {'model': model, 'alpha': 1.0},
            'axes': {'W0': {'start': 150.0e3, 'stop': 210.0e3, 'num': n},
                     'Omega0': {'start': 8.0, 'stop': 24.0, 'num': m}},
            'runs': 1, 'duration': duration, 'settle_time': duration / 2, 'start': 'paper',
            'sample_period': 0.01}


def task_overhead(engine, tasks: int = 200) -> float:
    """Wall time per task [s] of `tasks` tasks that hold no run, pipelined on `engine`."""
    t0 = time.perf_counter()
    for _ in engine.map([[] for _ in range(tasks)]):
        pass
    return (time.perf_counter() - t0) / tasks


def bench_engine(label: str, make, spec_raw: dict, work: Path) -> dict:
    """Run the bench sweep on a fresh engine from `make()`, then its per-task overhead."""
    import pandas as pd

    spec = parse_spec(spec_raw, work / 'bench.yaml')
    out = work / label.replace(' ', '_')
    engine = make()
    summary = run_sweep(spec, out, engine, maps=False, progress=False)
    runs = pd.read_parquet(out / TABLE).query('kind == "run"')
    busy = float(runs['wall_time_s'].sum())
    cpu = float(runs['cpu_time_s'].sum())
    compute = summary['compute_s']
    probe = make()
    probe.start()
    try:
        per_task = task_overhead(probe)
        slots = probe.slots
    finally:
        probe.close()
    mean_task = busy / summary['tasks']
    return {
        'engine': label, 'describe': summary['engine'], 'slots': slots,
        'runs': summary['computed'], 'failed': summary['runs_failed'], 'tasks': summary['tasks'],
        'runs_per_task': summary['batch'], 'startup_s': summary['startup_s'],
        'compute_s': compute, 'wall_s': summary['wall_time_s'],
        'runs_per_s': summary['computed'] / compute,
        'sim_s_per_wall_s': summary['computed'] * spec.duration / compute,
        'mean_run_s': busy / max(1, len(runs)),
        'mean_run_cpu_s': cpu / max(1, len(runs)),
        'busy_fraction': busy / (compute * slots),
        'task_overhead_ms': 1e3 * per_task,
        'task_overhead_pct': 100.0 * per_task * slots / mean_task,
    }


def _format(rows: list[dict], spec_raw: dict, load: tuple) -> str:
    head = (f'{spec_raw["name"]}: {rows[0]["runs"]} runs of {spec_raw["duration"]:g} s '
            f'(load average before: {load[0]:.2f})')
    lines = [head, '',
             '| engine | runs/s | simulated s / wall s | mean run (CPU) | start-up | compute | '
             'busy | runs/task | task overhead |',
             '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        lines.append(f'| {r["engine"]} | {r["runs_per_s"]:.3g} | {r["sim_s_per_wall_s"]:.0f} | '
                     f'{r["mean_run_s"]:.3f} s ({r["mean_run_cpu_s"]:.3f} s) | '
                     f'{r["startup_s"]:.1f} s | {r["compute_s"]:.1f} s | '
                     f'{100 * r["busy_fraction"]:.0f} % | {r["runs_per_task"]} | '
                     f'{r["task_overhead_ms"]:.2f} ms ({r["task_overhead_pct"]:.2f} %) |')
    by = {r['engine']: r for r in rows}
    one = by.get('pool 1')
    for name in ('pool 2', 'dask local 2'):
        if one and name in by:
            two = by[name]
            eff = two['runs_per_s'] / (2 * one['runs_per_s'])
            # the same with each run's wall time replaced by its CPU time: what the engine would
            # give if its workers had the cores to themselves (others' jobs share this machine)
            share = (two['mean_run_s'] / two['mean_run_cpu_s']) / (one['mean_run_s']
                                                                   / one['mean_run_cpu_s'])
            lines.append(f'scaling efficiency 1 -> 2 workers ({name}): {100 * eff:.0f} % measured, '
                         f'{100 * eff * share:.0f} % with the CPU the workers got')
    lines.append('(mean run: its own wall time on a worker, and its CPU time: a wall time above '
                 'the CPU time means the worker waited for a core; busy = sum of run times / '
                 '(workers x compute); task overhead from tasks without runs, and as a share of '
                 'a task of this sweep)')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print a Markdown table (or JSON)."""
    parser = argparse.ArgumentParser(prog='python -m drill_twin.bench.sweep',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--points', type=int, default=100, help='points (one run each)')
    parser.add_argument('--duration', type=float, default=100.0, help='simulated s per run')
    parser.add_argument('--model', choices=['M1', 'M2'], default='M2')
    parser.add_argument('--engines', default='pool1,pool2,dask2',
                        help='comma-separated subset of pool1, pool2, dask2')
    parser.add_argument('--json', action='store_true', help='print JSON')
    args = parser.parse_args(argv)
    spec_raw = bench_spec(args.points, args.duration, args.model)
    makers = {'pool1': ('pool 1', lambda: PoolEngine(1)),
              'pool2': ('pool 2', lambda: PoolEngine(2)),
              'dask2': ('dask local 2', lambda: DaskEngine('local:2'))}
    load = os.getloadavg()
    rows = []
    with tempfile.TemporaryDirectory(prefix='sweep_bench_') as tmp:
        for key in args.engines.split(','):
            label, make = makers[key.strip()]
            print(f'bench: {label} ...', file=sys.stderr, flush=True)
            rows.append(bench_engine(label, make, spec_raw, Path(tmp)))
    if args.json:
        print(json.dumps(json_ready({'spec': spec_raw, 'load_average_before': load,
                                     'rows': rows}), indent=2))
    else:
        print(_format(rows, spec_raw, load))
    return 0


if __name__ == '__main__':
    sys.exit(main())

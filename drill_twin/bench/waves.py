"""Benchmark and convergence study of M2 by characteristics (`model.characteristics`).

* `step_cost`: wall time of 100 s of the paper scenario (M2, alpha = 1, the default grid), best of
  several runs (the machine is shared), as ns per wave step and as a speed factor.
* `convergence_study`: ensembles of perturbed runs (relative perturbations 0, 1e-6, 2e-6, ... of
  the initial bit and axial speeds, as `bench`) per numerical setting, the mean and its standard
  error (over the runs on the ensemble's main attractor: an occasional run sticks and slips on the
  fourth mode instead of the fifth; those are counted apart) of the dominant frequency, omega
  max, omega mean, stick fraction and severity over t > settle_time: the characteristics against
  the wave step dt = dx / c (the cell dx), the bit sub-steps and the bit integration order, and
  for comparison the element solver against N1.

Outputs are compared at about the same sampling period (1 ms: every round(1 ms / dt) wave steps),
since omega max and the stick fraction are read off the samples.

``python -m drill_twin.bench.waves [--runs 8] [--quick] [--json PATH]`` prints both.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from drill_twin.analysis.metrics import summarize_run
from drill_twin.model.schemes import characteristics as ch
from drill_twin.model.params import Params, load_params
from drill_twin.model.signals import COLUMNS

__all__ = ['STATISTICS', 'StepCost', 'step_cost', 'Setting', 'Row', 'wave_settings',
           'element_settings', 'ensemble', 'convergence_study', 'format_rows', 'main']

STATISTICS = ('dominant_frequency_hz', 'omega_max', 'omega_mean', 'stick_fraction', 'severity')
SAMPLE_PERIOD = 1e-3  # [s] output period aimed at in every setting
ATTRACTOR_BAND = 0.3  # [Hz] runs whose dominant frequency is this far from the median: elsewhere


@dataclass(frozen=True)
class StepCost:
    """Cost of the stepping of one run."""

    duration: float      # simulated [s]
    dt: float            # wave step [s]
    dx: float            # cell [m]
    n_sub: int
    order: int
    steps: int
    best_wall: float     # best wall time of the stepping over the repeats [s]
    walls: tuple         # all repeats [s]

    @property
    def ns_per_step(self) -> float:
        """Wall time per wave step [ns] (best repeat)."""
        return 1e9 * self.best_wall / self.steps

    @property
    def speed_factor(self) -> float:
        """Simulated s per wall s (best repeat)."""
        return self.duration / self.best_wall


def _out_every(grid: ch.WaveGrid) -> int:
    return max(1, int(round(SAMPLE_PERIOD / grid.dt)))


def step_cost(p: Params, grid: ch.WaveGrid | None = None, duration: float = 100.0,
              repeats: int = 5) -> StepCost:
    """Time the stepping of `duration` s of the paper scenario; the best of `repeats`.

    Outputs every ~1 ms; compiled and warmed up first.
    """
    grid = ch.build_grid(p) if grid is None else grid
    ch.WaveRun(p, grid).run(0.05)   # compile and warm up
    walls = []
    for _ in range(repeats):
        run = ch.WaveRun(p, grid)
        t0 = time.perf_counter()
        run.run(duration, _out_every(grid))
        walls.append(time.perf_counter() - t0)
    return StepCost(duration, grid.dt, grid.dx, grid.n_sub, grid.order,
                    int(round(duration / grid.dt)), min(walls), tuple(walls))


@dataclass(frozen=True)
class Setting:
    """One numerical setting of the study."""

    label: str
    solver: str                  # 'characteristics' | 'elements'
    params: Params
    grid: ch.WaveGrid | None     # characteristics only


@dataclass(frozen=True)
class Row:
    """Ensemble statistics of one setting."""

    label: str
    runs: int
    mean: dict
    std_error: dict
    wall_per_run: float          # [s]
    values: list                 # per run, per statistic (all runs)
    other_attractor: int = 0     # runs on another attractor (left out of mean and error)
    other_frequencies: list = ()  # their dominant frequencies [Hz]


def _elements(p: Params) -> Params:
    """`p` with the element solver for M2 (the torsion_scheme key, where it exists)."""
    return p.replace(torsion_scheme='elements') if 'torsion_scheme' in p.as_dict() else p


def wave_settings(p: Params, quick: bool = False) -> list[Setting]:
    """Return the characteristics settings of the study.

    dt = dx / c from 4 ms to 0.125 ms (BDF2, no sub-steps), sub-steps at 2 and 1 ms, and backward
    Euler at 1 and 0.125 ms.
    """
    dts = (2e-3, 1e-3, 2.5e-4) if quick else (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4)
    out = []
    for dt in dts:
        g = ch.build_grid(p, dt)
        out.append(Setting(f'characteristics, dx = {g.dx:.4g} m (dt = {g.dt * 1e3:.4g} ms)',
                           'characteristics', p, g))
    subs = ((2e-3, 4),) if quick else ((2e-3, 2), (2e-3, 4), (1e-3, 4))
    for dt, n_sub in subs:
        g = ch.build_grid(p, dt, n_sub)
        out.append(Setting(f'characteristics, dx = {g.dx:.4g} m, {n_sub} bit sub-steps',
                           'characteristics', p, g))
    for dt in ((1e-3,) if quick else (1e-3, 1.25e-4)):
        g = ch.build_grid(p, dt, order=1)
        out.append(Setting(f'characteristics, dx = {g.dx:.4g} m, backward Euler',
                           'characteristics', p, g))
    return out


def element_settings(p: Params, n1s: tuple[int, ...] = (64, 128, 256)) -> list[Setting]:
    """Return the element-solver settings at N1 (dt of the config, 0.2 ms)."""
    q = _elements(p)
    return [Setting(f'elements, N1 = {n1} (dt = {q.dt * 1e3:g} ms)', 'elements',
                    q.replace(N1=n1), None) for n1 in n1s]


def _statistics(t: np.ndarray, data: np.ndarray, p: Params) -> list[float]:
    m = summarize_run(t, {name: data[:, i] for i, name in enumerate(COLUMNS)}, p)
    return [float(getattr(m, s)) for s in STATISTICS]


def ensemble(setting: Setting, runs: int = 8, duration: float = 100.0) -> Row:
    """Run `runs` perturbed runs of `setting`; mean and standard error of the statistics."""
    values = []
    t0 = time.perf_counter()
    for i in range(runs):
        if setting.solver == 'characteristics':
            run = ch.WaveRun(setting.params, setting.grid, 'paper', perturbation=1e-6 * i)
            data = run.run(duration, _out_every(setting.grid))
            values.append(_statistics(data[:, 0], data, setting.params))
        else:
            from drill_twin.pipeline.batch import run_batch
            result = run_batch(setting.params, duration, 'paper', SAMPLE_PERIOD,
                               perturbation=1e-6 * i)
            traj = result.trajectory
            values.append(_statistics(traj.t, traj.data, setting.params))
    wall = (time.perf_counter() - t0) / runs
    v = np.array(values)
    # M2 at alpha = 1 has coexisting attractors: most runs stick and slip on the fifth mode
    # (6.1 Hz), an occasional one on the fourth (4.7 Hz). Statistics of the runs on the
    # ensemble's own (median) attractor; the others are counted apart.
    f = v[:, 0]
    keep = np.abs(f - np.median(f)) < ATTRACTOR_BAND
    kept = v[keep]
    mean = kept.mean(axis=0)
    se = (kept.std(axis=0, ddof=1) / math.sqrt(kept.shape[0]) if kept.shape[0] > 1
          else np.full(v.shape[1], math.nan))
    return Row(setting.label, int(keep.sum()), dict(zip(STATISTICS, mean.tolist())),
               dict(zip(STATISTICS, se.tolist())), wall, v.tolist(), runs - int(keep.sum()),
               sorted(f[~keep].tolist()))


def convergence_study(p: Params, runs: int = 8, duration: float = 100.0, quick: bool = False,
                      progress=print) -> list[Row]:
    """`ensemble` over `wave_settings` and `element_settings`."""
    rows = []
    for s in wave_settings(p, quick) + element_settings(p, (64, 128) if quick else (64, 128, 256)):
        rows.append(ensemble(s, runs, duration))
        if progress is not None:
            progress(format_rows([rows[-1]], header=False), flush=True)
    return rows


def format_rows(rows: list[Row], header: bool = True, reference: Row | None = None) -> str:
    """Markdown table: mean (standard error) per statistic, and the difference from `reference`."""
    lines = []
    if header:
        lines.append('| setting | runs (+ other attractor) | ' + ' | '.join(STATISTICS)
                     + ' | s/run |')
        lines.append('|' + '---|' * (len(STATISTICS) + 3))
    for r in rows:
        cells = []
        for s in STATISTICS:
            cell = f'{r.mean[s]:.4f} ({r.std_error[s]:.2g})'
            if reference is not None and reference is not r:
                cell += f' {100 * (r.mean[s] / reference.mean[s] - 1):+.2f} %'
            cells.append(cell)
        other = (f' (+{r.other_attractor} at ' + ', '.join(f'{f:.2f}' for f in r.other_frequencies)
                 + ' Hz)') if r.other_attractor else ''
        lines.append(f'| {r.label} | {r.runs}{other} | ' + ' | '.join(cells)
                     + f' | {r.wall_per_run:.2f} |')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """Print the step cost and the convergence study (python -m drill_twin.bench.waves)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=8)
    ap.add_argument('--duration', type=float, default=100.0)
    ap.add_argument('--quick', action='store_true', help='fewer settings')
    ap.add_argument('--cost-only', action='store_true')
    ap.add_argument('--json', help='write the figures to this file')
    args = ap.parse_args(argv)
    p = _waves(load_params())
    cost = step_cost(p, duration=args.duration)
    print(f'M2 alpha = {p.alpha:g} by characteristics, default grid dx = {cost.dx:.4g} m, '
          f'dt = {cost.dt * 1e3:.4f} ms, {cost.n_sub} bit sub-step(s), order {cost.order}: '
          f'{cost.steps} steps of {args.duration:g} s in {1e3 * cost.best_wall:.1f} ms '
          f'(best of {len(cost.walls)}: ' + ', '.join(f'{1e3 * w:.1f}' for w in cost.walls)
          + f' ms): {cost.ns_per_step:.0f} ns per step, {cost.speed_factor:.0f}x real time',
          flush=True)
    report = {'step_cost': {**asdict(cost), 'ns_per_step': cost.ns_per_step,
                            'speed_factor': cost.speed_factor}}
    if not args.cost_only:
        rows = convergence_study(p, args.runs, args.duration, args.quick)
        finest = min((r for r in rows if r.label.startswith('characteristics, dx')
                      and 'sub-steps' not in r.label and 'Euler' not in r.label),
                     key=lambda r: float(r.label.split('dx = ')[1].split(' m')[0]))
        print(f'\nagainst the finest characteristics run ({finest.label}):')
        print(format_rows(rows, reference=finest))
        report['rows'] = [asdict(r) for r in rows]
        report['finest'] = finest.label
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump(report, fh, indent=1)
    return 0


def _waves(p: Params) -> Params:
    """`p` with the characteristics solver for M2 (where the torsion_scheme key exists)."""
    return (p.replace(torsion_scheme='characteristics') if 'torsion_scheme' in p.as_dict()
            else p)


if __name__ == '__main__':
    raise SystemExit(main())

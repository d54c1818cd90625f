"""The core's benchmark: simulated seconds per wall second, and the statistics against a finer step.

A stick-slip run is chaotic in detail (NOTES.md), so the statistics are compared as means over
`runs` slightly perturbed runs (relative perturbations of 0, 1e-6, 2e-6 ... of the initial bit and
axial speeds) at the configured step and at a step `refine` times smaller (M1 and M2 by elements:
`dt`; M2 by characteristics: `wave_dt`, i.e. the cell dx = c dt). The speed is that of the first
run at the configured step, on one core (the kernel is single-threaded). `bench_all` benchmarks
M1, M2 by characteristics (the default) and M2 by elements side by side.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import asdict, dataclass
from typing import Callable, Optional

import numpy as np

from drill_twin.pipeline.batch import run_batch
from drill_twin.errors import ConfigError
from drill_twin.model.params import Params
from drill_twin.model.schemes import scheme_class
from drill_twin.model.simulator import Simulator
from drill_twin.model.top_drive import control_period

__all__ = ['STATISTICS', 'ModelBench', 'bench_model', 'bench_all', 'interpreted_speed',
           'format_bench', 'as_dict', 'ConvergenceRow', 'convergence', 'format_convergence',
           'model_label']

STATISTICS = ('dominant_frequency_hz', 'omega_max', 'omega_mean', 'stick_fraction', 'severity')


@dataclass(frozen=True)
class ModelBench:
    """Benchmark figures of one model."""

    model: str
    duration: float              # simulated time per run [s]
    dt: float                    # physics step [s]
    speed_factor: float          # simulated s per wall s at dt [-]
    step_cost_us: float          # wall time per physics step [us]
    fine_speed_factor: float     # same at dt / refine [-]
    runs: int
    mean: dict[str, float]       # statistic -> mean over the runs at dt
    spread: dict[str, float]     # statistic -> standard deviation over the runs at dt
    fine_mean: dict[str, float]  # statistic -> mean at dt / refine
    fine_spread: dict[str, float]
    rel_diff: dict[str, float]   # statistic -> (mean - fine_mean) / fine_mean
    z_score: dict[str, float]    # statistic -> (mean - fine_mean) / its standard error


def model_label(p: Params) -> str:
    """'M1', 'M2 characteristics' or 'M2 elements'."""
    return p.model if p.model == 'M1' else f'M2 {scheme_class(p).name}'


def _refined(p: Params, refine: int) -> Params:
    """`p` with its step `refine` times smaller (the scheme's `step_key`: wave_dt or dt)."""
    key = scheme_class(p).step_key
    return p.replace(**{key: getattr(p, key) / refine})


class _Tally:
    """Count finished runs for a ``progress(done, total)`` callback (None: count silently)."""

    def __init__(self, total: int, progress: Optional[Callable[[float, float], None]]) -> None:
        self.done, self.total, self.progress = 0, total, progress

    def __call__(self) -> None:
        self.done += 1
        if self.progress is not None:
            self.progress(self.done, self.total)


def _ensemble(p: Params, duration: float, runs: int, tick: Callable[[], None] = lambda: None
              ) -> tuple:
    # samples on grid times (every round(1 ms / dt) wave steps; elements: 1 ms): omega max and
    # the stick fraction are read off the samples, and samples interpolated between grid states
    # 1 ms apart would cut the stick fraction by ~3 % at the default grid (waves_bench does so too)
    sample = control_period(p, 1e-3, low=0.0)
    results = []
    for i in range(runs):
        results.append(run_batch(p, duration, 'paper', sample_period=sample,
                                 perturbation=1e-6 * i))
        tick()
    stats = np.array([[getattr(r.metrics, s) for s in STATISTICS] for r in results])
    return results[0], stats


def bench_model(p: Params, duration: float = 100.0, runs: int = 3, refine: int = 4,
                progress: Optional[Callable[[float, float], None]] = None,
                tick: Optional[Callable[[], None]] = None) -> ModelBench:
    """Benchmark `p.model` in the paper scenario (compiles the kernel first, untimed).

    `progress(done, total)` is called after each of the 2 `runs` runs (`tick()` instead, when
    a caller counts runs over several benches).
    """
    if runs < 2:
        raise ConfigError('runs', runs, 'an integer >= 2 (the spread needs two runs)')
    tick = tick or _Tally(2 * runs, progress)
    Simulator(p).run(0.01)  # compile and warm up
    first, stats = _ensemble(p, duration, runs, tick)
    fine_p = _refined(p, refine)
    fine_first, fine_stats = _ensemble(fine_p, duration, runs, tick)
    mean, fine_mean = stats.mean(axis=0), fine_stats.mean(axis=0)
    spread, fine_spread = stats.std(axis=0, ddof=1), fine_stats.std(axis=0, ddof=1)
    std_error = np.sqrt((spread ** 2 + fine_spread ** 2) / runs)
    # a deterministic run (M1's limit cycle: every perturbed run the same) has a spread of
    # round-off only, and no z: NaN, printed n/a
    resolved = std_error > 1e-9 * np.maximum(np.abs(mean), np.abs(fine_mean))
    with np.errstate(divide='ignore', invalid='ignore'):
        z = np.where(resolved, (mean - fine_mean) / std_error, np.nan)
    step = Simulator(p).max_step
    steps = duration / step
    return ModelBench(
        model=model_label(p), duration=duration, dt=step, speed_factor=first.speed_factor,
        step_cost_us=1e6 * first.wall_time / steps, fine_speed_factor=fine_first.speed_factor,
        runs=runs, mean=dict(zip(STATISTICS, mean.tolist())),
        spread=dict(zip(STATISTICS, spread.tolist())),
        fine_mean=dict(zip(STATISTICS, fine_mean.tolist())),
        fine_spread=dict(zip(STATISTICS, fine_spread.tolist())),
        rel_diff=dict(zip(STATISTICS, ((mean - fine_mean) / np.abs(fine_mean)).tolist())),
        z_score=dict(zip(STATISTICS, z.tolist())))


def bench_all(p: Params, duration: float = 100.0, runs: int = 3, refine: int = 4,
              progress: Optional[Callable[[float, float], None]] = None) -> list[ModelBench]:
    """Run `bench_model` for M1, M2 by characteristics and M2 by elements (the rest of `p`).

    `progress(done, total)` after each of their 6 `runs` runs.
    """
    if runs < 2:
        raise ConfigError('runs', runs, 'an integer >= 2 (the spread needs two runs)')
    tick = _Tally(6 * runs, progress)
    return [bench_model(q, duration, runs, refine, tick=tick)
            for q in (p.replace(model='M1'),
                      p.replace(model='M2', torsion_scheme='characteristics'),
                      p.replace(model='M2', torsion_scheme='elements'))]


@dataclass(frozen=True)
class ConvergenceRow:
    """Statistics of one numerical setting (means over perturbed runs)."""

    setting: str
    mean: dict[str, float]
    spread: dict[str, float]


def convergence(p: Params, duration: float = 100.0, runs: int = 3,
                dts: tuple[float, ...] = (4e-4, 2e-4, 1e-4, 5e-5),
                n2s: tuple[int, ...] = (32, 64, 128, 256),
                wave_dts: tuple[float, ...] = (2e-3, 1e-3, 5e-4, 2.5e-4),
                progress: Optional[Callable[[float, float], None]] = None
                ) -> list[ConvergenceRow]:
    """Statistics of the paper scenario against the step, N2 and the cutting scheme.

    The step is dt (`dts`) for M1 and M2 by elements, wave_dt (`wave_dts`) for M2 by
    characteristics (`drill_twin.bench.waves` has the fuller study, with standard errors).
    `progress(done, total)` is called after each run.
    """
    if runs < 2:
        raise ConfigError('runs', runs, 'an integer >= 2 (the spread needs two runs)')
    scheme = scheme_class(p)
    key = scheme.step_key
    settings = [(f'{key} = {dt:g} s', p.replace(**{key: dt}))
                for dt in (wave_dts if scheme.fixed_step else dts)]
    settings += [(f'N2 = {n2}', p.replace(N2=n2)) for n2 in n2s]
    settings += [(f'N2 = {n2}, upwind', p.replace(N2=n2, cutting_scheme='upwind'))
                 for n2 in (64, 256)]
    rows, tick = [], _Tally(len(settings) * runs, progress)
    for label, q in settings:
        _, stats = _ensemble(q, duration, runs, tick)
        rows.append(ConvergenceRow(label, dict(zip(STATISTICS, stats.mean(axis=0).tolist())),
                                   dict(zip(STATISTICS, stats.std(axis=0, ddof=1).tolist()))))
    return rows


def format_convergence(model: str, rows: list[ConvergenceRow]) -> str:
    """Format `convergence` rows as a Markdown table: mean (spread) per statistic."""
    head = '| ' + model + ' | ' + ' | '.join(STATISTICS) + ' |'
    lines = [head, '|' + '---|' * (len(STATISTICS) + 1)]
    for r in rows:
        cells = [f'{r.mean[s]:.4g} ({r.spread[s]:.2g})' for s in STATISTICS]
        lines.append(f'| {r.setting} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def interpreted_speed(model: str, duration: float = 0.2) -> float:
    """Measure simulated s per wall s of the same kernel uncompiled (NUMBA_DISABLE_JIT=1)."""
    code = ('from drill_twin.model.params import load_params;'
            'from drill_twin.pipeline.batch import run_batch;'
            f'r = run_batch(load_params(overrides={{"model": "{model}"}}), {duration});'
            'print(r.speed_factor)')
    env = {**os.environ, 'NUMBA_DISABLE_JIT': '1'}
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         check=True)
    return float(out.stdout.split()[-1])


def format_bench(benches: list[ModelBench], interpreted: dict[str, float] | None = None) -> str:
    """Format `bench_model` results as a readable report."""
    lines = []
    for b in benches:
        lines.append(f'{b.model}: {b.speed_factor:.0f}x real time at dt = {b.dt:.4g} s '
                     f'({1e3 * b.step_cost_us:.0f} ns per step; {b.fine_speed_factor:.0f}x at '
                     'dt/4)'
                     + (f'; interpreted without numba: {interpreted[b.model]:.2f}x'
                        if interpreted and b.model in interpreted else ''))
        lines.append(f'  {"statistic (t > settle)":<24}{"mean at dt":>12}{"spread":>9}'
                     f'{"mean at dt/4":>14}{"spread":>9}{"difference":>12}{"z":>7}')
        for s in STATISTICS:
            lines.append(f'  {s:<24}{b.mean[s]:>12.4f}{b.spread[s]:>9.4f}{b.fine_mean[s]:>14.4f}'
                         f'{b.fine_spread[s]:>9.4f}{100 * b.rel_diff[s]:>11.2f}%'
                         + (f'{b.z_score[s]:>7.1f}' if math.isfinite(b.z_score[s])
                            else f'{"n/a":>7}'))
        lines.append(f'  ({b.runs} perturbed runs of {b.duration:g} s per step size; spread = '
                     'standard deviation between runs; z = difference / its standard error)')
    return '\n'.join(lines)


def as_dict(b: ModelBench) -> dict:
    """Return the figures as a JSON-ready dict."""
    return asdict(b)

"""The core's benchmark: simulated seconds per wall second, and the statistics against a finer step.

A stick-slip run is chaotic in detail (NOTES.md), so the statistics are compared as means over
`runs` slightly perturbed runs (relative perturbations of 0, 1e-6, 2e-6 ... of the initial bit and
axial speeds) at the configured step and at a step `refine` times smaller. The speed is that of the
first run at the configured step, on one core (the kernel is single-threaded).
"""
from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import asdict, dataclass

import numpy as np

from drill_twin.batch import run_batch
from drill_twin.model.params import Params
from drill_twin.model.simulator import Simulator

__all__ = ['STATISTICS', 'ModelBench', 'bench_model', 'interpreted_speed', 'format_bench',
           'as_dict']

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
    rel_diff: dict[str, float]   # statistic -> (mean - fine_mean) / fine_mean


def _ensemble(p: Params, duration: float, runs: int):
    results = [run_batch(p, duration, 'paper', perturbation=1e-6 * i) for i in range(runs)]
    stats = np.array([[getattr(r.metrics, s) for s in STATISTICS] for r in results])
    return results[0], stats


def bench_model(p: Params, duration: float = 100.0, runs: int = 3, refine: int = 4) -> ModelBench:
    """Benchmark `p.model` in the paper scenario (compiles the kernel first, untimed)."""
    run_batch(p, 0.01)  # compile and warm up
    first, stats = _ensemble(p, duration, runs)
    fine_p = p.replace(dt=p.dt / refine)
    fine_first, fine_stats = _ensemble(fine_p, duration, runs)
    mean, fine_mean = stats.mean(axis=0), fine_stats.mean(axis=0)
    steps = duration / Simulator(p).max_step
    return ModelBench(
        model=p.model, duration=duration, dt=p.dt, speed_factor=first.speed_factor,
        step_cost_us=1e6 * first.wall_time / steps, fine_speed_factor=fine_first.speed_factor,
        runs=runs, mean=dict(zip(STATISTICS, mean.tolist())),
        spread=dict(zip(STATISTICS, stats.std(axis=0).tolist())),
        fine_mean=dict(zip(STATISTICS, fine_mean.tolist())),
        rel_diff=dict(zip(STATISTICS, ((mean - fine_mean) / np.abs(fine_mean)).tolist())))


def interpreted_speed(model: str, duration: float = 0.2) -> float:
    """Simulated s per wall s of the same kernel, uncompiled (NUMBA_DISABLE_JIT=1)."""
    code = ('from drill_twin.model.params import load_params;'
            'from drill_twin.batch import run_batch;'
            f'r = run_batch(load_params(overrides={{"model": "{model}"}}), {duration});'
            'print(r.speed_factor)')
    env = {**os.environ, 'NUMBA_DISABLE_JIT': '1'}
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True, text=True,
                         check=True)
    return float(out.stdout.split()[-1])


def format_bench(benches: list[ModelBench], interpreted: dict[str, float] | None = None) -> str:
    """A readable report of `bench_model` results."""
    lines = []
    for b in benches:
        lines.append(f'{b.model}: {b.speed_factor:.0f}x real time at dt = {b.dt:g} s '
                     f'({b.step_cost_us:.2f} us per step; {b.fine_speed_factor:.0f}x at dt/4)'
                     + (f'; interpreted without numba: {interpreted[b.model]:.2f}x'
                        if interpreted and b.model in interpreted else ''))
        lines.append(f'  {"statistic (t > settle)":<24}{"mean at dt":>14}{"spread":>10}'
                     f'{"mean at dt/4":>14}{"difference":>12}')
        for s in STATISTICS:
            lines.append(f'  {s:<24}{b.mean[s]:>14.4f}{b.spread[s]:>10.4f}{b.fine_mean[s]:>14.4f}'
                         f'{100 * b.rel_diff[s]:>11.2f}%')
        lines.append(f'  ({b.runs} perturbed runs of {b.duration:g} s each; spread = standard '
                     'deviation between runs)')
    return '\n'.join(lines)


def as_dict(b: ModelBench) -> dict:
    """JSON-ready figures."""
    return asdict(b)

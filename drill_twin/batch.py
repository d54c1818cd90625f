"""Batch runs of the core: simulate a scenario, summarise it, write its time series and plot.

Used by the CLI (`drill-twin simulate`, `bench`) and the tests; no ROS here.
"""
from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from drill_twin.analysis.metrics import RunMetrics, summarize_run
from drill_twin.model.params import Params
from drill_twin.model.signals import csv_header
from drill_twin.model.simulator import Simulator, Trajectory

__all__ = ['BatchResult', 'run_batch', 'metrics_of', 'write_outputs', 'describe', 'json_ready']


@dataclass(frozen=True)
class BatchResult:
    """A finished batch run: its trajectory, metrics and cost."""

    trajectory: Trajectory
    metrics: RunMetrics
    wall_time: float  # [s] spent stepping

    @property
    def speed_factor(self) -> float:
        """Simulated seconds per wall-clock second [-]."""
        return float(self.trajectory.t[-1] / self.wall_time) if self.wall_time > 0 else math.inf


def metrics_of(traj: Trajectory) -> RunMetrics:
    """Compute the run metrics of a trajectory over t > settle_time (or its second half)."""
    return summarize_run(traj.t, traj.signals(), traj.params)


def run_batch(params: Params, duration: float, start: str = 'paper', sample_period: float = 1e-3,
              perturbation: float = 0.0,
              progress: Callable[[float, float], None] | None = None) -> BatchResult:
    """Simulate `duration` [s] of `params` from `start`, sampled every `sample_period` [s]."""
    sim = Simulator(params, start=start, perturbation=perturbation)
    t0 = time.perf_counter()
    traj = sim.run(duration, sample_period, progress)
    wall = time.perf_counter() - t0
    return BatchResult(trajectory=traj, metrics=metrics_of(traj), wall_time=wall)


def json_ready(obj):
    """`obj` with NaN and infinities as None (JSON has no NaN), tuples as lists."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {key: json_ready(value) for key, value in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(value) for value in obj]
    return obj


def describe(p: Params) -> str:
    """Name the model of `p` in a short title, e.g. 'M2 (alpha = 1.00, characteristics)'."""
    if p.model == 'M2' and p.torsion_scheme == 'elements':
        return f'M2 (alpha = {p.alpha:.2f}, elements, N1 = {p.N1})'
    if p.model == 'M2':
        return f'M2 (alpha = {p.alpha:.2f}, characteristics)'
    return f'M1 (C = {p.derived.C:.2f} N m/rad, {p.M1_stiffness})'


def write_outputs(result: BatchResult, out_dir: str | Path, stem: str,
                  parallel: bool = False) -> dict[str, Path]:
    """Write a run's time series, metrics and plot into `out_dir`.

    Files: `<stem>.csv` (every output, SI units in the header), `<stem>.json` (metrics and
    parameters) and `<stem>.png` (bit speed against the nominal speed). Each file appears whole
    or not at all (written beside, then renamed). With `parallel` (the CLI; POSIX only) a forked
    child writes the CSV while this process draws the plot: the two cost about the same.

    Raises
    ------
    OSError
        A file could not be written (then none of the three is left half-written).
    """
    from drill_twin.analysis.plots import plot_omega

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    traj, p = result.trajectory, result.trajectory.params
    paths = {'csv': out / f'{stem}.csv', 'json': out / f'{stem}.json', 'png': out / f'{stem}.png'}
    child = _fork_csv(traj.data, paths['csv']) if parallel else None
    if child is None:
        _write_csv(traj.data, paths['csv'])
    report = {'metrics': result.metrics.as_dict(), 'params': p.as_dict(), 'start': traj.start}
    _atomic(paths['json'], lambda tmp: tmp.write_text(json.dumps(json_ready(report), indent=2)))
    _atomic(paths['png'], lambda tmp: plot_omega(
        traj.t, traj['omega'], tmp, omega_nominal=p.Omega0,
        title=f'Bit speed, {describe(p)}, start: {traj.start}'))
    if child is not None:
        _, status = os.waitpid(child, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            raise OSError(f'{paths["csv"]}: could not be written (see the line above)')
    return paths


def _atomic(path: Path, write: Callable[[Path], object]) -> None:
    """Write `path` through a temporary file beside it, renamed into place when complete."""
    tmp = path.with_name(f'.{path.stem}.tmp{path.suffix}')
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _write_csv(data: np.ndarray, path: Path) -> None:
    _atomic(path, lambda tmp: np.savetxt(tmp, data, delimiter=',', header=csv_header(),
                                         comments='', fmt='%.10g'))


def _fork_csv(data: np.ndarray, path: Path) -> int | None:
    """Write the CSV in a forked child; return its pid (None where fork is not available)."""
    if not hasattr(os, 'fork'):
        return None
    pid = os.fork()
    if pid:
        return pid
    code = 0
    try:   # the child: write, then leave at once (no atexit, no buffers of the parent)
        _write_csv(data, path)
    except BaseException as exc:  # noqa: BLE001 (reported on stderr; the parent raises)
        print(f'{path}: {exc}', file=sys.stderr, flush=True)
        code = 1
    os._exit(code)

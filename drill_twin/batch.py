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
    profiles: list | None = None   # [(t, x, omega, tau)] along the string, with a profile rate

    @property
    def speed_factor(self) -> float:
        """Simulated seconds per wall-clock second [-]."""
        return float(self.trajectory.t[-1] / self.wall_time) if self.wall_time > 0 else math.inf


def metrics_of(traj: Trajectory) -> RunMetrics:
    """Compute the run metrics of a trajectory over t > settle_time (or its second half)."""
    return summarize_run(traj.t, traj.signals(), traj.params)


def run_batch(params: Params, duration: float, start: str = 'paper', sample_period: float = 1e-3,
              perturbation: float = 0.0,
              progress: Callable[[float, float], None] | None = None,
              profile_rate: float = 0.0) -> BatchResult:
    """Simulate `duration` [s] of `params` from `start`, sampled every `sample_period` [s].

    With `profile_rate` [Hz of simulated time] > 0 the state along the string is sampled too
    (`BatchResult.profiles`, for `recording.write_trajectory_bag`); the samples are the same.
    """
    sim = Simulator(params, start=start, perturbation=perturbation)
    t0 = time.perf_counter()
    profiles = None
    if profile_rate > 0:
        from drill_twin.recording import run_profiled
        traj, profiles = run_profiled(sim, duration, sample_period, profile_rate, progress)
    else:
        traj = sim.run(duration, sample_period, progress)
    wall = time.perf_counter() - t0
    return BatchResult(trajectory=traj, metrics=metrics_of(traj), wall_time=wall,
                       profiles=profiles)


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
    child draws the plot while this process writes the CSV: the two cost about the same.

    Raises
    ------
    OSError
        A file could not be written (then none of the three is left half-written).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    traj, p = result.trajectory, result.trajectory.params
    paths = {'csv': out / f'{stem}.csv', 'json': out / f'{stem}.json', 'png': out / f'{stem}.png'}

    def plot() -> None:
        from drill_twin.analysis.plots import plot_omega
        t, omega = _envelope(traj.t, traj['omega'])
        _atomic(paths['png'], lambda tmp: plot_omega(
            t, omega, tmp, omega_nominal=p.Omega0,
            title=f'Bit speed, {describe(p)}, start: {traj.start}'))

    child = _in_child(plot, paths['png']) if parallel else None
    _atomic(paths['csv'], lambda tmp: np.savetxt(tmp, traj.data, delimiter=',',
                                                 header=csv_header(), comments='', fmt='%.10g'))
    report = {'metrics': result.metrics.as_dict(), 'params': p.as_dict(), 'start': traj.start}
    _atomic(paths['json'], lambda tmp: tmp.write_text(json.dumps(json_ready(report), indent=2)))
    if child is None:
        plot()
    else:
        _, status = os.waitpid(child, 0)
        if os.waitstatus_to_exitcode(status) != 0:
            raise OSError(f'{paths["png"]}: could not be written (see the line above)')
    return paths


def _envelope(t: np.ndarray, x: np.ndarray, bins: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """Thin a long series for drawing, keeping every extreme a pixel column shows.

    The first, min, max and last sample of each of `bins` equal slices, in time order.
    """
    n = x.size
    per = n // bins
    if per < 8:
        return t, x
    m = bins * per
    xs = x[:m].reshape(bins, per)
    base = np.arange(bins)[:, None] * per
    picks = np.concatenate((base, base + per - 1, base + xs.argmin(axis=1)[:, None],
                            base + xs.argmax(axis=1)[:, None]), axis=1)
    keep = np.unique(np.concatenate((picks.ravel(), np.arange(m, n))))
    return t[keep], x[keep]


def _atomic(path: Path, write: Callable[[Path], object]) -> None:
    """Write `path` through a temporary file beside it, renamed into place when complete."""
    tmp = path.with_name(f'.{path.stem}.tmp{path.suffix}')
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _in_child(work: Callable[[], None], path: Path) -> int | None:
    """Run `work` in a forked child; return its pid (None where fork is not available)."""
    if not hasattr(os, 'fork'):
        return None
    pid = os.fork()
    if pid:
        return pid
    code = 0
    try:   # the child: work, then leave at once (no atexit, no buffers of the parent)
        work()
    except BaseException as exc:  # noqa: BLE001 (reported on stderr; the parent raises)
        print(f'{path}: {exc}', file=sys.stderr, flush=True)
        code = 1
    os._exit(code)

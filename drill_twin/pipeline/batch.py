"""Batch runs of the core: simulate a scenario, summarise it, write its time series and plot.

Used by the CLI (`drill-twin simulate`, `bench`) and the tests; no ROS here. Importing this module
does not import numba (the simulator is imported by `run_batch`), so the CLI can start the plot's
child process (`PlotWorker`) before the compiled kernels load.
"""
from __future__ import annotations

import json
import math
import mmap
import os
import pickle
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from drill_twin.analysis.metrics import RunMetrics, summarize_run
from drill_twin.model.params import Params
from drill_twin.model.schemes import scheme_class
from drill_twin.model.signals import csv_header

if TYPE_CHECKING:
    from drill_twin.model.simulator import Trajectory

__all__ = ['BatchResult', 'run_batch', 'metrics_of', 'write_outputs', 'write_csv', 'describe',
           'json_ready', 'PlotWorker']

_CSV_FORMAT = '%.10g'    # the CSV's number format (10 significant digits, as np.savetxt wrote)
_CSV_CHUNK = 4096        # rows per formatting call
#: with `write_csv(split=True)`: the rows this process formats (the child the rest; the plot's
#: child runs beside them on a 2-core machine)
_CSV_PARENT_SHARE = 0.7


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
    from drill_twin.model.simulator import Simulator

    sim = Simulator(params, start=start, perturbation=perturbation)
    t0 = time.perf_counter()
    profiles = None
    if profile_rate > 0:
        from drill_twin.pipeline.recording import run_profiled
        traj, profiles = run_profiled(sim, duration, sample_period, profile_rate, progress)
    else:
        traj = sim.run(duration, sample_period, progress)
    wall = time.perf_counter() - t0
    return BatchResult(trajectory=traj, metrics=metrics_of(traj), wall_time=wall,
                       profiles=profiles)


def json_ready(obj: Any) -> Any:
    """`obj` with NaN and infinities as None (JSON has no NaN), numpy scalars as Python ones."""
    if hasattr(obj, 'item') and not isinstance(obj, (list, tuple, dict)):
        try:
            obj = obj.item()
        except (TypeError, ValueError):
            pass
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(key): json_ready(value) for key, value in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(value) for value in obj]
    if obj is not None and not isinstance(obj, (str, int, float, bool)):
        return None if str(obj) in ('<NA>', 'nan') else str(obj)
    return obj


def describe(p: Params) -> str:
    """Name the model of `p` in a short title, e.g. 'M2 (alpha = 1.00, characteristics)'."""
    if p.model == 'M2':
        return f'M2 (alpha = {p.alpha:.2f}, {scheme_class(p).describe(p)})'
    return f'M1 (C = {p.derived.C:.2f} N m/rad, {p.M1_stiffness})'


def write_outputs(result: BatchResult, out_dir: str | Path, stem: str,
                  parallel: bool = False, plotter: PlotWorker | None = None) -> dict[str, Path]:
    """Write a run's time series, metrics and plot into `out_dir`.

    Files: `<stem>.csv` (every output, SI units in the header, numbers as '%.10g'),
    `<stem>.json` (metrics and parameters) and `<stem>.png` (bit speed against the nominal
    speed). Each file appears whole or not at all (written beside, then renamed). With a
    `plotter` (`PlotWorker.start`, the CLI's: started before the run, its matplotlib imported
    already) or with `parallel` (a worker started here; POSIX only) a forked child draws the plot
    while this process writes the CSV; the caller closes a `plotter` it passed.

    Raises
    ------
    OSError
        A file could not be written (then none of the three is left half-written).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    traj, p = result.trajectory, result.trajectory.params
    paths = {'csv': out / f'{stem}.csv', 'json': out / f'{stem}.json', 'png': out / f'{stem}.png'}
    title = f'Bit speed, {describe(p)}, start: {traj.start}'
    t, omega = _envelope(traj.t, traj['omega'])
    worker = plotter if plotter is not None else PlotWorker.start() if parallel else None
    try:
        drawing = worker is not None and worker.draw(t, omega, paths['png'], p.Omega0, title)
        _atomic(paths['csv'], lambda tmp: write_csv(tmp, traj.data, split=worker is not None))
        report = {'metrics': result.metrics.as_dict(), 'params': p.as_dict(),
                  'start': traj.start}
        _atomic(paths['json'],
                lambda tmp: tmp.write_text(json.dumps(json_ready(report), indent=2)))
        if not drawing:
            _draw(t, omega, paths['png'], p.Omega0, title)
        elif worker.wait() != 0:
            raise OSError(worker.error() or f'{paths["png"]}: could not be written')
        if p.well is not None:   # a real well: surface torque and bit speed [rpm] (docs/well.md)
            from drill_twin.analysis.well_plot import plot_well
            paths['well_png'] = out / f'{stem}_well.png'
            _atomic(paths['well_png'], lambda tmp: plot_well(
                traj.t, traj['surface_torque'], traj['omega'], traj['theta_dot'], tmp,
                f'{describe(p)}'))
    finally:
        if worker is not None and worker is not plotter:
            worker.close()
    return paths


def write_csv(path: str | Path, data: np.ndarray, split: bool = False) -> None:
    """Write the output rows `data` with the `signals` header: each number as '%.10g'.

    The bytes of np.savetxt(path, data, delimiter=',', header=csv_header(), comments='',
    fmt='%.10g') (the same formatting of each number), a block of rows per formatting call
    instead of a call per row, constant columns formatted once (0.22 against 0.35 s for the
    100 000 rows of 13 columns of a 100 s run). With `split` (POSIX) a forked child formats the
    last 30 % of the rows into a file beside `path` while this process formats the others; its
    part is then appended (OSError if the child failed).
    """
    path = Path(path)
    rows = data.shape[0]
    split = split and hasattr(os, 'fork') and rows >= 2 * _CSV_CHUNK
    half = int(rows * _CSV_PARENT_SHARE) if split else rows
    tail = path.with_name(f'{path.name}.tail')
    child = None
    if half < rows:
        parent = os.getpid()
        child = os.fork()
        if child == 0:   # the child: the last rows, then leave at once
            def write_tail() -> None:
                with open(tail, 'w', encoding='utf-8') as fh:
                    _format_rows(fh, data[half:])
            _exit_child(write_tail, lambda: str(path), parent, report=lambda text: None)
    try:
        with open(path, 'w', encoding='utf-8') as fh:
            fh.write(csv_header() + '\n')
            _format_rows(fh, data[:half])
            if child is not None:
                _, status = os.waitpid(child, 0)
                child = None
                if os.waitstatus_to_exitcode(status) != 0:   # its write failed (ENOSPC ...)
                    fh.flush()
                    os.fsync(fh.fileno())   # raises the same error here, if it is the disk
                    raise OSError(f'{path}: its last rows could not be written')
                fh.flush()
                with open(tail, 'rb') as part:
                    shutil.copyfileobj(part, fh.buffer, 1 << 20)
    finally:
        if child is not None:
            os.waitpid(child, 0)
        tail.unlink(missing_ok=True)


def _format_rows(fh, data: np.ndarray) -> None:
    """Write the rows of `data` to the text file `fh`, '%.10g' comma-separated, one a line.

    A column that holds one value bit for bit (e.g. W0, the ideal drive's speed) is formatted
    once and written into the row format as text.
    """
    data = np.ascontiguousarray(data, dtype=np.float64)
    rows, cols = data.shape
    if rows == 0:
        return
    bits = data.view(np.int64)
    constant = (bits == bits[0]).all(axis=0)
    row = ','.join(_CSV_FORMAT if not constant[j] else
                   (_CSV_FORMAT % data[0, j]).replace('%', '%%') for j in range(cols)) + '\n'
    varying = int(cols - constant.sum())
    values = np.ascontiguousarray(data[:, ~constant]).ravel().tolist()
    block = row * _CSV_CHUNK
    for start in range(0, rows, _CSV_CHUNK):
        n = min(_CSV_CHUNK, rows - start)
        fh.write((block if n == _CSV_CHUNK else row * n)
                 % tuple(values[start * varying:(start + n) * varying]))


def _draw(t: np.ndarray, omega: np.ndarray, path: Path, omega_nominal: float,
          title: str) -> None:
    """Draw the bit-speed plot into `path` (atomically)."""
    from drill_twin.analysis.plots import plot_omega
    _atomic(path, lambda tmp: plot_omega(t, omega, tmp, omega_nominal=omega_nominal,
                                         title=title))


class PlotWorker:
    """A forked child that imports matplotlib at once and draws a run's plot when handed it.

    `start` forks it (None where fork is not available); the CLI starts it before the run, so
    the plot's imports (0.25 s) overlap the loading of the compiled kernels. `draw` hands over the
    points (through memory shared before the fork) and returns at once; `wait` returns the
    child's exit code; `close` ends a child that got nothing to draw (it exits without writing)
    and collects it.
    """

    _BYTES = 1 << 20   # shared buffer for the points: the envelope has at most 16 000 (256 kB)

    def __init__(self, pid: int, fd: int, buffer: mmap.mmap) -> None:
        self._pid, self._fd, self._buffer = pid, fd, buffer
        self._status: int | None = None

    @classmethod
    def start(cls) -> PlotWorker | None:
        """Fork the worker now; None where fork is not available."""
        if not hasattr(os, 'fork'):
            return None
        buffer = mmap.mmap(-1, cls._BYTES)   # anonymous and shared: the child sees what we write
        read_fd, write_fd = os.pipe()
        parent = os.getpid()
        pid = os.fork()
        if pid == 0:
            os.close(write_fd)
            _plot_child(read_fd, buffer, parent)   # does not return
        os.close(read_fd)
        return cls(pid, write_fd, buffer)

    def draw(self, t: np.ndarray, omega: np.ndarray, path: Path, omega_nominal: float,
             title: str) -> bool:
        """Hand the plot to the child; False if it cannot take it (then draw it yourself)."""
        n = t.size
        if self._fd < 0 or 16 * n > self._BYTES:
            return False
        points = np.frombuffer(self._buffer, dtype=np.float64, count=2 * n)
        points[:n], points[n:] = t, omega
        message = pickle.dumps((n, str(path), float(omega_nominal), title))
        try:   # a small message: the pipe takes it whole without waiting for the child
            os.write(self._fd, message)
        except OSError:
            return False
        finally:
            os.close(self._fd)
            self._fd = -1
        return True

    def wait(self) -> int:
        """Wait for the child; return its exit code (0: the plot was written, or nothing asked)."""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
        if self._status is None:
            _, status = os.waitpid(self._pid, 0)
            self._status = os.waitstatus_to_exitcode(status)
        return self._status

    def close(self) -> None:
        """End the child if it has nothing to draw, and collect it (idempotent)."""
        self.wait()

    def error(self) -> str:
        """Return the child's error, ``<path>: <reason>``, after a `wait` that gave 1 (else '')."""
        if self._status != 1:
            return ''
        n = int.from_bytes(self._buffer[:8], 'little')
        return self._buffer[8:8 + n].decode(errors='replace') if 0 < n <= 4000 else ''


def _exit_child(work: Callable[[], None], label: Callable[[], str], parent: int,
                report: Callable[[str], None] | None = None) -> None:
    """Run `work` in a forked child, then leave at once (no atexit, no buffers flushed twice).

    Exit 0; 130 on Ctrl-C; 1 on any error, ``<label()>: <error>`` handed to `report` (default:
    printed on stderr); the parent sees the code and raises. The child dies with `parent` [pid]
    (`lifeline`).
    """
    from drill_twin.nodes.lifeline import die_with_parent
    code = 0
    try:
        die_with_parent(parent)
        work()
    except KeyboardInterrupt:
        code = 130
    except BaseException as exc:  # noqa: BLE001 (reported on stderr; the parent raises)
        text = f'{label()}: {exc}'
        if report is None:
            print(text, file=sys.stderr, flush=True)
        else:
            report(text)
        code = 1
    os._exit(code)


def _plot_child(read_fd: int, buffer: mmap.mmap, parent: int) -> None:
    """Run the worker: import the plotting now, then draw what the parent sends; exit."""
    path = ['plot']   # what an error names: the plot's path once it is known

    def draw() -> None:
        from drill_twin.analysis.plots import plot_omega   # noqa: F401 (imported ahead)
        chunks = []
        while True:
            chunk = os.read(read_fd, 65536)
            if not chunk:
                break
            chunks.append(chunk)
        if chunks:
            n, path[0], omega_nominal, title = pickle.loads(b''.join(chunks))
            points = np.frombuffer(buffer, dtype=np.float64, count=2 * n)
            _draw(points[:n], points[n:], Path(path[0]), omega_nominal, title)

    def report(text: str) -> None:   # the parent reads it from the shared buffer
        data = text.encode(errors='replace')[:4000]
        buffer[:8 + len(data)] = len(data).to_bytes(8, 'little') + data
    _exit_child(draw, lambda: path[0], parent, report)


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

"""The one adapter between the sweep and the core: every call into drill_twin's model is here.

The sweep uses only `load_params`, `Params.replace`, `Params.as_dict`, `run_batch` (its
`.metrics.as_dict()` and `.wall_time`) and `stability.axial_chatter_root`; a rename in the core is a
fix in this file alone. `run_tasks` is what a worker executes (a local process, a Dask worker): it
must stay importable by name (``drill_twin.apps.sweep.run.run_tasks``) and return plain data.
"""
from __future__ import annotations

import math
import os
import socket
import time
from dataclasses import dataclass
from typing import Any, Mapping

__all__ = ['RunTask', 'load_base', 'read_yaml', 'vary', 'param_values', 'unit_of',
           'metric_names', 'run_tasks', 'growth_rate', 'estimated_cost', 'check_affordable',
           'warm_up', 'worker_name']


@dataclass(frozen=True)
class RunTask:
    """One simulation of a sweep: its parameters, how it starts, and its identity.

    Attributes
    ----------
    key : str
        Content hash of everything the result depends on (the journal's key).
    params : object
        The validated `drill_twin.model.params.Params` of the run.
    start : str
        'paper' or 'nominal'.
    duration, sample_period : float
        Simulated time and output sampling [s].
    perturbation : float
        Relative change of the initial bit and axial speeds (from the run's seed) [-].
    """

    key: str
    params: Any
    start: str
    duration: float
    sample_period: float
    perturbation: float


def load_base(path: str | None, overrides: Mapping[str, Any] | None = None):
    """Read the base config (default config/paper.yaml) with `overrides`; ConfigError if refused."""
    from drill_twin.model.params import load_params

    return load_params(path, dict(overrides or {}))


def read_yaml(path) -> Any:
    """Read a spec file: UTF-8 YAML with no key given twice (ConfigError names the problem)."""
    from drill_twin.model.params import read_yaml as read

    return read(path, 'spec')


def check_affordable(params, duration: float, sample_period: float) -> None:
    """Refuse (ConfigError) a run the simulator would refuse for its size, before any run.

    That is more than `MAX_STEPS` physics steps, or more output samples than this machine's
    memory holds (13 float64 columns each).
    """
    from drill_twin.errors import ConfigError
    from drill_twin.model.signals import COLUMNS
    from drill_twin.model.simulator import MAX_STEPS, Simulator

    step = Simulator(params).max_step
    per_sample = max(1, math.ceil(sample_period / step - 1e-9))
    samples = int(round(duration / sample_period))
    steps = samples * per_sample
    if steps > MAX_STEPS:
        raise ConfigError('duration', duration, f'a run of at most {MAX_STEPS:.0e} physics steps '
                          f'(this one needs {steps:.3g} steps of {min(step, sample_period):.3g} '
                          's): shorten it or raise dt')
    try:
        memory = os.sysconf('SC_PHYS_PAGES') * os.sysconf('SC_PAGE_SIZE')
    except (ValueError, OSError, AttributeError):
        return
    need = samples * len(COLUMNS) * 8
    if need > memory:
        raise ConfigError('duration', duration, f'a run whose {samples:.3g} samples fit in memory '
                          f'({need / 1e9:.3g} GB of {memory / 1e9:.3g} GB): shorten it or raise '
                          'sample_period')


def vary(params, changes: Mapping[str, Any]):
    """Return `params` with `changes` applied, validated (ConfigError names the refused key)."""
    return params.replace(**dict(changes)) if changes else params


def param_values(params) -> dict[str, Any]:
    """Return the config keys of `params` and their values (what a run's identity is made of)."""
    return params.as_dict()


def unit_of(key: str) -> str:
    """Return the SI unit of a parameter key ('' if dimensionless or not declared)."""
    try:
        from drill_twin.model.params import SPECS

        unit = SPECS[key].unit
    except Exception:  # the schema moved or has no unit for it: label without one
        return ''
    return '' if unit in ('-', '') else unit


def metric_names() -> list[str]:
    """Name the scalar metrics of a run, in table order (the window as window_t0, window_t1)."""
    from dataclasses import fields

    from drill_twin.analysis.results import RunMetrics

    names = []
    for f in fields(RunMetrics):
        names += ['window_t0', 'window_t1'] if f.name == 'window' else [f.name]
    return names


def _flatten(metrics: Mapping[str, Any]) -> dict[str, float]:
    out = {}
    for name, value in metrics.items():
        if name == 'window':
            out['window_t0'], out['window_t1'] = float(value[0]), float(value[1])
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out[name] = float(value)
    return out


def worker_name() -> str:
    """Host and process id of this worker, e.g. 'node7:12345'."""
    return f'{socket.gethostname()}:{os.getpid()}'


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f'{type(exc).__name__}: {text[0]}' if text else type(exc).__name__


def run_tasks(tasks: list[RunTask]) -> list[dict[str, Any]]:
    """Run a batch of simulations one after the other; one plain result dict per task.

    A run that raises is a result too: status 'failed' and its error on one line; the batch goes
    on. Each dict holds 'key', 'status' ('ok' | 'failed'), 'error', 'wall_time_s' and
    'cpu_time_s' (run and metrics), 'kernel_time_s' (stepping only), 'worker', and on success
    every metric of `metric_names`.
    """
    from drill_twin.pipeline.batch import run_batch

    out = []
    worker = worker_name()
    for task in tasks:
        t0, c0 = time.perf_counter(), time.process_time()
        row: dict[str, Any] = {'key': task.key, 'worker': worker}
        try:
            result = run_batch(task.params, task.duration, start=task.start,
                               sample_period=task.sample_period, perturbation=task.perturbation)
            row.update(_flatten(result.metrics.as_dict()))
            row.update(status='ok', error='', kernel_time_s=float(result.wall_time))
        except Exception as exc:  # a failed run is recorded and the sweep goes on
            row.update(status='failed', error=_one_line(exc), kernel_time_s=math.nan)
        row['wall_time_s'] = time.perf_counter() - t0
        row['cpu_time_s'] = time.process_time() - c0
        out.append(row)
    return out


def growth_rate(params) -> float:
    """Growth rate Re(s) [1/s] of the nominal state's axial chatter root (NaN if it fails)."""
    from drill_twin.model.stability import axial_chatter_root

    try:
        rate = float(axial_chatter_root(params).real)
    except Exception:  # no converged root at this point: leave it out of the boundary
        return math.nan
    return rate if math.isfinite(rate) else math.nan


def estimated_cost(params, duration: float) -> float:
    """Estimate the wall time [s] of one run on one core (to size the first batches).

    A rough prior, on the slow side (about 0.6 us per physics step for M1, 0.9 us for M2 at
    N1 = 64, plus the metrics): once runs come back, `engines.BatchSizer` uses their times.
    """
    values = params.as_dict()
    step = float(values.get('dt', 2e-4))
    chain = max(1.0, values.get('N1', 64) / 64.0)
    per_step = 0.6e-6 if values.get('model') == 'M1' else 0.9e-6 * chain
    return duration / step * per_step + 5e-3


def warm_up() -> str:
    """Load the compiled kernel in this process (from numba's cache) with a tiny run."""
    from drill_twin.pipeline.batch import run_batch
    from drill_twin.model.params import load_params

    p = load_params()
    for model in ('M1', 'M2'):
        try:
            run_batch(p.replace(model=model), 0.2, sample_period=1e-3)
        except Exception:  # a warm-up that fails leaves the first real run to compile
            pass
    return worker_name()

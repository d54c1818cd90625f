"""SPEC.yaml of a sweep: validated in full, every point's parameters built, before any run.

A spec names a base config and overrides, then the points: a full grid over `axes` (each a list,
``{start, stop, num}`` spaced linearly, ``{start, stop, num, log: true}`` geometrically, or
``{start, stop, step}``), or an explicit list of `points`, optionally crossed with named `cases`
(override sets, e.g. M2 at alpha = 1 and M1). Every point is an ensemble of `runs` runs whose
initial bit and axial speeds are perturbed by a relative amount drawn from the run's seed. Any
problem is a `SpecError`: one line naming the spec, the key and what is wrong.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from drill_twin.apps.sweep import run as core
from drill_twin.errors import DrillTwinError
from drill_twin.model.schemes.base import STARTS

__all__ = ['SweepError', 'SpecError', 'Point', 'Run', 'SweepSpec', 'load_spec', 'parse_spec',
           'axis_values', 'axis_length', 'perturbation_of', 'run_key', 'KEYS', 'MAX_RUNS']

KEYS = {
    'name': 'a title for the summary and the maps',
    'description': 'free text for the summary',
    'base': 'the base config file (default config/paper.yaml; relative to the spec file)',
    'set': 'overrides of the base config for every point, {KEY: VALUE}',
    'axes': 'a full grid, {KEY: [values] | {start, stop, num[, log]} | {start, stop, step}}',
    'points': 'instead of axes: a list of points, [{KEY: VALUE, ...}, ...]',
    'cases': 'named override sets crossed with the points, {NAME: {KEY: VALUE, ...}}',
    'runs': 'ensemble size per point (default 1)',
    'perturbation': 'relative perturbation of the initial speeds per run (default 1e-6)',
    'seed': 'seed of the first run of each ensemble (default 0); run k uses seed + k',
    'duration': 'simulated time per run [s] (default 100)',
    'settle_time': 'metrics over t > settle_time [s] (default: the base config)',
    'start': 'initial state: paper | nominal (default paper)',
    'sample_period': 'output sampling for the metrics [s] (default 0.01)',
    'maps': 'the two axes of the heat maps, [X, Y] (default: the first two numeric axes)',
    'batch': 'runs per task sent to a worker (default: sized to about a second of work)',
}


class SweepError(DrillTwinError, RuntimeError):
    """A sweep that cannot go on (its workers keep dying, its output directory is foreign)."""


class SpecError(SweepError, ValueError):
    """A sweep that cannot start: unknown key, empty axis, a refused value, no scheduler, ..."""


@dataclass(frozen=True)
class Point:
    """One point of the sweep: the values it varies and its validated parameters."""

    index: int
    case: str | None
    values: dict[str, Any]     # every varied key -> the value this point's Params holds
    params: Any = field(repr=False)


@dataclass(frozen=True)
class Run:
    """Run `run` of the ensemble at point `point`: its seed, perturbation and task."""

    point: int
    run: int
    seed: int
    perturbation: float
    task: core.RunTask = field(repr=False)


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: its settings, points and runs (in table order)."""

    path: Path
    name: str
    description: str
    base: str | None
    overrides: dict[str, Any]
    axes: dict[str, list]
    cases: dict[str, dict[str, Any]]
    runs_per_point: int
    perturbation: float
    seed: int
    duration: float
    start: str
    sample_period: float
    maps: tuple[str, str] | None
    batch: int | None
    varied: list[str]          # table columns of the varied keys, in order
    points: list[Point]
    runs: list[Run]

    def resolved(self) -> dict[str, Any]:
        """Return the spec with its axes expanded (what DIR/spec.yaml holds)."""
        out: dict[str, Any] = {'name': self.name}
        if self.description:
            out['description'] = self.description
        out['base'] = self.base
        out['set'] = self.overrides
        if self.axes:
            out['axes'] = self.axes
        else:
            out['points'] = [{k: p.values[k] for k in self.varied if k in p.values}
                             for p in self.points if p.case == self.points[0].case]
        if self.cases:
            out['cases'] = self.cases
        out.update(runs=self.runs_per_point, perturbation=self.perturbation, seed=self.seed,
                   duration=self.duration, start=self.start, sample_period=self.sample_period)
        if self.maps:
            out['maps'] = list(self.maps)
        if self.batch:
            out['batch'] = self.batch
        return _plain(out)


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _number(where: str, value: Any, *, integer: bool = False, low: float | None = None,
            low_open: bool = False) -> float | int:
    if isinstance(value, str):  # YAML 1.1 reads 1e-6 (no dot) as a string
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SpecError(f'{where}: {value!r} is not a finite number')
    if integer:
        if value != int(value):
            raise SpecError(f'{where}: {value!r} is not an integer')
        value = int(value)
    if low is not None and (value < low or (low_open and value == low)):
        raise SpecError(f'{where}: {value!r} must be {">" if low_open else ">="} {low:g}')
    return value


def axis_length(where: str, raw: Any) -> int:
    """Count the values of one axis, without building them (checked as `axis_values`)."""
    if isinstance(raw, (list, tuple)):
        return len(raw)
    if isinstance(raw, Mapping) and ('num' in raw) != ('step' in raw) and 'start' in raw \
            and 'stop' in raw:
        if 'num' in raw:
            return max(1, int(_number(f'{where}.num', raw['num'], integer=True)))
        start, stop = _number(f'{where}.start', raw['start']), _number(f'{where}.stop', raw['stop'])
        step = _number(f'{where}.step', raw['step'])
        if step != 0 and (stop - start) * step >= 0:
            return int(math.floor((stop - start) / step + 1e-9)) + 1
    return 1   # malformed: `axis_values` names the problem


def axis_values(where: str, raw: Any) -> list:
    """Expand one axis: a list, {start, stop, num[, log]} or {start, stop, step}."""
    if isinstance(raw, (list, tuple)):
        values = [_plain(v) for v in raw]
    elif isinstance(raw, Mapping):
        allowed = {'start', 'stop', 'num', 'log', 'step'}
        extra = sorted(set(raw) - allowed)
        if extra:
            raise SpecError(f'{where}: unknown key {extra[0]!r} (a range has start, stop and num '
                            '[, log: true], or start, stop and step)')
        for key in ('start', 'stop'):
            if key not in raw:
                raise SpecError(f'{where}: a range needs {key} (and num or step)')
        start, stop = _number(f'{where}.start', raw['start']), _number(f'{where}.stop', raw['stop'])
        if ('num' in raw) == ('step' in raw):
            raise SpecError(f'{where}: give one of num (points from start to stop) or step')
        if 'step' in raw:
            if raw.get('log'):
                raise SpecError(f'{where}: log spacing takes num, not step')
            step = _number(f'{where}.step', raw['step'])
            if step == 0 or (stop - start) * step < 0:
                raise SpecError(f'{where}: step {step!r} does not lead from {start!r} to {stop!r}')
            count = int(math.floor((stop - start) / step + 1e-9)) + 1
            values = [start + i * step for i in range(count)]
        else:
            num = _number(f'{where}.num', raw['num'], integer=True)
            if num < 1:
                raise SpecError(f'{where}: empty axis (num = {num}; at least 1 value)')
            if raw.get('log'):
                if start <= 0 or stop <= 0:
                    raise SpecError(f'{where}: log spacing needs start and stop > 0')
                values = [float(v) for v in np.geomspace(start, stop, num)]
            else:
                values = [float(v) for v in np.linspace(start, stop, num)]
    else:
        raise SpecError(f'{where}: an axis is a list of values or a range {{start, stop, num}}, '
                        f'not {raw!r} (put a constant under set:)')
    if not values:
        raise SpecError(f'{where}: empty axis (no values)')
    return values


def perturbation_of(seed: int, scale: float) -> float:
    """Return a run's relative perturbation: scale x a random sign x U(0.5, 1), from `seed`.

    Its size never falls below half the scale, so a run from the nominal state is always
    perturbed; run k of every point draws the same value (common random numbers).
    """
    rng = np.random.default_rng(seed)
    size = rng.uniform(0.5, 1.0)
    sign = 1.0 if rng.random() < 0.5 else -1.0
    return float(scale * sign * size)


def run_key(params_values: Mapping[str, Any], start: str, duration: float, sample_period: float,
            perturbation: float, seed: int) -> str:
    """Content hash of everything a run's result depends on (16 hex digits)."""
    blob = json.dumps({'v': 1, 'params': dict(params_values), 'start': start,
                       'duration': duration, 'sample_period': sample_period,
                       'perturbation': perturbation, 'seed': seed}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _nonempty(key: str, value: Any, what: str) -> dict:
    """`value` as a mapping with at least one entry (SpecError naming `key` otherwise)."""
    mapping = _mapping(key, value)
    if not mapping:
        raise SpecError(f'{key}: no {what} given')
    return mapping


def _mapping(where: str, raw: Any) -> dict[str, Any]:
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise SpecError(f'{where}: a mapping {{KEY: VALUE}} expected, not {raw!r}')
    return {str(k): v for k, v in raw.items()}


def _describe(values: Mapping[str, Any], case: str | None) -> str:
    text = ', '.join(f'{k}={v!r}' for k, v in values.items())
    return f'case {case!r}, {text}' if case is not None else text


#: runs a spec may hold unless told otherwise (``--max-runs N``, ``--yes``): about 8 minutes of
#: 100 s M2 runs on 2 cores; a spec is counted before any point or run is built
MAX_RUNS = 10_000


def load_spec(path: str | Path, max_runs: float = MAX_RUNS) -> SweepSpec:
    """Read and validate SPEC.yaml; SpecError (one line) if anything is wrong.

    A non-UTF-8 file or a key given twice is refused; so is a spec of more than `max_runs` runs
    (counted before anything is built) and a point whose run the simulator would refuse.
    """
    path = Path(path)
    try:
        raw = core.read_yaml(path)
    except DrillTwinError as exc:
        allowed = str(getattr(exc, 'allowed', exc))
        for wanted, said in (('a readable YAML file ', 'cannot read the spec '),
                             ('valid YAML ', 'not valid YAML '),
                             ('a UTF-8 text file ', 'not a UTF-8 text file ')):
            if allowed.startswith(wanted):
                allowed = said + allowed[len(wanted):]
        raise SpecError(f'{path}: {allowed}') from None
    return parse_spec(raw, path, max_runs)


def parse_spec(raw: Any, path: str | Path = 'SPEC', max_runs: float = MAX_RUNS) -> SweepSpec:
    """Validate a spec already read from YAML (`path` names it in errors and anchors `base`)."""
    path = Path(path)
    name = str(path)
    if not isinstance(raw, Mapping):
        raise SpecError(f'{name}: a YAML mapping of sweep keys expected ({", ".join(KEYS)})')
    for key in raw:
        if key not in KEYS:
            raise SpecError(f'{name}: unknown key {key!r} (a spec has: {", ".join(KEYS)})')
    try:
        return _parse(dict(raw), path, max_runs)
    except SpecError as exc:
        message = str(exc)
        raise SpecError(message if message.startswith(name + ':') else f'{name}: {message}') \
            from None


def _parse(raw: dict[str, Any], path: Path, max_runs: float) -> SweepSpec:
    base, overrides, base_params = _base(raw, path)
    settings = _settings(raw)
    _check_size(raw, settings['runs'], max_runs, base_params, settings['duration'])
    axes, grid, varied = _grid(raw)
    cases = {}
    if 'cases' in raw:
        for case, changes in _nonempty('cases', raw['cases'], 'case').items():
            cases[case] = _mapping(f'cases.{case}', changes)
            varied += [k for k in cases[case] if k not in varied]
    known = core.param_values(base_params)
    for key in varied:  # an unknown key fails here once, not once per point
        if key not in known:
            raise SpecError(f'{_where_is(key, axes, cases)}: unknown parameter key {key!r} (the '
                            f'keys of config/paper.yaml: {", ".join(known)})')
    points = _points(base_params, grid, cases, varied, settings)
    name = raw.get('name') or path.stem
    return SweepSpec(
        path=path, name=str(name), description=str(raw.get('description') or ''), base=base,
        overrides=overrides, axes=axes, cases=cases, runs_per_point=settings['runs'],
        perturbation=settings['perturbation'], seed=settings['seed'],
        duration=settings['duration'], start=settings['start'],
        sample_period=settings['sample_period'], maps=_maps(raw.get('maps'), axes, points),
        batch=settings['batch'], varied=varied, points=points, runs=_runs(points, settings))


def _base(raw: dict[str, Any], path: Path) -> tuple[str | None, dict[str, Any], Any]:
    """Read the base of a spec: (base file, overrides, the base Params)."""
    base = raw.get('base')
    if base is not None:
        if not isinstance(base, str) or not base:
            raise SpecError(f'base: a config file name expected, not {base!r}')
        candidate = Path(base)
        if not candidate.is_absolute():
            candidate = path.parent / candidate
        base = str(candidate)
    overrides = _mapping('set', raw.get('set'))
    if 'settle_time' in raw:
        if 'settle_time' in overrides:
            raise SpecError('settle_time: given both at the top level and under set:')
        overrides['settle_time'] = _number('settle_time', raw['settle_time'], low=0.0)
    try:
        base_params = core.load_base(base, overrides)
    except DrillTwinError as exc:
        where = 'set' if overrides else 'base'
        raise SpecError(f'{where}: {exc}') from None
    return base, overrides, base_params


def _settings(raw: dict[str, Any]) -> dict[str, Any]:
    """Read the run settings of a spec: runs, perturbation, seed, duration, sampling, start."""
    runs = _number('runs', raw.get('runs', 1), integer=True, low=1)
    perturbation = abs(float(_number('perturbation', raw.get('perturbation', 1e-6))))
    seed = _number('seed', raw.get('seed', 0), integer=True, low=0)
    duration = float(_number('duration', raw.get('duration', 100.0), low=0.0, low_open=True))
    sample_period = float(_number('sample_period', raw.get('sample_period', 0.01), low=0.0,
                                  low_open=True))
    if duration / sample_period < 16:
        raise SpecError(f'sample_period: {sample_period!r} s leaves fewer than 16 samples in '
                        f'{duration!r} s (the metrics need at least 8 in the settled window)')
    start = raw.get('start', 'paper')
    if start not in STARTS:
        raise SpecError(f'start: {start!r} is not one of {" | ".join(STARTS)}')
    batch = raw.get('batch')
    if batch is not None:
        batch = _number('batch', batch, integer=True, low=1)
    if runs > 1 and perturbation == 0.0:
        raise SpecError('perturbation: 0 makes the runs of an ensemble identical; give a '
                        'perturbation > 0 or runs: 1')
    return dict(runs=runs, perturbation=perturbation, seed=seed, duration=duration,
                sample_period=sample_period, start=start, batch=batch)


def _check_size(raw: dict[str, Any], runs: int, max_runs: float, base_params,
                duration: float) -> None:
    """Count the spec's runs (nothing built) and refuse more than `max_runs`, with the count."""
    if 'axes' in raw and 'points' in raw:
        raise SpecError('give axes (a full grid) or points (a list), not both')
    if 'axes' in raw:
        points = 1
        for key, value in _nonempty('axes', raw['axes'], 'axis').items():
            points *= axis_length(f'axes.{key}', value)
    elif 'points' in raw:
        points = len(raw['points']) if isinstance(raw['points'], list) else 1
    else:
        points = 1
    cases = raw.get('cases')
    points *= max(1, len(cases) if isinstance(cases, Mapping) else 1)
    total = points * runs
    if total > max_runs:
        cost = total * core.estimated_cost(base_params, duration)
        raise SpecError(f'{total:.4g} runs ({points:.4g} points x {runs} runs, about '
                        f'{cost / 3600:.3g} core-hours) is more than the {max_runs:g} allowed; '
                        'give --max-runs N (or --yes) to run them, or fewer points')


def _grid(raw: dict[str, Any]) -> tuple[dict[str, list], list[dict[str, Any]], list[str]]:
    """Expand the axes or points of a spec: (axes, the points' values, the varied keys)."""
    axes: dict[str, list] = {}
    if 'axes' in raw:
        for key, value in _nonempty('axes', raw['axes'], 'axis').items():
            axes[key] = axis_values(f'axes.{key}', value)
        grid = [dict(zip(axes, combo)) for combo in itertools.product(*axes.values())]
        return axes, grid, list(axes)
    if 'points' not in raw:
        return axes, [{}], []
    listed = raw['points']
    if not isinstance(listed, list) or not listed:
        raise SpecError('points: a non-empty list of {KEY: VALUE} expected')
    grid, varied = [], []
    for i, item in enumerate(listed):
        point = _mapping(f'points[{i}]', item)
        if not point:
            raise SpecError(f'points[{i}]: an empty point')
        grid.append(point)
        varied += [k for k in point if k not in varied]
    return axes, grid, varied


def _points(base_params, grid: list[dict[str, Any]], cases: dict[str, dict[str, Any]],
            varied: list[str], settings: dict[str, Any]) -> list[Point]:
    """Build every point's validated parameters; a run the simulator would refuse is refused now."""
    points: list[Point] = []
    checked: dict[str, None] = {}
    for case in (list(cases) or [None]):
        for values in grid:
            changes = {**(cases[case] if case is not None else {}), **values}
            try:
                params = core.vary(base_params, changes)
                actual = core.param_values(params)
                identity = json.dumps(actual, sort_keys=True, default=str)
                if identity not in checked:
                    core.check_affordable(params, settings['duration'],
                                          settings['sample_period'])
                    checked[identity] = None
            except DrillTwinError as exc:
                raise SpecError(f'point {len(points)} ({_describe(values, case)}): {exc}') \
                    from None
            points.append(Point(len(points), case, {k: actual[k] for k in varied}, params))
    return points


def _runs(points: list[Point], settings: dict[str, Any]) -> list[Run]:
    """Build the runs of every point's ensemble, in table order."""
    start, duration = settings['start'], settings['duration']
    sample_period, seed = settings['sample_period'], settings['seed']
    run_list: list[Run] = []
    for point in points:
        values = core.param_values(point.params)
        for k in range(settings['runs']):
            s = seed + k
            pert = perturbation_of(s, settings['perturbation'])
            key = run_key(values, start, duration, sample_period, pert, s)
            task = core.RunTask(key, point.params, start, duration, sample_period, pert)
            run_list.append(Run(point.index, k, s, pert, task))
    return run_list


def _where_is(key: str, axes: Mapping, cases: Mapping) -> str:
    if key in axes:
        return f'axes.{key}'
    for case, changes in cases.items():
        if key in changes:
            return f'cases.{case}.{key}'
    return f'points: {key}'


def _numeric(points: list[Point], key: str) -> bool:
    return all(isinstance(p.values[key], (int, float)) and not isinstance(p.values[key], bool)
               for p in points)


def _maps(raw: Any, axes: Mapping[str, list], points: list[Point]) -> tuple[str, str] | None:
    if raw is None:
        numeric = [k for k, v in axes.items() if len(v) >= 2 and _numeric(points, k)]
        return (numeric[0], numeric[1]) if len(numeric) >= 2 else None
    if not isinstance(raw, (list, tuple)) or len(raw) != 2 or raw[0] == raw[1]:
        raise SpecError(f'maps: two different axes [X, Y] expected, not {raw!r}')
    for key in raw:
        if key not in axes:
            raise SpecError(f'maps: {key!r} is not an axis (axes: {", ".join(axes) or "none"})')
        if not _numeric(points, key):
            raise SpecError(f'maps: axis {key!r} is not numeric')
    return (str(raw[0]), str(raw[1]))

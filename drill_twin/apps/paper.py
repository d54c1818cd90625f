"""The paper's two simulations end to end (``drill-twin paper``): runs, bags, figures, a table.

Simulation 1 (Fig. 5) runs M2 at alpha = 1.00, 0.80, 0.40 and M1; Simulation 2 (Figs. 6-9) sets
M1 against M2 at alpha = 1.00, reusing those two runs. The runs are the scenario file
`config/scenario_paper.yaml`; every number printed is computed from the runs and the model.
"""
from __future__ import annotations

import json
import math
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from drill_twin.analysis.metrics import RunMetrics, spectrum
from drill_twin.pipeline.batch import describe, json_ready, run_batch
from drill_twin.errors import BagError, ConfigError
from drill_twin.model.modal import natural_frequencies
from drill_twin.model.params import (Params, check_number, default_config_path, load_params,
                                     read_yaml)
from drill_twin.model.simulator import STARTS, Trajectory
from drill_twin.model.stability import axial_chatter_root
from drill_twin.pipeline.runs import write_run_info

__all__ = ['RunSpec', 'Scenario', 'RunResult', 'PaperResult', 'default_scenario_path',
           'load_scenario', 'reproduce', 'FIGURES']

#: figure key -> file name written by `reproduce`.
FIGURES = {'fig5': 'fig5_alpha.png', 'fig6': 'fig6_compare.png', 'fig7': 'fig7_zoom.png',
           'fig8': 'fig8_spectrum.png', 'fig9': 'fig9_spectrum_low.png'}
_KEYS = {'config', 'duration', 'start', 'sample_period', 'bag_rate', 'runs', 'simulation1',
         'simulation2'}
_RUN_KEYS = {'name', 'overrides', 'reference_hz', 'reference_text'}
_NAME = re.compile(r'^[A-Za-z0-9_.-]+$')
_AGREE = 0.03   # a dominant frequency within 3 % of the paper's counts as agreeing [-]


@dataclass(frozen=True)
class RunSpec:
    """One run of the scenario: a name, its parameters, the paper's frequency if it gives one."""

    name: str
    params: Params
    reference_hz: float | None = None   # the paper's dominant frequency [Hz]
    reference_text: str = ''            # what the paper calls it ('sixth natural frequency')


@dataclass(frozen=True)
class Scenario:
    """The runs of Simulations 1 and 2 and how to sample them (from a scenario YAML file)."""

    path: Path
    duration: float            # simulated time per run [s]
    start: str                 # initial state 'paper' | 'nominal'
    sample_period: float       # simulation output sampling [s]
    bag_rate: float            # bag sampling rate [Hz]
    runs: tuple[RunSpec, ...]
    simulation1: tuple[str, ...]   # four run names: Fig. 5 (a)-(d)
    simulation2: tuple[str, str]   # two run names: Figs. 6-9

    @property
    def decimation(self) -> int:
        """Samples per bag sample, 1 / (bag_rate sample_period) [-]."""
        return int(round(1.0 / (self.bag_rate * self.sample_period)))


@dataclass(frozen=True, eq=False)
class RunResult:
    """A finished run: metrics (1 ms samples), modes, where its bag is."""

    spec: RunSpec
    metrics: RunMetrics
    natural_hz: np.ndarray     # natural frequencies of the run's model, lowest first [Hz]
    nearest_mode: int          # 1-based number of the mode nearest the dominant frequency
    bag: Path
    wall_time: float           # [s] spent simulating

    @property
    def nearest_hz(self) -> float:
        """Frequency of the nearest mode [Hz]."""
        return float(self.natural_hz[self.nearest_mode - 1])

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: name, model, metrics (SI), paper's value, modes, bag."""
        return {'name': self.spec.name, 'model': describe(self.spec.params),
                'reference_hz': self.spec.reference_hz, 'metrics': self.metrics.as_dict(),
                'natural_hz': [float(f) for f in self.natural_hz[:8]],
                'nearest_mode': self.nearest_mode, 'nearest_hz': self.nearest_hz,
                'bag': str(self.bag), 'wall_time': self.wall_time}


@dataclass(frozen=True, eq=False)
class PaperResult:
    """Every run, the figures and bags written, and the sentences on where we differ."""

    scenario: Scenario
    runs: tuple[RunResult, ...]
    figures: dict[str, Path]
    notes: tuple[str, ...]

    def format(self) -> str:
        """Dominant frequencies against the paper's, the modes, and the notes (no final newline)."""
        m0 = self.runs[0].metrics
        n = round((m0.window[1] - m0.window[0]) / self.scenario.sample_period) + 1
        head = (f'Dominant frequency of ω: Hann-windowed FFT over t ∈ [{m0.window[0]:.3f}, '
                f'{m0.window[1]:.3f}] s ({n} samples every {self.scenario.sample_period * 1e3:g} '
                f'ms), resolution {m0.frequency_resolution_hz:.4f} Hz, peak refined by '
                'parabolic interpolation.')
        rows = [('run', 'model', 'f dom [Hz]', 'paper [Hz]', 'nearest mode [Hz]', 'stick [%]',
                 'severity [-]', 'ω max [rad/s]')]
        for r in self.runs:
            m, ref = r.metrics, r.spec.reference_hz
            rows.append((r.spec.name, describe(r.spec.params), f'{m.dominant_frequency_hz:.3f}',
                         f'{ref:.2f}' if ref is not None else '-',
                         f'{r.nearest_hz:.3f} (mode {r.nearest_mode})',
                         f'{100 * m.stick_fraction:.1f}', f'{m.severity:.3f}',
                         f'{m.omega_max:.1f}'))
        widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
        table = ['  '.join(c.ljust(w) if i < 2 else c.rjust(w)
                           for i, (c, w) in enumerate(zip(row, widths))).rstrip() for row in rows]
        modes = ['Natural frequencies [Hz] (linearised, top drive held, bit free):'] + [
            f'  {describe(r.spec.params)}: ' + ', '.join(f'{f:.3f}' for f in r.natural_hz[:7])
            for r in self.runs]
        wall = sum(r.wall_time for r in self.runs)
        files = [f'{len(self.runs)} runs of {m0.window[1]:.0f} s simulated in {wall:.1f} s',
                 'figures: ' + ', '.join(str(p) for p in self.figures.values()),
                 'bags: ' + ', '.join(str(r.bag) for r in self.runs)]
        return '\n'.join([head, ''] + table + [''] + modes + [''] + list(self.notes) + ['']
                         + files)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: runs, notes, figure paths."""
        return json_ready({'scenario': str(self.scenario.path),
                           'duration': self.runs[0].metrics.window[1],
                           'runs': [r.as_dict() for r in self.runs], 'notes': list(self.notes),
                           'figures': {k: str(p) for k, p in self.figures.items()}})


def default_scenario_path() -> Path:
    """`config/scenario_paper.yaml` beside the default `config/paper.yaml`."""
    return default_config_path().parent / 'scenario_paper.yaml'


def _number(key: str, value: Any) -> float:
    return check_number(key, value, low=0.0, low_open=True)


def _names(key: str, value: Any, count: int, known: set[str]) -> tuple[str, ...]:
    if not isinstance(value, list) or len(value) != count or \
            any(not isinstance(v, str) or v not in known for v in value):
        raise ConfigError(key, value, f'a list of {count} run names out of {sorted(known)}')
    return tuple(value)


def _run_spec(i: int, raw: Any, base: Path) -> RunSpec:
    where = f'runs[{i}]'
    if not isinstance(raw, dict):
        raise ConfigError(where, raw, 'a mapping with name, overrides, reference_hz')
    for key in set(raw) - _RUN_KEYS:
        raise ConfigError(f'{where}.{key}', raw[key], 'one of ' + ', '.join(sorted(_RUN_KEYS)))
    name = raw.get('name')
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError(f'{where}.name', name, 'a file-name-safe word ([A-Za-z0-9_.-]+)')
    overrides = raw.get('overrides') or {}
    if not isinstance(overrides, dict):
        raise ConfigError(f'{where}.overrides', overrides, 'a mapping of config/paper.yaml keys')
    try:
        params = load_params(base, overrides)
    except ConfigError as exc:
        raise ConfigError(f'{where} ({name}).{exc.key}', exc.value, exc.allowed) from None
    ref = raw.get('reference_hz')
    text = raw.get('reference_text', '')
    if not isinstance(text, str):
        raise ConfigError(f'{where}.reference_text', text, 'a string')
    return RunSpec(name, params, None if ref is None else _number(f'{where}.reference_hz', ref),
                   text)


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Read and validate a scenario file (default `config/scenario_paper.yaml`).

    Parameters
    ----------
    path : str or pathlib.Path, optional
        The YAML file.

    Returns
    -------
    Scenario
        The runs with validated parameters.

    Raises
    ------
    ConfigError
        Unreadable file, unknown or missing key, or a bad value (the message names it).
    """
    path = Path(path) if path is not None else default_scenario_path()
    raw = read_yaml(path, 'scenario')
    if not isinstance(raw, dict):
        raise ConfigError('scenario', str(path), 'a YAML mapping')
    for key in set(raw) - _KEYS:
        raise ConfigError(key, raw[key], 'a key of a scenario: ' + ', '.join(sorted(_KEYS)))
    for key in sorted(_KEYS - set(raw)):
        raise ConfigError(key, None, 'a value (the key is missing from the scenario)')
    base = path.parent / str(raw['config'])
    if not base.is_file():
        raise ConfigError('config', raw['config'], f'a parameter file relative to {path.parent}')
    if raw['start'] not in STARTS:
        raise ConfigError('start', raw['start'], ' | '.join(STARTS))
    runs = raw['runs']
    if not isinstance(runs, list) or not runs:
        raise ConfigError('runs', runs, 'a non-empty list of runs')
    specs = tuple(_run_spec(i, r, base) for i, r in enumerate(runs))
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise ConfigError('runs', names, 'runs with distinct names')
    sample_period = _number('sample_period', raw['sample_period'])
    bag_rate = _number('bag_rate', raw['bag_rate'])
    ratio = 1.0 / (bag_rate * sample_period)
    if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise ConfigError('bag_rate', bag_rate, f'1 / (k sample_period) for an integer k >= 1 '
                          f'(sample_period = {sample_period:g} s)')
    return Scenario(path=path, duration=_number('duration', raw['duration']), start=raw['start'],
                    sample_period=sample_period, bag_rate=bag_rate, runs=specs,
                    simulation1=_names('simulation1', raw['simulation1'], 4, set(names)),
                    simulation2=_names('simulation2', raw['simulation2'], 2, set(names)))


def _decimate(traj: Trajectory, k: int) -> Trajectory:
    """Every k-th sample of `traj` (samples k-1, 2k-1, ...: point samples, no averaging)."""
    return Trajectory(data=np.ascontiguousarray(traj.data[k - 1::k]), params=traj.params,
                      start=traj.start)


def _nearest_mode(natural: np.ndarray, f: float) -> int:
    return int(np.argmin(np.abs(natural - f))) + 1 if math.isfinite(f) else 1


def _notes(runs: list[RunResult]) -> tuple[str, ...]:
    """Return the honest sentences: where a dominant frequency differs from the paper's, and why."""
    notes = []
    for r in runs:
        ref, m, p = r.spec.reference_hz, r.metrics, r.spec.params
        f = m.dominant_frequency_hz
        if ref is None:
            continue
        name = describe(p)
        if math.isfinite(f) and abs(f - ref) <= _AGREE * ref:
            notes.append(f'{name}: {f:.3f} Hz agrees with the paper\'s {ref:.2f} Hz '
                         f'(within {100 * _AGREE:g} %).')
            continue
        if p.model == 'M2':
            k_ref = _nearest_mode(r.natural_hz, ref)
            chatter = axial_chatter_root(p).imag / (2 * math.pi)
            notes.append(
                f'{name} locks at {f:.3f} Hz, next to its mode {r.nearest_mode} '
                f'({r.nearest_hz:.3f} Hz), not at the paper\'s {ref:.2f} Hz (its '
                f'{r.spec.reference_text or "value"}; our mode {k_ref}, '
                f'{r.natural_hz[k_ref - 1]:.3f} Hz). The mode M2 locks onto is selected by the '
                f'regenerative chatter of the axial motion, {chatter:.2f} Hz here, '
                f'{"above" if chatter > r.nearest_hz else "below"} our mode {r.nearest_mode}: '
                'its stiffness eps1 zeta a nb and its delay 2 pi / (nb Omega0) depend on the '
                f'number of blades nb = {p.nb}, and the stick-slip amplitude on W0 = '
                f'{p.W0 * 1e-3:.0f} kN (d0 = {p.derived.d0 * 1e3:.2f} mm); the paper gives '
                'neither (shared/paper/NOTES.md), and other values select other modes.')
        else:
            f1 = float(r.natural_hz[0])
            other = 'series' if p.M1_stiffness == 'printed' else 'printed'
            q = p.replace(M1_stiffness=other)
            f1_other = float(natural_frequencies(q)[0])
            notes.append(
                f'{name} sticks and slips at {f:.3f} Hz, '
                f'{"below" if f < f1 else "above"} its natural frequency '
                f'{f1:.4f} Hz = sqrt(C/I)/2pi with C = {p.derived.C:.2f} N m/rad '
                f'({p.M1_stiffness}), not at the paper\'s {ref:.2f} Hz. With C = '
                f'{q.derived.C:.2f} N m/rad ({other}: '
                + ('pipe and BHA in series, the alpha -> 0 limit of M2'
                   if other == 'series' else 'as printed in Table 1')
                + f') the natural frequency is {f1_other:.4f} Hz (--set M1_stiffness={other}); '
                'the paper\'s 0.45 Hz matches the series stiffness, not its printed C '
                '(NOTES.md erratum 3).')
    notes.extend(_alpha_note(runs))
    notes.append('Stick-slip runs are chaotic in detail: compare their statistics (dominant '
                 'frequency, stick fraction), not the curves point by point.')
    return tuple(notes)


def _alpha_note(runs: list[RunResult]) -> list[str]:
    """Describe Simulation 1 in one sentence: how the dominant frequency moves as alpha falls."""
    m2 = sorted((r for r in runs if r.spec.params.model == 'M2'),
                key=lambda r: -r.spec.params.alpha)
    m1 = [r for r in runs if r.spec.params.model == 'M1']
    if len(m2) < 2 or not m1:
        return []
    steps = ', '.join(f'{r.metrics.dominant_frequency_hz:.3f} Hz (mode {r.nearest_mode}) at '
                      f'alpha = {r.spec.params.alpha:.2f}' for r in m2)
    f_m1 = m1[0].metrics.dominant_frequency_hz
    # M1 has one mode: M2 behaves like it once its stick-slip runs on its own fundamental mode.
    like_m1 = [r for r in m2 if r.nearest_mode == 1]
    if like_m1:
        verdict = (f'from alpha = {like_m1[0].spec.params.alpha:.2f} down M2 sticks and slips on '
                   'its fundamental mode like M1, as in the paper.')
    else:
        verdict = ('unlike the paper, even the smallest alpha here stays on a higher mode, far '
                   'from M1 (the alpha -> 0 limit is checked separately, README "Verification").')
    return [f'Simulation 1: the dominant frequency of M2 is {steps}, against {f_m1:.3f} Hz for '
            f'M1; ' + verdict]


def reproduce(out_dir: str | Path, duration: float | None = None,
              progress: Callable[[float, float], None] | None = None,
              scenario: Scenario | str | Path | None = None,
              overwrite: bool = False) -> PaperResult:
    """Run Simulations 1 and 2, write the bags and Figs. 5-9, compare with the paper.

    Every run of the scenario is simulated once. Its bag, ``<out_dir>/bags/paper_<name>/``, holds
    the trajectory at `Scenario.bag_rate` (every k-th sample), with ``drill_twin_run.yaml`` naming
    its parameters; the figures ``fig5_alpha.png`` ... ``fig9_spectrum_low.png`` go into
    `out_dir`, as do ``paper.txt`` (`PaperResult.format`) and ``paper.json``.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Output directory (created).
    duration : float, optional
        Simulated time per run [s]; the scenario's (100 s) by default.
    progress : callable, optional
        ``progress(done, total)`` in simulated seconds over all runs [s].
    scenario : Scenario or str or pathlib.Path, optional
        The scenario or its file; `config/scenario_paper.yaml` by default.
    overwrite : bool
        Replace existing bags of the same names (else `BagError` before anything runs).

    Returns
    -------
    PaperResult
        Runs, figures, notes; ``format()`` gives the table.

    Raises
    ------
    ConfigError
        A bad scenario or duration.
    BagError
        A bag exists and `overwrite` is false, or a bag cannot be written.
    """
    from drill_twin.pipeline.recording import write_trajectory_bag

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    duration = sc.duration if duration is None else _number('duration', duration)
    if duration * sc.bag_rate < 16:
        raise ConfigError('duration', duration, f'>= {16 / sc.bag_rate:g} s (16 bag samples)')
    out = Path(out_dir)
    bags = {r.name: out / 'bags' / f'paper_{r.name}' for r in sc.runs}
    if not overwrite:
        for path in bags.values():
            if path.exists():
                raise BagError(path, 'exists; pass overwrite=True (--overwrite) or another --out')
    total = duration * len(sc.runs)
    results, trajectories = [], {}
    for i, spec in enumerate(sc.runs):
        offset = i * duration

        def step(done: float, _total: float, offset: float = offset) -> None:
            if progress is not None:
                progress(offset + done, total)

        t0 = time.perf_counter()
        batch = run_batch(spec.params, duration, start=sc.start, sample_period=sc.sample_period,
                          progress=step)
        wall = time.perf_counter() - t0
        trajectories[spec.name] = batch.trajectory
        bag = write_trajectory_bag(_decimate(batch.trajectory, sc.decimation), bags[spec.name],
                                   overwrite=overwrite)
        write_run_info(bag, spec.params, run=spec.name, start=sc.start,
                       sample_period=sc.decimation * sc.sample_period,
                       source=f'drill_twin.apps.paper.reproduce ({sc.path.name})')
        natural = natural_frequencies(spec.params)
        f = batch.metrics.dominant_frequency_hz
        results.append(RunResult(spec, batch.metrics, natural, _nearest_mode(natural, f), bag,
                                 wall))
    figures = _figures(out, sc, trajectories)
    result = PaperResult(scenario=sc, runs=tuple(results), figures=figures,
                         notes=_notes(results))
    (out / 'paper.txt').write_text(result.format() + '\n')
    (out / 'paper.json').write_text(json.dumps(result.as_dict(), indent=2))
    return result


def _label(p: Params) -> str:
    if p.model == 'M2':
        return f'M2, α = {p.alpha:.2f}'
    return f'M1, C = {p.derived.C:.2f} N·m/rad'


def _figures(out: Path, sc: Scenario, trajs: dict[str, Trajectory]) -> dict[str, Path]:
    """Figs. 5-9 from the full-rate trajectories."""
    import matplotlib

    from drill_twin.analysis import plots

    p0 = trajs[sc.simulation1[0]].params
    panels = [(_label(trajs[n].params), trajs[n].t, trajs[n]['omega']) for n in sc.simulation1]
    paths = {'fig5': plots.plot_panels(
        panels, out / FIGURES['fig5'], omega_nominal=p0.Omega0,
        title='Simulation 1: bit speed ω(t), M2 as α decreases, and M1')}
    pair = [trajs[n] for n in sc.simulation2]
    curves = [(_label(tr.params), tr.t, tr['omega']) for tr in pair]
    what = ' against '.join(_label(tr.params) for tr in pair)
    t_end = min(tr.t[-1] for tr in pair)
    with matplotlib.rc_context({'lines.antialiased': False}):   # dense curves: small PNGs
        paths['fig6'] = plots.plot_compare(curves, out / FIGURES['fig6'], omega_nominal=p0.Omega0,
                                           title=f'Simulation 2: bit speed ω(t), {what}')
        paths['fig7'] = plots.plot_compare(curves, out / FIGURES['fig7'], omega_nominal=p0.Omega0,
                                           t_range=(0.0, min(10.0, t_end)),
                                           title=f'Simulation 2: bit speed ω(t), 0–10 s, {what}')
    specs = [spectrum(tr.t, tr['omega'], t_start=tr.params.settle_time) for tr in pair]
    labels = [c[0] for c in curves]
    for key, f_max in (('fig8', 20.0), ('fig9', 2.0)):
        paths[key] = plots.plot_spectrum(
            specs, out / FIGURES[key], f_max=f_max, labels=labels,
            title=f'Simulation 2: spectrum of ω, 0–{f_max:g} Hz, {what}')
    return paths

"""The views of one run from its bag (``drill-twin report PATH``): figures and a metrics table.

`make_report` reads the bag with `drill_twin.pipeline.runs.load_run`, draws the paper's views of it
(Figs. 5-9: omega(t) against the nominal speed, a 0-10 s zoom, spectra 0-20 Hz and 0-2 Hz, W and T),
the space-time picture of omega(x, t) along the string when the bag has the ``profile`` topic
(`drill_twin.pipeline.runs.load_profiles`), and writes the metrics of
`drill_twin.analysis.metrics.summarize_run` as Markdown and JSON.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from drill_twin.analysis.metrics import RunMetrics, spectrum, summarize_run
from drill_twin.pipeline.runs import (RUN_FILE, REQUIRED, RunSignals, load_profiles, load_run,
                                      write_run_info)
from drill_twin.pipeline.batch import json_ready
from drill_twin.model.params import Params

__all__ = ['RUN_FILE', 'REQUIRED', 'RunSignals', 'Report', 'load_run', 'make_report',
           'metrics_of_run', 'metrics_markdown', 'write_run_info']

ZOOM = (0.0, 10.0)                 # the zoom of Fig. 7 [s]
F_MAX, F_MAX_LOW = 20.0, 2.0       # upper ends of the spectra of Figs. 8 and 9 [Hz]
# SI units of the metrics fields, for the Markdown table.
_UNITS = {'window': 's', 'dominant_frequency_hz': 'Hz', 'frequency_resolution_hz': 'Hz',
          'omega_nominal': 'rad/s', 'omega_min': 'rad/s', 'omega_max': 'rad/s',
          'omega_mean': 'rad/s', 'severity': '-', 'severity_sliding_mean': '-',
          'stick_fraction': '-', 'backward_fraction': '-', 'bounce_fraction': '-',
          'rop_mean': 'm/s', 'mse_mean': 'Pa', 'T_mean': 'N m', 'W_mean': 'N', 'd_mean': 'm'}


@dataclass(frozen=True, eq=False)
class Report:
    """What `make_report` wrote: file paths by kind, and the metrics of the run."""

    run: RunSignals
    metrics: RunMetrics
    paths: dict[str, Path]

    def format(self) -> str:
        """Format the run, its metrics table and the files written (no trailing newline)."""
        head = [f'{self.run.path}: {self.run.title}',
                f'{self.run.t.size} samples every {self.run.sample_period * 1e3:g} ms, '
                f't = {self.run.t[0]:.3f} .. {self.run.t[-1]:.3f} s; parameters: '
                f'{self.run.params_source}']
        files = ['written: ' + ', '.join(str(p) for p in self.paths.values())]
        return '\n'.join(head + [self.metrics.format()] + files)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary: bag, model, parameter source, metrics (SI), file paths."""
        return json_ready({'bag': str(self.run.path), 'model': self.run.title,
                           'params_source': self.run.params_source,
                           'samples': int(self.run.t.size),
                           'sample_period': self.run.sample_period,
                           'metrics': self.metrics.as_dict(),
                           'files': {k: str(p) for k, p in self.paths.items()}})


def metrics_of_run(run: RunSignals) -> RunMetrics:
    """`summarize` of a run read from a bag, with its parameters (t > settle_time, SI units)."""
    return summarize_run(run.t, run.signals, run.params)


def metrics_markdown(metrics: RunMetrics, title: str) -> str:
    """Format `metrics` as a Markdown table: field, value (6 significant digits, SI), unit."""
    lines = [f'# {title}', '', '| quantity | value | unit |', '|---|---|---|']
    for key, value in metrics.as_dict().items():
        if isinstance(value, (tuple, list)):
            text = ' .. '.join(_g(v) for v in value)
        else:
            text = _g(value)
        lines.append(f'| {key} | {text} | {_UNITS.get(key, "")} |')
    return '\n'.join(lines) + '\n'


def _g(value: float) -> str:
    return 'undefined' if isinstance(value, float) and math.isnan(value) else f'{value:.6g}'


def make_report(path: str | Path, out_dir: str | Path, params: Params | None = None,
                progress: Callable[[float, float], None] | None = None,
                namespace: str | None = None) -> Report:
    """Figures and metrics of one bag, written into `out_dir`.

    Writes ``omega.png`` (omega(t), nominal speed dashed), ``omega_zoom.png`` (0-10 s),
    ``spectrum.png`` (0-20 Hz), ``spectrum_low.png`` (0-2 Hz), both over t > settle_time,
    ``forces.png`` (W and T), ``space_time.png`` (omega(x, t) along the string, depth down, time
    across; only when the bag has the ``profile`` topic), ``metrics.md`` and ``metrics.json``.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag.
    out_dir : str or pathlib.Path
        Output directory (created; existing files of these names are replaced).
    params : Params, optional
        The run's parameters (see `load_run`).
    progress : callable, optional
        ``progress(done, total)`` in steps (reading the bag, each figure, the tables) [-].
    namespace : str, optional
        Namespace of the topics (see `load_run`).

    Returns
    -------
    Report
        The run, its metrics and the paths written.

    Raises
    ------
    BagError, ConfigError, AnalysisError
        Unreadable bag, bad parameters, or signals the metrics cannot use (too short a run).
    """
    from drill_twin.analysis import plots

    run = load_run(path, params, namespace)
    profiles = load_profiles(path, namespace)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p, t, om = run.params, run.t, run['omega']
    metrics = metrics_of_run(run)
    name = run.path.name if run.path.is_dir() else run.path.stem
    label = f'{run.title}\nbag {name}'
    total = 7 if profiles is None else 8
    steps = iter(range(1, total + 1))

    def done(path: Path) -> Path:
        if progress is not None:
            progress(next(steps), total)
        return path

    paths = {'omega': done(plots.plot_omega(t, om, out / 'omega.png', omega_nominal=p.Omega0,
                                            title=f'Bit speed ω(t), {label}'))}
    zoom = (ZOOM[0], min(ZOOM[1], t[-1])) if t[0] < ZOOM[1] else None
    paths['omega_zoom'] = done(plots.plot_omega(
        t, om, out / 'omega_zoom.png', omega_nominal=p.Omega0, t_range=zoom,
        title=f'Bit speed ω(t), 0–{ZOOM[1]:g} s, {label}'))
    spec = spectrum(t, om, t_start=p.settle_time)
    for key, f_max in (('spectrum', F_MAX), ('spectrum_low', F_MAX_LOW)):
        f_max = min(f_max, 0.5 / run.sample_period)   # at most the Nyquist frequency
        paths[key] = done(plots.plot_spectrum(spec, out / f'{key}.png', f_max=f_max,
                                              title=f'Spectrum of ω, 0–{f_max:g} Hz, {label}'))
    paths['forces'] = done(plots.plot_forces(t, run['W'], run['T'], out / 'forces.png',
                                             title=f'Weight and torque on bit, {label}'))
    if profiles is not None:
        paths['space_time'] = done(plots.plot_space_time(
            profiles.t, profiles.x, profiles.omega, out / 'space_time.png',
            omega_nominal=p.Omega0,
            title=f'Angular speed along the string ω(x, t), {label}'))
    paths['metrics_md'] = out / 'metrics.md'
    paths['metrics_md'].write_text(metrics_markdown(metrics, f'{name}: {run.title}'))
    done(paths['metrics_md'])
    paths['metrics_json'] = out / 'metrics.json'
    report = Report(run=run, metrics=metrics, paths=paths)
    sources = dict(run.sources)
    if profiles is not None:
        sources['omega(x, t)'] = profiles.topic + (f' (every {profiles.stride}th)'
                                                   if profiles.stride > 1 else '')
    doc = {**report.as_dict(), 'sources': sources, 'params': p.as_dict()}
    done(paths['metrics_json']).write_text(json.dumps(json_ready(doc), indent=2))
    return report

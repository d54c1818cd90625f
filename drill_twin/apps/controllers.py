"""Surface control against stick-slip, in batch (``drill-twin controllers``): laws x scenarios.

Each law of `config/controllers.yaml` (the `drill_twin.control.laws` drive laws, and ``ideal``:
the imposed speed of the paper) runs on each scenario with the top drive in the loop
(`drill_twin.model.top_drive.ControlledRun`, ``top_drive: inertia``), as an ensemble of perturbed
runs from the paper start (the runs are chaotic: one run says little). Per scenario and law the
table gives, as ensemble means (standard errors in the JSON): the stick-slip severity
(max - min) / (2 mean) of the bit speed, the stick fraction, mean bit speed, ROP, MSE, the motor
torque range and the time in saturation, over t > settle_time; and the torque reflection
coefficient |r| the law presents at the first torsional mode and at the ideal run's stick-slip
frequency (`control.impedance.reflection_coefficient`, sampled at the law's period): a law that
reflects |r| ~ 1 at the mode where the stick-slip lives cannot damp it from the surface.

Figures per scenario (``<out>/<scenario>_*.png``): bit and top-drive speed over the last 10 s,
motor torque, and the bit-speed spectra, one line per law (run 0 of each ensemble).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

from drill_twin.analysis.metrics import spectrum
from drill_twin.pipeline.batch import describe, json_ready, metrics_of
from drill_twin.control import (MotorLimits, drive_law_from_dict, pipe_impedance,
                                reflection_coefficient)
from drill_twin.errors import ConfigError, ModelError, run_command
from drill_twin.model.modal import natural_frequencies
from drill_twin.model.params import Params, check_number, load_params, read_yaml
from drill_twin.model.simulator import STARTS, Simulator
from drill_twin.model.top_drive import ControlledRun, grid_period
from drill_twin.pipeline.pool import pooled_map

__all__ = ['StudySpec', 'ScenarioSpec', 'load_spec', 'default_spec_path', 'run_study',
           'format_table', 'main', 'QUICK']

_KEYS = {'config', 'duration', 'settle_time', 'start', 'runs', 'perturbation', 'control_period',
         'limits', 'scenarios', 'laws'}
#: --quick: short runs, two per ensemble (for tests and a look at the figures)
QUICK = {'duration': 6.0, 'settle_time': 2.0, 'runs': 2}
_TAIL = 10.0        # [s] shown in the time figures
_FIG_EVERY = 0.01   # [s] figure sampling
_DPI = 110          # [dots/in] of the figures


def default_spec_path() -> Path:
    """`config/controllers.yaml` beside the default parameter file."""
    from drill_twin.model.params import default_config_path
    return default_config_path().parent / 'controllers.yaml'


@dataclass(frozen=True)
class ScenarioSpec:
    """One scenario: name, parameters (the inertia drive set), text, and the drive's overrides.

    `drive` is merged into every law's mapping on this scenario (e.g. ``{Z_p: 298.57}``: tune
    the laws for the real pipe rather than the model's sqrt(alpha) Z_p at alpha < 1).
    """

    name: str
    params: Params
    text: str = ''
    drive: dict = field(default_factory=dict)


@dataclass(frozen=True)
class StudySpec:
    """A controllers study: scenarios, laws (mappings of `drive_law_from_dict`), the runs."""

    scenarios: tuple[ScenarioSpec, ...]
    laws: tuple[dict, ...]
    duration: float
    settle_time: float
    start: str
    runs: int
    perturbation: float
    control_period: float
    limits: MotorLimits = field(default_factory=MotorLimits)


def _number(key: str, value: Any, low: float, high: float) -> float:
    return check_number(key, value, low=low, high=high)


def load_spec(path: str | Path | None = None, overrides: Optional[dict] = None) -> StudySpec:
    """Read a study file (default `config/controllers.yaml`); `overrides` replace its top keys."""
    path = Path(path) if path is not None else default_spec_path()
    raw = read_yaml(path, 'scenario')
    if not isinstance(raw, dict):
        raise ConfigError('scenario', str(path), 'a YAML mapping (config/controllers.yaml)')
    raw = {**raw, **{k: v for k, v in (overrides or {}).items() if v is not None}}
    for key in raw:
        if key not in _KEYS:
            raise ConfigError(key, raw[key], 'one of ' + ', '.join(sorted(_KEYS)))
    from drill_twin.model.params import default_config_path
    base = Path(path).parent / raw['config'] if 'config' in raw else default_config_path()
    limits = MotorLimits.from_dict(raw.get('limits'))
    start = raw.get('start', 'paper')
    if start not in STARTS:
        raise ConfigError('start', start, ' | '.join(STARTS))
    runs = raw.get('runs', 4)
    if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= 1000:
        raise ConfigError('runs', runs, 'an integer in [1, 1000]')
    spec = StudySpec(_scenarios(raw.get('scenarios'), base, limits), _laws(raw.get('laws')),
                     _number('duration', raw.get('duration', 60.0), 1e-2, 1e5),
                     _number('settle_time', raw.get('settle_time', 20.0), 0.0, 1e5),
                     start, runs, _number('perturbation', raw.get('perturbation', 1e-6), 0, 1),
                     _number('control_period', raw.get('control_period', 2e-3), 1e-3, 1e-2),
                     limits)
    for law in spec.laws:   # every law builds on every scenario before anything runs
        for sc in spec.scenarios:
            _build_law({**law, **sc.drive}, sc.params, spec, Simulator(sc.params))
    return spec


def _scenarios(listed: Any, base: Path, limits: MotorLimits) -> tuple[ScenarioSpec, ...]:
    """Read the study's scenarios: each a name, parameter overrides (inertia drive), text, drive."""
    scenarios = []
    for i, sc in enumerate(listed or []):
        if not isinstance(sc, dict) or 'name' not in sc:
            raise ConfigError(f'scenarios[{i}]', sc, 'a mapping with name, overrides, text')
        over = dict(sc.get('overrides') or {})
        over.update(top_drive='inertia', tau_min=limits.tau_min, tau_max=limits.tau_max)
        drive = sc.get('drive') or {}
        if not isinstance(drive, dict):
            raise ConfigError(f'scenarios[{i}].drive', drive, 'a mapping of law keys')
        scenarios.append(ScenarioSpec(str(sc['name']), load_params(base, over),
                                      str(sc.get('text', '')), dict(drive)))
    if not scenarios:
        raise ConfigError('scenarios', listed, 'at least one scenario')
    return tuple(scenarios)


def _laws(listed: Any) -> tuple[dict, ...]:
    """Read the study's laws: each a mapping with a law (and name, tuning, ...)."""
    laws = []
    for i, law in enumerate(listed or []):
        if not isinstance(law, dict) or 'law' not in law:
            raise ConfigError(f'laws[{i}]', law, 'a mapping with law (and name, tuning, ...)')
        laws.append(dict(law))
    if not laws:
        raise ConfigError('laws', listed, 'at least one law')
    return tuple(laws)


def _law_name(law: dict) -> str:
    return str(law.get('name', law['law']))


def _build_law(law: dict, p: Params, spec: StudySpec, sim: Simulator):
    """Build the drive law of mapping `law` on `p` (None for 'ideal') at a period `sim` samples."""
    if law['law'] == 'ideal':
        return None
    raw = {k: v for k, v in law.items() if k != 'name'}
    raw['period'] = grid_period(sim, float(raw.get('period', spec.control_period)))
    raw.setdefault('limits', {'tau_min': spec.limits.tau_min, 'tau_max': spec.limits.tau_max,
                              'speed_max': spec.limits.speed_max})
    return drive_law_from_dict(raw, p)


def _one_run(task: tuple) -> dict:
    """Run one (scenario, law, run index); return its metrics and, for run 0, figure data."""
    spec, s_index, law, i = task
    sc = spec.scenarios[s_index]
    p = sc.params.replace(settle_time=spec.settle_time)
    ideal = law['law'] == 'ideal'
    if ideal:
        p = p.replace(top_drive='ideal')
    pert = spec.perturbation * (i + 1)
    sim = Simulator(p, spec.start, pert)
    period = grid_period(sim, spec.control_period)
    out: dict[str, Any] = {'scenario': sc.name, 'law': _law_name(law), 'run': i}
    t0 = time.perf_counter()
    try:
        if ideal:
            traj = sim.run(spec.duration, period)
            sat = ((traj['motor_torque'] < p.tau_min) | (traj['motor_torque'] > p.tau_max))
        else:
            drive_law = _build_law({**law, **sc.drive}, p, spec, sim)
            period = drive_law.period
            traj = ControlledRun(sim, drive_law).run(spec.duration)
            sat = traj.saturated
    except ModelError as exc:
        out['error'] = str(exc)
        return out
    out['wall_time'] = time.perf_counter() - t0
    m = metrics_of(traj)
    win = traj.t > m.window[0] - 1e-12
    tm = traj['motor_torque'][win]
    out.update(period=period, severity=m.severity, stick_fraction=m.stick_fraction,
               omega_mean=m.omega_mean, rop_mean=m.rop_mean, mse_mean=m.mse_mean,
               dominant_frequency_hz=m.dominant_frequency_hz, omega_max=m.omega_max,
               motor_torque_min=float(np.min(tm)), motor_torque_max=float(np.max(tm)),
               saturation_fraction=float(np.mean(sat[win])),
               theta_dot_ptp=float(np.ptp(traj['theta_dot'][win])))
    if i == 0:
        keep = max(1, int(round(_FIG_EVERY / period)))
        tail = traj.t > traj.t[-1] - _TAIL
        sp = spectrum(traj.t, traj['omega'], t_start=m.window[0])
        out['figure'] = {'t': traj.t[tail][::keep], 'omega': traj['omega'][tail][::keep],
                         'theta_dot': traj['theta_dot'][tail][::keep],
                         'motor_torque': traj['motor_torque'][tail][::keep],
                         'spectrum': sp}
    return out


_STATS = ('severity', 'stick_fraction', 'omega_mean', 'rop_mean', 'mse_mean',
          'dominant_frequency_hz', 'omega_max', 'saturation_fraction', 'theta_dot_ptp')


def _combine(spec: StudySpec, s_index: int, law: dict, runs: list[dict]) -> dict:
    """One record per scenario and law: ensemble means, standard errors, |r| of the law."""
    sc = spec.scenarios[s_index]
    p = sc.params
    ok = [r for r in runs if 'error' not in r]
    rec: dict[str, Any] = {'scenario': sc.name, 'text': sc.text, 'model': p.model,
                           'alpha': p.alpha if p.model == 'M2' else None,
                           'M1_stiffness': p.M1_stiffness if p.model == 'M1' else None,
                           'describe': describe(p), 'law': _law_name(law),
                           'drive': dict(sc.drive),
                           'limits': {'tau_min': p.tau_min, 'tau_max': p.tau_max},
                           'runs': len(runs), 'runs_failed': len(runs) - len(ok),
                           'errors': [r['error'] for r in runs if 'error' in r],
                           'duration': spec.duration, 'settle_time': spec.settle_time,
                           'control_period': ok[0]['period'] if ok else None}
    for key in _STATS:
        x = np.array([r[key] for r in ok], dtype=float)
        rec[key] = float(np.mean(x)) if x.size else math.nan
        rec[key + '_se'] = float(np.std(x, ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan
    rec['motor_torque_min'] = min((r['motor_torque_min'] for r in ok), default=math.nan)
    rec['motor_torque_max'] = max((r['motor_torque_max'] for r in ok), default=math.nan)
    rec['rop_mean_m_per_h'] = rec['rop_mean'] * 3600.0
    f1 = float(natural_frequencies(p, 1)[0])
    rec['first_mode_hz'] = f1
    rec['wall_time'] = float(sum(r.get('wall_time', 0.0) for r in runs))
    return rec


def _reflections(spec: StudySpec, records: list[dict]) -> None:
    """Add |r| at the first mode and at the ideal run's stick-slip frequency to each record."""
    ideal_f = {r['scenario']: r['dominant_frequency_hz'] for r in records if r['law'] == 'ideal'}
    by_name = {sc.name: (i, sc) for i, sc in enumerate(spec.scenarios)}
    laws = {_law_name(law): law for law in spec.laws}
    for rec in records:
        i, sc = by_name[rec['scenario']]
        f_ss = ideal_f.get(rec['scenario'], rec['dominant_frequency_hz'])
        rec['stick_slip_hz'] = f_ss
        law = laws[rec['law']]
        if law['law'] == 'ideal':
            rec['r_first_mode'] = rec['r_stick_slip'] = 1.0
            continue
        p = sc.params
        drive = _build_law({**law, **sc.drive}, p, spec, Simulator(p))
        Zp = pipe_impedance(p)
        rec['r_first_mode'] = float(abs(reflection_coefficient(drive, rec['first_mode_hz'], Zp,
                                                               sampled=True)))
        rec['r_stick_slip'] = (float(abs(reflection_coefficient(drive, f_ss, Zp, sampled=True)))
                               if math.isfinite(f_ss) and f_ss > 0 else math.nan)


def run_study(spec_path: str | Path | None = None, out_dir: str | Path | None = 'out/controllers',
              duration: Optional[float] = None, runs: Optional[int] = None, quick: bool = False,
              jobs: int = 1, figures: bool = True,
              progress: Optional[Callable[[int, int], None]] = None) -> list[dict]:
    """Run the study of `spec_path`; return one record per scenario and law (module docstring).

    `duration` [s] and `runs` override the file's; `quick` takes `QUICK` (short runs, two per
    ensemble); `jobs` worker processes (1: in this process); figures (and ``table.txt``,
    ``records.json``) go to `out_dir` unless `figures` is False or `out_dir` is None.
    `progress(done, total)` after each run.
    """
    over: dict[str, Any] = dict(QUICK) if quick else {}
    if duration is not None:
        over['duration'] = duration
    if runs is not None:
        over['runs'] = runs
    spec = load_spec(spec_path, over)
    if spec.settle_time >= spec.duration:
        raise ConfigError('settle_time', spec.settle_time, f'< duration = {spec.duration:g} s')
    tasks = [(spec, s, law, i) for s in range(len(spec.scenarios)) for law in spec.laws
             for i in range(spec.runs)]
    results: list[dict] = []
    if jobs > 1:
        pooled_map(_one_run, tasks, jobs, results, progress)
    else:
        for task in tasks:
            results.append(_one_run(task))
            if progress:
                progress(len(results), len(tasks))
    records, figs = [], {}
    for s in range(len(spec.scenarios)):
        for law in spec.laws:
            name = _law_name(law)
            runs_ = [r for r in results if r['scenario'] == spec.scenarios[s].name
                     and r['law'] == name]
            records.append(_combine(spec, s, law, runs_))
            fig = next((r['figure'] for r in runs_ if 'figure' in r), None)
            if fig is not None:
                figs[(spec.scenarios[s].name, name)] = fig
    _reflections(spec, records)
    if figures and out_dir is not None:
        out = Path(out_dir)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError('--out', str(out), f'a writable directory ({exc.strerror})') from None
        for sc in spec.scenarios:
            _figures(sc, [(law, figs[(sc.name, law)]) for law in map(_law_name, spec.laws)
                          if (sc.name, law) in figs], out)
        (out / 'table.txt').write_text(format_table(records) + '\n')
        (out / 'records.json').write_text(json.dumps(json_ready(records), indent=1) + '\n')
    return records


# -- figures --------------------------------------------------------------------------------------
def _figures(sc: ScenarioSpec, runs: Sequence[tuple[str, dict]], out: Path) -> list[Path]:
    """Bit and top-drive speed, motor torque and spectra of one scenario, one line per law."""
    from drill_twin.analysis.plots import new_figure, save_figure

    if not runs:
        return []
    paths = []
    n = len(runs)
    fig, axes = new_figure(n, (9.0, 1.6 * n + 0.8))
    for ax, (name, f) in zip(axes, runs):
        ax.plot(f['t'], f['omega'], lw=0.8, label='bit ω')
        ax.plot(f['t'], f['theta_dot'], lw=0.8, label='top drive Θ̇')
        ax.set_ylabel('rad/s')
        ax.set_title(name, fontsize=9, loc='left')
        ax.grid(alpha=0.3)
    axes[0].legend(loc='upper right', fontsize=8)
    axes[-1].set_xlabel('t [s]')
    fig.suptitle(f'{sc.name}: bit and top-drive speed ({sc.text})', fontsize=10)
    paths.append(save_figure(fig, out / f'{sc.name}_speeds.png', _DPI))

    fig, (ax,) = new_figure(1, (9.0, 4.5))
    for name, f in runs:
        ax.plot(f['t'], np.asarray(f['motor_torque']) / 1e3, lw=0.8, label=name)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('motor torque [kN m]')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f'{sc.name}: motor torque (ideal: the torque that keeps the imposed speed)',
                 fontsize=10)
    paths.append(save_figure(fig, out / f'{sc.name}_motor_torque.png', _DPI))

    fig, (ax,) = new_figure(1, (9.0, 4.5))
    for name, f in runs:
        sp = f['spectrum']
        sel = sp.freq <= 10.0
        ax.semilogy(sp.freq[sel], np.maximum(sp.amplitude[sel], 1e-6), lw=0.8, label=name)
    ax.set_xlabel('f [Hz]')
    ax.set_ylabel('amplitude of bit ω [rad/s]')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f'{sc.name}: bit-speed spectra (settled window)', fontsize=10)
    paths.append(save_figure(fig, out / f'{sc.name}_spectra.png', _DPI))
    return paths


# -- table ----------------------------------------------------------------------------------------
def format_table(records: Sequence[dict]) -> str:
    """Format the study's table: one line per scenario and law (ensemble means)."""
    head = (f'{"scenario":<14} {"law":<19} {"severity":>8} {"stick":>6} {"mean ω":>7} '
            f'{"ROP":>6} {"MSE":>6} {"τm min":>7} {"τm max":>7} {"sat":>6} {"f_ss":>6} '
            f'{"|r| f1":>7} {"|r| f_ss":>8}')
    units = (f'{"":<14} {"":<19} {"[-]":>8} {"[%]":>6} {"[rad/s]":>7} {"[m/h]":>6} '
             f'{"[MPa]":>6} {"[kN m]":>7} {"[kN m]":>7} {"[%]":>6} {"[Hz]":>6} {"":>7} {"":>8}')
    lines = [head, units]
    for r in records:
        if r['runs_failed'] == r['runs']:
            lines.append(f'{r["scenario"]:<14} {r["law"]:<19} every run failed: '
                         f'{r["errors"][0] if r["errors"] else ""}')
            continue
        lines.append(
            f'{r["scenario"]:<14} {r["law"]:<19} {r["severity"]:8.3f} '
            f'{100 * r["stick_fraction"]:6.1f} {r["omega_mean"]:7.2f} '
            f'{r["rop_mean_m_per_h"]:6.1f} {r["mse_mean"] / 1e6:6.0f} '
            f'{r["motor_torque_min"] / 1e3:7.1f} {r["motor_torque_max"] / 1e3:7.1f} '
            f'{100 * r["saturation_fraction"]:6.1f} {r["stick_slip_hz"]:6.3f} '
            f'{r["r_first_mode"]:7.4f} {r["r_stick_slip"]:8.4f}'
            + (f'  ({r["runs_failed"]} of {r["runs"]} runs failed)' if r['runs_failed'] else ''))
    return '\n'.join(lines)


# -- command line ---------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the arguments of ``drill-twin controllers``.

    Also ``python -m drill_twin.apps.controllers``.
    """
    parser.add_argument('scenario', nargs='?', default=None,
                        help='study file (default config/controllers.yaml)')
    parser.add_argument('--out', default='out/controllers',
                        help='output directory for figures, table.txt, records.json '
                             '(default out/controllers)')
    parser.add_argument('--duration', type=float, help='simulated time of every run [s]')
    parser.add_argument('--runs', type=int, help='perturbed runs per scenario and law')
    parser.add_argument('--quick', action='store_true',
                        help=f'short runs for a smoke test ({QUICK["duration"]:g} s, '
                             f'{QUICK["runs"]} runs each)')
    parser.add_argument('--jobs', type=int, default=2, help='worker processes (default 2)')
    parser.add_argument('--no-figures', action='store_true', help='write no files')
    parser.add_argument('--json', action='store_true',
                        help='print one JSON record per scenario and law instead of the table')
    parser.set_defaults(func=run_args)
    return parser


def run_args(args: argparse.Namespace) -> int:
    """Run the study as the parsed arguments say; print the table or JSON records."""
    from drill_twin.apps.sweep.summary import Progress
    line: list[Progress] = []
    started = time.monotonic()

    def progress(done: int, total: int) -> None:
        # redrawn on a terminal, a line every 10 s otherwise (a log, CI): the sweep's progress
        if not line:
            line.append(Progress(total, 0, enabled=not args.json, label='controllers'))
            line[0].t0 = started
        line[0].update(done, 0, min(max(1, args.jobs), total - done))
        if done == total:
            line[0].finish()

    t0 = time.perf_counter()
    records = run_study(args.scenario, None if args.no_figures else args.out, args.duration,
                        args.runs, args.quick, max(1, args.jobs), not args.no_figures, progress)
    if args.json:
        for rec in records:
            print(json.dumps(json_ready(rec)))
    else:
        print(format_table(records))
        print(f'(ensemble means over t > settle_time; motor limits '
              f'[{records[0]["limits"]["tau_min"] / 1e3:g}, '
              f'{records[0]["limits"]["tau_max"] / 1e3:g}] kN m; |r| the torque reflection '
              f'at the first mode f1 and at the ideal drive\'s stick-slip frequency f_ss; '
              f'{time.perf_counter() - t0:.1f} s)')
        if not args.no_figures:
            print(f'figures, table.txt, records.json: {args.out}')
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m drill_twin.apps.controllers [SCENARIO] [--out DIR] [--quick] [--json]``."""
    parser = add_arguments(argparse.ArgumentParser(
        prog='drill-twin controllers',
        description='surface control laws against stick-slip on the twin, in batch'))
    args = parser.parse_args(argv)
    return run_command('drill-twin controllers', lambda: run_args(args))


if __name__ == '__main__':
    sys.exit(main())

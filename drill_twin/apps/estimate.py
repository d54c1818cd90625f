"""The virtual downhole sensor offline (``drill-twin estimate BAG_OR_CSV``): estimate.csv, figure.

Input: a rosbag2 bag, of which only ``<ns>/top_drive/measurement`` (sensor_msgs/JointState,
joints top_drive and torque_sub: `interface.messages.drive_measurement_values`) is read, or a
rig CSV whose columns are named with their units in brackets: ``t [s]``, ``theta_dot [rad/s]``
or ``[rpm]``, ``surface_torque [N m]`` or ``[kN m]``, optionally ``motor_torque`` (the same
torque units), ``omega [rad/s]`` (the truth, to score against) and ``rop [m/s | m/h | ft/h]``
(the block's speed, which ``drill-twin calibrate`` uses on bottom; the estimator does not).
The string is the one of ``--config`` (default config/paper.yaml), never the bag's own topics:
a bag stripped to the measurement gives the same estimate as the full one. Where the bag also
holds the truth (``<ns>/joint_states``' bit at its stamps, else ``<ns>/bit/angular_speed`` at
its log time) the errors are reported (`estimation.score`).

The sensors' noise, which the hindcast's std needs, is ``--torque-noise`` / ``--speed-noise``
or else estimated from the data (`noise_level`); their latency is ``--delay``.
Problems in the stream are one line each on stderr (`estimation.stream.check_stream`); the
estimate is invalid over them (``valid`` = 0, NaN).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from drill_twin.errors import BagError, ConfigError

__all__ = ['EstimateRun', 'read_input', 'read_csv', 'read_bag', 'run_estimate', 'noise_level',
           'add_arguments', 'CSV_COLUMNS']

#: accepted CSV columns: name -> {unit: factor to SI}
CSV_COLUMNS = {'t': {'s': 1.0},
               'theta_dot': {'rad/s': 1.0, 'rpm': 2.0 * math.pi / 60.0},
               'surface_torque': {'N m': 1.0, 'kN m': 1e3},
               'motor_torque': {'N m': 1.0, 'kN m': 1e3},
               'omega': {'rad/s': 1.0, 'rpm': 2.0 * math.pi / 60.0},
               'rop': {'m/s': 1.0, 'm/h': 1.0 / 3600.0, 'ft/h': 0.3048 / 3600.0}}
_REQUIRED = ('t', 'theta_dot', 'surface_torque')
_HEADER = re.compile(r'^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\[(.*)\])?\s*$')
_OUTPUT = (('t', 's'), ('valid', '-'), ('t_hind', 's'), ('hind_omega', 'rad/s'),
           ('hind_T', 'N m'), ('hind_std_omega', 'rad/s'), ('hind_std_T', 'N m'),
           ('now_omega', 'rad/s'), ('now_T', 'N m'), ('now_std_omega', 'rad/s'),
           ('now_std_T', 'N m'), ('regime', '-'), ('hind_regime', '-'), ('severity', '-'))


def noise_level(x, block: int = 50, quantile: float = 25.0) -> float:
    """Std of white noise on `x`: a low quantile over blocks of their second differences' MAD.

    Per block of `block` samples MAD / 0.6745 / sqrt(6) (white noise of std s has second
    differences of std sqrt(6) s); the `quantile`-th percentile over the blocks keeps the quiet
    stretches, where the signal's own curvature does not count. A signal busy up to the Nyquist
    frequency everywhere (6 Hz stick-slip read at 100 Hz) is taken for noise: give the sensors'
    figures then (``--torque-noise``, ``--speed-noise``). NaN are ignored.
    """
    import numpy as np
    d2 = np.diff(np.asarray(x, dtype=np.float64), 2)
    d2 = d2[np.isfinite(d2)]
    if d2.size == 0:
        return 0.0
    n = max(1, d2.size // block)
    blocks = d2[:n * block].reshape(n, -1) if d2.size >= block else d2.reshape(1, -1)
    mad = np.median(np.abs(blocks - np.median(blocks, axis=1, keepdims=True)), axis=1)
    return float(np.percentile(mad, quantile) / 0.6745 / math.sqrt(6.0))


def read_csv(path: Path):
    """(SurfaceStream, truth (t, omega) or None) of a rig CSV (module docstring)."""
    import numpy as np
    from drill_twin.estimation.stream import SurfaceStream
    try:
        lines = path.read_text(encoding='utf-8').splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError('input', str(path), f'a readable UTF-8 CSV file ({exc})') from None
    lines = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith('#')]
    if len(lines) < 2:
        raise ConfigError('input', str(path), 'a CSV with a header line and samples')
    names, factors = [], []
    for col in lines[0].split(','):
        m = _HEADER.match(col)
        if not m:
            raise ConfigError('CSV column', col.strip(), 'NAME [UNIT], e.g. t [s]')
        name, unit = m.group(1), (m.group(2) or '').strip()
        if name in CSV_COLUMNS:
            if unit not in CSV_COLUMNS[name]:
                raise ConfigError(f'CSV column {name}', unit or 'no unit',
                                  ' | '.join(f'[{u}]' for u in CSV_COLUMNS[name]))
            factors.append(CSV_COLUMNS[name][unit])
        else:
            factors.append(None)   # another column: not read
        names.append(name)
    for need in _REQUIRED:
        if need not in names:
            raise ConfigError('CSV columns', ', '.join(names),
                              'the columns t [s], theta_dot [rad/s | rpm], surface_torque '
                              '[N m | kN m] (optionally motor_torque, omega, rop)')
    data = np.full((len(lines) - 1, len(names)), np.nan)
    for i, line in enumerate(lines[1:]):
        cells = line.split(',')
        if len(cells) != len(names):
            raise ConfigError(f'CSV line {i + 2}', line[:60], f'{len(names)} comma-separated '
                              'values, as the header')
        for j, cell in enumerate(cells):
            if factors[j] is None:
                continue
            text = cell.strip()
            try:
                data[i, j] = float(text) if text else math.nan
            except ValueError:
                raise ConfigError(f'CSV line {i + 2} {names[j]}', text, 'a number (or empty / '
                                  'nan for a missing value)') from None
    cols = {n: data[:, j] * factors[j] for j, n in enumerate(names) if factors[j] is not None}
    stream = SurfaceStream(t=cols['t'], theta_dot=cols['theta_dot'],
                           surface_torque=cols['surface_torque'],
                           motor_torque=cols.get('motor_torque'), rop=cols.get('rop'),
                           source=str(path))
    truth = (cols['t'], cols['omega']) if 'omega' in cols else None
    return stream, truth


def _find(topics, suffix: str, type_name: str) -> Optional[str]:
    hits = sorted(name for name, info in topics.items()
                  if (name == suffix or name.endswith('/' + suffix))
                  and info.type_name == type_name)
    if not hits:
        return None
    return '/drill/' + suffix if '/drill/' + suffix in hits else hits[0]


def _truth(reader, topics):
    """(t, bit speed) of the bag's truth: joint_states' bit at its stamps, else None.

    A bag without joint_states falls back to bit/angular_speed, a Float64 without a stamp, at
    its log time (0-20 ms behind the simulated time of a live recording).
    """
    import numpy as np
    from drill_twin.bag import deserialize
    from drill_twin.interface import topics as T
    from drill_twin.interface.messages import joint_values, seconds_of
    tt, ww = [], []
    stamped = _find(topics, T.JOINT_STATES, 'sensor_msgs/msg/JointState')
    if stamped is not None:
        for rec in reader.records([stamped]):
            msg = deserialize(rec.data, rec.type_name)
            w = joint_values(msg).get('omega')
            if w is not None:
                tt.append(seconds_of(msg.header.stamp))
                ww.append(w)
    if len(tt) < 2:
        tt, ww = [], []
        unstamped = _find(topics, 'bit/angular_speed', 'std_msgs/msg/Float64')
        for rec in reader.records([unstamped] if unstamped else []):
            tt.append(rec.log_time_ns * 1e-9)
            ww.append(deserialize(rec.data, rec.type_name).data)
    if len(tt) < 2:
        return None
    order = np.argsort(tt, kind='stable')
    return np.asarray(tt)[order], np.asarray(ww)[order]


def read_bag(path: Path):
    """(SurfaceStream, truth (t, omega) or None) of a bag's top_drive/measurement."""
    import numpy as np
    from drill_twin.bag import BagReader, deserialize
    from drill_twin.estimation.stream import SurfaceStream
    from drill_twin.interface import topics as T
    from drill_twin.interface.messages import drive_measurement_values
    with BagReader(path) as reader:
        topics = reader.topics
        topic = _find(topics, T.DRIVE_MEASUREMENT, 'sensor_msgs/msg/JointState')
        if topic is None:
            raise BagError(path, f'has no {T.DRIVE_MEASUREMENT} (sensor_msgs/JointState), the '
                           'surface measurement the estimator reads; topics: '
                           + (', '.join(sorted(topics)) or 'none'))
        t, w, ts, tm, th = [], [], [], [], []
        for rec in reader.records([topic]):
            msg = deserialize(rec.data, rec.type_name)
            got = drive_measurement_values(msg)
            if got is None:
                continue
            stamp, m = got
            t.append(stamp)
            w.append(m['theta_dot'])
            ts.append(m.get('surface_torque', math.nan))
            tm.append(m.get('motor_torque', math.nan))
            th.append(msg.position[0] if len(msg.position) else math.nan)
        truth = _truth(reader, topics)
    if not t:
        raise BagError(path, f'{topic}: no message with a top_drive speed')
    if all(math.isnan(x) for x in ts):
        raise BagError(path, f'{topic}: no torque_sub effort (the string torque at the top)')
    stream = SurfaceStream(t=np.asarray(t), theta_dot=np.asarray(w), surface_torque=np.asarray(ts),
                           motor_torque=np.asarray(tm), theta=np.asarray(th), source=topic)
    return stream, truth


def read_input(path: str | Path):
    """(SurfaceStream, truth or None) of a bag (directory, metadata.yaml, .mcap) or a CSV."""
    path = Path(path)
    if not path.exists():
        raise ConfigError('input', str(path), 'an existing bag or CSV file')
    if path.is_file() and path.suffix.lower() == '.csv':
        return read_csv(path)
    return read_bag(path)


@dataclass
class EstimateRun:
    """What `run_estimate` did: the estimate, its files, errors against the truth if any."""

    source: str
    samples: int
    valid_fraction: float
    lag: float
    notes: list
    files: dict
    errors: dict = field(default_factory=dict)
    noise: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-ready (NaN as None)."""
        from drill_twin.pipeline.batch import json_ready
        return json_ready(self.__dict__.copy())

    def format(self) -> str:
        """Text summary."""
        out = [f'{self.source}: {self.samples} samples, {100 * self.valid_fraction:.1f} % '
               f'estimated; hindcast lag T + delay = {self.lag:.4f} s; sensor noise '
               f'({self.noise["source"]}) torque {self.noise["torque"]:.4g} N m, speed '
               f'{self.noise["speed"]:.4g} rad/s']
        for name, s in self.errors.items():
            out.append(f'{name:9s} bit-speed RMS {s["rms_pct"]:.2f} % of Omega0, stick '
                       f'precision {s["precision"]:.3f} recall {s["recall"]:.3f}, onset delay '
                       f'median {s["onset_median"]:.3f} s, severity error '
                       f'{s["severity_error"]:.3f}')
        out.append('written: ' + ', '.join(str(p) for p in self.files.values()))
        return '\n'.join(out)


def _write_csv(path: Path, est) -> None:
    import numpy as np
    cols = [np.asarray(getattr(est, name), dtype=np.float64) for name, _ in _OUTPUT]
    header = ','.join(f'{n} [{u}]' for n, u in _OUTPUT)
    np.savetxt(path, np.column_stack(cols), delimiter=',', header=header, comments='',
               fmt='%.9g')


def _figure(path: Path, est, stream, truth) -> None:
    from drill_twin.analysis.plots import new_figure, save_figure
    fig, (ax,) = new_figure(1)
    if truth is not None:
        ax.plot(truth[0], truth[1], 'k-', lw=1.2, label='truth (the bag\'s bit speed)')
    ax.plot(est.t, est.now_omega, '-', color='tab:red', lw=0.9, label='nowcast')
    ax.fill_between(est.t, est.now_omega - 2 * est.now_std_omega,
                    est.now_omega + 2 * est.now_std_omega, color='tab:red', alpha=0.15, lw=0,
                    label='nowcast +- 2 std')
    ax.plot(est.t_hind, est.hind_omega, '-', color='tab:blue', lw=0.7,
            label='hindcast (at t - T)')
    ax.plot(stream.t, stream.theta_dot, ':', color='tab:gray', lw=0.9, label='surface speed')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('bit speed [rad/s]')
    ax.set_title(f'virtual downhole sensor: {stream.source}')
    ax.legend(loc='upper right', fontsize=7, ncol=2)
    save_figure(fig, path)


def run_estimate(path: str | Path, config: Optional[str] = None, out: str = 'out/estimate',
                 delay: float = 0.0, members: int = 4, warn=None,
                 torque_noise: Optional[float] = None,
                 speed_noise: Optional[float] = None) -> EstimateRun:
    """Estimate the bit from the input's surface measurement; write estimate.csv, estimate.png.

    `warn(line)` gets each problem found in the input (one line each). The sensors' noise
    [N m, rad/s] is estimated from the data (`noise_level`) unless given.
    """
    from drill_twin.estimation.estimator import EstimatorConfig, estimate
    from drill_twin.estimation.score import score
    from drill_twin.model.params import load_params
    p = load_params(config)
    stream, truth = read_input(path)
    noise = {'torque': noise_level(stream.surface_torque) if torque_noise is None
             else torque_noise,
             'speed': noise_level(stream.theta_dot) if speed_noise is None else speed_noise}
    noise['source'] = ('estimated from the data' if torque_noise is None and speed_noise is None
                       else 'given' if torque_noise is not None and speed_noise is not None
                       else 'given and estimated')
    cfg = EstimatorConfig(delay=delay, members=members, torque_noise=noise['torque'],
                          speed_noise=noise['speed'])
    est = estimate(stream, p, cfg)
    for line in est.notes:
        if warn is not None:
            warn(line)
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    files = {'csv': outdir / 'estimate.csv', 'figure': outdir / 'estimate.png'}
    _write_csv(files['csv'], est)
    _figure(files['figure'], est, stream, truth)
    errors = {}
    if truth is not None and est.valid.any():
        kw = dict(omega_nominal=p.Omega0, omega_stick=p.omega_stick,
                  settle=float(stream.t[0]) + 2.0 * est.lag, window=p.severity_window)
        for name, about, w in (('nowcast', est.t, est.now_omega),
                               ('hindcast', est.t_hind, est.hind_omega)):
            errors[name] = score(est.t, about, w, truth[0], truth[1], **kw).as_dict()
    return EstimateRun(source=str(path), samples=int(est.t.size),
                       valid_fraction=float(est.valid.mean()), lag=est.lag, notes=est.notes,
                       files={k: str(v) for k, v in files.items()}, errors=errors, noise=noise)


def _cmd(args: argparse.Namespace) -> int:
    def warn(line: str) -> None:
        print(f'drill-twin estimate: warning: {line}', file=sys.stderr)
    result = run_estimate(args.input, args.config, args.out, args.delay, args.members, warn,
                          args.torque_noise, args.speed_noise)
    if args.json:
        print(json.dumps(result.as_dict(), indent=2))
    else:
        print(result.format())
    return 0


def add_arguments(sp: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``drill-twin estimate`` to parser `sp`."""
    sp.set_defaults(func=_cmd)
    sp.add_argument('input', metavar='BAG_OR_CSV', help='a bag with top_drive/measurement, or '
                    'a rig CSV (t [s], theta_dot [rad/s | rpm], surface_torque [N m | kN m])')
    sp.add_argument('--config', help='the string: parameter file (default config/paper.yaml)')
    sp.add_argument('--out', default='out/estimate', help='output directory (default '
                    'out/estimate)')
    sp.add_argument('--delay', type=float, default=0.0,
                    help='known latency of the readings [s] (default 0)')
    sp.add_argument('--members', type=int, default=4,
                    help='ensemble members beside the given model (default 4)')
    sp.add_argument('--torque-noise', type=float, metavar='N_M',
                    help='std of the torque reading [N m] (default: estimated from the data)')
    sp.add_argument('--speed-noise', type=float, metavar='RAD_S',
                    help='std of the speed reading [rad/s] (default: estimated from the data)')
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    return sp

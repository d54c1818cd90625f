"""`drill-twin`: one command over the twin (batch runs, natural frequencies, benchmarks, bags).

Each subcommand parses its arguments, makes one library call and prints; a `DrillTwinError` becomes
one line on stderr and exit code 2. Figures go to stdout, progress to stderr; `--json` prints
machine-readable output instead.
"""
from __future__ import annotations

import argparse
import atexit
import gc
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

from drill_twin.errors import run_command

__all__ = ['main']


class _Progress:
    """Progress of a long run on stderr.

    A bar redrawn on a terminal (at most every 0.2 s); else (a log, CI) a plain line every 5 s,
    and at the end of a run that took that long.
    """

    def __init__(self, label: str, enabled: bool = True, unit: str = 's simulated') -> None:
        self.label, self.enabled, self._last, self.unit = label, enabled, 0.0, unit
        self.tty = sys.stderr.isatty()
        self._started = time.monotonic()

    def __call__(self, done: float, total: float) -> None:
        now = time.monotonic()
        every = 0.2 if self.tty else 5.0
        if not self.enabled or now - (self._last or self._started) < every and (
                done < total or not self.tty and not self._last):
            return
        self._last = now
        if self.tty:
            filled = int(30 * done / total)
            count = (f'{done:7.1f}/{total:.1f} s' if self.unit == 's simulated'
                     else f'{done:g}/{total:g} {self.unit}')
            sys.stderr.write(f'\r{self.label} [{"#" * filled}{"." * (30 - filled)}] {count}')
            if done >= total:
                sys.stderr.write('\n')
        else:
            count = (f'{done:.1f} of {total:.1f} s simulated' if self.unit == 's simulated'
                     else f'{done:g} of {total:g} {self.unit}')
            sys.stderr.write(f'{self.label}: {count}, {now - self._started:.0f} s elapsed\n')
        sys.stderr.flush()


def _params(args: argparse.Namespace):
    from drill_twin.model.params import load_params, parse_overrides

    overrides = parse_overrides(args.set)
    if getattr(args, 'model', None):
        overrides['model'] = args.model
    if getattr(args, 'alpha', None) is not None:
        overrides['alpha'] = args.alpha
    return load_params(args.config, overrides)


def _output_dir(path: str | Path, key: str = '--out') -> Path:
    """Create output directory `path` (and its parents) now, or refuse it with one line."""
    import os

    from drill_twin.errors import ConfigError
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ConfigError(key, str(out), 'a directory (this is a file)')
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(key, str(out), f'a directory that can be created ({exc.strerror})') \
            from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ConfigError(key, str(out), 'a writable directory')
    return out


def _new_bag(path: str | Path | None, overwrite: bool = False) -> None:
    """Refuse a bag path that exists (unless `overwrite`) before anything is run or written."""
    from drill_twin.errors import BagError
    if path is not None and Path(path).exists() and not overwrite:
        raise BagError(path, 'already exists (choose another path, or --overwrite)')


def _print_json(obj) -> None:
    from drill_twin.pipeline.batch import json_ready
    print(json.dumps(json_ready(obj), indent=2))


def _show(result, as_json: bool) -> int:
    """Print a result (``as_dict()`` as JSON, or its ``format()``); exit code 0."""
    if as_json:
        _print_json(result.as_dict())
    else:
        print(result.format())
    return 0


def _cmd_modes(args: argparse.Namespace) -> int:
    from drill_twin.model.modal import natural_frequencies

    p = _params(args)
    freqs = natural_frequencies(p, args.count)
    if args.count is not None and len(freqs) < args.count:
        from drill_twin.pipeline.batch import describe
        print(f'drill-twin modes: note: {describe(p)} has {len(freqs)} modes, not '
              f'{args.count} (raise N1 for more)', file=sys.stderr)
    if args.json:
        _print_json({'model': p.model, 'alpha': p.alpha, 'N1': p.N1,
                     'frequencies_hz': freqs.tolist()})
        return 0
    from drill_twin.pipeline.batch import describe
    print(f'Natural frequencies of {describe(p)}, top drive held, bit free:')
    for i, f in enumerate(freqs, 1):
        print(f'  mode {i:2d}: {f:9.4f} Hz')
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from drill_twin.pipeline.batch import PlotWorker, describe, run_batch, write_outputs

    p = _params(args)
    _output_dir(args.out)            # everything checked before anything runs or is written
    _new_bag(args.bag, args.overwrite)
    if args.profile_rate and not args.bag:
        from drill_twin.errors import ConfigError
        raise ConfigError('--profile-rate', args.profile_rate, 'only with --bag (the profile '
                          'travels in the bag)')
    # the plot's child imports matplotlib while this process loads the compiled kernels and runs
    plotter = PlotWorker.start()
    try:
        result = run_batch(p, args.duration, args.start, args.sample_period,
                           progress=_Progress(f'{p.model} {args.start}', not args.json),
                           profile_rate=args.profile_rate)
        stem = args.name or f'simulate_{p.model}_{args.start}'
        try:
            paths = write_outputs(result, args.out, stem, parallel=True, plotter=plotter)
        except OSError as exc:   # a full disk, a directory gone: one line, nothing half-written
            why = exc.strerror or str(exc).strip().splitlines()[0]
            print(f'drill-twin simulate: error: {exc.filename or args.out}: cannot be written '
                  f'({why}); no file of this run is left half-written', file=sys.stderr)
            return 1
    finally:
        if plotter is not None:
            plotter.close()
    if args.bag:
        from drill_twin.pipeline.recording import write_trajectory_bag
        paths['bag'] = write_trajectory_bag(result.trajectory, args.bag, overwrite=args.overwrite,
                                            profiles=result.profiles)
    if args.json:
        _print_json({'model': p.model, 'start': args.start, 'duration': args.duration,
                     'speed_factor': result.speed_factor, 'metrics': result.metrics.as_dict(),
                     'files': {k: str(v) for k, v in paths.items()}})
        return 0
    print(f'{describe(p)}, start: {args.start}, {args.duration:g} s simulated in '
          f'{result.wall_time:.2f} s ({_factor(result.speed_factor)} real time)')
    print(result.metrics.format())
    for kind, path in paths.items():
        print(f'wrote {kind}: {path}')
    return 0


def _factor(x: float) -> str:
    """Format a speed factor with the digits it needs: '1234x', '12.3x', '0.106x'."""
    return f'{x:.0f}x' if x >= 100 else f'{x:.3g}x'


def _cmd_bench(args: argparse.Namespace) -> int:
    from drill_twin.bench.simulate import (as_dict, bench_all, bench_model, format_bench,
                                           interpreted_speed)

    p = _params(args)
    models = [args.model] if args.model else ['M2'] if p.well is not None else ['M1', 'M2']
    progress = _Progress(f'bench {", ".join(models)}', not args.json, unit='runs')
    if args.model or p.well is not None:   # one model, with the configured torsion scheme
        benches = [bench_model(p.replace(model=models[0]), args.duration, args.runs,
                               progress=progress)]
    else:            # M1, M2 by characteristics, M2 by elements
        benches = bench_all(p, args.duration, args.runs, progress=progress)
    interpreted = {m: interpreted_speed(m) for m in models} if args.interpreted else None
    if args.json:
        _print_json({'benches': [as_dict(b) for b in benches], 'interpreted_speed': interpreted})
    else:
        print(format_bench(benches, interpreted))
    return 0


def _cmd_convergence(args: argparse.Namespace) -> int:
    from drill_twin.bench.simulate import convergence, format_convergence

    p = _params(args)
    rows = convergence(p, args.duration, args.runs,
                       progress=_Progress(f'convergence {p.model}', not args.json, unit='runs'))
    if args.json:
        _print_json({'model': p.model, 'alpha': p.alpha, 'duration': args.duration,
                     'runs': args.runs, 'rows': [r.__dict__ for r in rows]})
    else:
        print(format_convergence(f'{p.model}, alpha = {p.alpha:g}', rows))
        print(f'(mean over {args.runs} perturbed runs of {args.duration:g} s, t > settle_time; '
              'spread in brackets)')
    return 0


def _cmd_live(args: argparse.Namespace) -> int:
    import yaml

    from drill_twin.apps.live import check_run, run_live

    from drill_twin.control import load_schedule

    # everything checked before anything starts or is written
    check_run(args.duration, args.rtf, args.rate)
    params = _params(args)
    measurement = _measurement_keys(args, params)
    if args.schedule:
        load_schedule(args.schedule).check_limits(params)
    if args.drive:
        from drill_twin.apps.live import check_drive
        if args.schedule:
            from drill_twin.errors import ConfigError
            raise ConfigError('--schedule', args.schedule, "nothing with --drive (the drive "
                              "law's 'setpoint' takes the schedule mapping)")
        check_drive(args.drive, params)
    elif args.free_running:
        from drill_twin.errors import ConfigError
        raise ConfigError('--free-running', True, 'only with --drive (a drive law in the loop)')
    stem = f'out/live_{time.strftime("%Y%m%d_%H%M%S", time.gmtime())}'
    record = None if args.no_record else (args.record or stem)
    _new_bag(record)
    view = (args.view_address, args.view_port) if args.view else None
    if view is not None:
        _check_view(*view)
    # the run's parameters: a temporary file while it runs (the recorder wants a new directory),
    # then inside its bag (drill_twin_run.yaml), so a run's files stay together; nothing is
    # written under out/ without a recording
    config = Path(tempfile.mkdtemp(prefix='drill_twin_live_')) / 'params.yaml'
    atexit.register(shutil.rmtree, config.parent, True)   # removed however the run ends
    config.write_text(yaml.safe_dump(params.as_dict(), sort_keys=False))
    if record is not None:
        parent = _output_dir(Path(record).parent, '--record')
        try:   # root may pass os.access where nothing can be created (/proc)
            tempfile.TemporaryFile(dir=parent).close()
        except OSError as exc:
            from drill_twin.errors import ConfigError
            raise ConfigError('--record', str(record), f'a bag path whose directory is writable '
                              f'({parent}: {exc.strerror or exc})') from None

    last_line = [time.monotonic()]

    def progress(p) -> None:   # redrawn on a terminal; a line every 5 s in a log (or CI)
        if args.json:
            return
        if sys.stderr.isatty():
            sys.stderr.write('\r' + p.format())
        elif time.monotonic() - last_line[0] >= 5.0:
            last_line[0] = time.monotonic()
            sys.stderr.write('live: ' + p.format().strip() + '\n')
        sys.stderr.flush()

    if view is not None:
        print(f'Foxglove: open ws://{args.view_address}:{args.view_port} (layout '
              'config/foxglove/drill_twin.json)', file=sys.stderr)
    summary = run_live(args.duration, config=config, schedule=args.schedule,
                       real_time_factor=args.rtf, publish_rate=args.rate, record=record,
                       progress=progress, view=view, drive=args.drive,
                       lockstep=not args.free_running, estimate=args.estimate,
                       sim_params=measurement)
    if not args.json and sys.stderr.isatty():
        sys.stderr.write('\n')
    if record:
        from drill_twin.pipeline.runs import write_run_info
        if Path(record).is_dir():
            write_run_info(record, params, start='live')
    clean = all(code == 0 for code in summary.exit_codes.values())
    missing = summary.missing() if record else {}
    if missing:
        clean = False
        gaps = ', '.join(f'{t}: {kept} of {n}' for t, (kept, n) in missing.items())
        print(f'drill-twin live: error: the recording is incomplete: {record} holds {gaps} '
              'messages the run published (the recorder did not keep up)', file=sys.stderr)
    if args.json:
        _print_json({'metrics': summary.metrics.as_dict() if summary.metrics else None,
                     'samples': summary.samples, 'lost': summary.lost,
                     'sim_time': summary.sim_time, 'wall_time': summary.wall_time,
                     'achieved_rtf': summary.achieved_rtf, 'exit_codes': summary.exit_codes,
                     'diagnostics': summary.diagnostics, 'bag': record,
                     'recorded_states': summary.recorded.get('joint_states') if record
                     else None, 'recorded': summary.recorded, 'expected': summary.expected,
                     'estimate': summary.estimate or None,
                     'note': summary.note})
    else:
        print(summary.format())
        if record:
            print(f'recorded bag: {record}  (./run.sh bag info {record}; ./run.sh report {record})')
    return 0 if clean else 1


def _measurement_keys(args: argparse.Namespace, params) -> dict:
    """Return the sim's ``measurement_*`` keys of ``live --measurement-rate``, ``--rig-sensors``."""
    from drill_twin.interface.sim_params import MEASUREMENT_SPECS
    keys = {'measurement_rate': MEASUREMENT_SPECS['measurement_rate'][1].check(
        '--measurement-rate', args.measurement_rate)}
    if args.rig_sensors:   # the benchmark's rig (docs/estimator.md): noise, quantum, latency
        from drill_twin.estimation.rig import RPM, RigSensors
        rig = RigSensors()
        keys.update(measurement_torque_noise=rig.torque_noise * params.derived.T0,
                    measurement_speed_quantum=rig.speed_quantum_rpm * RPM,
                    measurement_delay=rig.delay, measurement_seed=rig.seed)
    return keys


def _check_view(address: str, port: int) -> None:
    """Refuse a view port that cannot be bound now; warn when every interface is served."""
    import socket

    from drill_twin.errors import ConfigError
    if address in ('0.0.0.0', '::', ''):
        print(f'drill-twin live: warning: --view-address {address!r} serves every network '
              'interface: anyone who can reach this host can set parameters and reset the '
              'twin (127.0.0.1 keeps it on this host)', file=sys.stderr)
    try:
        infos = socket.getaddrinfo(address, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise ConfigError('--view-address', address, f'an address of this host ({exc})') \
            from None
    family, _, _, _, where = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(where)
        except OSError as exc:
            raise ConfigError('--view-port', port, f'a port free on {address} ({exc.strerror}; '
                              'pick another with --view-port)') from None


def _cmd_bench_live(args: argparse.Namespace) -> int:
    from drill_twin.bench.live import run_benchmark

    result = run_benchmark(args.duration, real_time_factor=args.rtf, publish_rate=args.rate,
                           model=args.model, config=args.config,
                           progress=_Progress('simulator node', not args.json))
    return _show(result, args.json)


def _cmd_bench_drive(args: argparse.Namespace) -> int:
    from drill_twin.bench.drive import run_drive_benchmark
    from drill_twin.errors import ConfigError

    if args.set:   # both nodes read one parameter file; --set would reach the simulator only
        raise ConfigError('--set', args.set, 'a parameter file (both nodes read it)')
    result = run_drive_benchmark(args.duration, lockstep=args.lockstep,
                                 real_time_factor=args.rtf, law=args.law,
                                 control_period=args.period, config=args.config,
                                 progress=_Progress('drive loop', not args.json))
    return _show(result, args.json)


def _cmd_report(args: argparse.Namespace) -> int:
    from drill_twin.model.params import parse_overrides
    from drill_twin.pipeline.runs import load_run
    from drill_twin.apps.report import make_report

    if args.config:
        params = _params(args)
    elif args.set:   # the bag's own parameters, with the overrides
        params = load_run(args.path).params.replace(**parse_overrides(args.set))
    else:
        params = None
    # a directory of its own per bag, so reports of several runs do not overwrite each other
    out = args.out or f'out/report_{Path(args.path.rstrip("/")).name.removesuffix(".mcap")}'
    _output_dir(out)   # a file, a path under a file, /proc/x: one line before any work
    try:
        report = make_report(args.path, out, params=params)
    except OSError as exc:   # a full disk while writing the figures (a BagError: as it is)
        from drill_twin.errors import DrillTwinError
        if isinstance(exc, DrillTwinError):
            raise
        print(f'drill-twin report: error: {exc.filename or out}: cannot be written '
              f'({exc.strerror or exc})', file=sys.stderr)
        return 1
    return _show(report, args.json)


def _cmd_paper(args: argparse.Namespace) -> int:
    from drill_twin.apps.paper import reproduce

    result = reproduce(args.out, args.duration, progress=_Progress('paper', not args.json),
                       scenario=args.scenario, overwrite=args.overwrite)
    return _show(result, args.json)


def _cmd_bag_info(args: argparse.Namespace) -> int:
    from drill_twin.bag import bag_info

    info = bag_info(args.path)
    return _show(info, args.json)


def _cmd_bag_recover(args: argparse.Namespace) -> int:
    from drill_twin.bag.recover import recover_bag

    result = recover_bag(args.path, args.out)
    lost = result.lost_messages
    if args.json:
        _print_json({'bag': str(result.bag), 'action': result.action,
                     'messages': result.messages, 'expected': result.expected,
                     'lost_messages': lost, 'report': result.lines(),
                     'damaged_original': str(result.damaged) if result.damaged else None})
    else:
        print('\n'.join(result.lines()))
    return 0 if lost == 0 or (lost is None and not result.lost) else 1


def _cmd_params(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from drill_twin.model.params import SPECS, describe_keys, load_params
    if args.json:
        defaults = load_params().as_dict()
        _print_json({key: {**asdict(spec), 'default': defaults[key], 'allowed': spec.allowed()}
                     for key, spec in SPECS.items()})
    else:
        print(describe_keys())
    return 0


def _cmd_opcua(args: argparse.Namespace) -> int:
    from drill_twin.apps.opcua import run
    return run(_params(args), args)


def _cmd_fmu(args: argparse.Namespace) -> int:
    from drill_twin.apps.fmu import run
    return run(_params(args), args)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='drill-twin', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    def add(name: str, help_text: str, func, model: bool = True) -> argparse.ArgumentParser:
        sp = sub.add_parser(name, help=help_text, description=help_text)
        sp.set_defaults(func=func)
        sp.add_argument('config', nargs='?', default=None,
                        help='parameter file (default: config/paper.yaml)')
        sp.add_argument('--set', action='append', metavar='KEY=VALUE',
                        help='override a parameter for this run, e.g. --set C=896.1 (repeatable; '
                        'every key with its unit and range: drill-twin params)')
        if model:
            sp.add_argument('--model', choices=['M1', 'M2'], help='model (default: the config)')
            sp.add_argument('--alpha', type=float, help='M2 wave-speed parameter in (0, 1]')
        sp.add_argument('--json', action='store_true', help='print JSON instead of text')
        return sp

    sp = sub.add_parser('params', help='every parameter key: allowed values, unit, live or at '
                        'reset, meaning', description='every parameter key (the schema of '
                        'config/paper.yaml and --set)')
    sp.set_defaults(func=_cmd_params)
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    from drill_twin.apps.sweep import add_arguments as sweep_arguments
    sweep_arguments(sub.add_parser(
        'sweep', help='operating maps: parameter sweeps and ensembles on a local pool or Dask',
        description='operating maps: parameter sweeps and ensembles on a local pool or Dask'))
    # The study imports the whole twin: its own parser runs only when it is asked for.
    sp = sub.add_parser('controllers', add_help=False,
                        help='surface control laws against stick-slip on M1 and M2: table, '
                        'figures, --json (config/controllers.yaml; --help for its options)')
    sp.add_argument('arguments', nargs=argparse.REMAINDER)   # main() hands them to the study
    # the virtual downhole sensor (issue 19): offline estimate and its benchmark
    from drill_twin.apps.estimate import add_arguments as estimate_arguments
    from drill_twin.bench.estimator import add_arguments as bench_estimator_arguments
    estimate_arguments(sub.add_parser(
        'estimate', help='virtual downhole sensor: the bit from a bag or rig CSV of surface data',
        description='the bit speed and torque (hindcast, nowcast, std, regime) from '
        'top_drive/measurement of a bag, or from a rig CSV'))
    bench_estimator_arguments(sub.add_parser(
        'bench-estimator', help='the virtual downhole sensor against the twin: errors, stick '
        'detection, cost', description='the virtual downhole sensor against the twin'))
    # calibration from logs (issue 20): the fit and its synthetic recovery benchmark
    from drill_twin.apps.calibrate import add_arguments as calibrate_arguments
    from drill_twin.bench.calibrate import add_arguments as bench_calibrate_arguments
    calibrate_arguments(sub.add_parser(
        'calibrate', help='fit the twin to logged surface data (off-bottom start-ups): values, '
        '95 %% intervals, calibration.yaml', description='fit well and schema keys to rig CSVs '
        'or bags of off-bottom start-ups; 95 % intervals, correlation, identifiability'))
    bench_calibrate_arguments(sub.add_parser(
        'bench-calibrate', help='calibrate on seeded synthetic Well B start-ups: recovery, '
        'interval coverage, time per fit', description='calibrate on seeded synthetic Well B '
        'start-ups through the rig sensor model'))
    add('modes', 'linearised natural frequencies [Hz], lowest first', _cmd_modes).add_argument(
        '--count', type=int, default=6, help='how many (default 6)')
    sp = add('simulate', 'batch run of a scenario: summary, CSV, JSON, PNG', _cmd_simulate)
    sp.add_argument('--duration', type=float, default=100.0, help='simulated time [s]')
    sp.add_argument('--start', choices=['paper', 'nominal'], default='paper',
                    help="initial state: the paper's (17)-(19) or the exact nominal state")
    sp.add_argument('--sample-period', type=float, default=1e-3, help='output sampling [s]')
    sp.add_argument('--out', default='out', help='output directory (default out/)')
    sp.add_argument('--name', help='file stem (default simulate_<model>_<start>)')
    sp.add_argument('--bag', help='also write the run as a rosbag2 MCAP bag directory')
    sp.add_argument('--overwrite', action='store_true', help='replace an existing bag')
    sp.add_argument('--profile-rate', type=float, default=0.0,
                    help='with --bag: also record the string (profile, markers) this often '
                    '[Hz of simulated time], at most 1 / sample period')
    sp = add('bench', 'speed of M1 and M2 and their statistics against a 4x finer step', _cmd_bench)
    sp.add_argument('--duration', type=float, default=100.0, help='simulated time per run [s]')
    sp.add_argument('--runs', type=int, default=12, help='perturbed runs per step size')
    sp.add_argument('--interpreted', action='store_true',
                    help='also time the kernel without numba (slow: 0.2 s simulated)')
    sp = add('convergence', 'statistics of the paper scenario against dt, N2 and the cutting '
             'scheme', _cmd_convergence)
    sp.add_argument('--duration', type=float, default=100.0, help='simulated time per run [s]')
    sp.add_argument('--runs', type=int, default=3, help='perturbed runs per setting')
    sp = add('live', 'the live twin: simulator, controller and recorder nodes, then a summary',
             _cmd_live)
    sp.add_argument('--duration', type=float, default=60.0, help='simulated time [s] (default 60)')
    sp.add_argument('--rtf', type=float, default=1.0,
                    help='real-time factor: 1 real time, 5 five times faster, 0 fastest')
    sp.add_argument('--rate', type=float, default=100.0, help='publish rate [Hz] (default 100)')
    sp.add_argument('--schedule', help='controller schedule YAML (default: constant Omega0)')
    sp.add_argument('--drive', metavar='YAML', help='close the loop: the top drive as an inertia '
                    'with a motor, and the drive_controller node running this drive law (e.g. '
                    'config/drive_soft_torque.yaml) on the surface measurements')
    sp.add_argument('--free-running', action='store_true', help='with --drive: the simulator '
                    'steps on the newest command instead of waiting for each (lockstep)')
    sp.add_argument('--estimate', action='store_true', help='also run the estimator node (the '
                    'bit from top_drive/measurement alone) and report its error against the '
                    'truth')
    sp.add_argument('--measurement-rate', type=float, default=100.0, metavar='HZ',
                    help='top_drive/measurement per simulated second with the ideal top drive '
                    '(default 100; the drive loop measures every control period)')
    sp.add_argument('--rig-sensors', action='store_true', help="read the measurement as the "
                    "benchmark's rig does: torque noise 1 %% of T0, speed quantised to 0.1 rpm, "
                    '20 ms delay (seeded)')
    sp.add_argument('--record', help='bag directory to record (default out/live_<UTC time>)')
    sp.add_argument('--no-record', action='store_true', help='do not start the recorder')
    sp.add_argument('--view', action='store_true', help='serve the run to Foxglove (WebSocket; '
                    'layout config/foxglove/drill_twin.json)')
    sp.add_argument('--view-address', default='127.0.0.1',
                    help='address the view binds (default 127.0.0.1: this host only)')
    sp.add_argument('--view-port', type=int, default=8765,
                    help='port of the view (default 8765; 0 = any free port)')
    sp = add('bench-live', 'the simulator node in real time: achieved factor, overruns, jitter, '
             'CPU, memory', _cmd_bench_live)
    sp.add_argument('--duration', type=float, default=60.0, help='simulated time [s] (default 60)')
    sp.add_argument('--rtf', type=float, default=1.0, help='real-time factor (default 1)')
    sp.add_argument('--rate', type=float, default=100.0, help='publish rate [Hz] (default 100)')
    sp = add('bench-drive', 'the drive loop over DDS: simulator and drive controller nodes, '
             'control-loop latency and missed periods', _cmd_bench_drive, model=False)
    sp.add_argument('--duration', type=float, default=20.0, help='simulated time [s] (default 20)')
    sp.add_argument('--rtf', type=float, default=1.0,
                    help='real-time factor (default 1; 0 = as fast as possible)')
    sp.add_argument('--lockstep', action='store_true',
                    help='the simulator waits for each period\'s command (default: free-running)')
    from drill_twin.control.laws import TORQUE_LAWS
    sp.add_argument('--law', default=TORQUE_LAWS[0], choices=TORQUE_LAWS,
                    help=f'drive law (published tuning; default {TORQUE_LAWS[0]})')
    sp.add_argument('--period', type=float,
                    help="control period [s] (default: the simulator's, 2 ms = 2 wave steps, "
                    '1.989 ms)')
    from drill_twin.apps import fmu, opcua
    opcua.add_arguments(add('opcua', 'the live twin over OPC UA (asyncua): signals, set-points, '
                            'parameters, Reset/Pause/Resume', _cmd_opcua))
    fmu.add_arguments(add('fmu', 'export the twin as an FMI 2.0 co-simulation FMU', _cmd_fmu))
    sp = sub.add_parser('report', help='figures and a metrics table of any bag (live or batch)',
                        description='figures and a metrics table of any bag (live or batch)')
    sp.set_defaults(func=_cmd_report)
    sp.add_argument('path', help='bag directory or .mcap file')
    sp.add_argument('--out', help='output directory (default out/report_<the bag\'s name>)')
    sp.add_argument('--config', help="parameter file, if the bag does not carry its own")
    sp.add_argument('--set', action='append', metavar='KEY=VALUE', help='override a parameter')
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    sp = sub.add_parser('paper', help="reproduce the paper's Simulations 1 and 2 (Figs. 5-9)",
                        description="reproduce the paper's Simulations 1 and 2 (Figs. 5-9)")
    sp.set_defaults(func=_cmd_paper)
    sp.add_argument('--out', default='out/paper', help='output directory (default out/paper)')
    sp.add_argument('--duration', type=float, help='simulated time per run [s] (default 100)')
    sp.add_argument('--scenario', help='scenario file (default config/scenario_paper.yaml)')
    sp.add_argument('--overwrite', action='store_true', help='replace existing bags')
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    bag = sub.add_parser('bag', help='rosbag2 MCAP bags: info, recover',
                         description='rosbag2 MCAP bags: info, recover')
    bag_sub = bag.add_subparsers(dest='bag_command', required=True, metavar='BAG_COMMAND')
    sp = bag_sub.add_parser('info', help='topics, types, counts, duration, size (as ros2 bag info)')
    sp.add_argument('path', help='bag directory, its metadata.yaml, or an .mcap file')
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    sp.set_defaults(func=_cmd_bag_info)
    sp = bag_sub.add_parser('recover', help='rebuild a readable bag from a killed recorder',
                            epilog='exit code 0: nothing lost; 1: recovered, some messages '
                            'lost; 2: no bag could be recovered')
    sp.add_argument('path', help='bag directory or .mcap file')
    sp.add_argument('-o', '--out', help='write the recovered bag here (default: repair in place, '
                    'keeping the original as <name>_0.mcap.damaged)')
    sp.add_argument('--json', action='store_true', help='print JSON instead of text')
    sp.set_defaults(func=_cmd_bag_recover)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of `drill-twin`; returns the exit code.

    Without `argv` (the process's own command line: the console script, ``python -m``) the
    process ends when this returns, so three start-up and exit costs are cut: numba imports
    `coverage` when it is installed, for measuring coverage of compiled code (40 ms; skipped
    unless coverage is already running), the garbage collector's youngest generation runs every
    50 000 allocations instead of 700 while numba and numpy import (20-40 ms), and the
    interpreter's last collection over the objects they leave is spared (0.12 s; `gc.freeze`).
    """
    own_process = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    if own_process:
        sys.modules.setdefault('coverage', None)   # `import coverage` fails: numba skips it
        gc.set_threshold(50_000)
    from drill_twin.nodes.lifeline import sigterm_as_interrupt
    if argv[:1] == ['controllers']:   # its own parser, with its own --help
        from drill_twin.apps.controllers import main as controllers_main
        with sigterm_as_interrupt():
            return controllers_main(argv[1:])
    args = _parser().parse_args(argv)
    try:   # SIGTERM is Ctrl-C for every command: children stopped, exit 130
        with sigterm_as_interrupt():
            return run_command(f'drill-twin {args.command}', lambda: args.func(args))
    finally:
        if own_process:
            gc.freeze()


if __name__ == '__main__':
    sys.exit(main())

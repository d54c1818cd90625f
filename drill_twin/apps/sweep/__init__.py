"""Parameter sweeps and ensembles: operating maps of the drill-string over any parameter keys.

``drill-twin sweep SPEC.yaml [--out DIR] [--workers N | --scheduler ADDRESS | --serial] [--json]``
(also ``python -m drill_twin.apps.sweep SPEC.yaml ...``). The spec (`spec.py`) is validated in full
before any run; runs go to a local process pool (default, all cores), a Dask cluster
(``--scheduler tcp://HOST:PORT``) or a LocalCluster here (``--scheduler local:N``) (`engines.py`);
every finished run is journalled at once (`table.py`), so the same command on the same DIR
resumes. The results: DIR/sweep.parquet (one row per run and per point), DIR/runs.csv (the
journal), heat maps (`maps.py`), DIR/summary.md and DIR/summary.json.
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import signal
import sys
import threading
from pathlib import Path

__all__ = ['add_arguments', 'main', 'run_from_args', 'default_out']

_PROG = 'drill-twin sweep'


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the sweep's arguments to `parser` (a subparser of drill-twin, or a parser of its own)."""
    parser.add_argument('spec', metavar='SPEC.yaml', help='the sweep: base config, overrides, '
                        'axes or points, runs per point, duration (see config/sweep_smoke.yaml)')
    parser.add_argument('--out', metavar='DIR',
                        help='output directory (default out/sweep_<name> for SPEC '
                        '[sweep_]<name>.yaml); the same DIR '
                        'again resumes the sweep')
    engine = parser.add_mutually_exclusive_group()
    engine.add_argument('--workers', type=int, metavar='N',
                        help='local worker processes (default: all cores)')
    engine.add_argument('--scheduler', metavar='ADDRESS',
                        help='a Dask scheduler, tcp://HOST:PORT, or local:N for a LocalCluster '
                        'of N worker processes on 127.0.0.1')
    engine.add_argument('--serial', action='store_true',
                        help='run everything in this process, one run after the other')
    parser.add_argument('--max-runs', type=float, metavar='N',
                        help='refuse a spec of more than N runs (default 10000; counted before '
                        'anything is built)')
    parser.add_argument('--yes', action='store_true',
                        help='run a spec of any size (no --max-runs limit)')
    parser.add_argument('--connect-timeout', type=float, default=10.0, metavar='S',
                        help='give up on an unreachable --scheduler after S seconds (default 10)')
    parser.add_argument('--batch', type=int, metavar='N',
                        help='runs per task sent to a worker (default: about 1 s of work)')
    parser.add_argument('--retry-failed', action='store_true',
                        help='run again the runs that failed in an earlier session')
    parser.add_argument('--no-maps', action='store_true', help='skip the heat maps')
    parser.add_argument('--quiet', action='store_true', help='no progress on stderr')
    parser.add_argument('--json', action='store_true', help='print the summary as JSON')
    parser.set_defaults(func=run_from_args)
    return parser


def default_out(spec_path: str) -> Path:
    """out/sweep_<name> for SPEC <name>.yaml or sweep_<name>.yaml."""
    stem = Path(spec_path).stem
    return Path('out') / f'sweep_{stem[6:] if stem.startswith("sweep_") else stem}'


def _resume_command(args: argparse.Namespace, out: Path) -> str:
    words = ['drill-twin', 'sweep', args.spec, '--out', str(out)]
    if args.workers is not None:
        words += ['--workers', str(args.workers)]
    if args.scheduler:
        words += ['--scheduler', args.scheduler]
    if args.serial:
        words.append('--serial')
    return shlex.join(words)


class _Terminated(KeyboardInterrupt):
    """SIGTERM, handled as Ctrl-C."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def run_from_args(args: argparse.Namespace) -> int:
    """Run the sweep the parsed arguments describe; return the exit code (130 if interrupted).

    DrillTwinError (a bad spec, an unreachable scheduler) propagates: the caller prints one line.
    """
    from drill_twin.apps.sweep.driver import Interrupted, run_sweep
    from drill_twin.apps.sweep.engines import make_engine
    from drill_twin.apps.sweep.spec import MAX_RUNS, SpecError, load_spec

    limit = MAX_RUNS if args.max_runs is None else args.max_runs
    if not limit >= 1:
        raise SpecError(f'--max-runs {args.max_runs:g}: at least 1')
    spec = load_spec(args.spec, float('inf') if args.yes else limit)
    if args.batch is not None and args.batch < 1:
        raise SpecError(f'--batch {args.batch}: at least 1')
    out = Path(args.out) if args.out else default_out(args.spec)
    if not args.connect_timeout > 0:
        raise SpecError(f'--connect-timeout {args.connect_timeout}: a time > 0 s')
    engine = make_engine(args.serial, args.workers, args.scheduler, args.connect_timeout)
    main_thread = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    try:
        summary = run_sweep(spec, out, engine, batch=args.batch, retry_failed=args.retry_failed,
                            maps=not args.no_maps, progress=not args.quiet)
    except Interrupted as exc:
        print(f'{_PROG}: interrupted; {exc}; resume with: {_resume_command(args, out)}',
              file=sys.stderr)
        return 130
    except OSError as exc:   # the output directory cannot be written (permissions, disk full)
        from drill_twin.apps.sweep.spec import SweepError
        where = exc.filename or out
        kept = (f'; the finished runs are in {out / "runs.csv"}'
                if (out / 'runs.csv').is_file() else '')
        raise SweepError(f'{where}: {exc.strerror or exc}{kept}') from None
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, old)
    try:
        print(json.dumps(summary, indent=2) if args.json else _format(summary), flush=True)
    except BrokenPipeError:   # stdout closed early (| head): the sweep itself is done
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    if summary.get('lost'):
        print(f'{_PROG}: {summary["lost"]} runs were not computed ('
              f'{"; ".join(summary.get("lost_errors", []))}); run the same command again to retry: '
              f'{_resume_command(args, out)}', file=sys.stderr)
        return 1
    return 0


def _format(s: dict) -> str:
    rate = (f' ({s["runs_per_s"]:.3g} runs/s, {s["sim_s_per_wall_s"]:.4g} simulated s per wall s)'
            if s.get('runs_per_s') else '')
    lines = [f'sweep {s["name"]}: {s["points"]} points x {s["runs_per_point"]} runs = '
             f'{s["runs_total"]} runs; {s["computed"]} computed, {s["reused"]} reused, '
             f'{s["runs_failed"]} failed; {s["wall_time_s"]:.1f} s{rate}',
             f'engine   {s["engine"]}',
             f'table    {s["table"]}   (pandas.read_parquet; kind = run | point)',
             f'journal  {s["journal"]}']
    lines += [f'map      {m}' for m in s.get('maps', [])]
    out = Path(s['out'])
    lines.append(f'summary  {out / "summary.md"}, {out / "summary.json"}')
    for f in s.get('failures', [])[:5]:
        lines.append(f'failed   point {f["point"]} run {f["run"]}: {f["error"]}')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """`python -m drill_twin.apps.sweep SPEC ...`: parse, run, one line per error (exit 2)."""
    from drill_twin.errors import run_command

    parser = add_arguments(argparse.ArgumentParser(
        prog=_PROG, description=__doc__.splitlines()[0]))
    args = parser.parse_args(argv)
    return run_command(_PROG, lambda: args.func(args), 'interrupted before any run')

"""``drill-twin fmu``: export the twin as an FMI 2.0 co-simulation FMU (`drill_twin.adapters.fmu`).

With ``--simulate SECONDS`` the FMU just written is run through FMPy (an independent importer;
``pip install fmpy``) at its default communication step, and the wall time is printed.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

__all__ = ['add_arguments', 'run']


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the export's options to `parser` (the drill-twin subparser)."""
    parser.add_argument('--out', default='drill_twin.fmu', help='FMU file (default drill_twin.fmu)')
    parser.add_argument('--start', choices=['paper', 'nominal'], default='paper',
                        help='initial state (default paper; an FMU parameter too)')
    parser.add_argument('--step', type=float, default=0.01, help='default communication step '
                        '[s], moved to whole wave steps (default 0.01)')
    parser.add_argument('--simulate', type=float, metavar='SECONDS', help='then run the FMU '
                        'this long through FMPy and print the speed')
    return parser


def run(params, args: argparse.Namespace) -> int:
    """Export, optionally simulate through FMPy; print what was written; exit code 0."""
    from drill_twin.adapters.fmu import export_fmu
    from drill_twin.errors import ConfigError

    if args.simulate is not None and not (0 < args.simulate <= 1e6):
        raise ConfigError('--simulate', args.simulate, 'a duration in (0, 1e6] s')
    path, step = export_fmu(params, args.out, args.start, source=args.config or
                            'config/paper.yaml', step_size=args.step)
    out = {'fmu': str(path), 'fmi_version': '2.0', 'kind': 'co-simulation',
           'default_step': step, 'size_bytes': path.stat().st_size}
    if args.simulate is not None:
        try:
            import fmpy
        except ImportError:
            raise ConfigError('--simulate', args.simulate, 'FMPy installed (pip install '
                              'fmpy)') from None
        t0 = time.perf_counter()
        result = fmpy.simulate_fmu(str(path), stop_time=args.simulate, output_interval=step,
                                   output=['omega'])
        wall = time.perf_counter() - t0
        if result['time'][-1] < args.simulate - 1.5 * step:
            raise ConfigError('--simulate', args.simulate, f'a run the FMU completes (it '
                              f'stopped at t = {result["time"][-1]:g} s: see its log)')
        out.update(simulated=float(result['time'][-1]), wall_time=wall,
                   speed_factor=float(result['time'][-1]) / wall)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f'wrote {path} (FMI 2.0 co-simulation, {out["size_bytes"] / 1024:.0f} KiB); default '
          f'communication step {step:.9g} s')
    if args.simulate is not None:
        print(f'FMPy: {out["simulated"]:g} s simulated in {out["wall_time"]:.3f} s wall '
              f'({out["speed_factor"]:.0f}x real time, FMU load and start included)',
              file=sys.stdout)
    return 0

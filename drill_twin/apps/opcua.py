"""``drill-twin opcua``: the live twin served over OPC UA (`drill_twin.adapters.opcua`).

Everything is checked before the server binds: the parameters, the pacing (the sim node's own
specs), the tag mapping, the users file and the bind (anonymous access on a loopback address
only). SIGINT and SIGTERM stop it cleanly (exit 0).
"""
from __future__ import annotations

import argparse
import sys

__all__ = ['add_arguments', 'run']


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the server's options to `parser` (the drill-twin subparser)."""
    parser.add_argument('--address', default='127.0.0.1', help='address to bind (default '
                        '127.0.0.1; any other needs --users)')
    parser.add_argument('--port', type=int, default=4840, help='TCP port (default 4840; 0 = any '
                        'free port, printed at start)')
    parser.add_argument('--tags', metavar='YAML', help='site tag mapping (browse names and '
                        'units, e.g. config/opcua_drillbotics.yaml; default: the signal names)')
    parser.add_argument('--users', metavar='YAML', help='username -> sha256 hex of the password; '
                        'given, anonymous access is off')
    parser.add_argument('--start', choices=['paper', 'nominal'], default='paper',
                        help='initial state (default paper)')
    parser.add_argument('--rtf', type=float, default=1.0,
                        help='real-time factor: 1 real time, 0 as fast as possible')
    parser.add_argument('--rate', type=float, default=100.0,
                        help='signal updates per simulated second [Hz] (default 100)')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='stop stepping at this simulated time [s] (default 0: never)')
    parser.add_argument('--control-period', type=float, default=0.002,
                        help='inertia drive: control period [s] (whole wave steps; default '
                        '0.002)')
    parser.add_argument('--lockstep', action='store_true', help='inertia drive: step one control '
                        'period per write of motor_torque_command (default: free-running)')
    return parser


def _one_line(record) -> bool:
    """Log filter: asyncua's errors as one line each (a client's fault is no traceback here)."""
    if record.name.startswith('asyncua') and record.exc_info:
        record.msg = f'{record.getMessage()}: {record.exc_info[1]!r}'
        record.args, record.exc_info, record.exc_text = (), None, None
    return True


def run(params, args: argparse.Namespace) -> int:
    """Check everything, then serve until the duration, SIGINT or SIGTERM; exit code."""
    import asyncio
    import logging
    import signal

    from drill_twin.adapters.opcua import TwinServer, check_bind, describe, load_users
    from drill_twin.adapters.tags import load_tag_map
    from drill_twin.errors import ConfigError
    from drill_twin.interface.sim_params import SIM_NODE_SPECS

    rtf = SIM_NODE_SPECS['real_time_factor'][1].check('--rtf', args.rtf)
    rate = SIM_NODE_SPECS['publish_rate'][1].check('--rate', args.rate)
    duration = SIM_NODE_SPECS['duration'][1].check('--duration', args.duration)
    period = SIM_NODE_SPECS['control_period'][1].check('--control-period', args.control_period)
    if not 0 <= args.port <= 65535:
        raise ConfigError('--port', args.port, 'a TCP port in [0, 65535]')
    if args.lockstep and params.top_drive != 'inertia':
        raise ConfigError('--lockstep', True, 'only with top_drive: inertia (the drive loop)')
    users = load_users(args.users)
    check_bind(args.address, users)
    tags = load_tag_map(args.tags)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter('drill-twin opcua: %(message)s'))
    handler.addFilter(_one_line)
    logging.basicConfig(level=logging.WARNING, handlers=[handler], force=True)
    logging.getLogger('asyncua').setLevel(logging.ERROR)   # not its per-request lines
    logging.getLogger('asyncua.server.server').setLevel(logging.CRITICAL)   # start: ours says it
    logging.getLogger('drill_twin.opcua').setLevel(logging.INFO)

    async def serve() -> None:
        server = TwinServer(params, args.start, args.address, args.port, tags, users, rtf, rate,
                            period, args.lockstep)
        await server.start()
        print(describe(server), file=sys.stderr, flush=True)
        loop = asyncio.get_running_loop()
        task = asyncio.current_task()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, task.cancel)
        try:
            await server.run(duration)
            if duration:
                print(f'drill-twin opcua: reached t = {server.sim.t:g} s; serving the last '
                      'state until SIGINT', file=sys.stderr, flush=True)
                await asyncio.Event().wait()
        except asyncio.CancelledError:
            pass
        finally:
            await server.stop()

    asyncio.run(serve())
    return 0

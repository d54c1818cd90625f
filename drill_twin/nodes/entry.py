"""Console-script entry points of the nodes (``ros2 run drill_twin sim`` ...).

Each one makes SIGINT and SIGTERM end the process quietly (exit 0) while the heavy imports run,
before the node's runtime takes the signals over (`drill_twin.nodes.runtime`): a signal during
start-up never prints a traceback.
"""
import importlib
import os
import signal
import sys

_label = 'node'   # the executable's name, for the one line a signal during start-up prints
__all__ = ['quiet_start', 'sim', 'controller', 'drive_controller', 'recorder', 'replay', 'view']


def _quiet_exit(*_):
    # Nothing is open yet (no node, no file): end at once. sys.exit would raise SystemExit in the
    # middle of an extension's import, which Python reports as a traceback.
    os.write(2, f'{_label}: stopped during start-up; nothing was started\n'.encode())
    os._exit(0)


def quiet_start(label: str = '') -> None:
    """Make SIGINT and SIGTERM end the process at once, quietly, until the runtime takes over.

    The nodes' modules call it first thing when run as ``python -m drill_twin.nodes.<node>``;
    `label` (default: the script's name) starts the one line it prints.
    """
    global _label
    _label = label or os.path.splitext(os.path.basename(sys.argv[0] if sys.argv else ''))[0] \
        or 'node'
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _quiet_exit)


def _main(module: str) -> None:
    try:   # a SIGINT may land while the handlers are being installed: Python's own handler
        quiet_start(module)
    except KeyboardInterrupt:
        _quiet_exit()
    try:
        main = importlib.import_module(f'drill_twin.nodes.{module}').main
    except KeyboardInterrupt:
        sys.exit(0)
    sys.exit(main())


def sim() -> None:
    """Run ``sim``, the simulator node."""
    _main('sim')


def controller() -> None:
    """Run ``controller``, the surface controller node."""
    _main('controller')


def drive_controller() -> None:
    """Run ``drive_controller``, a drive law in the loop (torque commands)."""
    _main('drive_controller')


def recorder() -> None:
    """Run ``recorder``, the bag recorder node."""
    _main('recorder')


def replay() -> None:
    """Run ``replay``, the bag replay node."""
    _main('replay')


def estimator() -> None:
    """Run ``estimator``, the virtual downhole sensor (the bit from the surface measurement)."""
    _main('estimator')


def view() -> None:
    """``view``: the Foxglove live view node."""
    _main('view')

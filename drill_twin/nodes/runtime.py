"""One runtime for the twin's nodes: start, spin until a signal or the end of the work, stop.

Exit codes (all four nodes):

* 0: a normal end: SIGINT or SIGTERM (also during start-up), or the node's work is done;
* 1: a failure with data: a bag that is missing, unreadable or already exists, a full disk
  (`BagError` and the other `DrillTwinError`s), at start-up or while running;
* 2: a bad configuration: a parameter or argument refused at start-up (`ConfigError`, rclpy's
  `ParameterException`, ``ValueError``).

Either way the reason is one line on stderr, ``<executable>: error: <reason>``.

rclpy's own signal handlers are off: SIGINT and SIGTERM set a stop event. The node is built; if
no signal came meanwhile its `start()` runs (when it has one: the recorder creates its bag, replay
starts playing); the spin loop ends within `_SPIN_TIMEOUT` of a signal; the node's
`drain(executor)` (when it has one: the recorder writes what is queued) runs, and the node is
destroyed. A node may end the run itself by setting its `done` event and `exit_code`.
Started by a launcher (`launch.ChildNode`), the node gets SIGTERM when the launcher ends, however
it ends (`lifeline.die_with_launcher`): no node outlives `drill-twin live`.
"""
from __future__ import annotations

import signal
import sys
import threading
from typing import Callable, Optional

import rclpy
from rclpy.exceptions import InvalidNamespaceException, InvalidNodeNameException
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from drill_twin.errors import ConfigError, DrillTwinError
from drill_twin.nodes.lifeline import die_with_launcher

__all__ = ['EXIT_OK', 'EXIT_FAILED', 'EXIT_CONFIG', 'run', 'signal_stop_event']

EXIT_OK, EXIT_FAILED, EXIT_CONFIG = 0, 1, 2
_SPIN_TIMEOUT = 0.1   # [s] the longest the spin loop takes to see a stop
_CONFIG_ERRORS = (ConfigError, ParameterException, InvalidNamespaceException,
                  InvalidNodeNameException, ValueError)


def signal_stop_event() -> threading.Event:
    """Return an event that SIGINT and SIGTERM set (and that ends `run`'s spin loop)."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def run(label: str, make_node: Callable[[], Node], args: Optional[list[str]] = None,
        executor: Callable[[], Executor] = SingleThreadedExecutor) -> int:
    """Run one node to its end and return the exit code (module docstring).

    Parameters
    ----------
    label : str
        The executable's name, for the one-line errors (``sim: ...``).
    make_node : callable
        Builds the node (after rclpy.init); a ConfigError, ParameterException or ValueError it
        raises is a bad configuration.
    args : list of str, optional
        Command-line arguments (``--ros-args ...``); default sys.argv.
    executor : callable
        Makes the executor that spins the node (default SingleThreadedExecutor).
    """
    stop = signal_stop_event()
    die_with_launcher()   # started by a launcher: its end is our SIGTERM (no orphans)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:   # a malformed --ros-args: rclpy's RCLError, named by its text
        print(f'{label}: error: bad arguments: {str(exc).splitlines()[0]}', file=sys.stderr)
        return EXIT_CONFIG
    try:
        if stop.is_set():
            print(f'{label}: stopped during start-up; nothing was started', file=sys.stderr)
            return EXIT_OK
        try:
            node = make_node()
            if stop.is_set():   # a signal during start-up: nothing was started
                node.destroy_node()
                print(f'{label}: stopped during start-up; nothing was started', file=sys.stderr)
                return EXIT_OK
            start = getattr(node, 'start', None)
            if start is not None:
                try:
                    start()
                except BaseException:
                    node.destroy_node()
                    raise
        except _CONFIG_ERRORS as exc:
            if stop.is_set():
                return EXIT_OK
            print(f'{label}: error: {exc}', file=sys.stderr)
            return EXIT_CONFIG
        except DrillTwinError as exc:
            print(f'{label}: error: {exc}', file=sys.stderr)
            return EXIT_FAILED
        return _spin(label, node, stop, executor())
    finally:
        rclpy.try_shutdown()


def _spin(label: str, node: Node, stop: threading.Event, executor: Executor) -> int:
    executor.add_node(node)
    done = getattr(node, 'done', None) or threading.Event()
    code = EXIT_OK
    try:
        while not stop.is_set() and not done.is_set():
            executor.spin_once(timeout_sec=_SPIN_TIMEOUT)
        drain = getattr(node, 'drain', None)
        if drain is not None:
            drain(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except DrillTwinError as exc:
        print(f'{label}: error: {exc}', file=sys.stderr)
        code = EXIT_FAILED
    finally:
        code = max(code, int(getattr(node, 'exit_code', EXIT_OK) or EXIT_OK))
        executor.remove_node(node)
        node.destroy_node()
    return code

"""Node processes and an in-process observer: what the launcher, the benchmark and the tests share.

`ChildNode` runs one node as ``python -m <module> --ros-args ...`` with its output in a log
file and always stops it (SIGINT, then SIGTERM, then SIGKILL); the node dies with this process
too, however it ends (`lifeline`: SIGTERM from the kernel, a clean stop). `Monitor` is an rclpy
node of its own context that records topics with their arrival times and calls services.
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Optional, Sequence

from drill_twin.nodes.lifeline import child_env

__all__ = ['ChildNode', 'Monitor', 'node_command', 'ros_env']

_STOP_TIMEOUT = 5.0           # [s] per escalation step when stopping a child


# -- child processes ----------------------------------------------------------------------------
def ros_env(domain_id: Optional[int] = None, discovery: str = 'LOCALHOST') -> dict[str, str]:
    """Build the environment for node processes: ours, with the discovery range and domain set."""
    env = dict(os.environ)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = str(domain_id)
    env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    env['PYTHONUNBUFFERED'] = '1'
    return env


def node_command(module: str, namespace: str = '', params: Optional[Mapping[str, Any]] = None,
                 ros_args: Sequence[str] = ()) -> list[str]:
    """``python -m module --ros-args -r __ns:=namespace -p key:=value ...`` (YAML values)."""
    cmd = [sys.executable, '-m', module, '--ros-args']
    if namespace:
        cmd += ['-r', f'__ns:={namespace}']
    for key, value in (params or {}).items():
        text = ('true' if value else 'false') if isinstance(value, bool) else str(value)
        if isinstance(value, float):
            text = repr(value)     # keeps 100.0 a double for the parameter's type
        cmd += ['-p', f'{key}:={text}']
    return cmd + list(ros_args)


class ChildNode:
    """A node in a child process, its output in a log file; `stop` always ends it.

    Parameters
    ----------
    name : str
        Label for logs and summaries.
    cmd : sequence of str
        The command line (see `node_command`).
    env : mapping
        The environment (see `ros_env`).
    log_path : path
        Where stdout and stderr go.
    """

    def __init__(self, name: str, cmd: Sequence[str], env: Mapping[str, str],
                 log_path: str | Path) -> None:
        self.name, self.log_path = name, Path(log_path)
        self._log = open(self.log_path, 'w')
        self.proc = subprocess.Popen(list(cmd), env=child_env(dict(env)), stdout=self._log,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)

    @property
    def pid(self) -> int:
        """Process id."""
        return self.proc.pid

    def alive(self) -> bool:
        """Return True while the process runs."""
        return self.proc.poll() is None

    def send(self, sig: int) -> None:
        """Send `sig` if the process still runs."""
        if self.alive():
            self.proc.send_signal(sig)

    def wait(self, timeout: float) -> Optional[int]:
        """Wait up to `timeout` [s]; the exit code, or None if still running."""
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, sig: int = signal.SIGINT, timeout: float = _STOP_TIMEOUT,
             sent: bool = False) -> Optional[int]:
        """Send `sig` (unless `sent` already), then SIGTERM, then SIGKILL, `timeout` [s] apart.

        Returns the exit code (negative: ended by that signal).
        """
        for i, s in enumerate((sig, signal.SIGTERM, signal.SIGKILL)):
            if not (i == 0 and sent):
                self.send(s)
            code = self.wait(timeout)
            if code is not None:
                break
        self._log.close()
        return self.proc.returncode

    def output(self, tail: int = 4000) -> str:
        """Return the last `tail` characters of the log."""
        self._log.flush()
        try:
            return self.log_path.read_text(errors='replace')[-tail:]
        except OSError:
            return ''


# -- the in-process observer --------------------------------------------------------------------
@contextlib.contextmanager
def _discovery_env(discovery: str) -> Iterator[None]:
    """Set the discovery range for this process only while initialising (rcl reads it at init)."""
    old = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery
    try:
        yield
    finally:
        if old is None:
            os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
        else:
            os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = old


class Monitor:
    """An rclpy node of its own context that records topics with their arrival times.

    Parameters
    ----------
    topics : mapping
        Topic name -> (message class, QoS, convert); ``convert(msg)`` gives what is stored
        (None stores the message). Records are ``(wall time [s, monotonic], stored)``.
    domain_id : int, optional
        DDS domain (default: ROS_DOMAIN_ID).
    discovery : str
        ROS_AUTOMATIC_DISCOVERY_RANGE of this node.
    name : str
        Node name.
    namespace : str
        Node namespace (the run's, e.g. ``/drill``; topic names given absolute stay so).
    context : rclpy.Context, optional
        An initialised context to use (then `close` leaves it up); default: a new one.
    """

    def __init__(self, topics: Mapping[str, tuple], domain_id: Optional[int] = None,
                 discovery: str = 'LOCALHOST', name: str = 'drill_twin_monitor',
                 context=None, namespace: str = '') -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        if domain_id is None:
            domain_id = int(os.environ.get('ROS_DOMAIN_ID', '0'))
        self._own_context = context is None
        if context is None:
            context = rclpy.Context()
            with _discovery_env(discovery):
                rclpy.init(context=context, domain_id=domain_id,
                           signal_handler_options=SignalHandlerOptions.NO)
        self.context = context
        self.node = rclpy.create_node(name, context=self.context, namespace=namespace or None)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.records: dict[str, list] = {topic: [] for topic in topics}
        self.subscriptions = {}
        for topic, (cls, qos, convert) in topics.items():
            self.subscriptions[topic] = self.node.create_subscription(
                cls, topic, self._callback(topic, convert), qos)

    def _callback(self, topic: str, convert: Optional[Callable]) -> Callable:
        store = self.records[topic]

        def callback(msg) -> None:
            store.append((time.monotonic(), msg if convert is None else convert(msg)))
        return callback

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for `seconds` [s] of wall time."""
        self.spin_until(lambda: False, seconds)

    def spin_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Process callbacks until `condition()` or `timeout` [s]; return condition()."""
        end = time.monotonic() + timeout
        while not condition() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))
        return condition()

    def matched(self, topic: str) -> bool:
        """Return True once the subscription to `topic` has a publisher."""
        return self.subscriptions[topic].get_publisher_count() > 0

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        """Call a service (waits for it); the response, or None on timeout."""
        client = self.node.create_client(srv_type, name)
        try:
            if not self.spin_until(client.service_is_ready, timeout):
                return None
            future = client.call_async(request)
            self.spin_until(future.done, timeout)
            return future.result() if future.done() else None
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        import rclpy
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self._own_context:
            rclpy.try_shutdown(context=self.context)

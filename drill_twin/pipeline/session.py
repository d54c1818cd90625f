"""A live session: the twin's nodes as child processes, watched from here, started and stopped once.

`LiveSession` is the one start - wait - resume - watch - stop sequence the launcher
(`drill_twin.apps.live`), the real-time benchmark (`drill_twin.bench.live`) and the tests share::

    with LiveSession(specs, topics, namespace='/drill') as s:
        s.wait_ready(lambda: s.monitor.matched('/drill/joint_states'), timeout=30.0)
        s.resume()                                   # the sim starts paused
        s.wait(lambda: done(), limit=60.0)          # raises LiveError if a node dies
        codes = s.stop()                             # SIGINT, then SIGTERM, then SIGKILL

The children always end, also on an exception or Ctrl-C (`__exit__`).
"""
from __future__ import annotations

import math
import signal
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence

from drill_twin.errors import DrillTwinError
from drill_twin.nodes.launch import ChildNode, Monitor, node_command, ros_env

__all__ = ['LiveError', 'LiveSession']


class LiveError(DrillTwinError, RuntimeError):
    """The live twin could not start or run (a node exited, or the graph never came up)."""


class LiveSession:
    """Child nodes in a namespace and a `Monitor` of their topics.

    Parameters
    ----------
    specs : sequence of (name, module, params)
        The nodes to start (``drill_twin.nodes.sim`` ...), each with its ROS parameters.
    topics : mapping
        What the monitor records: topic -> (message class, QoS, convert) (see `Monitor`).
    namespace : str
        Namespace of every node.
    log_dir : path
        Where each node's output goes (``<name>.log``).
    domain_id : int, optional
        DDS domain; default the caller's ROS_DOMAIN_ID.
    discovery : str
        ROS_AUTOMATIC_DISCOVERY_RANGE of every node (LOCALHOST keeps DDS on this host).
    before_start : callable, optional
        ``before_start(monitor)`` runs once the monitor is up, before any node starts (it may
        raise LiveError: nothing is started then).
    """

    def __init__(self, specs: Sequence[tuple[str, str, Mapping[str, Any]]],
                 topics: Mapping[str, tuple], *, namespace: str, log_dir: str | Path,
                 domain_id: Optional[int] = None, discovery: str = 'LOCALHOST',
                 before_start: Optional[Callable[[Monitor], None]] = None) -> None:
        self.namespace = namespace.rstrip('/')
        self._specs, self._topics = list(specs), dict(topics)
        self._log_dir, self._domain_id, self._discovery = Path(log_dir), domain_id, discovery
        self.children: list[ChildNode] = []
        self.monitor: Optional[Monitor] = None
        self.t_resume = math.nan     # monotonic time of `resume` [s]
        self.exit_codes: dict[str, Optional[int]] = {}
        self._before_start = before_start

    def __enter__(self) -> LiveSession:
        self._log_dir.mkdir(parents=True, exist_ok=True)
        self.monitor = Monitor(self._topics, domain_id=self._domain_id,
                               discovery=self._discovery, namespace=self.namespace)
        if self._before_start is not None:
            try:
                self._before_start(self.monitor)
            except BaseException:
                self.monitor.close()
                raise
        env = ros_env(self._domain_id, self._discovery)
        for name, module, params in self._specs:
            self.children.append(ChildNode(name, node_command(module, self.namespace, params),
                                           env, self._log_dir / f'{name}.log'))
        return self

    def __exit__(self, *exc) -> None:
        for child in self.children:
            if child.alive():
                child.stop(signal.SIGINT)
        if self.monitor is not None:
            self.monitor.close()

    @property
    def logs(self) -> dict[str, str]:
        """Node name -> log file."""
        return {c.name: str(c.log_path) for c in self.children}

    def child(self, name: str) -> ChildNode:
        """Return the child node called `name`."""
        return next(c for c in self.children if c.name == name)

    def check_alive(self, when: str = '') -> None:
        """Raise LiveError with its output if a node has exited."""
        dead = [c for c in self.children if not c.alive()]
        if dead:
            c = dead[0]
            raise LiveError(f'node {c.name} exited with code {c.proc.returncode}{when}:\n'
                            f'{c.output()}')

    def wait_ready(self, ready: Callable[[], bool], timeout: float) -> None:
        """Spin until `ready()`; LiveError if a node exits or `timeout` [s] passes."""
        def check() -> bool:
            self.check_alive(' during start-up')
            return ready()
        if not self.monitor.spin_until(check, timeout):
            raise LiveError(f'the nodes did not come up within {timeout:g} s; logs: '
                            + ', '.join(self.logs.values()))

    def resume(self, sim: str = 'sim') -> None:
        """Resume the (paused) simulator through its pause service."""
        from std_srvs.srv import SetBool
        reply = self.monitor.call(SetBool, f'{self.namespace}/{sim}/pause',
                                  SetBool.Request(data=False))
        if reply is None or not reply.success:
            raise LiveError(f'the simulator did not resume: {reply}')
        self.t_resume = time.monotonic()

    def wait(self, done: Callable[[], bool], limit: float,
             on_tick: Optional[Callable[[], None]] = None, what: str = 'the run') -> None:
        """Spin until `done()`, calling `on_tick()` about 5 times a second.

        Raises LiveError if a node exits or `limit` [s] of wall time pass.
        """
        start = time.monotonic()
        while not done():
            if time.monotonic() - start > limit:
                raise LiveError(f'{what} did not finish within {limit:.0f} s')
            self.check_alive()
            self.monitor.spin_until(done, 0.2)
            if on_tick is not None:
                on_tick()

    def stop(self) -> dict[str, Optional[int]]:
        """Stop every node (SIGINT to all first, then each escalates); return the exit codes."""
        for child in self.children:
            child.send(signal.SIGINT)
        for child in self.children:
            self.exit_codes[child.name] = child.stop(signal.SIGINT, sent=True)
        self.monitor.spin_for(0.0)
        return self.exit_codes

"""Recorder node: write the twin's topics, as received, into a rosbag2-compatible MCAP bag.

``ros2 run drill_twin recorder --ros-args -r __ns:=/drill -p use_sim_time:=true -p bag_name:=run1``
(bag ``bags/run1``; ``-p output:=PATH`` names the bag directory in one path).

Raw subscriptions hand over the CDR bytes, which are written without re-encoding. By default
every topic under the node's namespace that has a publisher is recorded (found again every
``discovery_period``; never ``/rosout``, ``/parameter_events``), with ``/clock`` (so ``ros2 bag
play`` and the replay node give ``use_sim_time`` nodes their clock; ``record_clock:=false`` drops
it) and ``/diagnostics`` (what explains a run afterwards), or the topics of the ``topics``
parameter. The log time of a message is its ``header.stamp`` (the simulation time) when its first
field is a ``std_msgs/Header``, the clock value for ``/clock``, else its receive time on the
node's clock (simulation time under ``use_sim_time:=true``, which header-less topics of the twin
therefore need); ``/diagnostics`` also takes the receive time, whatever clock its publisher
stamps with, so a bag's span stays the run's. SIGINT and
SIGTERM stop taking new work, drain what is queued, finish the bag and exit 0; the bag is flushed
at least once a second, so SIGKILL loses about a second at most (``drill-twin bag recover``).

Parameters are checked before anything is created: ``discovery_period`` is a number of seconds in
[`DISCOVERY_PERIOD_MIN`, `DISCOVERY_PERIOD_MAX`], ``compression`` one of zstd, lz4, none,
``bag_name`` a plain name (no ``/``), ``topics`` valid topic names.

Exit codes (one line on stderr for every non-zero one, no traceback):

- 0: stopped by SIGINT or SIGTERM, the bag finished -- also when the signal came during start-up
  (even during the imports; a bag is only created if recording had started);
- 1: the bag could not be created (it exists, the directory cannot be made) or written (disk
  full, I/O error). A failed write stops the recording at once and finishes the bag with what
  reached the disk (see :class:`drill_twin.bag.writer.BagWriteError`); the line names the bag,
  the cause and what was kept;
- 2: a bad configuration: an invalid parameter or ROS argument; nothing was created.
"""
if __name__ == '__main__':   # a signal during the imports below ends the process quietly
    from drill_twin.nodes import entry
    entry.quiet_start()

import functools
import math
import sys
import threading
import time
from pathlib import Path
from typing import Dict, List, Optional

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg

from drill_twin.bag.constants import (CLOCK_TOPIC, COMPRESSIONS, DEFAULT_COMPRESSION,
                                      EXCLUDED_TOPICS)
from drill_twin.bag.qos import qos_to_yaml
from drill_twin.bag.ros import has_header, header_stamp_ns, message_class, subscription_qos
from drill_twin.bag.writer import BagWriteError, BagWriter, TopicHandle
from drill_twin.errors import BagError, ConfigError
from drill_twin.interface.topics import DIAGNOSTICS
from drill_twin.nodes import runtime

__all__ = ['RecorderNode', 'main', 'DISCOVERY_PERIOD_MIN', 'DISCOVERY_PERIOD_MAX']

DISCOVERY_PERIOD_MIN = 0.01   # [s] wall time; shorter is a busy loop
DISCOVERY_PERIOD_MAX = 60.0   # [s] wall time; longer would miss topics for minutes
_QUEUE_DEPTH = 100        # subscription history: room for a burst between two spins
_FLUSH_CHECK = 0.2        # [s] wall time between checks that the bag was flushed recently
# flow control: ~/ack carries the oldest of the newest stamps written on these topics (the state
# and, with a drive loop, the per-period measurement and command: each one of them complete)
_ACKED = ('/joint_states', '/top_drive/measurement', '/top_drive/torque_command')


def _default_bag_name() -> str:
    from datetime import datetime, timezone
    return datetime.now(timezone.utc).strftime('run_%Y%m%dT%H%M%SZ')


class RecorderNode(Node):
    """Record topics into one bag.

    Construction declares and checks the parameters and creates nothing; :meth:`start`
    creates the bag and starts recording.

    Raises
    ------
    ConfigError, rclpy.exceptions.ParameterException
        On an invalid parameter (from the constructor).
    BagError
        If the bag exists (and ``overwrite`` is false) or cannot be created (from
        :meth:`start`).

    Attributes
    ----------
    failure : BagWriteError or None
        Set when writing the bag failed; recording stopped and the bag was finished with
        what had been written.
    """

    def __init__(self) -> None:
        super().__init__('recorder')
        topics = self._declare('topics', Parameter.Type.STRING_ARRAY,
                               'topics to record (relative names resolve in the node '
                               'namespace); empty = every topic under the namespace') or []
        bag_dir = self._declare('bag_dir', 'bags', 'directory that receives the bag directory')
        bag_name = self._declare('bag_name', '',
                                 'bag directory name; empty = run_<UTC timestamp>')
        output = self._declare('output', '', 'the bag directory as one path; overrides '
                               'bag_dir and bag_name when set')
        self._overwrite = self._declare('overwrite', False,
                                        'replace an existing bag of that name')
        self._record_clock = self._declare('record_clock', True, 'also record /clock (then '
                                           'ros2 bag play needs no --clock)')
        compression = self._declare('compression', DEFAULT_COMPRESSION,
                                    f'chunk compression, one of {COMPRESSIONS}')
        period = self._declare('discovery_period', 0.5,
                               'wall time between topic discoveries [s], in '
                               f'[{DISCOVERY_PERIOD_MIN}, {DISCOVERY_PERIOD_MAX}]',
                               dynamic=True)

        if compression not in COMPRESSIONS:
            raise ConfigError('compression', compression, 'one of ' + ', '.join(COMPRESSIONS))
        if isinstance(period, bool) or not isinstance(period, (int, float)) or not (
                math.isfinite(period)
                and DISCOVERY_PERIOD_MIN <= period <= DISCOVERY_PERIOD_MAX):
            raise ConfigError('discovery_period', period, f'a number of seconds in '
                              f'[{DISCOVERY_PERIOD_MIN}, {DISCOVERY_PERIOD_MAX}]')
        if '/' in bag_name or bag_name in ('.', '..'):
            raise ConfigError('bag_name', bag_name, 'a directory name without "/" '
                              '(use output:=PATH for a path)')
        self._wanted = {self._resolve(t) for t in topics} if topics else None
        self._compression = compression
        self._period = float(period)
        self.bag_path = (Path(output) if output
                         else Path(bag_dir) / (bag_name or _default_bag_name()))
        self.bag: Optional[BagWriter] = None
        self.failure: Optional[BagWriteError] = None
        self.done = threading.Event()   # set on a failed write: the runtime then stops
        self.exit_code = runtime.EXIT_OK
        self._ack = None
        self._acked: Dict[str, int] = {}   # acknowledged topic -> newest stamp written [ns]
        self._recording: Dict[str, object] = {}
        self._skipped: set = set()

    def _declare(self, name: str, default, description: str, dynamic: bool = False):
        """Declare a read-only parameter (a change needs a new bag) and return its value."""
        descriptor = ParameterDescriptor(description=description, read_only=True,
                                         dynamic_typing=dynamic)
        return self.declare_parameter(name, default, descriptor).value

    def _resolve(self, topic: str) -> str:
        try:
            return self.resolve_topic_name(topic)
        except _rclpy.RCLError:
            raise ConfigError('topics', topic, 'valid topic names') from None

    def start(self) -> None:
        """Create the bag, start the timers and subscribe to what is there."""
        self.bag = BagWriter(self.bag_path, overwrite=self._overwrite,
                             compression=self._compression)
        self._ack = self.create_publisher(ClockMsg, '~/ack', 10)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self._period, self._discover_callback, clock=wall)
        self.create_timer(_FLUSH_CHECK, self._flush_callback, clock=wall)
        self.get_logger().info(f'recording into {self.bag.directory}')
        self._discover_callback()

    def _failed(self, err: BagWriteError) -> None:
        """Stop recording after a failed write (the writer already finished the bag)."""
        if self.failure is None:
            self.failure = err
            print(f'recorder: error: {err}', file=sys.stderr, flush=True)
            self.exit_code = runtime.EXIT_FAILED
            self.done.set()
        for subscription in self._recording.values():
            self.destroy_subscription(subscription)
        self._recording.clear()

    # -- discovery ---------------------------------------------------------------------------

    def _selected(self, name: str) -> bool:
        if self._ack is not None and name == self._ack.topic_name:   # our own acknowledgements
            return False
        if name == CLOCK_TOPIC:
            return bool(self._record_clock)
        if self._wanted is not None:
            return name in self._wanted
        if name == DIAGNOSTICS:
            return True
        if name in EXCLUDED_TOPICS or any(part.startswith('_') for part in name.split('/')):
            return False
        namespace = self.get_namespace().rstrip('/')
        return not namespace or name.startswith(namespace + '/')

    def _discover_callback(self) -> None:
        if self.failure is not None or self.bag is None or self.bag.closed:
            return
        for name, types in self.get_topic_names_and_types():
            if name in self._recording or name in self._skipped or not self._selected(name):
                continue
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(name)]
            if not offered:
                continue  # nothing to record until something publishes
            self._subscribe(name, types, offered)
            if self.failure is not None:
                return

    def _subscribe(self, name: str, types: List[str], offered: list) -> None:
        type_name = types[0]
        if len(types) > 1:
            self.get_logger().warning(f'{name} has several types {types}; '
                                      f'recording {type_name}')
        try:
            cls = message_class(type_name)
            handle = self.bag.add_topic(name, type_name, qos_to_yaml(offered))
        except BagWriteError as err:
            self._failed(err)
            return
        except (ValueError, BagError) as err:
            self.get_logger().error(f'not recording {name}: {err}')
            self._skipped.add(name)
            return
        qos = subscription_qos(offered, _QUEUE_DEPTH)
        # Clock's first field has a Header stamp's layout: its value is the log time
        stamped = (type_name == 'rosgraph_msgs/msg/Clock'
                   or (has_header(cls) and name != DIAGNOSTICS))
        callback = functools.partial(self._message_callback, handle, stamped)
        self._recording[name] = self.create_subscription(cls, name, callback, qos, raw=True)
        self.get_logger().info(f'recording {name} [{type_name}]')

    # -- recording ---------------------------------------------------------------------------

    def _message_callback(self, handle: TopicHandle, stamped: bool, data: bytes,
                          info: dict) -> None:
        log_time = header_stamp_ns(data) if stamped else None
        if log_time is None:
            log_time = self.get_clock().now().nanoseconds
        publish_time = info.get('source_timestamp') or log_time
        if self.bag is not None and not self.bag.closed:
            try:
                self.bag.write(handle, data, log_time, publish_time)
            except BagWriteError as err:
                self._failed(err)
                return
            if stamped and handle.topic.endswith(_ACKED):   # flow control (sim: ack_topic)
                self._acked[handle.topic] = log_time
                msg = ClockMsg()
                msg.clock.sec, msg.clock.nanosec = divmod(min(self._acked.values()),
                                                          1_000_000_000)
                self._ack.publish(msg)

    def _flush_callback(self) -> None:
        if self.bag is not None and not self.bag.closed:
            try:
                self.bag.flush_if_due()
            except BagWriteError as err:
                self._failed(err)

    @property
    def recorded_topics(self) -> List[str]:
        """Names of the topics subscribed so far."""
        return sorted(self._recording)

    def drain(self, executor, quiet: float = 0.2, limit: float = 2.0) -> None:
        """Spin until no message arrived for ``quiet`` [s] (at most ``limit`` [s] wall)."""
        if self.bag is None:
            return
        end = time.monotonic() + limit
        count, calm_since = self.bag.message_count, time.monotonic()
        while (time.monotonic() < end and time.monotonic() - calm_since < quiet
               and self.failure is None):
            executor.spin_once(timeout_sec=0.02)
            if self.bag.message_count != count:
                count, calm_since = self.bag.message_count, time.monotonic()

    def finish(self) -> Optional[Path]:
        """Stop recording and finish the bag (idempotent); return its directory."""
        for subscription in self._recording.values():
            self.destroy_subscription(subscription)
        self._recording.clear()
        if self.bag is None or self.bag.closed:
            return None
        try:
            path = self.bag.close()
        except BagWriteError as err:
            self._failed(err)
            return None
        self.get_logger().info(f'bag finished: {path} ({self.bag.message_count} messages)')
        return path

    def destroy_node(self) -> None:
        """Finish the bag, then destroy the node."""
        self.finish()
        super().destroy_node()


def main(args=None) -> int:
    """Run the recorder until SIGINT/SIGTERM (exit codes: module docstring, `runtime`)."""
    return runtime.run('recorder', RecorderNode, args)


if __name__ == '__main__':
    sys.exit(main())

"""Recorder node: write the twin's topics, as received, into a rosbag2-compatible MCAP bag.

``ros2 run drill_twin recorder --ros-args -r __ns:=/drill -p use_sim_time:=true -p bag_name:=run1``
(bag ``bags/run1``; ``-p output:=PATH`` names the bag directory in one path).

Raw subscriptions hand over the CDR bytes, which are written without re-encoding. By default
every topic under the node's namespace that has a publisher is recorded (found again every
``discovery_period``; never ``/clock``, ``/rosout``, ``/parameter_events``), or the topics of the
``topics`` parameter. The log time of a message is its ``header.stamp`` (the simulation time) when
its first field is a ``std_msgs/Header``, else its receive time on the node's clock (simulation
time under ``use_sim_time:=true``, which header-less topics of the twin therefore need). SIGINT and
SIGTERM stop taking new work, drain what is queued, finish the bag and exit 0; the bag is flushed
at least once a second, so SIGKILL loses about a second at most (``drill-twin bag recover``).
"""
import functools
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Dict, List, Optional

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import NameValidationException, ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from . import _ros_io as io
from ..bag.constants import COMPRESSIONS, DEFAULT_COMPRESSION, EXCLUDED_TOPICS
from ..bag.qos import qos_to_yaml
from ..bag.ros import has_header, header_stamp_ns, message_class
from ..bag.writer import BagWriter, TopicHandle
from ..errors import BagError

__all__ = ['RecorderNode', 'main']

_QUEUE_DEPTH = 100        # subscription history: room for a burst between two spins
_FLUSH_CHECK = 0.2        # [s] wall time between checks that the bag was flushed recently


def _default_bag_name() -> str:
    return datetime.now(timezone.utc).strftime('run_%Y%m%dT%H%M%SZ')


class RecorderNode(Node):
    """Record topics into one bag; the bag is created when the node is constructed.

    Raises
    ------
    BagError
        If the bag exists (and ``overwrite`` is false) or cannot be created.
    ValueError
        On an invalid ``compression`` or topic name.
    """

    def __init__(self) -> None:
        super().__init__('recorder')
        topics = self._declare('topics', Parameter.Type.STRING_ARRAY,
                               'topics to record (relative names resolve in the node namespace); '
                               'empty = every topic under the namespace') or []
        bag_dir = self._declare('bag_dir', 'bags', 'directory that receives the bag directory')
        bag_name = self._declare('bag_name', '', 'bag directory name; empty = run_<UTC timestamp>')
        output = self._declare('output', '', 'the bag directory as one path; overrides bag_dir '
                               'and bag_name when set')
        overwrite = self._declare('overwrite', False, 'replace an existing bag of that name')
        compression = self._declare('compression', DEFAULT_COMPRESSION,
                                    f'chunk compression, one of {COMPRESSIONS}')
        period = self._declare('discovery_period', 0.5, 'wall time between topic discoveries [s]')

        self._wanted = {self._resolve(t) for t in topics} if topics else None
        directory = Path(output) if output else Path(bag_dir) / (bag_name or _default_bag_name())
        self.bag = BagWriter(directory, overwrite=overwrite, compression=compression)
        self._recording: Dict[str, object] = {}
        self._skipped: set = set()
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(period), self._discover_callback, clock=wall)
        self.create_timer(_FLUSH_CHECK, self._flush_callback, clock=wall)
        self._discover_callback()
        self.get_logger().info(f'recording into {self.bag.directory}')

    def _declare(self, name: str, default, description: str):
        """Declare a read-only parameter (a change needs a new bag) and return its value."""
        descriptor = ParameterDescriptor(description=description, read_only=True)
        return self.declare_parameter(name, default, descriptor).value

    def _resolve(self, topic: str) -> str:
        try:
            return self.resolve_topic_name(topic)
        except _rclpy.RCLError as err:
            raise ValueError(f'topics: {topic!r} is not a valid topic name ({err})') from None

    # -- discovery -------------------------------------------------------------------------------

    def _selected(self, name: str) -> bool:
        if self._wanted is not None:
            return name in self._wanted
        if name in EXCLUDED_TOPICS or any(part.startswith('_') for part in name.split('/')):
            return False
        namespace = self.get_namespace().rstrip('/')
        return not namespace or name.startswith(namespace + '/')

    def _discover_callback(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._recording or name in self._skipped or not self._selected(name):
                continue
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(name)]
            if not offered:
                continue  # nothing to record until something publishes
            self._subscribe(name, types, offered)

    def _subscribe(self, name: str, types: List[str], offered: list) -> None:
        type_name = types[0]
        if len(types) > 1:
            self.get_logger().warning(f'{name} has several types {types}; recording {type_name}')
        try:
            cls = message_class(type_name)
            handle = self.bag.add_topic(name, type_name, qos_to_yaml(offered))
        except (ValueError, BagError) as err:
            self.get_logger().error(f'not recording {name}: {err}')
            self._skipped.add(name)
            return
        reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
        latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
        qos = QoSProfile(
            depth=_QUEUE_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        callback = functools.partial(self._message_callback, handle, has_header(cls))
        self._recording[name] = self.create_subscription(cls, name, callback, qos, raw=True)
        self.get_logger().info(f'recording {name} [{type_name}]')

    # -- recording -------------------------------------------------------------------------------

    def _message_callback(self, handle: TopicHandle, stamped: bool, data: bytes,
                          info: dict) -> None:
        log_time = header_stamp_ns(data) if stamped else None
        if log_time is None:
            log_time = self.get_clock().now().nanoseconds
        publish_time = info.get('source_timestamp') or log_time
        if not self.bag.closed:
            self.bag.write(handle, data, log_time, publish_time)

    def _flush_callback(self) -> None:
        self.bag.flush_if_due()

    @property
    def recorded_topics(self) -> List[str]:
        """Names of the topics subscribed so far."""
        return sorted(self._recording)

    def drain(self, executor, quiet: float = 0.2, limit: float = 2.0) -> None:
        """Spin until no message arrived for ``quiet`` [s] (at most ``limit`` [s] of wall time)."""
        end = time.monotonic() + limit
        count, calm_since = self.bag.message_count, time.monotonic()
        while time.monotonic() < end and time.monotonic() - calm_since < quiet:
            executor.spin_once(timeout_sec=0.02)
            if self.bag.message_count != count:
                count, calm_since = self.bag.message_count, time.monotonic()

    def finish(self) -> Optional[Path]:
        """Stop recording and finish the bag (idempotent); return its directory."""
        for subscription in self._recording.values():
            self.destroy_subscription(subscription)
        self._recording.clear()
        if self.bag.closed:
            return None
        path = self.bag.close()
        self.get_logger().info(f'bag finished: {path} ({self.bag.message_count} messages)')
        return path

    def destroy_node(self) -> None:
        """Finish the bag, then destroy the node."""
        self.finish()
        super().destroy_node()


def main(args=None) -> int:
    """Run the recorder until SIGINT/SIGTERM; 0 on a clean finish, 1 if the bag was refused."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = io.signal_stop_event()
    try:
        node = RecorderNode()
    except (BagError, ValueError, ParameterException, NameValidationException) as err:
        print(f'recorder: error: {err}', file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
        node.drain(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""Replay node: publish a bag back onto its topics at the recorded pace, with ``/clock``.

``ros2 run drill_twin replay bags/run1`` or ``... replay --ros-args -p bag:=bags/run1 -p rate:=2.0``

A pacing thread sleeps to absolute deadlines on ``time.monotonic()`` (message ``i`` goes out at
``start + (t_i - t_0) / rate``) and publishes the recorded CDR bytes unchanged; the main thread
spins the executor. With ``clock`` (default) it publishes ``rosgraph_msgs/Clock`` on ``/clock``
from the bag's log times (``clock_rate`` ticks per wall second, plus one at every message), so
nodes with ``use_sim_time:=true`` follow the bag; a ``/clock`` recorded in the bag (a live
bag has one) is then not played as well. With ``clock:=false`` a recorded ``/clock`` plays as any
topic, as ``ros2 bag play`` without ``--clock`` does. Without ``loop`` the node exits 0 at the
end of the bag; SIGINT and SIGTERM stop it cleanly (exit 0). A bad bag gives a one-line error,
exit 1; a bad parameter (a ``start_offset`` past the end of the bag, no bag) exit 2
(`runtime`).
"""

if __name__ == '__main__':   # a signal during the imports below ends the process quietly
    from drill_twin.nodes import entry
    entry.quiet_start()

import sys
import threading
import time
from pathlib import Path
from typing import Dict, List, Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from . import runtime
from ..bag.constants import CLOCK_TOPIC
from ..bag.reader import BagReader
from ..bag.ros import message_class, qos_profile_from_dict
from ..errors import BagError, ConfigError

__all__ = ['ReplayNode', 'main']

_ACK_TIMEOUT = 2.0  # [s] at the end, wait this long for reliable subscribers to acknowledge


def _clock_message(ns: int) -> Clock:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(ns, 1_000_000_000)
    return msg


class ReplayNode(Node):
    """Publish the messages of one bag; :meth:`start` begins playing on a thread.

    Parameters
    ----------
    bag : str, optional
        Bag path used when the ``bag`` parameter is empty (the positional command-line argument).

    Raises
    ------
    BagError
        If the bag is missing or unreadable.
    ValueError
        If no bag is given, or a parameter is out of range.
    """

    def __init__(self, bag: str = '') -> None:
        super().__init__('replay')
        path = self._declare('bag', '', 'bag directory or .mcap file') or bag
        self._rate = self._declare('rate', 1.0, 'playback speed factor (2 = twice as fast)',
                                   FloatingPointRange(from_value=1e-3, to_value=1e3))
        self._offset = self._declare('start_offset', 0.0, 'skip this much of the bag [s]',
                                     FloatingPointRange(from_value=0.0, to_value=1e9))
        self._loop = self._declare('loop', False, 'start again at the end of the bag')
        wanted = self._declare('topics', Parameter.Type.STRING_ARRAY,
                               'topics to play; empty = all') or []
        clock = self._declare('clock', True, 'publish /clock from the bag log times')
        clock_rate = self._declare('clock_rate', 100.0, '/clock ticks per wall second [Hz]',
                                   FloatingPointRange(from_value=1.0, to_value=1e4))
        self._wait_for = self._declare('wait_for_subscribers', 0,
                                       'before playing, wait until every topic has this many '
                                       'subscribers', IntegerRange(from_value=0, to_value=100))
        if not path:
            raise ValueError('no bag given: pass a path or -p bag:=PATH')
        self.path = Path(path)
        with BagReader(self.path) as reader:  # fails early, with the one-line BagError
            topics = dict(reader.topics)
            self.start_ns, self.end_ns = reader.start_ns, reader.end_ns
        length = (self.end_ns - self.start_ns) * 1e-9
        if self._offset > length:   # nothing would ever play (a loop would spin on nothing)
            raise ConfigError('start_offset', self._offset, f'at most the bag\'s length, '
                              f'{length:.3f} s')
        wanted = {t if t.startswith('/') else '/' + t for t in wanted}
        for name in sorted(wanted - set(topics)):
            self.get_logger().warning(f'{name} is not in the bag')
        self._topics: Optional[List[str]] = sorted(wanted & set(topics)) if wanted else None
        self._players: Dict[str, object] = {}
        for name, info in topics.items():
            if self._topics is not None and name not in self._topics:
                continue
            if clock and name == CLOCK_TOPIC:   # ours follows the same log times
                continue
            try:
                cls = message_class(info.type_name)
            except ValueError as err:
                self.get_logger().error(f'not playing {name}: {err}')
                continue
            qos = qos_profile_from_dict(info.qos[0] if info.qos else {})
            self._players[name] = self.create_publisher(cls, name, qos)
        self._clock_pub = None
        if clock:
            self._clock_pub = self.create_publisher(
                Clock, CLOCK_TOPIC, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self._clock_period = 1.0 / clock_rate
        self._last_clock = None
        self._stop = threading.Event()
        self.done = threading.Event()
        self.exit_code = 0
        self.published = 0
        self._thread = threading.Thread(target=self._run, name='replay', daemon=True)

    def _declare(self, name: str, default, description: str, value_range=None):
        descriptor = ParameterDescriptor(description=description, read_only=True)
        if isinstance(value_range, FloatingPointRange):
            descriptor.floating_point_range = [value_range]
        elif isinstance(value_range, IntegerRange):
            descriptor.integer_range = [value_range]
        return self.declare_parameter(name, default, descriptor).value

    # -- playing ---------------------------------------------------------------------------------

    def start(self) -> None:
        """Start the pacing thread."""
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop playing and join the thread (idempotent)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def _run(self) -> None:
        try:
            self._wait_for_subscribers()
            while not self._stop.is_set():
                if self._play_once() == 0 and not self._stop.is_set():
                    raise BagError(self.path, 'no message to play from start_offset on (with '
                                   'the topics asked for)')
                if not self._loop:
                    break
            for publisher in self._players.values():
                if self._stop.is_set():
                    break
                publisher.wait_for_all_acked(Duration(seconds=_ACK_TIMEOUT))
        except BagError as err:
            self.get_logger().error(str(err))
            self.exit_code = 1
        finally:
            self.done.set()

    def _wait_for_subscribers(self) -> None:
        while self._wait_for and not self._stop.is_set():
            if all(p.get_subscription_count() >= self._wait_for
                   for p in self._players.values()):
                return
            self._stop.wait(0.02)

    def _publish_clock(self, ns: int) -> None:
        if self._clock_pub is not None and (self._last_clock is None or ns > self._last_clock):
            self._clock_pub.publish(_clock_message(ns))
            self._last_clock = ns

    def _play_once(self) -> int:
        """Play the bag once from `start_offset`; return the messages published."""
        t0 = self.start_ns + int(round(self._offset * 1e9))
        count = 0
        self._last_clock = None
        with BagReader(self.path) as reader:
            wall0 = time.monotonic()
            next_tick = wall0
            for record in reader.records(self._topics, start_ns=t0):
                publisher = self._players.get(record.topic)
                if publisher is None:
                    continue
                deadline = wall0 + (record.log_time_ns - t0) / 1e9 / self._rate
                while True:
                    now = time.monotonic()
                    if self._stop.is_set():
                        return count
                    if now >= deadline:
                        break
                    if self._clock_pub is not None and now >= next_tick:
                        self._publish_clock(t0 + int((now - wall0) * self._rate * 1e9))
                        next_tick = max(next_tick + self._clock_period, now)
                    wake = min(deadline, next_tick) if self._clock_pub is not None else deadline
                    self._stop.wait(max(0.0, wake - now))
                self._publish_clock(record.log_time_ns)
                publisher.publish(record.data)
                self.published += 1
                count += 1
        return count

    def destroy_node(self) -> None:
        """Stop playing, then destroy the node."""
        self.stop()
        super().destroy_node()


def main(args=None) -> int:
    """Play a bag (exit codes: `drill_twin.nodes.runtime`)."""
    argv = list(sys.argv if args is None else args)
    positional = remove_ros_args(argv)[1:]

    return runtime.run('replay', lambda: ReplayNode(positional[0] if positional else ''), argv)


if __name__ == '__main__':
    sys.exit(main())

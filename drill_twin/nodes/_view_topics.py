"""The view's topic forwarder: the twin's ROS topics as Foxglove channels, CDR bytes unchanged.

Every topic under the node's namespace that has a publisher (found again every discovery), plus
``/clock`` and ``/diagnostics``; never ``/rosout`` or ``/parameter_events``. A topic is subscribed
in ROS (raw) while some client subscribes to its channel, as foxglove_bridge does, or while a
`consumer` needs it. The message time is the header stamp of a message that starts with a
``std_msgs/Header`` (simulated time), the clock value for ``rosgraph_msgs/Clock``, else the receive
time on the node's clock; ``/diagnostics`` also takes the receive time (its stamps are the
publisher's, not necessarily simulated time). A latched topic is sent again to a new subscriber.
"""
from __future__ import annotations

import functools
import threading
from typing import Any, Callable, Optional

from rclpy.qos import DurabilityPolicy

from drill_twin.bag.ros import has_header, header_stamp_ns, message_class, subscription_qos
from drill_twin.bag.schema import message_definition
from drill_twin.errors import BagError
from drill_twin.interface import topics

__all__ = ['TopicForwarder', 'GLOBAL_TOPICS', 'EXCLUDED_TOPICS', 'stamped_by_header']

GLOBAL_TOPICS = (topics.CLOCK, topics.DIAGNOSTICS)   # twin topics outside the namespace
EXCLUDED_TOPICS = ('/rosout', '/parameter_events')
_QUEUE_DEPTH = 100        # subscription history: room for a burst between two spins
_CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'


def stamped_by_header(name: str, type_name: str, cls: type) -> bool:
    """Return True if a message's time is its header stamp (or the Clock's value).

    Else it is the receive time.
    """
    return type_name == _CLOCK_TYPE or (has_header(cls) and name != topics.DIAGNOSTICS)


class TopicForwarder:
    """Advertise the selected topics as channels and forward their messages while watched.

    Parameters
    ----------
    node : rclpy.node.Node
        The view node: the ROS graph, its clock and subscriptions.
    foxglove : module
        The foxglove-sdk module.
    context : foxglove.Context
        The channels' context (the server's).
    consumers : mapping, optional
        Topic -> callable ``(data, log_time [ns])`` fed every message of that topic (the
        view's `FramePublisher`).
    wanted : callable, optional
        ``wanted() -> bool``: whether the consumers need their topics subscribed now.
    """

    def __init__(self, node, foxglove, context, consumers: Optional[dict] = None,
                 wanted: Optional[Callable[[], bool]] = None) -> None:
        self._node, self._fg, self._context = node, foxglove, context
        self._consumers = dict(consumers or {})
        self._consumers_wanted = wanted or (lambda: False)
        self._lock = threading.Lock()
        self._channels: dict[str, Any] = {}       # ROS topic -> foxglove Channel
        self._routes: dict[str, tuple] = {}        # ROS topic -> (class, QoS, callback)
        self._forwarding: dict[str, Any] = {}     # ROS topic -> subscription, while watched
        self._watchers: dict[str, set[int]] = {}  # topic -> ids of the clients watching
        self._skipped: set[str] = set()
        self._latched: dict[str, tuple[bytes, int]] = {}   # topic -> last (data, log time)
        self.forwarded = 0                        # messages forwarded to the server
        self._wake = node.create_guard_condition(self.update_subscriptions)

    @property
    def served_topics(self) -> list[str]:
        """Names of the topics advertised so far."""
        return sorted(self._routes)

    def _selected(self, name: str) -> bool:
        if name in EXCLUDED_TOPICS or any(part.startswith('_') for part in name.split('/')):
            return False
        if name in GLOBAL_TOPICS:
            return True
        namespace = self._node.get_namespace().rstrip('/')
        return not namespace or name.startswith(namespace + '/')

    def discover(self) -> None:
        """Advertise the new topics that have a publisher; (un)subscribe as watched."""
        node = self._node
        for name, types in node.get_topic_names_and_types():
            if name in self._routes or name in self._skipped or not self._selected(name):
                continue
            offered = [info.qos_profile for info in node.get_publishers_info_by_topic(name)]
            if offered:   # nothing to forward until something publishes
                self._advertise(name, types, offered)
        self.update_subscriptions()

    def _advertise(self, name: str, types: list, offered: list) -> None:
        type_name, log = types[0], self._node.get_logger()
        if len(types) > 1:
            log.warning(f'{name} has several types {types}; serving {type_name}')
        try:
            cls = message_class(type_name)
            schema = self._fg.Schema(name=type_name, encoding='ros2msg',
                                     data=message_definition(type_name).encode())
        except (ValueError, BagError) as err:
            log.error(f'not serving {name}: {err}')
            self._skipped.add(name)
            return
        qos = subscription_qos(offered, _QUEUE_DEPTH)
        latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        channel = self._fg.Channel(name, schema=schema, message_encoding='cdr',
                                   context=self._context)
        self._channels[name] = channel
        callback = functools.partial(self._message, name, channel,
                                     stamped_by_header(name, type_name, cls), latched)
        self._routes[name] = (cls, qos, callback)
        log.info(f'serving {name} [{type_name}]')

    def watch(self, client_id: int, topic: str, watching: bool) -> None:
        """Note that a client (un)subscribed a channel; the executor thread (un)subscribes ROS."""
        with self._lock:
            clients = self._watchers.setdefault(topic, set())
            (clients.add if watching else clients.discard)(client_id)
        if watching:
            self.resend_latched(topic)
        try:
            self._wake.trigger()
        except Exception:   # the node is being destroyed: nothing to update any more
            pass

    def watched(self, topic: str) -> bool:
        """Return True while some client subscribes to `topic`'s channel."""
        with self._lock:
            return bool(self._watchers.get(topic))

    def update_subscriptions(self) -> None:
        """Subscribe to the topics some client (or consumer) needs; drop the others."""
        with self._lock:
            wanted = {t for t, clients in self._watchers.items() if clients}
        if self._consumers_wanted():
            wanted |= set(self._consumers)
        node = self._node
        for name, (cls, qos, callback) in self._routes.items():
            if name in wanted and name not in self._forwarding:
                self._forwarding[name] = node.create_subscription(cls, name, callback, qos,
                                                                  raw=True)
            elif name not in wanted and name in self._forwarding:
                node.destroy_subscription(self._forwarding.pop(name))

    def _message(self, name: str, channel, stamped: bool, latched: bool, data: bytes,
                 info=None) -> None:
        log_time = header_stamp_ns(data) if stamped else None
        if log_time is None or log_time < 0:
            log_time = max(self._node.get_clock().now().nanoseconds, 0)
        channel.log(data, log_time=log_time)
        self.forwarded += 1
        if latched:
            with self._lock:
                self._latched[name] = (data, log_time)
        consumer = self._consumers.get(name)
        if consumer is not None:
            consumer(data, log_time)

    def resend_latched(self, topic: str) -> None:
        """Send the last message of a latched topic again (a client just subscribed to it).

        Only while the topic is subscribed: a new subscription gets the latched message from
        DDS itself.
        """
        with self._lock:
            last = self._latched.get(topic)
        channel = self._channels.get(topic)
        if last is not None and channel is not None and topic in self._forwarding:
            channel.log(last[0], log_time=last[1])

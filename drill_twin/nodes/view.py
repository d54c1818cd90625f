"""The live view node (``ros2 run drill_twin view``): the running twin over Foxglove's WebSocket.

``ros2 run drill_twin view --ros-args -r __ns:=/drill -p use_sim_time:=true`` serves
``ws://127.0.0.1:8765`` (parameters ``view_address``, ``view_port``; port 0 picks a free one,
logged) with the ``foxglove-sdk`` package; open it in Foxglove (desktop or web: open connection,
Foxglove WebSocket, the address) or Lichtblick and load ``config/foxglove/drill_twin.json``.
Clients may offer either subprotocol name, ``foxglove.sdk.v1`` or ``foxglove.websocket.v1``
(`drill_twin.nodes._view_handshake`: the SDK itself accepts only the first).

What a client gets:

* **Channels**: every topic under the node's namespace that has a publisher (found again every
  ``discovery_period``), plus ``/clock`` and ``/diagnostics``; never ``/rosout`` or
  ``/parameter_events``. A topic is subscribed in ROS (raw) while some client subscribes to its
  channel, as foxglove_bridge does, and forwarded unchanged: CDR bytes (encoding
  ``cdr``) with the ``ros2msg`` schema of ``drill_twin.bag.schema.message_definition`` (the
  text rosbag2 writes). The message time is the header stamp when the message starts with a
  ``std_msgs/Header`` (simulated time), the clock value for ``rosgraph_msgs/Clock``, else the
  receive time on the node's clock -- simulation time under ``use_sim_time:=true``, which the
  header-less topics therefore need. With ``use_sim_time`` the server also announces the
  simulated time every 50 ms (the protocol's ``time`` capability), so Foxglove's clock follows
  /clock, and when simulated time goes back (a reset of the simulator) it starts a new session,
  so the clients drop what they buffered and plot the new run from t = 0. A latched topic
  (``params``) is sent again when a client subscribes to it. ``/diagnostics`` takes the receive
  time too. One more channel, ``<namespace>/frames``, carries Foxglove's own
  ``foxglove.FrameTransforms``: frames ``top_drive`` and ``bit`` under the markers' ``drill``
  (`drill_twin.nodes._view_frames`), so the 3-D panel needs no tf.
* **Parameters**: the simulator's (node ``sim_node``, default ``sim`` in the namespace), named as
  foxglove_bridge names them, ``<node>.<parameter>`` (``/drill/sim.publish_rate``). Get and set
  are forwarded to the simulator's ROS parameter services, so a value is validated by the same
  rules as ``ros2 param set``; a refusal keeps the old value and sends a warning status naming
  the parameter and the simulator's reason, a success none. Changes made elsewhere (parameter
  events) reach clients that subscribed to parameter updates, once.
* **Services**: the simulator's ``reset`` (std_srvs/Trigger) and ``pause`` (std_srvs/SetBool)
  under their ROS names (``/drill/sim/reset``), ``cdr``-encoded, forwarded to the simulator; no
  answer within ``call_timeout`` is a service-call failure with that reason.

A client that disappears mid-stream only ends its own connection. Exit codes as every node
(`drill_twin.nodes.runtime`): 0 on SIGINT/SIGTERM, 1 when the server cannot start (the port is
taken, foxglove-sdk missing), 2 for a bad parameter.
"""
from __future__ import annotations

if __name__ == '__main__':   # a signal during the imports below ends the process quietly
    from drill_twin.nodes import entry
    entry.quiet_start()

import math
import re
import sys
from typing import Optional

from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from drill_twin.errors import ConfigError, DrillTwinError
from drill_twin.nodes import runtime
from drill_twin.nodes._view_frames import FramePublisher
from drill_twin.nodes._view_handshake import LEGACY_SUBPROTOCOL, SubprotocolShim
from drill_twin.nodes._view_params import ParameterBridge, Statuses
from drill_twin.nodes._view_services import ServiceBridge
from drill_twin.nodes._view_topics import EXCLUDED_TOPICS, GLOBAL_TOPICS, TopicForwarder

try:   # a ROS install without the pip requirements: a one-line error at start, no traceback
    import foxglove
    from foxglove.websocket import Capability, ServerListener
except ImportError as _exc:   # pragma: no cover - the venv and CI install it
    foxglove, Capability, _IMPORT_ERROR = None, None, _exc
    ServerListener = object
else:
    _IMPORT_ERROR = None

__all__ = ['ViewNode', 'ViewError', 'main', 'served_port', 'SUBPROTOCOL', 'SUBPROTOCOLS',
           'GLOBAL_TOPICS', 'EXCLUDED_TOPICS']

SUBPROTOCOL = 'foxglove.sdk.v1'   # what foxglove-sdk 0.30 accepts (foxglove.websocket.v1 renamed)
SUBPROTOCOLS = (SUBPROTOCOL, LEGACY_SUBPROTOCOL)   # what a client may offer (the shim)
_TICK = 0.05              # [s] wall: simulated time announced to clients this often
_PARAM_EVENTS_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
_SERVING = re.compile(r'Foxglove WebSocket server on ws://(\S+):(\d+) ')


def served_port(log_text: str) -> Optional[int]:
    """Return the port a view logged it serves on (its first such line), or None.

    For launchers that start the view with ``view_port:=0`` and read its log.
    """
    match = _SERVING.search(log_text)
    return int(match.group(2)) if match else None


class ViewError(DrillTwinError, OSError):
    """The view cannot serve: foxglove-sdk is missing, or the address or port cannot be bound."""

    def __init__(self, what: str, problem: str) -> None:
        self.what, self.problem = what, problem
        super().__init__(f'{what}: {problem}')


class _Listener(ServerListener):
    """The server's callbacks (on the SDK's threads), handed to the view's parts."""

    def __init__(self, node: 'ViewNode') -> None:
        self._node = node

    def on_subscribe(self, client, channel) -> None:
        self._node.topics.watch(client.id, channel.topic, True)

    def on_unsubscribe(self, client, channel) -> None:   # also when the client is gone
        self._node.topics.watch(client.id, channel.topic, False)

    def on_get_parameters(self, client, param_names, request_id=None):
        return self._answer('get parameters', self._node.parameters.get, list(param_names))

    def on_set_parameters(self, client, parameters, request_id=None):
        return self._answer('set parameters', self._node.parameters.set, list(parameters))

    def _answer(self, what: str, method, argument) -> list:
        """Call `method`; never let an error escape into the server's thread (a status)."""
        try:
            return method(argument)
        except Exception as exc:  # noqa: BLE001 (reported to the client as an error status)
            self._node.statuses.show(f'{what} failed: {type(exc).__name__}: {exc}', 'Error',
                                     what)
            return []


class _SimClock:
    """Announce simulated time to the clients; a new session when it goes back (a reset)."""

    def __init__(self, node: Node) -> None:
        self._node, self.server, self._last = node, None, -1   # last announced [ns]

    def tick(self) -> None:
        now = self._node.get_clock().now().nanoseconds
        if self.server is None or now <= 0:
            return
        if now < self._last:
            self.server.clear_session()
            self._node.get_logger().info(f'simulated time went back to {now * 1e-9:.3f} s (a '
                                         'reset): new session, clients start afresh')
        self._last = now
        self.server.broadcast_time(now)


class ViewNode(Node):
    """Serve the twin's topics, the simulator's parameters and services to Foxglove clients.

    The node declares and checks its parameters and wires the parts, each with one job:
    `TopicForwarder` (topics as channels), `FramePublisher` (the 3-D frames),
    `ParameterBridge` and `ServiceBridge` (the simulator's parameters and services),
    `Statuses` (what clients are told) and `SubprotocolShim` (the handshake of older clients).

    Raises
    ------
    ConfigError
        On an invalid parameter (nothing is served).
    ViewError
        If foxglove-sdk is not installed or the server cannot bind its address and port.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('view', **kwargs)
        address, port, sim_node, period, timeout = self._read_parameters()
        namespace = self.get_namespace().rstrip('/')
        self.sim_name = (sim_node if sim_node.startswith('/')
                         else f'{namespace}/{sim_node}').rstrip('/')
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._fg_context = foxglove.Context()
        self.statuses = Statuses(foxglove, self.get_logger())
        self.parameters = ParameterBridge(self, foxglove, self.sim_name, timeout, self.statuses)
        self.service_bridge = ServiceBridge(self, foxglove, self.sim_name, timeout)
        self.frames = FramePublisher(foxglove, self._fg_context, namespace)
        self.topics = TopicForwarder(self, foxglove, self._fg_context,
                                     consumers=self.frames.consumers,
                                     wanted=self.wants_frames)
        self.frames.watched = self.wants_frames
        self.clock = _SimClock(self)
        self.server, self._shim = None, None
        self._serve(address, port, namespace)
        self.parameters.subscribe_events(self, _PARAM_EVENTS_QOS)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(period, self.topics.discover, clock=wall)
        if self._sim_time:
            self.create_timer(_TICK, self.clock.tick, clock=wall)
        self._log_start(address)
        self.topics.discover()

    def _read_parameters(self) -> tuple:
        """Declare and check the parameters: (address, port, sim node, period, timeout)."""
        address = self._declare('view_address', '127.0.0.1',
                                'address the WebSocket server binds (127.0.0.1: this host only)')
        port = self.declare_parameter('view_port', 8765, ParameterDescriptor(
            description='WebSocket port; 0 = any free port (logged)', read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=65535, step=1)])).value
        sim_node = self._declare('sim_node', 'sim', 'the simulator node whose parameters and '
                                 'services are served (a relative name is in the namespace)')
        period = self._declare('discovery_period', 0.5,
                               'wall time between topic discoveries [s], in [0.01, 60]')
        timeout = self._declare('call_timeout', 2.0, 'longest wait for an answer of the '
                                'simulator to a parameter or service request [s wall], in '
                                '[0.1, 60]')
        if not isinstance(address, str) or not address.strip():
            raise ConfigError('view_address', address, 'a host name or IP address')
        for key, value, low, high in (('discovery_period', period, 0.01, 60.0),
                                      ('call_timeout', timeout, 0.1, 60.0)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and low <= value <= high):
                raise ConfigError(key, value, f'a number of seconds in [{low:g}, {high:g}]')
        if not isinstance(sim_node, str) or not sim_node.strip('/'):
            raise ConfigError('sim_node', sim_node, 'a node name, e.g. sim')
        if foxglove is None:
            raise ViewError('foxglove-sdk', f'cannot be imported ({_IMPORT_ERROR}); '
                            'pip install -r requirements.txt')
        return address, int(port), sim_node, float(period), float(timeout)

    def _declare(self, name: str, default, description: str):
        descriptor = ParameterDescriptor(description=description, read_only=True)
        return self.declare_parameter(name, default, descriptor).value

    def _serve(self, address: str, port: int, namespace: str) -> None:
        """Start the SDK's server on a loopback port and the shim on (address, port)."""
        capabilities = [Capability.Parameters, Capability.Services]
        if self._sim_time:
            capabilities.append(Capability.Time)
        try:
            server = foxglove.start_server(
                name=f'drill_twin view ({namespace or "/"})', host='127.0.0.1', port=0,
                capabilities=capabilities, server_listener=_Listener(self),
                supported_encodings=['cdr'], services=self.service_bridge.services(),
                context=self._fg_context)
        except (RuntimeError, OSError, ValueError) as exc:
            raise ViewError('127.0.0.1:0', f'cannot serve: {exc}') from None
        try:
            self._shim = SubprotocolShim(address, port, server.port)
        except OSError as exc:
            server.stop()
            raise ViewError(f'{address}:{port}', f'cannot serve: {exc}') from None
        self.server = server
        self.port = self._shim.port
        self.statuses.server = self.parameters.server = self.clock.server = server

    def _log_start(self, address: str) -> None:
        log = self.get_logger()
        log.info(f'Foxglove WebSocket server on ws://{address}:{self.port} (subprotocol '
                 f'{SUBPROTOCOL} or {LEGACY_SUBPROTOCOL}); parameters and services of '
                 f'{self.sim_name}')
        if address not in ('127.0.0.1', 'localhost', '::1'):
            log.warning(f'serving beyond this host on {address}: anyone who can reach it can '
                        'set parameters and reset the simulator')
        if not self._sim_time:
            log.warning('use_sim_time is false: header-less topics are stamped with wall time, '
                        'header stamps are simulated time; run with -p use_sim_time:=true')

    def wants_frames(self) -> bool:
        """Return True while a client subscribes to the frames channel."""
        return self.topics.watched(self.frames.topic)

    @property
    def served_topics(self) -> list[str]:
        """Names of the topics advertised so far."""
        return self.topics.served_topics

    def destroy_node(self) -> None:
        """Stop the WebSocket server (clients are disconnected), then destroy the node."""
        server, shim = self.server, self._shim
        self.server = self._shim = None
        if shim is not None:
            shim.stop()
        if server is not None:
            self.statuses.server = self.parameters.server = self.clock.server = None
            server.stop()
            print(f'[INFO] [{self.get_name()}]: stopped serving; {self.topics.forwarded} '
                  'messages forwarded', file=sys.stderr, flush=True)
        super().destroy_node()


def main(args: Optional[list[str]] = None) -> int:
    """Entry point ``view``: run the view node (exit codes: `drill_twin.nodes.runtime`)."""
    return runtime.run('view', ViewNode, args)


if __name__ == '__main__':
    sys.exit(main())

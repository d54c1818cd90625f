"""The live view node (``ros2 run drill_twin view``): the running twin over Foxglove's WebSocket.

``ros2 run drill_twin view --ros-args -r __ns:=/drill -p use_sim_time:=true`` serves
``ws://127.0.0.1:8765`` (parameters ``view_address``, ``view_port``; port 0 picks a free one,
logged) with the ``foxglove-sdk`` package; open it in Foxglove (desktop or web: open connection,
Foxglove WebSocket, the address) and load ``config/foxglove/drill_twin.json``.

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
  (``params``) is sent again when a client subscribes to it.
* **Parameters**: the simulator's (node ``sim_node``, default ``sim`` in the namespace), named as
  foxglove_bridge names them, ``<node>.<parameter>`` (``/drill/sim.publish_rate``). Get and set
  are forwarded to the simulator's ROS parameter services, so a value is validated by the same
  rules as ``ros2 param set``; a refusal keeps the old value and sends a warning status naming
  the parameter and the simulator's reason. Changes made elsewhere (parameter events) reach
  clients that subscribed to parameter updates.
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

import functools
import math
import re
import sys
import threading
from pathlib import Path
from typing import Any, Optional

from rcl_interfaces.msg import (IntegerRange, ParameterDescriptor, ParameterEvent,
                                ParameterType as RosParameterType)
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter, parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_srvs.srv import SetBool, Trigger

from drill_twin.bag.cdr import serialize
from drill_twin.bag.ros import has_header, header_stamp_ns, message_class, subscription_qos
from drill_twin.bag.schema import message_definition
from drill_twin.errors import BagError, ConfigError, DrillTwinError
from drill_twin.interface import topics
from drill_twin.nodes import runtime

try:   # a ROS install without the pip requirements: a one-line error at start, no traceback
    import foxglove
    from foxglove.websocket import Capability, ServerListener
except ImportError as _exc:   # pragma: no cover - the venv and CI install it
    foxglove, Capability, _IMPORT_ERROR = None, None, _exc
    ServerListener = object
else:
    _IMPORT_ERROR = None

__all__ = ['ViewNode', 'ViewError', 'main', 'served_port', 'SUBPROTOCOL', 'GLOBAL_TOPICS',
           'EXCLUDED_TOPICS']

SUBPROTOCOL = 'foxglove.sdk.v1'   # what foxglove-sdk 0.30 accepts (foxglove.websocket.v1 renamed)
GLOBAL_TOPICS = (topics.CLOCK, topics.DIAGNOSTICS)   # twin topics outside the namespace
EXCLUDED_TOPICS = ('/rosout', '/parameter_events')
_QUEUE_DEPTH = 100        # subscription history: room for a burst between two spins
_CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
_TICK = 0.05              # [s] wall: simulated time announced to clients this often
_PARAM_EVENTS_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
_SERVICES = {'reset': Trigger, 'pause': SetBool}   # the simulator's services, as Foxglove's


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


def _srv_definition(srv_type: type) -> tuple[str, str, str]:
    """Return (``pkg/srv/Type``, request text, response text) from the installed ``.srv``."""
    package = srv_type.__module__.split('.')[0]
    name = srv_type.__name__
    dirs = []
    try:
        from ament_index_python.packages import get_package_share_directory
        dirs.append(Path(get_package_share_directory(package)))
    except (ImportError, LookupError, OSError, ValueError):
        pass
    dirs.append(Path(sys.prefix) / 'share' / package)
    for share in dirs:
        path = share / 'srv' / f'{name}.srv'
        if path.is_file():
            request, _, response = path.read_text(encoding='utf-8').partition('\n---\n')
            return f'{package}/srv/{name}', request.strip('\n'), response.strip('\n')
    raise BagError(f'share/{package}/srv/{name}.srv', 'not found')


def _to_foxglove(name: str, value_msg) -> Optional[Any]:
    """Return the foxglove Parameter of an rcl_interfaces ParameterValue (None when NOT_SET)."""
    kind = value_msg.type
    if kind == RosParameterType.PARAMETER_NOT_SET:
        return None
    value = parameter_value_to_python(value_msg)
    if kind == RosParameterType.PARAMETER_DOUBLE:
        return foxglove.Parameter(name, value=float(value), type=foxglove.ParameterType.Float64)
    if kind == RosParameterType.PARAMETER_DOUBLE_ARRAY:
        return foxglove.Parameter(name, value=[float(v) for v in value],
                                  type=foxglove.ParameterType.Float64Array)
    if kind == RosParameterType.PARAMETER_BYTE_ARRAY:
        return foxglove.Parameter(name, value=bytes(value))
    if kind in (RosParameterType.PARAMETER_BOOL_ARRAY, RosParameterType.PARAMETER_INTEGER_ARRAY,
                RosParameterType.PARAMETER_STRING_ARRAY):
        value = list(value)
    return foxglove.Parameter(name, value=value)


def _coerce(value: Any, kind: int) -> Any:
    """Return the value a client sent in the simulator parameter's type, where that is lossless.

    JSON cannot tell 50.0 from 50, so a whole number for a double parameter becomes a float;
    an integral float for an integer parameter an int. Anything else is passed on as it is (the
    simulator then refuses a wrong type with its reason).
    """
    if isinstance(value, bool):
        return value
    if kind == RosParameterType.PARAMETER_DOUBLE and isinstance(value, int):
        return float(value)
    if (kind == RosParameterType.PARAMETER_INTEGER and isinstance(value, float)
            and math.isfinite(value) and value.is_integer()):
        return int(value)
    if kind == RosParameterType.PARAMETER_DOUBLE_ARRAY and isinstance(value, list):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                for v in value]
    return value


class _Listener(ServerListener):
    """The server's callbacks (on the SDK's threads), handed to the node."""

    def __init__(self, node: 'ViewNode') -> None:
        self._node = node

    def on_subscribe(self, client, channel) -> None:
        self._node.watch(client.id, channel.topic, True)

    def on_unsubscribe(self, client, channel) -> None:   # also when the client is gone
        self._node.watch(client.id, channel.topic, False)

    def on_get_parameters(self, client, param_names, request_id=None):
        return self._answer('get parameters', self._node.get_sim_parameters, list(param_names))

    def on_set_parameters(self, client, parameters, request_id=None):
        return self._answer('set parameters', self._node.set_sim_parameters, list(parameters))

    def _answer(self, what: str, method, argument) -> list:
        """Call `method`; never let an error escape into the server's thread (a status)."""
        try:
            return method(argument)
        except Exception as exc:  # noqa: BLE001 (reported to the client as an error status)
            self._node.report_error(f'{what} failed: {type(exc).__name__}: {exc}', what)
            return []


class ViewNode(Node):
    """Serve the twin's topics, the simulator's parameters and services to Foxglove clients.

    Raises
    ------
    ConfigError
        On an invalid parameter (nothing is served).
    ViewError
        If foxglove-sdk is not installed or the server cannot bind its address and port.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('view', **kwargs)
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
        namespace = self.get_namespace().rstrip('/')
        self.sim_name = (sim_node if sim_node.startswith('/')
                         else f'{namespace}/{sim_node}').rstrip('/')
        self._timeout = float(timeout)
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._lock = threading.Lock()
        self._channels: dict[str, Any] = {}       # ROS topic -> foxglove Channel
        self._routes: dict[str, tuple] = {}        # ROS topic -> (class, QoS, callback)
        self._forwarding: dict[str, Any] = {}     # ROS topic -> subscription, while watched
        self._watchers: dict[str, set[int]] = {}  # ROS topic -> ids of the clients watching
        self._wake = self.create_guard_condition(self._update_subscriptions)
        self._skipped: set[str] = set()
        self._latched: dict[str, tuple[bytes, int]] = {}   # topic -> last (data, log time)
        self._types: dict[str, int] = {}          # simulator parameter -> rcl ParameterType
        self._last_clock = -1                     # simulated time last announced [ns]
        self._statuses: set[str] = set()          # ids of the refusals on show
        self.forwarded = 0                        # messages forwarded to the server
        sim = self.sim_name
        self._get = self.create_client(GetParameters, f'{sim}/get_parameters')
        self._set = self.create_client(SetParameters, f'{sim}/set_parameters')
        self._list = self.create_client(ListParameters, f'{sim}/list_parameters')
        self._service_clients = {name: self.create_client(srv, f'{sim}/{name}')
                                 for name, srv in _SERVICES.items()}
        self._fg_context = foxglove.Context()
        capabilities = [Capability.Parameters, Capability.Services]
        if self._sim_time:
            capabilities.append(Capability.Time)
        try:
            self.server = foxglove.start_server(
                name=f'drill_twin view ({namespace or "/"})', host=address, port=int(port),
                capabilities=capabilities, server_listener=_Listener(self),
                supported_encodings=['cdr'], services=self._foxglove_services(),
                context=self._fg_context)
        except (RuntimeError, OSError, ValueError) as exc:
            raise ViewError(f'{address}:{port}', f'cannot serve: {exc}') from None
        self.port = self.server.port
        self.create_subscription(ParameterEvent, '/parameter_events', self._parameter_event,
                                 _PARAM_EVENTS_QOS)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(period), self._discover, clock=wall)
        if self._sim_time:
            self.create_timer(_TICK, self._tick, clock=wall)
        self.get_logger().info(
            f'Foxglove WebSocket server on ws://{address}:{self.port} (subprotocol '
            f'{SUBPROTOCOL}); parameters and services of {sim}')
        if address not in ('127.0.0.1', 'localhost', '::1'):
            self.get_logger().warning(f'serving beyond this host on {address}: anyone who can '
                                      'reach it can set parameters and reset the simulator')
        if not self._sim_time:
            self.get_logger().warning('use_sim_time is false: header-less topics are stamped '
                                      'with wall time, header stamps are simulated time; run '
                                      'with -p use_sim_time:=true')
        self._discover()

    def _declare(self, name: str, default, description: str):
        descriptor = ParameterDescriptor(description=description, read_only=True)
        return self.declare_parameter(name, default, descriptor).value

    def destroy_node(self) -> None:
        """Stop the WebSocket server (clients are disconnected), then destroy the node."""
        server = getattr(self, 'server', None)
        if server is not None:
            self.server = None
            server.stop()
            print(f'[INFO] [{self.get_name()}]: stopped serving; {self.forwarded} messages '
                  'forwarded', file=sys.stderr, flush=True)
        super().destroy_node()

    # -- topics ----------------------------------------------------------------------------------
    def _selected(self, name: str) -> bool:
        if name in EXCLUDED_TOPICS or any(part.startswith('_') for part in name.split('/')):
            return False
        if name in GLOBAL_TOPICS:
            return True
        namespace = self.get_namespace().rstrip('/')
        return not namespace or name.startswith(namespace + '/')

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._routes or name in self._skipped or not self._selected(name):
                continue
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(name)]
            if offered:   # nothing to forward until something publishes
                self._forward_topic(name, types, offered)
        self._update_subscriptions()

    def _forward_topic(self, name: str, types: list, offered: list) -> None:
        type_name = types[0]
        if len(types) > 1:
            self.get_logger().warning(f'{name} has several types {types}; serving {type_name}')
        try:
            cls = message_class(type_name)
            schema = foxglove.Schema(name=type_name, encoding='ros2msg',
                                     data=message_definition(type_name).encode())
        except (ValueError, BagError) as err:
            self.get_logger().error(f'not serving {name}: {err}')
            self._skipped.add(name)
            return
        qos = subscription_qos(offered, _QUEUE_DEPTH)
        latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        channel = foxglove.Channel(name, schema=schema, message_encoding='cdr',
                                   context=self._fg_context)
        self._channels[name] = channel
        stamped = has_header(cls) or type_name == _CLOCK_TYPE
        callback = functools.partial(self._message, name, channel, stamped, latched)
        self._routes[name] = (cls, qos, callback)
        self.get_logger().info(f'serving {name} [{type_name}]')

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

    def _update_subscriptions(self) -> None:
        """Subscribe to the topics some client watches; drop the others."""
        with self._lock:
            wanted = {t for t, clients in self._watchers.items() if clients}
        for name, (cls, qos, callback) in self._routes.items():
            if name in wanted and name not in self._forwarding:
                self._forwarding[name] = self.create_subscription(cls, name, callback, qos,
                                                                  raw=True)
            elif name not in wanted and name in self._forwarding:
                self.destroy_subscription(self._forwarding.pop(name))

    def _message(self, name: str, channel, stamped: bool, latched: bool, data: bytes,
                 info=None) -> None:
        log_time = header_stamp_ns(data) if stamped else None
        if log_time is None or log_time < 0:
            log_time = max(self.get_clock().now().nanoseconds, 0)
        channel.log(data, log_time=log_time)
        self.forwarded += 1
        if latched:
            with self._lock:
                self._latched[name] = (data, log_time)

    def _tick(self) -> None:
        """Announce simulated time; start a new session when it went back (a reset)."""
        now = self.get_clock().now().nanoseconds
        if self.server is None or now <= 0:
            return
        if now < self._last_clock:
            self.server.clear_session()
            self.get_logger().info(f'simulated time went back to {now * 1e-9:.3f} s (a '
                                   'reset): new session, clients start afresh')
        self._last_clock = now
        self.server.broadcast_time(now)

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

    @property
    def served_topics(self) -> list[str]:
        """Names of the topics advertised so far."""
        return sorted(self._routes)

    # -- parameters (called on the server's threads) ---------------------------------------------
    def _qualified(self, name: str) -> str:
        return f'{self.sim_name}.{name}'

    def _local(self, name: str) -> Optional[str]:
        prefix = self.sim_name + '.'
        return name[len(prefix):] if name.startswith(prefix) and len(name) > len(prefix) else None

    def _call(self, client, request, what: str):
        """Call a simulator service from a server thread; the response, or None (status sent)."""
        if not client.service_is_ready() and not client.wait_for_service(self._timeout):
            self._status(f'{what}: {client.srv_name} is not available', 'Error', what)
            return None
        response = client.call(request, timeout_sec=self._timeout)
        if response is None:
            self._status(f'{what}: no answer from {client.srv_name} within '
                         f'{self._timeout:g} s', 'Error', what)
        return response

    def _status(self, message: str, level: str, status_id: str) -> None:
        server = self.server
        if server is not None:
            server.publish_status(message, getattr(foxglove.StatusLevel, level), status_id)
            self._statuses.add(status_id)
        if level == 'Error':   # one call site per severity (rclpy requires it)
            self.get_logger().error(message)
        else:
            self.get_logger().warning(message)

    def _read(self, names: list[str]) -> list:
        """Return the foxglove Parameters of simulator parameters `names` (local names)."""
        if not names:
            return []
        response = self._call(self._get, GetParameters.Request(names=names),
                              'get parameters')
        if response is None:
            return []
        out = []
        for name, value in zip(names, response.values):
            if value.type != RosParameterType.PARAMETER_NOT_SET:
                self._types[name] = value.type
            param = _to_foxglove(self._qualified(name), value)
            if param is not None:
                out.append(param)
        return out

    def get_sim_parameters(self, names: list[str]) -> list:
        """Answer a client's getParameters: the simulator's, all of them for an empty list."""
        if not names:
            listed = self._call(self._list, ListParameters.Request(), 'list parameters')
            local = sorted(listed.result.names) if listed is not None else []
        else:
            local = [n for n in (self._local(name) for name in names) if n]
        return self._read(local)

    def report_error(self, message: str, status_id: str) -> None:
        """Show `message` to the clients as an error status."""
        self._status(message, 'Error', status_id)

    def set_sim_parameters(self, parameters: list) -> list:
        """Answer a client's setParameters through the simulator's set_parameters service.

        Returns the simulator's values after the set (a refused one keeps its old value); each
        refusal is a warning status with the simulator's reason.
        """
        wanted = [(p, self._local(p.name)) for p in parameters]
        local = [n for _, n in wanted if n]
        unknown = [n for n in local if n not in self._types]
        if unknown:
            self._read(unknown)   # learn their types
        msgs, names = [], []
        for param, name in wanted:
            if name is None:
                self._status(f'{param.name}: not a parameter of {self.sim_name}',
                             'Warning', f'param:{param.name}')
                continue
            value = param.get_value()
            if value is None:
                self._status(f'{param.name}: the simulator\'s parameters cannot be unset',
                             'Warning', f'param:{param.name}')
                continue
            value = _coerce(value, self._types.get(name, -1))
            try:
                msgs.append(RosParameter(name, value=value).to_parameter_msg())
            except TypeError as exc:
                self._status(f'{param.name}={value!r} refused: {exc}', 'Warning',
                             f'param:{param.name}')
                continue
            names.append(name)
        if msgs:
            response = self._call(self._set, SetParameters.Request(parameters=msgs),
                                  'set parameters')
            if response is not None:
                for name, msg, result in zip(names, msgs, response.results):
                    status_id = f'param:{self._qualified(name)}'
                    if result.successful and status_id in self._statuses:
                        self._statuses.discard(status_id)
                        self.server.remove_status([status_id])
                    else:
                        value = parameter_value_to_python(msg.value)
                        self._status(f'{self._qualified(name)}={value!r} refused by '
                                     f'{self.sim_name}: {result.reason}', 'Warning',
                                     status_id)
        return self._read(local)

    def _parameter_event(self, event: ParameterEvent) -> None:
        """Pass changes of the simulator's parameters made elsewhere to subscribed clients."""
        if event.node != self.sim_name or self.server is None:
            return
        out = []
        for p in list(event.new_parameters) + list(event.changed_parameters):
            self._types[p.name] = p.value.type
            param = _to_foxglove(self._qualified(p.name), p.value)
            if param is not None:
                out.append(param)
        if out:
            self.server.publish_parameter_values(out)

    # -- services --------------------------------------------------------------------------------
    def _foxglove_services(self) -> list:
        out = []
        for name, srv in _SERVICES.items():
            type_name, request, response = _srv_definition(srv)
            schema = foxglove.ServiceSchema(
                name=type_name,
                request=foxglove.MessageSchema(encoding='cdr', schema=foxglove.Schema(
                    name=f'{type_name}_Request', encoding='ros2msg', data=request.encode())),
                response=foxglove.MessageSchema(encoding='cdr', schema=foxglove.Schema(
                    name=f'{type_name}_Response', encoding='ros2msg', data=response.encode())))
            out.append(foxglove.Service(f'{self.sim_name}/{name}', schema=schema,
                                        handler=functools.partial(self._service_call, name, srv)))
        return out

    def _service_call(self, name: str, srv: type, request) -> bytes:
        """Forward a client's service call to the simulator; an exception is a call failure."""
        if request.encoding != 'cdr':
            raise ValueError(f'encoding {request.encoding!r} is not supported; use cdr')
        ros_request = deserialize_message(request.payload, srv.Request)
        client = self._service_clients[name]
        if not client.service_is_ready() and not client.wait_for_service(self._timeout):
            raise RuntimeError(f'{client.srv_name} is not available')
        response = client.call(ros_request, timeout_sec=self._timeout)
        if response is None:
            raise RuntimeError(f'no answer from {client.srv_name} within {self._timeout:g} s')
        return serialize(response)


def main(args: Optional[list[str]] = None) -> int:
    """Entry point ``view``: run the view node (exit codes: `drill_twin.nodes.runtime`)."""
    return runtime.run('view', ViewNode, args)


if __name__ == '__main__':
    sys.exit(main())

"""The view's parameter bridge: a Foxglove client's get/set of the simulator's ROS parameters.

Names as foxglove_bridge gives them, ``<node>.<parameter>`` (``/drill/sim.publish_rate``). Get and
set go through the simulator's parameter services, so a value is checked by the same rules as
``ros2 param set``; a refusal keeps the old value and shows a warning status naming the parameter
and the simulator's reason. Changes made elsewhere (parameter events) reach the clients that
subscribed to parameter updates; a change made through the view does not come round again that
way (the SDK already sent it to them).
"""
from __future__ import annotations

import math
import threading
from typing import Any, Optional

from rcl_interfaces.msg import ParameterEvent, ParameterType as RosParameterType
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.parameter import Parameter as RosParameter, parameter_value_to_python

__all__ = ['Statuses', 'ParameterBridge', 'to_foxglove', 'coerce']


def to_foxglove(foxglove, name: str, value_msg) -> Optional[Any]:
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


def coerce(value: Any, kind: int) -> Any:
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


class Statuses:
    """The status messages on show to the clients, each also logged (warning or error)."""

    def __init__(self, foxglove, logger) -> None:
        self._foxglove, self._logger = foxglove, logger
        self.server = None
        self._shown: set[str] = set()
        self._lock = threading.Lock()

    def show(self, message: str, level: str, status_id: str) -> None:
        """Send a status (``'Warning'`` or ``'Error'``) to every client and log it."""
        server = self.server
        if server is not None:
            server.publish_status(message, getattr(self._foxglove.StatusLevel, level), status_id)
            with self._lock:
                self._shown.add(status_id)
        if level == 'Error':   # one call site per severity (rclpy requires it)
            self._logger.error(message)
        else:
            self._logger.warning(message)

    def clear(self, status_id: str) -> None:
        """Remove the status `status_id` if it is on show."""
        with self._lock:
            shown = status_id in self._shown
            self._shown.discard(status_id)
        server = self.server
        if shown and server is not None:
            server.remove_status([status_id])


class ParameterBridge:
    """Forward a client's parameter requests to the simulator node `sim_name` (server threads).

    Parameters
    ----------
    node : rclpy.node.Node
        The view node (creates the service clients and the parameter-events subscription).
    foxglove : module
        The foxglove-sdk module.
    sim_name : str
        The simulator's full node name (``/drill/sim``).
    timeout : float
        Longest wait for the simulator's answer [s wall].
    statuses : Statuses
        Where refusals and failures are shown.
    """

    def __init__(self, node, foxglove, sim_name: str, timeout: float,
                 statuses: Statuses) -> None:
        self._fg, self.sim_name, self._timeout = foxglove, sim_name, timeout
        self._statuses = statuses
        self.server = None
        self._types: dict[str, int] = {}      # simulator parameter -> rcl ParameterType
        self._sent: dict[str, Any] = {}       # local name -> value set through the view
        self._lock = threading.Lock()
        self._get = node.create_client(GetParameters, f'{sim_name}/get_parameters')
        self._set = node.create_client(SetParameters, f'{sim_name}/set_parameters')
        self._list = node.create_client(ListParameters, f'{sim_name}/list_parameters')

    def subscribe_events(self, node, qos) -> None:
        """Follow the simulator's parameter events (changes made elsewhere)."""
        node.create_subscription(ParameterEvent, '/parameter_events', self.on_event, qos)

    def qualified(self, name: str) -> str:
        """``<sim node>.<name>``: the name a client sees."""
        return f'{self.sim_name}.{name}'

    def _local(self, name: str) -> Optional[str]:
        prefix = self.sim_name + '.'
        return name[len(prefix):] if name.startswith(prefix) and len(name) > len(prefix) else None

    def call(self, client, request, what: str):
        """Call a simulator service from a server thread; the response, or None (status sent)."""
        if not client.service_is_ready() and not client.wait_for_service(self._timeout):
            self._statuses.show(f'{what}: {client.srv_name} is not available', 'Error', what)
            return None
        response = client.call(request, timeout_sec=self._timeout)
        if response is None:
            self._statuses.show(f'{what}: no answer from {client.srv_name} within '
                                f'{self._timeout:g} s', 'Error', what)
        return response

    def _read(self, names: list[str]) -> list:
        """Return the foxglove Parameters of simulator parameters `names` (local names)."""
        if not names:
            return []
        response = self.call(self._get, GetParameters.Request(names=names), 'get parameters')
        if response is None:
            return []
        out = []
        for name, value in zip(names, response.values):
            if value.type != RosParameterType.PARAMETER_NOT_SET:
                self._types[name] = value.type
            param = to_foxglove(self._fg, self.qualified(name), value)
            if param is not None:
                out.append(param)
        return out

    def get(self, names: list[str]) -> list:
        """Answer a client's getParameters: the simulator's, all of them for an empty list."""
        if not names:
            listed = self.call(self._list, ListParameters.Request(), 'list parameters')
            local = sorted(listed.result.names) if listed is not None else []
        else:
            local = [n for n in (self._local(name) for name in names) if n]
        return self._read(local)

    def _request(self, param) -> Optional[tuple[str, Any]]:
        """(local name, rcl Parameter message) of a client's parameter, or None (status sent)."""
        name = self._local(param.name)
        status_id = f'param:{param.name}'
        if name is None:
            self._statuses.show(f'{param.name}: not a parameter of {self.sim_name}', 'Warning',
                                status_id)
            return None
        value = param.get_value()
        if value is None:
            self._statuses.show(f'{param.name}: the simulator\'s parameters cannot be unset',
                                'Warning', status_id)
            return None
        value = coerce(value, self._types.get(name, -1))
        try:
            return name, RosParameter(name, value=value).to_parameter_msg()
        except TypeError as exc:
            self._statuses.show(f'{param.name}={value!r} refused: {exc}', 'Warning', status_id)
            return None

    def set(self, parameters: list) -> list:
        """Answer a client's setParameters through the simulator's set_parameters service.

        Returns the simulator's values after the set (a refused one keeps its old value); each
        refusal is a warning status with the simulator's reason, and a success removes a
        refusal of that parameter still on show.
        """
        local = [n for n in (self._local(p.name) for p in parameters) if n]
        unknown = [n for n in local if n not in self._types]
        if unknown:
            self._read(unknown)   # learn their types
        requests = [r for r in (self._request(p) for p in parameters) if r is not None]
        if requests:
            msgs = [msg for _, msg in requests]
            with self._lock:   # the SDK sends the values back: no echo from parameter events
                self._sent.update((name, parameter_value_to_python(msg.value))
                                  for name, msg in requests)
            response = self.call(self._set, SetParameters.Request(parameters=msgs),
                                 'set parameters')
            if response is None:   # no answer: no change of the view's to wait for
                with self._lock:
                    for name, _ in requests:
                        self._sent.pop(name, None)
            else:
                for (name, msg), result in zip(requests, response.results):
                    status_id = f'param:{self.qualified(name)}'
                    if result.successful:
                        self._statuses.clear(status_id)
                        continue
                    with self._lock:
                        self._sent.pop(name, None)
                    value = parameter_value_to_python(msg.value)
                    self._statuses.show(f'{self.qualified(name)}={value!r} refused by '
                                        f'{self.sim_name}: {result.reason}', 'Warning',
                                        status_id)
        return self._read(local)

    def _echo(self, name: str, value_msg) -> bool:
        """Return True (once) if this change is the one the view just set."""
        with self._lock:
            if name in self._sent and self._sent[name] == parameter_value_to_python(value_msg):
                del self._sent[name]
                return True
        return False

    def on_event(self, event: ParameterEvent) -> None:
        """Pass changes of the simulator's parameters made elsewhere to subscribed clients."""
        if event.node != self.sim_name or self.server is None:
            return
        out = []
        for p in list(event.new_parameters) + list(event.changed_parameters):
            self._types[p.name] = p.value.type
            if self._echo(p.name, p.value):
                continue
            param = to_foxglove(self._fg, self.qualified(p.name), p.value)
            if param is not None:
                out.append(param)
        if out:
            self.server.publish_parameter_values(out)

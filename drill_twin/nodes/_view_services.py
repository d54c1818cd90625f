"""The view's service bridge: the simulator's reset and pause, callable from a Foxglove client.

Offered under their ROS names (``/drill/sim/reset``), ``cdr``-encoded with the ``ros2msg`` text of
the installed ``.srv``; a call is forwarded to the simulator, and no answer within the timeout is
a service-call failure with that reason.
"""
from __future__ import annotations

import functools
import sys
from pathlib import Path

from rclpy.serialization import deserialize_message
from std_srvs.srv import SetBool, Trigger

from drill_twin.bag.cdr import serialize
from drill_twin.errors import BagError

__all__ = ['SERVICES', 'ServiceBridge', 'srv_definition']

SERVICES = {'reset': Trigger, 'pause': SetBool}   # the simulator's services, as Foxglove's


def srv_definition(srv_type: type) -> tuple[str, str, str]:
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


class ServiceBridge:
    """The simulator's services as foxglove Services, each call forwarded over ROS.

    Parameters
    ----------
    node : rclpy.node.Node
        The view node (creates the service clients).
    foxglove : module
        The foxglove-sdk module.
    sim_name : str
        The simulator's full node name.
    timeout : float
        Longest wait for an answer [s wall].
    """

    def __init__(self, node, foxglove, sim_name: str, timeout: float) -> None:
        self._fg, self.sim_name, self._timeout = foxglove, sim_name, timeout
        self._clients = {name: node.create_client(srv, f'{sim_name}/{name}')
                         for name, srv in SERVICES.items()}

    def services(self) -> list:
        """Return the foxglove Services to offer."""
        fg, out = self._fg, []
        for name, srv in SERVICES.items():
            type_name, request, response = srv_definition(srv)
            schema = fg.ServiceSchema(
                name=type_name,
                request=fg.MessageSchema(encoding='cdr', schema=fg.Schema(
                    name=f'{type_name}_Request', encoding='ros2msg', data=request.encode())),
                response=fg.MessageSchema(encoding='cdr', schema=fg.Schema(
                    name=f'{type_name}_Response', encoding='ros2msg', data=response.encode())))
            out.append(fg.Service(f'{self.sim_name}/{name}', schema=schema,
                                  handler=functools.partial(self.call, name, srv)))
        return out

    def call(self, name: str, srv: type, request) -> bytes:
        """Forward a client's service call to the simulator; an exception is a call failure."""
        if request.encoding != 'cdr':
            raise ValueError(f'encoding {request.encoding!r} is not supported; use cdr')
        ros_request = deserialize_message(request.payload, srv.Request)
        client = self._clients[name]
        if not client.service_is_ready() and not client.wait_for_service(self._timeout):
            raise RuntimeError(f'{client.srv_name} is not available')
        response = client.call(ros_request, timeout_sec=self._timeout)
        if response is None:
            raise RuntimeError(f'no answer from {client.srv_name} within {self._timeout:g} s')
        return serialize(response)

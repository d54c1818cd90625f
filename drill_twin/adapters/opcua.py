"""The live twin over OPC UA (`asyncua`): an object with the signals, inputs, parameters, methods.

Address space (browse names through the site's `TagMap`; node ids are not part of the contract)::

    Objects/DrillTwin                       object (namespace urn:drill_twin)
        <signal> ...                        Double, read-only, one per `SIGNALS` row: value,
                                            SourceTimestamp = 1970-01-01 + simulated time,
                                            EngineeringUnits (UNECE code where one exists)
        top_drive_speed_setpoint, W0_setpoint, motor_torque_command
                                            Double, writable (`table.INPUTS`), EURange
        Parameters/<key> ...                one per schema key, writable: live keys (Omega0, W0)
                                            at once, the others at the next Reset; EURange
        status, last_refusal                String: running | paused | failed: <reason>; the
                                            reason of the last refused write
        Reset(), Pause(), Resume()          methods

A refused write returns BadOutOfRange (a value the schema refuses) or BadTypeMismatch (not a
number, not a word) and the reason goes to ``last_refusal`` and the log: asyncua 2.1's server
sends no DiagnosticInfos in a WriteResponse. The drive (``top_drive``): 'ideal' imposes the
speed set-point; 'inertia' runs the drive loop one control period (a whole number of wave
steps) at a time: free-running holds the newest ``motor_torque_command``; in lockstep every
accepted write of it steps exactly one period before the write returns, so a client that writes,
then reads, gets the batch run of its law. Anonymous access only on a loopback address: any
other bind needs a users file (username/password tokens only).
"""
from __future__ import annotations

import asyncio
import logging
import os
from datetime import datetime, timedelta, timezone
from typing import Any, Callable, Optional

from asyncua import Server, ua
from asyncua.crypto.permission_rules import UserRole

from drill_twin.adapters.table import INPUTS, OUTPUTS, PARAMETERS, SPEED, WEIGHT
from drill_twin.adapters.table import check_input, input_spec
from drill_twin.adapters.opcua_access import Users, check_bind, load_users
from drill_twin.adapters.tags import PARAMETER, TagMap
from drill_twin.errors import ConfigError, DrillTwinError
from drill_twin.interface.sim_params import state_stride
from drill_twin.model.params import LIVE_KEYS, Params, Spec
from drill_twin.model.simulator import Simulator

__all__ = ['TwinServer', 'NAMESPACE', 'DEFAULT_PORT', 'check_bind', 'describe', 'load_users',
           'unit_id']

NAMESPACE = 'urn:drill_twin'
DEFAULT_PORT = 4840
EPOCH = datetime(1970, 1, 1, tzinfo=timezone.utc)   # simulated time 0 as a SourceTimestamp
_UNECE = 'http://www.opcfoundation.org/UA/units/un/cefact'
#: unit -> UNECE Rec. 20 common code (EUInformation.UnitId); others get UnitId -1.
_CODES = {'s': 'SEC', 'rad/s': '2A', 'N m': 'NU', 'N': 'NEW', 'm': 'MTR', 'm/s': 'MTS',
          'rad': 'C81', 'Pa': 'PAL', 'kg': 'KGM', 'kg m^2': 'B32', 'kg/m^3': 'KMQ', 'Hz': 'HTZ',
          '-': 'C62', 'kN': 'B47', 'kN m': 'B48', 'm/h': 'M60', 'rpm': 'M46', 'mm': 'MMT',
          'deg': 'DD'}
_LOG = logging.getLogger('drill_twin.opcua')


def unit_id(unit: str) -> int:
    """Return the OPC UA UnitId of `unit`: its UNECE common code packed in an Int32 (-1: none)."""
    code = _CODES.get(unit)
    if code is None:
        return -1
    value = 0
    for c in code:
        value = (value << 8) | ord(c)
    return value


def _variant(spec: Spec) -> ua.VariantType:
    return {'float': ua.VariantType.Double, 'int': ua.VariantType.Int64}.get(
        spec.kind, ua.VariantType.String)


class TwinServer:
    """The twin served over OPC UA (module docstring); `start`, then `run`, then `stop`.

    Parameters
    ----------
    params : Params
    start : {'paper', 'nominal'}
    address, port : str, int
        Where to bind (port 0: a free one; `port` tells which after `start`).
    tags : TagMap, optional
    users : dict, optional
        username -> sha256 hex of the password; given, anonymous access is off.
    real_time_factor : float
        1 real time, 0 as fast as possible (free-running only).
    publish_rate : float
        Signal updates per simulated second [Hz].
    control_period : float
        The inertia drive's control period [s], moved to whole wave steps.
    lockstep : bool
        Inertia drive: step one period per torque write.
    """

    def __init__(self, params: Params, start: str = 'paper', address: str = '127.0.0.1',
                 port: int = DEFAULT_PORT, tags: Optional[TagMap] = None,
                 users: Optional[dict] = None, real_time_factor: float = 1.0,
                 publish_rate: float = 100.0, control_period: float = 0.002,
                 lockstep: bool = False) -> None:
        check_bind(address, users)
        self.params, self.pending = params, params
        self.start_kind, self.address, self.port = start, address, port
        self.tags, self.users = tags or TagMap(), users or {}
        self.rtf, self.rate, self.lockstep = real_time_factor, publish_rate, lockstep
        self.control_period = control_period
        self.sim = Simulator(params, start)
        self.status, self.last_refusal = 'running', ''
        self.paused = False
        self._nodes: dict[str, Any] = {}        # internal name -> Node
        self._writers: dict[Any, Callable] = {}  # NodeId -> handler(value) -> None
        self._server: Optional[Server] = None
        self._task: Optional[asyncio.Task] = None
        self._wake = asyncio.Event()
        self._configure()

    # -- the model side -------------------------------------------------------------------------
    def _configure(self) -> None:
        """Set the tick from the drive: a control period (inertia) or a publish period."""
        sim = self.sim
        self.inertia = sim.params.top_drive == 'inertia'
        self.torque = sim.motor_torque
        if self.inertia:
            self.grid_steps = max(1, round(self.control_period / sim.max_step)) \
                if sim.fixed_step else 0
            self.tick = self.grid_steps * sim.max_step if sim.fixed_step else self.control_period
            self.stride = state_stride(self.rate, self.tick)
        else:
            self.grid_steps, self.tick, self.stride = 0, 1.0 / self.rate, 1
        self.ticks = 0

    def step_tick(self) -> None:
        """Advance one tick (a control period with the inertia drive); ModelError stops it."""
        sim = self.sim
        if self.inertia:
            sim.set_motor_torque(self.torque)
            sim.step_grid(self.grid_steps) if self.grid_steps else sim.step(self.tick)
        else:
            sim.step(self.tick)
        self.ticks += 1

    def reset(self) -> None:
        """Start again at t = 0 with the pending parameters (structural writes apply here)."""
        self.params = self.pending
        self.sim.reset(self.params, self.start_kind)
        self._configure()
        self.status = 'paused' if self.paused else 'running'

    # -- OPC UA ---------------------------------------------------------------------------------
    @property
    def endpoint(self) -> str:
        """The endpoint URL clients connect to."""
        host = f'[{self.address}]' if ':' in self.address else self.address
        return f'opc.tcp://{host}:{self.port}'

    async def start(self) -> None:
        """Build the address space and listen (ConfigError if the port is taken)."""
        server = Server(user_manager=Users(self.users) if self.users else None)
        await server.init()
        server.set_endpoint(f'opc.tcp://{self.address}:{self.port}')
        server.set_server_name('drill_twin')
        server.set_security_policy([ua.SecurityPolicyType.NoSecurity])
        server.set_identity_tokens([ua.UserNameIdentityToken] if self.users
                                   else [ua.AnonymousIdentityToken])
        idx = await server.register_namespace(NAMESPACE)
        self._idx, self._server = idx, server
        await self._build(server, idx)
        attribute_service = server.iserver.attribute_service
        self._write_through = attribute_service.write
        attribute_service.write = self._write    # this instance only: validation first
        try:
            await server.start()
        except OSError as exc:
            await server.iserver.stop()
            why = os.strerror(exc.errno) if exc.errno else str(exc)
            raise ConfigError('--port', self.port, f'a free port on {self.address} ({why})') \
                from None
        if self.port == 0:
            sockets = server.bserver._server.sockets
            self.port = sockets[0].getsockname()[1]
        await self.publish()

    async def _build(self, server: Server, idx: int) -> None:
        obj = await server.nodes.objects.add_object(
            ua.NodeId('DrillTwin', idx), ua.QualifiedName(self.tags.object, idx))
        p = self.params
        for s in OUTPUTS:
            self._nodes[s.name] = await self._analog(obj, s.name, s.description, 0.0,
                                                     ua.VariantType.Double, None, False)
        for i in INPUTS:
            node = await self._analog(obj, i.name, i.description, i.start(p, self.start_kind),
                                      ua.VariantType.Double, input_spec(i.name, p), True)
            self._nodes[i.name] = node
            self._writers[node.nodeid] = self._input_writer(i.name)
        folder = await obj.add_object(ua.NodeId('DrillTwin.Parameters', idx),
                                      ua.QualifiedName('Parameters', idx))
        for key, spec in PARAMETERS.items():
            value = getattr(p, key)
            node = await self._analog(folder, PARAMETER + key, spec.description, value,
                                      _variant(spec), spec if spec.kind in ('float', 'int')
                                      else None, True)
            self._nodes[PARAMETER + key] = node
            self._writers[node.nodeid] = self._parameter_writer(key)
        for name in ('status', 'last_refusal'):
            self._nodes[name] = await obj.add_variable(ua.NodeId(f'DrillTwin.{name}', idx),
                                                       ua.QualifiedName(name, idx), '',
                                                       ua.VariantType.String)
        for name, call in (('Reset', self._reset_method), ('Pause', self._pause_method),
                           ('Resume', self._resume_method)):
            await obj.add_method(ua.NodeId(f'DrillTwin.{name}', idx), ua.QualifiedName(name, idx),
                                 call, [],
                                 [ua.VariantType.String])

    async def _analog(self, parent, name: str, description: str, value: Any,
                      vt: ua.VariantType, spec: Optional[Spec], writable: bool):
        """Add an AnalogItem (BaseAnalogType without a range) with its unit properties."""
        tag = self.tags.tag(name)
        nodeid = ua.NodeId(f'DrillTwin.{name}', self._idx)
        item = ua.AddNodesItem()
        item.RequestedNewNodeId = nodeid
        item.BrowseName = ua.QualifiedName(tag.name, self._idx)
        item.NodeClass = ua.NodeClass.Variable
        item.ParentNodeId = parent.nodeid
        item.ReferenceTypeId = ua.NodeId(ua.ObjectIds.HasComponent)
        numeric = vt != ua.VariantType.String
        item.TypeDefinition = ua.NodeId(
            ua.ObjectIds.AnalogItemType if spec is not None else ua.ObjectIds.BaseAnalogType
            if numeric else ua.ObjectIds.BaseDataVariableType)
        attrs = ua.VariableAttributes()
        attrs.DisplayName = ua.LocalizedText(tag.name)
        shown = f' [{tag.unit}]' if tag.unit and tag.unit != '-' else ''
        attrs.Description = ua.LocalizedText(description + shown)
        attrs.Value = ua.Variant(self._site(name, value), vt)
        attrs.DataType = ua.NodeId({ua.VariantType.Double: ua.ObjectIds.Double,
                                    ua.VariantType.Int64: ua.ObjectIds.Int64}.get(
                                        vt, ua.ObjectIds.String))
        attrs.ValueRank = -1
        mask = ua.AccessLevel.CurrentRead.mask | (ua.AccessLevel.CurrentWrite.mask
                                                  if writable else 0)
        attrs.AccessLevel = attrs.UserAccessLevel = mask
        item.NodeAttributes = attrs
        result = (await self._server.iserver.isession.add_nodes([item]))[0]
        result.StatusCode.check()
        node = self._server.get_node(nodeid)
        if numeric:
            eu = ua.EUInformation(NamespaceUri=_UNECE, UnitId=unit_id(tag.unit),
                                  DisplayName=ua.LocalizedText(tag.unit),
                                  Description=ua.LocalizedText(tag.unit))
            await node.add_property(ua.NodeId(f'DrillTwin.{name}.EngineeringUnits', self._idx),
                                    ua.QualifiedName('EngineeringUnits', 0), eu)
        if spec is not None:
            low, high = (self._site(name, spec.low), self._site(name, spec.high))
            await node.add_property(ua.NodeId(f'DrillTwin.{name}.EURange', self._idx),
                                    ua.QualifiedName('EURange', 0),
                                    ua.Range(Low=min(low, high), High=max(low, high)))
        return node

    def _site(self, name: str, value: Any) -> Any:
        tag = self.tags.tag(name)
        return value * tag.factor if tag.factor != 1.0 and isinstance(value, float) else value

    def _si(self, name: str, value: Any) -> Any:
        tag = self.tags.tag(name)
        return value / tag.factor if tag.factor != 1.0 else value

    # -- writes ---------------------------------------------------------------------------------
    async def _write(self, params: ua.WriteParameters, user: Any = None) -> list[ua.StatusCode]:
        """Validate writes to our variables, then let the address space store the accepted ones."""
        results: list[Optional[ua.StatusCode]] = []
        accepted = []
        for wv in params.NodesToWrite:
            handler = self._writers.get(wv.NodeId)
            status = None
            if handler is not None and wv.AttributeId == ua.AttributeIds.Value:
                status = await self._validate(wv, handler, user)
            results.append(status)
            if status is None:
                accepted.append(wv)
        if accepted:
            through = ua.WriteParameters(NodesToWrite=accepted)
            kwargs = {} if user is None else {'user': user}
            done = iter(await self._write_through(through, **kwargs))
            results = [next(done) if r is None else r for r in results]
        return results

    async def _validate(self, wv: ua.WriteValue, handler: Callable, user: Any):
        """Run `handler` on the written value: None if accepted, else the refusal's status."""
        if user is not None and user.role != UserRole.Admin:
            level = self._server.iserver.aspace.read_attribute_value(
                wv.NodeId, ua.AttributeIds.UserAccessLevel)
            if not ua.ua_binary.test_bit(level.Value.Value, ua.AccessLevel.CurrentWrite):
                return ua.StatusCode(ua.StatusCodes.BadUserAccessDenied)
        variant = wv.Value.Value if wv.Value is not None else None
        expected = (await self._server.get_node(wv.NodeId).read_data_value()).Value.VariantType
        value = None if variant is None else variant.Value
        name = await self._server.get_node(wv.NodeId).read_browse_name()
        if variant is None or variant.VariantType != expected:
            return self._refuse(ua.StatusCodes.BadTypeMismatch, f'{name.Name}={value!r} is '
                                f'invalid; allowed: a {expected.name} (got '
                                f'{variant.VariantType.name if variant else "no value"})')
        try:
            await handler(value)
        except ConfigError as exc:
            code = ua.StatusCodes.BadNotWritable if exc.key == 'top_drive' else \
                ua.StatusCodes.BadInvalidState if exc.key == 'paused' else \
                ua.StatusCodes.BadOutOfRange
            return self._refuse(code, str(exc))
        except DrillTwinError as exc:   # the model stopped (ModelError) on a lockstep step
            return self._refuse(ua.StatusCodes.BadInvalidState, str(exc))
        return None

    def _refuse(self, code: int, reason: str) -> ua.StatusCode:
        self.last_refusal = reason
        _LOG.warning('write refused (%s): %s', ua.StatusCode(code).name, reason)
        asyncio.get_running_loop().create_task(self._write_text('last_refusal', reason))
        return ua.StatusCode(code)

    def _input_writer(self, name: str) -> Callable:
        async def write(value: float) -> None:
            value = check_input(name, self._si(name, value), self.sim.params)
            if name == SPEED:
                self.sim.set_command(top_drive_speed=value)
            elif name == WEIGHT:
                self.sim.set_command(W0=value)
            else:
                self.torque = value
                if self.lockstep:
                    if self.paused or self.status.startswith('failed'):
                        raise ConfigError('paused', self.status, 'running (Resume, or Reset)')
                    ok = self._step_or_fail()
                    await self.publish()
                    if not ok:
                        raise ConfigError('paused', self.status, 'running (Reset)')
        return write

    def _parameter_writer(self, key: str) -> Callable:
        async def write(value: Any) -> None:
            value = self._si(PARAMETER + key, value)
            self.pending = self.pending.replace(**{key: value})   # the schema's checks
            if key in LIVE_KEYS:
                self.params = self.params.replace(**{key: value})
                if key == 'Omega0':
                    self.sim.set_command(top_drive_speed=value)
                elif key == 'W0':
                    self.sim.set_command(W0=value)
        return write

    # -- methods --------------------------------------------------------------------------------
    async def _reset_method(self, parent) -> list[ua.Variant]:
        try:
            self.reset()
        except DrillTwinError as exc:
            self.status = f'failed: {exc}'
            return [ua.Variant(self.status, ua.VariantType.String)]
        for i in INPUTS:   # the commands held again are the parameters' nominal ones
            value = self._site(i.name, float(i.start(self.params, self.start_kind)))
            await self._server.write_attribute_value(
                self._nodes[i.name].nodeid, ua.DataValue(ua.Variant(value, ua.VariantType.Double)))
        await self.publish()
        self._wake.set()
        return [ua.Variant(f'reset: t = 0, {self.params.model}', ua.VariantType.String)]

    async def _pause_method(self, parent) -> list[ua.Variant]:
        self.paused = True
        if self.status == 'running':
            self.status = 'paused'
        await self._write_text('status', self.status)
        return [ua.Variant(f'paused at t = {self.sim.t:.6f} s', ua.VariantType.String)]

    async def _resume_method(self, parent) -> list[ua.Variant]:
        self.paused = False
        if self.status == 'paused':
            self.status = 'running'
        await self._write_text('status', self.status)
        self._wake.set()
        return [ua.Variant(f'running at t = {self.sim.t:.6f} s', ua.VariantType.String)]

    # -- publishing and pacing ------------------------------------------------------------------
    async def _write_text(self, name: str, text: str) -> None:
        await self._server.write_attribute_value(
            self._nodes[name].nodeid, ua.DataValue(ua.Variant(text, ua.VariantType.String)))

    async def publish(self) -> None:
        """Write every signal's value, stamped with the simulated time."""
        state = self.sim.state()
        stamp = EPOCH + timedelta(seconds=state.t)
        now = datetime.now(timezone.utc)
        for s in OUTPUTS:
            value = ua.Variant(float(self._site(s.name, float(getattr(state, s.name)))),
                               ua.VariantType.Double)
            await self._server.write_attribute_value(
                self._nodes[s.name].nodeid,
                ua.DataValue(value, SourceTimestamp=stamp, ServerTimestamp=now))
        await self._write_text('status', self.status)

    def _step_or_fail(self) -> bool:
        try:
            self.step_tick()
            return True
        except DrillTwinError as exc:
            self.status = f'failed: {exc}'
            _LOG.error('%s', self.status)
            return False

    async def run(self, duration: float = 0.0) -> None:
        """Step at the real-time factor until `duration` [s] of simulated time (0: forever).

        In lockstep the client's torque writes step the model; this only waits.
        """
        loop = asyncio.get_running_loop()
        next_wall = loop.time()
        while not (duration and self.sim.t >= duration - 1e-9):
            if self.lockstep and self.inertia:
                await asyncio.sleep(0.05)
                continue
            if self.paused or self.status.startswith('failed'):
                self._wake.clear()
                await self._wake.wait()
                next_wall = loop.time()
                continue
            ok = self._step_or_fail()
            if not ok or self.ticks % self.stride == 0:
                await self.publish()
            if self.rtf > 0:
                next_wall += self.tick / self.rtf
                delay = next_wall - loop.time()
                if delay < -0.1:        # too far behind (a loaded host): do not catch up
                    next_wall = loop.time()
                await asyncio.sleep(max(0.0, delay))
            elif self.ticks % 20 == 0:
                await asyncio.sleep(0)  # as fast as possible, still serving clients

    async def stop(self) -> None:
        """Stop serving (idempotent)."""
        if self._server is not None:
            server, self._server = self._server, None
            await server.stop()


def describe(server: TwinServer) -> str:
    """One line on what is served: endpoint, model, drive, access."""
    p = server.params
    drive = (f'inertia drive, {"lockstep" if server.lockstep else "free-running"}, control '
             f'period {server.tick:.6g} s' if server.inertia else 'ideal drive')
    access = 'username/password' if server.users else 'anonymous (this host only)'
    rtf = 'as fast as possible' if server.rtf == 0 else f'real-time factor {server.rtf:g}'
    return (f'OPC UA {server.endpoint}: {p.model} {server.start_kind}, {drive}, {rtf}, '
            f'{access}; object {server.tags.object}')

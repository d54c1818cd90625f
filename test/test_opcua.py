"""The OPC UA server, seen by an independent client (asyncua's): browse, read, write, refuse."""
import asyncio
import contextlib
import hashlib
import math
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from asyncua import Client, ua

from drill_twin.adapters import opcua as opcua_adapter
from drill_twin.adapters.opcua import NAMESPACE, TwinServer, check_bind, unit_id
from drill_twin.adapters.table import SPEED, TORQUE
from drill_twin.adapters.tags import load_tag_map
from drill_twin.errors import ConfigError
from drill_twin.model.params import load_params
from drill_twin.model.signals import SIGNALS
from drill_twin.model.simulator import Simulator

ROOT = Path(__file__).resolve().parents[1]
TICK = 0.01   # [s] simulated time per update at the default 100 Hz (ideal drive)
WALL = 60.0   # [s] the longest wait for anything (a loaded host)


@contextlib.asynccontextmanager
async def serving(params, **kwargs):
    """A TwinServer on a free port of 127.0.0.1, stepping; stopped at the end."""
    server = TwinServer(params, port=0, **kwargs)
    await server.start()
    task = asyncio.create_task(server.run())
    try:
        yield server
    finally:
        assert not task.done(), task.exception()   # the stepping never died
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        await server.stop()


async def browse(client, obj='DrillTwin'):
    """Find the twin's object from Objects by browse name; its children by browse name."""
    idx = await client.get_namespace_index(NAMESPACE)
    roots = [n for n in await client.nodes.objects.get_children()
             if await n.read_browse_name() == ua.QualifiedName(obj, idx)]
    assert len(roots) == 1
    kids = {(await k.read_browse_name()).Name: k for k in await roots[0].get_children()}
    return idx, roots[0], kids


async def prop(node, name):
    for p in await node.get_properties():
        if (await p.read_browse_name()).Name == name:
            return await p.read_value()
    raise KeyError(name)


async def until(condition, what):
    end = time.monotonic() + WALL
    while not await condition():
        assert time.monotonic() < end, f'waited {WALL:g} s for {what}'
        await asyncio.sleep(0.02)


def write(node, value, vt=ua.VariantType.Double):
    return node.write_value(ua.DataValue(ua.Variant(value, vt)))


async def refused(node, value, code, vt=ua.VariantType.Double):
    with pytest.raises(ua.UaStatusCodeError) as err:
        await write(node, value, vt)
    assert err.value.code == code, err.value


def test_browse_read_at_rate_write_a_set_point_refuse_bad_writes():
    params = load_params()
    high = 1.5 * params.Omega0

    async def body():
        async with serving(params, real_time_factor=4.0) as server, \
                Client(server.endpoint) as client:
            idx, root, kids = await browse(client)
            # every signal of the table, with its unit; the inputs with their range
            assert opcua_adapter.OUTPUTS is SIGNALS
            assert {s.name for s in SIGNALS} <= set(kids)
            for s in SIGNALS:
                eu = await prop(kids[s.name], 'EngineeringUnits')
                assert (eu.DisplayName.Text, eu.UnitId) == (s.unit, unit_id(s.unit))
            assert unit_id('rad/s') == (ord('2') << 8) | ord('A')   # UNECE 2A
            rng = await prop(kids[SPEED], 'EURange')
            assert (rng.Low, rng.High) == (-params.top_drive_speed_max,
                                           params.top_drive_speed_max)
            # the bit speed at rate: a subscription, stamped with the simulated time
            seen = []

            class Handler:
                def datachange_notification(self, node, value, data):
                    seen.append((value, data.monitored_item.Value.SourceTimestamp))

            sub = await client.create_subscription(20, Handler())
            await sub.subscribe_data_change(kids['omega'])

            async def enough():
                return len(seen) >= 20
            await until(enough, '20 bit speeds')
            await sub.delete()
            t = [(s - opcua_adapter.EPOCH).total_seconds() for _, s in seen]
            assert all(b > a for a, b in zip(t, t[1:]))
            assert all(abs(x / TICK - round(x / TICK)) < 1e-4 for x in t)
            assert all(math.isfinite(v) for v, _ in seen)
            # a set-point written while paused applies from that time on
            assert 'paused' in (await root.call_method(f'{idx}:Pause'))
            t_pause = await kids['t'].read_value()
            await write(kids[SPEED], high)
            await root.call_method(f'{idx}:Resume')

            async def later():
                return await kids['t'].read_value() > t_pause + 2.0
            await until(later, '2 s more of simulated time')
            await root.call_method(f'{idx}:Pause')
            t_read, omega, theta_dot = [await kids[n].read_value()
                                        for n in ('t', 'omega', 'theta_dot')]
            # bad writes: one status each, the reason in last_refusal, nothing changed
            parameters = {(await k.read_browse_name()).Name: k
                          for k in await kids['Parameters'].get_children()}
            await refused(parameters['alpha'], 5.0, ua.StatusCodes.BadOutOfRange)
            assert await kids['last_refusal'].read_value() == \
                'alpha=5.0 is invalid; allowed: a number in [0.01, 1]'
            await refused(parameters['W0'], 1.0, ua.StatusCodes.BadOutOfRange)
            assert 'sigma1 a l nb' in await kids['last_refusal'].read_value()
            await refused(kids[SPEED], 1e3, ua.StatusCodes.BadOutOfRange)
            await refused(kids[SPEED], 'fast', ua.StatusCodes.BadTypeMismatch,
                          ua.VariantType.String)
            await refused(kids[TORQUE], 1e4, ua.StatusCodes.BadNotWritable)   # ideal drive
            await refused(kids['omega'], 1.0, ua.StatusCodes.BadUserAccessDenied)
            assert await kids[SPEED].read_value() == high
            assert await parameters['alpha'].read_value() == params.alpha
            return t_pause, t_read, omega, theta_dot

    t_pause, t_read, omega, theta_dot = asyncio.run(body())
    # the same run by the Simulator: the bit responds exactly as the model says
    sim, flat = Simulator(params), Simulator(params)
    k_pause, k_read = round(t_pause / TICK), round(t_read / TICK)
    for k in range(k_read):
        if k == k_pause:
            sim.set_command(top_drive_speed=high)
        state, other = sim.step(TICK), flat.step(TICK)
    assert state.t == pytest.approx(t_read, abs=1e-6)
    assert theta_dot == pytest.approx(high, rel=1e-12)
    assert omega == pytest.approx(state.omega, rel=1e-9, abs=1e-9)
    assert abs(omega - other.omega) > 1e-3     # the step changed the bit's motion


def test_lockstep_each_torque_write_steps_one_control_period():
    params = load_params(overrides={'top_drive': 'inertia'})
    torques = [params.derived.T0 * (1.0 + 0.2 * math.sin(0.1 * k)) for k in range(60)]

    async def body():
        async with serving(params, start='nominal', lockstep=True) as server, \
                Client(server.endpoint) as client:
            idx, root, kids = await browse(client)
            times = []
            for tau in torques:
                await write(kids[TORQUE], tau)
                times.append(await kids['t'].read_value())
            return server.tick, times, await kids['omega'].read_value(), \
                await kids['motor_torque'].read_value()

    period, times, omega, held = asyncio.run(body())
    sim = Simulator(params, 'nominal')
    n = round(period / sim.max_step)
    assert n == 2 and period == pytest.approx(2 * sim.max_step, rel=1e-15)   # 2 ms -> 2 steps
    for tau in torques:
        sim.set_motor_torque(tau)
        state = sim.step_grid(n)
    assert times == pytest.approx([(k + 1) * period for k in range(60)], rel=1e-12)
    assert omega == state.omega and held == torques[-1]     # the batch loop, bit for bit


def test_a_site_mapping_renames_and_converts():
    params = load_params()
    tags = load_tag_map(ROOT / 'config' / 'opcua_drillbotics.yaml')

    async def body():
        async with serving(params, tags=tags, real_time_factor=4.0) as server, \
                Client(server.endpoint) as client:
            idx, root, kids = await browse(client, 'DrillingRig')
            assert {'SurfaceRPM', 'SurfaceTorque', 'DownholeRPM', 'SurfaceRPMSetPoint'} <= \
                set(kids) and 'theta_dot' not in kids
            eu = await prop(kids['SurfaceRPM'], 'EngineeringUnits')
            assert (eu.DisplayName.Text, eu.UnitId) == ('rpm', unit_id('rpm'))
            rng = await prop(kids['SurfaceRPMSetPoint'], 'EURange')
            assert rng.High == pytest.approx(params.top_drive_speed_max * 60 / (2 * math.pi))
            first = await kids['SurfaceRPM'].read_value()
            await write(kids['SurfaceRPMSetPoint'], 150.0)     # rpm
            t0 = await kids['t'].read_value()

            async def later():
                return await kids['t'].read_value() > t0 + 0.1
            await until(later, '0.1 s of simulated time')
            return first, await kids['SurfaceRPM'].read_value(), server.sim.command

    first, rpm, command = asyncio.run(body())
    assert first == pytest.approx(params.Omega0 * 60 / (2 * math.pi), rel=1e-12)
    assert rpm == pytest.approx(150.0, rel=1e-9)
    assert command.top_drive_speed == pytest.approx(150.0 * 2 * math.pi / 60, rel=1e-12)


def test_tag_mappings_are_checked(tmp_path):
    bad = {'unknown.yaml': 'tags: {omegaa: X}\n', 'twice.yaml': 'tags: {omega: A, T: A}\n',
           'unit.yaml': 'tags: {omega: {tag: A, unit: kN}}\n', 'name.yaml': 'tags: {T: "a b"}\n',
           'shadow.yaml': 'tags: {omega: T}\n', 'keys.yaml': 'tag: {}\n'}
    want = {'unknown.yaml': 'tags.omegaa', 'twice.yaml': 'tags.T', 'unit.yaml': 'tags.omega.unit',
            'name.yaml': 'tags.T', 'shadow.yaml': 'tags.omega', 'keys.yaml': '--tags'}
    for name, text in bad.items():
        (tmp_path / name).write_text(text)
        with pytest.raises(ConfigError) as err:
            load_tag_map(tmp_path / name)
        assert err.value.key == want[name], (name, str(err.value))
    assert 'rad/s | rpm' in str(_error(load_tag_map, tmp_path / 'unit.yaml'))
    m = load_tag_map(ROOT / 'config' / 'opcua_drillbotics.yaml')
    assert m.tag('theta_dot').factor == pytest.approx(60 / (2 * math.pi))
    assert m.tag('parameters.W0').name == 'W0' and m.tag('W0').name == 'SurfaceWOB'


def _error(call, *args):
    try:
        call(*args)
    except ConfigError as exc:
        return exc
    raise AssertionError('no ConfigError')


def test_off_host_needs_users_and_users_need_their_password(tmp_path):
    with pytest.raises(ConfigError) as err:
        check_bind('0.0.0.0', None)
    assert err.value.key == '--address'
    check_bind('127.0.0.1', None)
    check_bind('::1', None)
    users = {'driller': hashlib.sha256(b'kelly bushing').hexdigest()}

    async def body():
        async with serving(load_params(), users=users) as server:
            anonymous = Client(server.endpoint)
            with pytest.raises(ua.UaStatusCodeError):
                await anonymous.connect()
            with contextlib.suppress(Exception):
                await anonymous.disconnect()
            wrong = Client(server.endpoint)
            wrong.set_user('driller')
            wrong.set_password('rotary table')
            with pytest.raises(ua.UaStatusCodeError):
                await wrong.connect()
            with contextlib.suppress(Exception):
                await wrong.disconnect()
            right = Client(server.endpoint)
            right.set_user('driller')
            right.set_password('kelly bushing')
            async with right:
                idx, root, kids = await browse(right)
                await write(kids[SPEED], 10.0)     # a user may write
                return await kids[SPEED].read_value()

    assert asyncio.run(body()) == 10.0


def test_a_taken_port_and_clients_that_vanish():
    async def body():
        async with serving(load_params(), real_time_factor=4.0) as server:
            other = TwinServer(load_params(), port=server.port)
            with pytest.raises(ConfigError) as err:
                await other.start()
            assert err.value.key == '--port' and 'in use' in str(err.value)
            # a half-sent hello, then gone
            reader, writer = await asyncio.open_connection('127.0.0.1', server.port)
            writer.write(b'HELF\x40\x00\x00\x00\x00\x00')
            await writer.drain()
            writer.transport.abort()
            # a client that vanishes with a call under way
            gone = Client(server.endpoint)
            await gone.connect()
            idx, root, kids = await browse(gone)
            call = asyncio.create_task(root.call_method(f'{idx}:Pause'))
            gone.uaclient.protocol.transport.abort()
            with contextlib.suppress(Exception):
                await asyncio.wait_for(call, 5.0)
            with contextlib.suppress(Exception):
                await gone.disconnect()
            # the server serves on, and a new client sees the twin step
            async with Client(server.endpoint) as client:
                idx, root, kids = await browse(client)
                await root.call_method(f'{idx}:Resume')
                t0 = await kids['t'].read_value()

                async def later():
                    return await kids['t'].read_value() > t0 + 0.1
                await until(later, 'the twin to step on')
                return server.status

    assert asyncio.run(body()) == 'running'


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_the_command_serves_until_sigint_and_refuses_a_taken_port():
    port = _free_port()
    cmd = [sys.executable, '-m', 'drill_twin.cli', 'opcua', '--port', str(port), '--rtf', '4']
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        async def read_t():
            end = time.monotonic() + WALL
            while True:
                try:
                    async with Client(f'opc.tcp://127.0.0.1:{port}') as client:
                        idx, root, kids = await browse(client)
                        t0 = await kids['t'].read_value()
                        await asyncio.sleep(0.5)
                        return t0, await kids['t'].read_value()
                except (OSError, asyncio.TimeoutError):
                    assert time.monotonic() < end and proc.poll() is None, proc.poll()
                    await asyncio.sleep(0.5)

        t0, t1 = asyncio.run(read_t())
        assert t1 > t0
        second = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=WALL)
        assert second.returncode == 2
        assert second.stderr.strip().splitlines() == [
            f'drill-twin opcua: error: --port={port} is invalid; allowed: a free port on '
            '127.0.0.1 (Address already in use)']
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=WALL)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err and f'OPC UA opc.tcp://127.0.0.1:{port}: M2 paper' in err
    off_host = subprocess.run(cmd[:4] + ['--address', '0.0.0.0'], cwd=ROOT, capture_output=True,
                              text=True, timeout=WALL)
    assert off_host.returncode == 2 and len(off_host.stderr.strip().splitlines()) == 1
    assert "--address='0.0.0.0' is invalid" in off_host.stderr


def test_a_new_signal_appears_in_opc_ua(monkeypatch):
    """By construction: the address space lists the table's rows, whatever they are."""
    from drill_twin.model.signals import Signal
    extra = SIGNALS + (Signal('bit_power', 'W', 'an output added to the table'),)
    from drill_twin.adapters import tags
    monkeypatch.setattr(opcua_adapter, 'OUTPUTS', extra)
    monkeypatch.setattr(tags, 'OUTPUTS', extra)

    async def no_state(self):   # the model has no such output to publish yet
        return None
    monkeypatch.setattr(TwinServer, 'publish', no_state)

    async def body():
        server = TwinServer(load_params(), port=0)
        await server.start()
        try:
            async with Client(server.endpoint) as client:
                idx, root, kids = await browse(client)
                eu = await prop(kids['bit_power'], 'EngineeringUnits')
                return eu.DisplayName.Text, (await kids['bit_power'].read_description()).Text
        finally:
            await server.stop()

    assert asyncio.run(body()) == ('W', 'an output added to the table [W]')


def test_reset_starts_again_with_the_parameters_written():
    params = load_params()

    async def body():
        async with serving(params, real_time_factor=4.0) as server, \
                Client(server.endpoint) as client:
            idx, root, kids = await browse(client)
            parameters = {(await k.read_browse_name()).Name: k
                          for k in await kids['Parameters'].get_children()}
            await write(kids[SPEED], 10.0)
            await write(parameters['dOmega0'], 0.5)          # at the next reset
            assert server.sim.params.dOmega0 == params.dOmega0
            await root.call_method(f'{idx}:Pause')
            assert 'reset' in await root.call_method(f'{idx}:Reset')
            return (await kids['t'].read_value(), await kids[SPEED].read_value(),
                    await kids['omega'].read_value(), server.sim.params.dOmega0)

    t, speed, omega, d_omega0 = asyncio.run(body())
    assert (t, speed, d_omega0) == (0.0, params.Omega0, 0.5)
    assert omega == pytest.approx(1.5 * params.Omega0, rel=1e-12)   # (19): (1 + dOmega0) Omega0


def test_free_running_the_newest_torque_holds():
    params = load_params(overrides={'top_drive': 'inertia'})
    tau = 0.8 * params.derived.T0

    async def body():
        async with serving(params, start='nominal', real_time_factor=4.0) as server, \
                Client(server.endpoint) as client:
            idx, root, kids = await browse(client)
            await write(kids[TORQUE], tau)
            t0 = await kids['t'].read_value()

            async def later():
                return await kids['t'].read_value() > t0 + 0.2
            await until(later, '0.2 s of simulated time')
            await root.call_method(f'{idx}:Pause')
            return server.tick, await kids['t'].read_value(), \
                await kids['motor_torque'].read_value()

    period, t, held = asyncio.run(body())
    assert held == pytest.approx(tau, rel=1e-12)     # the motor gives the torque written
    assert abs(t / period - round(t / period)) < 1e-6   # states at whole control periods

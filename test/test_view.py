"""The Foxglove live view (``drill_twin.nodes.view``) and a real simulator, through the protocol.

One simulator and one view run for the whole module (child processes on a ROS domain of their
own, discovery on localhost; starting them once keeps the module near 30 s). A `websockets`
client speaks Foxglove's WebSocket protocol as the Foxglove app does: JSON ops ``serverInfo``,
``advertise``, ``subscribe``, ``getParameters``/``setParameters``/``parameterValues``,
``status``, ``advertiseServices``; binary frames 0x01 message data (subscription id, log time,
payload), 0x02 time, client 0x02 service call request and server 0x03 service call response
(ws-protocol ``docs/spec.md``). foxglove-sdk 0.30 accepts only the renamed subprotocol
``foxglove.sdk.v1`` (the same protocol as ``foxglove.websocket.v1``); the view's shim accepts both.
A `Monitor` subscription to the same topics gives what the ROS topics carry. Where node and npm
exist, Foxglove's own npm client (``test/foxglove_npm``: ``@foxglove/ws-protocol`` 0.8.0, which
offers only ``foxglove.websocket.v1``) connects too, installed once into ``.cache/foxglove_npm``.
"""
import json
import math
import os
import random
import re
import shutil
import signal
import struct
import subprocess
import threading
import time
from collections import defaultdict
from pathlib import Path

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger
from websockets.sync.client import connect

from drill_twin.bag.cdr import serialize
from drill_twin.bag.ros import message_class
from drill_twin.bag.schema import message_definition
from drill_twin.interface import qos as Q, topics as T
from drill_twin.interface.sim_params import SIM_NODE_SPECS, SIM_READ_ONLY_SPECS
from drill_twin.model.params import SPECS, load_params
from drill_twin.model.signals import JOINT_NAMES
from drill_twin.nodes.launch import ChildNode, Monitor, node_command, ros_env
from drill_twin.nodes.view import SUBPROTOCOL, SUBPROTOCOLS, served_port

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / 'config' / 'foxglove' / 'drill_twin.json'
SIM, VIEW = 'drill_twin.nodes.sim', 'drill_twin.nodes.view'
CONTROLLER = 'drill_twin.nodes.controller'
NS = T.NAMESPACE
SIM_NAME = f'{NS}/sim'
START_TIMEOUT = 30.0   # [s] two node processes importing rclpy (+ numba) on a loaded 2-core machine
MARKERS = f'{NS}/{T.MARKERS}'   # the 3-D panel's topic (visualization_msgs/MarkerArray)
FRAMES = f'{NS}/{T.VIEW_FRAMES}'   # the view's foxglove.FrameTransforms channel
NPM_DIR = ROOT / 'test' / 'foxglove_npm'
#: what the layout may draw: the sim's topics, the commands, the estimator node's
ALL_TOPICS = {**T.TOPICS, **T.COMMAND_TOPICS, **T.ESTIMATE_TOPICS}
NPM_CACHE = Path(os.environ.get('DRILL_TWIN_NPM_CACHE', ROOT / '.cache' / 'foxglove_npm'))


def resolved(name):
    """The full name of a twin topic in the namespace the launcher uses."""
    return name if name.startswith('/') else f'{NS}/{name}'


def stamp_ns(msg):
    """Header stamp [ns] of a stamped message."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class FoxgloveClient:
    """A minimal Foxglove WebSocket client (enough of the protocol for these tests)."""

    def __init__(self, port, subprotocol=SUBPROTOCOL):
        # max_queue None: the reader thread never stops reading, so the server's close frame is
        # read behind the data at close() (a full queue of 16 frames held it for close_timeout)
        self.ws = connect(f'ws://127.0.0.1:{port}', subprotocols=[subprotocol],
                          open_timeout=10, max_size=None, max_queue=None, legacy=True)
        self.pushes = []                     # parameters of parameterValues without an id
        self.info = None
        self.sessions = []                   # sessionId of every serverInfo
        self.channels = {}                   # topic -> advertised channel
        self.services = {}                   # name -> advertised service
        self.replies = {}                    # request id -> parameters
        self.status = []                     # status messages
        self.messages = defaultdict(list)    # topic -> [(log time ns, payload, monotonic)]
        self.times = []                      # binary time frames [ns]
        self.responses = {}                  # call id -> (service id, encoding, payload)
        self.failures = {}                   # call id -> message
        self._topic_of = {}                  # subscription id -> topic
        self._next = 0

    def close(self):
        self.ws.close()

    def handle(self, frame):
        if isinstance(frame, str):
            msg = json.loads(frame)
            op = msg['op']
            if op == 'serverInfo':
                self.info = msg
                self.sessions.append(msg.get('sessionId'))
            elif op == 'advertise':
                self.channels.update({c['topic']: c for c in msg['channels']})
            elif op == 'advertiseServices':
                self.services.update({s['name']: s for s in msg['services']})
            elif op == 'parameterValues' and 'id' in msg:
                self.replies[msg['id']] = msg['parameters']
            elif op == 'parameterValues':
                self.pushes.extend(msg['parameters'])
            elif op == 'status':
                self.status.append(msg)
            elif op == 'serviceCallFailure':
                self.failures[msg['callId']] = msg['message']
            return
        op = frame[0]
        if op == 0x01:
            sub, log_time = struct.unpack_from('<IQ', frame, 1)
            self.messages[self._topic_of[sub]].append((log_time, bytes(frame[13:]),
                                                       time.monotonic()))
        elif op == 0x02:
            self.times.append(struct.unpack_from('<Q', frame, 1)[0])
        elif op == 0x03:
            service, call, n = struct.unpack_from('<III', frame, 1)
            self.responses[call] = (service, frame[13:13 + n].decode(), bytes(frame[13 + n:]))

    def pump(self, until=lambda: False, timeout=5.0):
        """Handle frames until `until()` or `timeout` [s]; return until()."""
        end = time.monotonic() + timeout
        while not until():
            left = end - time.monotonic()
            if left <= 0:
                break
            try:
                self.handle(self.ws.recv(timeout=left))
            except TimeoutError:
                break
        return until()

    def subscribe(self, topics):
        assert self.pump(lambda: all(t in self.channels for t in topics), 10.0), \
            sorted(set(topics) - set(self.channels))
        subs = []
        for topic in topics:
            self._next += 1
            self._topic_of[self._next] = topic
            subs.append({'id': self._next, 'channelId': self.channels[topic]['id']})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def request(self, op, request_id, **fields):
        """Send a parameter request and wait for its parameterValues; the parameters."""
        self.ws.send(json.dumps({'op': op, 'id': request_id, **fields}))
        assert self.pump(lambda: request_id in self.replies, 10.0), f'no reply to {op}'
        return {p['name']: p for p in self.replies[request_id]}

    def call(self, name, srv, request, call_id):
        """Call a service through the protocol (cdr); the decoded response."""
        assert self.pump(lambda: name in self.services, 10.0), sorted(self.services)
        header = struct.pack('<III', self.services[name]['id'], call_id, 3) + b'cdr'
        self.ws.send(b'\x02' + header + serialize(request))
        assert self.pump(lambda: call_id in self.responses or call_id in self.failures, 10.0)
        assert call_id not in self.failures, self.failures[call_id]
        service, encoding, payload = self.responses[call_id]
        assert (service, encoding) == (self.services[name]['id'], 'cdr')
        return deserialize_message(payload, srv.Response)

    def decoded(self, topic):
        cls = message_class(T.TOPICS[topic[len(NS) + 1:] if topic.startswith(NS + '/')
                                     else topic].type_name)
        return [(t, deserialize_message(data, cls)) for t, data, _ in self.messages[topic]]


def wait_for_port(child, timeout=START_TIMEOUT):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        port = served_port(child.output(100_000))
        if port is not None:
            return port
        assert child.alive(), child.output()
        time.sleep(0.1)
    raise AssertionError('the view logged no port:\n' + child.output())


@pytest.fixture(scope='module')
def twin(tmp_path_factory):
    """A simulator (100 Hz, real time), its controller and a view on port 0, on their own domain."""
    domain = random.Random().randint(101, 232)
    env = ros_env(domain)
    logs = tmp_path_factory.mktemp('view')
    sim = ChildNode('sim', node_command(SIM, NS, {'publish_rate': 100.0, 'severity_window': 2.0}),
                    env, logs / 'sim.log')   # a short window: the metrics topics publish soon
    controller = ChildNode('controller', node_command(CONTROLLER, NS, {'use_sim_time': True}),
                           env, logs / 'controller.log')
    # call_timeout 10 s: on a loaded host the sim's parameter services answered a get in over
    # the default 2 s once (the view then says so and answers nothing); these tests judge what
    # the answers hold, not how fast they come
    view = ChildNode('view', node_command(VIEW, NS, {'view_port': 0, 'use_sim_time': True,
                                                     'discovery_period': 0.2,
                                                     'call_timeout': 10.0}),
                     env, logs / 'view.log')
    monitor = None
    try:
        port = wait_for_port(view)
        monitor = Monitor({
            f'{NS}/{T.JOINT_STATES}': (JointState, Q.MONITOR_QOS, None),
            f'{NS}/bit/angular_speed': (Float64, Q.MONITOR_QOS, lambda m: m.data),
        }, domain_id=domain, name='view_test_monitor')
        assert monitor.spin_until(lambda: len(monitor.records[f'{NS}/{T.JOINT_STATES}']) > 10,
                                  START_TIMEOUT), sim.output()
        yield type('Twin', (), dict(port=port, sim=sim, view=view, monitor=monitor,
                                    domain=domain, env=env, logs=logs))
    finally:
        if monitor is not None:
            monitor.close()
        codes = view.stop(), controller.stop(), sim.stop()
        view_log = (logs / 'view.log').read_text()
        assert 'Traceback' not in view_log, view_log
        assert codes == (0, 0, 0), (view_log, (logs / 'sim.log').read_text())


@pytest.fixture
def client(twin):
    c = FoxgloveClient(twin.port)
    yield c
    c.close()


def sim_parameter(twin, name, value):
    """Set one simulator parameter through its ROS service; (successful, reason)."""
    req = SetParameters.Request(parameters=[
        ParameterMsg(name=name, value=Parameter(name, value=value).get_parameter_value())])
    reply = twin.monitor.call(SetParameters, f'{SIM_NAME}/set_parameters', req)
    assert reply is not None
    return reply.results[0].successful, reply.results[0].reason


# -- channels -----------------------------------------------------------------------------------
def test_channels_are_the_twins_topics_with_their_ros2msg_schemas(client):
    expected = {resolved(name): topic.type_name for name, topic in T.TOPICS.items()}
    assert client.pump(lambda: set(expected) <= set(client.channels), 10.0), \
        sorted(set(expected) - set(client.channels))
    assert set(client.info['capabilities']) >= {'parameters', 'services', 'time'}
    assert client.info['supportedEncodings'] == ['cdr']
    for topic, type_name in expected.items():
        channel = client.channels[topic]
        assert (channel['encoding'], channel['schemaEncoding'], channel['schemaName']) == \
            ('cdr', 'ros2msg', type_name), channel
        assert channel['schema'] == message_definition(type_name), topic
    for topic in client.channels:   # nothing beyond the twin: its namespace, /clock, /diagnostics
        assert topic.startswith(NS + '/') or topic in (T.CLOCK, T.DIAGNOSTICS), topic


def test_messages_decode_to_what_the_ros_topics_carry_at_the_same_stamps(twin, client):
    joints, speed = f'{NS}/{T.JOINT_STATES}', f'{NS}/bit/angular_speed'
    wrench, params = f'{NS}/{T.WRENCH}', f'{NS}/{T.PARAMS}'
    mon = twin.monitor
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: mon.spin_until(stop.is_set, 30.0))
    spinner.start()   # the ROS side records arrival times while the client reads
    try:
        client.subscribe([joints, speed, wrench, params, T.CLOCK])
        # ~1.5 s of forwarding at 100 Hz, counted from the messages (a fixed 1.5 s assumed the
        # view's ROS subscriptions matched the sim's writers at once on a busy host)
        client.pump(lambda: len(client.messages[joints]) > 150
                    and len(client.messages[speed]) > 150, 15.0)
    finally:
        stop.set()
        spinner.join()
    fox = client.decoded(joints)
    # what is still queued at the ROS side: every state the view forwarded (a fixed 0.3 s
    # assumed the monitor's executor was on time)
    mon.spin_until(lambda: {log_time for log_time, _ in fox}
                   <= {stamp_ns(m) for _, m in mon.records[joints]}, 5.0)
    ros = {stamp_ns(m): (t, m) for t, m in mon.records[joints]}
    assert len(fox) > 80, len(fox)   # ~1.5 s at 100 Hz
    latencies = []
    for log_time, msg in fox:
        assert log_time == stamp_ns(msg)   # the message time is the header stamp
        arrival, ros_msg = ros[log_time]
        assert list(msg.name) == list(ros_msg.name) == list(JOINT_NAMES)
        for field in ('position', 'velocity', 'effort'):
            assert list(getattr(msg, field)) == list(getattr(ros_msg, field)), field
    for log_time, data, received in client.messages[joints]:
        latencies.append(received - ros[log_time][0])
    latencies.sort()
    p50, p99 = latencies[len(latencies) // 2], latencies[int(0.99 * (len(latencies) - 1))]
    print(f'\nview forwarding: {len(fox)} joint_states; arrival after the ROS subscriber: '
          f'p50 {1e3 * p50:.2f} ms, p99 {1e3 * p99:.2f} ms')
    assert p50 < 0.05, latencies   # forwarding adds milliseconds, not a backlog

    # header-less: the same values in the same order as the bit speed of joint_states, stamped
    # with the view's simulated time on arrival (a few ticks after the state's stamp at most)
    states = [(stamp_ns(m), m.velocity[1]) for _, m in mon.records[joints]]
    got = [(t, m.data) for t, m in client.decoded(speed)]
    assert len(got) > 80
    values = [v for _, v in got]
    starts = [j for j in range(len(states) - len(got) + 1)
              if [v for _, v in states[j:j + len(got)]] == values]
    assert starts, 'bit/angular_speed is not the sequence joint_states carries'
    ros_values = [v for _, v in mon.records[speed]]   # and what the topic itself carries
    assert any(ros_values[j:j + len(values)] == values for j in range(len(ros_values)))
    for (log_time, _), (stamp, _) in zip(got, states[starts[0]:]):
        assert abs(log_time - stamp) <= 100_000_000, (log_time, stamp)

    for log_time, msg in client.decoded(wrench):
        assert log_time == stamp_ns(msg)
        assert msg.header.frame_id == 'bit' and math.isfinite(msg.wrench.torque.z)
    clock = client.decoded(T.CLOCK)
    assert clock and all(t == m.clock.sec * 10**9 + m.clock.nanosec for t, m in clock)
    times = client.times   # the time capability: the view's simulated time, in step with /clock
    assert len(times) > 10 and times == sorted(times)
    assert max(t for t, _ in clock) - 0.2e9 < times[-1] < max(t for t, _ in clock) + 0.2e9
    latched = client.decoded(params)   # sent again to a late subscriber
    assert latched and 'model:' in latched[-1][1].data


# -- parameters ---------------------------------------------------------------------------------
def test_parameters_are_the_simulators(client):
    every = client.request('getParameters', 'all', parameterNames=[])
    expected = {f'{SIM_NAME}.{k}' for k in [*SPECS, *SIM_NODE_SPECS, *SIM_READ_ONLY_SPECS]}
    assert expected <= set(every), sorted(expected - set(every))
    alpha = f'{SIM_NAME}.alpha'
    assert every[alpha] == {'name': alpha, 'type': 'float64', 'value': 1.0}
    assert every[f'{SIM_NAME}.model']['value'] == 'M2'
    assert every[f'{SIM_NAME}.N1']['value'] == 64 and 'type' not in every[f'{SIM_NAME}.N1']
    two = client.request('getParameters', 'two', parameterNames=[
        f'{SIM_NAME}.W0', f'{SIM_NAME}.publish_rate', '/elsewhere.x'])
    assert set(two) == {f'{SIM_NAME}.W0', f'{SIM_NAME}.publish_rate'}


def test_publish_rate_set_through_the_protocol_changes_the_simulator(twin, client):
    joints = f'{NS}/{T.JOINT_STATES}'
    name = f'{SIM_NAME}.publish_rate'
    client.subscribe([joints])
    client.ws.send(json.dumps({'op': 'subscribeParameterUpdates', 'parameterNames': [name]}))
    try:   # 50, not 50.0: JSON has no float type, the view gives the double parameter a float
        reply = client.request('setParameters', 'rate50',
                               parameters=[{'name': name, 'value': 50}])
        assert reply[name]['value'] == 50.0 and reply[name]['type'] == 'float64'
        client.pump(timeout=1.0)   # a parameter event would come within milliseconds
        assert client.status == []   # a success is no warning (it was "refused by ...: ")
        assert [p['value'] for p in client.pushes if p['name'] == name] == [50.0]   # once
        client.pushes.clear()
        client.pump(timeout=0.3)   # messages already on their way at 100 Hz
        start = len(client.messages[joints])
        client.pump(timeout=1.0)
        stamps = [t for t, _, _ in client.messages[joints][start:]]
        steps = {round((b - a) * 1e-6) for a, b in zip(stamps, stamps[1:])}
        assert len(stamps) > 20 and steps == {20}, steps   # [ms] of simulated time
    finally:
        reply = client.request('setParameters', 'rate100',
                               parameters=[{'name': name, 'value': 100.0}])
        assert reply[name]['value'] == 100.0


@pytest.mark.parametrize('key, value', [('alpha', 0.0), ('W0', 1000.0), ('config_file', 'x')])
def test_a_refused_parameter_keeps_its_value_and_names_the_sims_reason(twin, client, key, value):
    name = f'{SIM_NAME}.{key}'
    before = client.request('getParameters', 'before', parameterNames=[name])[name]['value']
    reply = client.request('setParameters', 'refused',
                           parameters=[{'name': name, 'value': value}])
    assert reply[name]['value'] == before
    ok, reason = sim_parameter(twin, key, value)   # the same request straight to the simulator
    assert not ok and reason
    assert client.pump(lambda: client.status, 5.0)
    status = client.status[-1]
    assert status['level'] == 1 and reason in status['message'] and name in status['message']


# -- services -----------------------------------------------------------------------------------
def test_pause_and_reset_through_the_protocol(twin, client):
    joints = f'{NS}/{T.JOINT_STATES}'
    for name, srv in ((f'{SIM_NAME}/reset', 'std_srvs/srv/Trigger'),
                      (f'{SIM_NAME}/pause', 'std_srvs/srv/SetBool')):
        assert client.pump(lambda: name in client.services, 10.0)
        service = client.services[name]
        assert service['type'] == srv
        assert service['request']['encoding'] == 'cdr'
        assert service['request']['schemaEncoding'] == 'ros2msg'
    client.subscribe([joints])
    client.pump(timeout=0.5)
    reply = client.call(f'{SIM_NAME}/pause', SetBool, SetBool.Request(data=True), 1)
    assert reply.success and reply.message.startswith('paused at t = '), reply
    try:
        client.pump(timeout=0.3)
        count = len(client.messages[joints])
        client.pump(timeout=0.7)
        assert len(client.messages[joints]) == count   # paused: nothing steps
    finally:
        reply = client.call(f'{SIM_NAME}/pause', SetBool, SetBool.Request(data=False), 2)
    assert reply.success and reply.message.startswith('running at t = ')
    assert client.pump(lambda: len(client.messages[joints]) > count + 10, 5.0)
    before = client.messages[joints][-1][0]
    reply = client.call(f'{SIM_NAME}/reset', Trigger, Trigger.Request(), 3)
    assert reply.success and reply.message.startswith('reset to t = 0'), reply
    start = len(client.messages[joints])
    assert client.pump(lambda: len(client.messages[joints]) > start + 20, 5.0)
    after = [t for t, _, _ in client.messages[joints][start:]]
    assert min(after) < before and min(after) < 0.5e9   # simulated time started again at 0
    assert len(set(client.sessions)) == 2   # a new session: Foxglove drops the old run's data


# -- robustness ---------------------------------------------------------------------------------
def view_subscribes(twin, topic):
    """Return True while the view node has a ROS subscription to `topic`."""
    infos = twin.monitor.node.get_subscriptions_info_by_topic(topic)
    return any(info.node_name == 'view' for info in infos)


def test_a_client_vanishing_mid_stream_leaves_the_twin_and_the_view_running(twin):
    joints = f'{NS}/{T.JOINT_STATES}'
    everything = [resolved(name) for name in T.STATE_TOPICS] + [T.CLOCK]
    mon = twin.monitor
    # ROS subscriptions only while a client watches (as foxglove_bridge)
    # (bounds of evidence-based waits: 15 s, for the view's subscriptions to match on a busy host)
    assert mon.spin_until(lambda: not view_subscribes(twin, joints), 15.0)
    for i in range(3):
        gone = FoxgloveClient(twin.port)
        gone.subscribe(everything)
        assert gone.pump(lambda: len(gone.messages[joints]) > 5, 15.0)
        assert view_subscribes(twin, joints)
        gone.ws.socket.close()   # no close frame: the connection just ends
    slow = FoxgloveClient(twin.port)
    slow.subscribe(everything)   # and one that never reads again
    time.sleep(1.0)
    slow.ws.socket.close()
    assert mon.spin_until(lambda: not view_subscribes(twin, joints), 15.0)   # all gone: dropped
    n = len(mon.records[joints])
    assert mon.spin_until(lambda: len(mon.records[joints]) > n + 50, 15.0)   # the twin steps on
    assert twin.view.alive() and twin.sim.alive()
    fresh = FoxgloveClient(twin.port)
    try:
        fresh.subscribe([joints])
        assert fresh.pump(lambda: len(fresh.messages[joints]) > 20, 15.0)   # the view serves on
    finally:
        fresh.close()
    assert 'Traceback' not in twin.view.output(100_000)


def test_a_taken_port_is_one_line_and_exit_1_sigint_is_exit_0(twin):
    taken = ChildNode('view2', node_command(VIEW, NS, {'view_port': twin.port}), twin.env,
                      twin.logs / 'view_taken.log')
    assert taken.wait(START_TIMEOUT) == 1, taken.output()
    lines = taken.output().strip().splitlines()
    assert lines[-1].startswith(f'view: error: 127.0.0.1:{twin.port}: cannot serve'), lines
    assert 'Traceback' not in taken.output()
    other = ChildNode('view3', node_command(VIEW, NS, {'view_port': 0}), twin.env,
                      twin.logs / 'view_other.log')
    wait_for_port(other)
    assert other.stop(signal.SIGINT) == 0, other.output()
    bad = ChildNode('view4', node_command(VIEW, NS, {'call_timeout': 0.0}), twin.env,
                    twin.logs / 'view_bad.log')
    assert bad.wait(START_TIMEOUT) == 2, bad.output()
    assert 'call_timeout=0.0 is invalid' in bad.output()


# -- the layout ---------------------------------------------------------------------------------
def _panel_ids(node):
    if isinstance(node, str):
        return [node]
    return _panel_ids(node['first']) + _panel_ids(node['second'])


def _check_path(path):
    """Split ``/topic.field.sub[1]`` (or ``[:]``, every element) and walk the fields through the
    topic's message class."""
    topics = {resolved(n): t.type_name for n, t in ALL_TOPICS.items()}
    topic = max((t for t in topics if path.startswith(t + '.')), key=len, default=None)
    assert topic is not None, f'{path}: no twin topic'
    cls = message_class(topics[topic])
    index = None
    for part in path[len(topic) + 1:].split('.'):
        m = re.fullmatch(r'([a-z_0-9]+)(?:\[(\d+|:)\])?', part)
        assert m and cls is not None, f'{path}: {part}'
        fields = cls.get_fields_and_field_types()
        assert m.group(1) in fields, f'{path}: {cls.__name__} has no field {m.group(1)}'
        kind = fields[m.group(1)]
        if m.group(2) is not None:
            assert kind.startswith('sequence<'), f'{path}: {m.group(1)} is no sequence'
            index = None if m.group(2) == ':' else int(m.group(2))
            kind = kind[len('sequence<'):-1]
        cls = message_class(kind.replace('/', '/msg/')) if '/' in kind else None
    assert cls is None, f'{path}: ends on a message, not a value'
    return topic, index


def test_the_layout_names_only_topics_and_fields_the_twin_publishes():
    layout = json.loads(LAYOUT.read_text())
    configs = layout['configById']
    assert sorted(_panel_ids(layout['layout'])) == sorted(configs)
    drawn, services = set(), set()
    for panel, config in configs.items():
        kind = panel.split('!')[0]
        for series in config.get('paths', []):
            topic, index = _check_path(series['value'])
            drawn.add(topic)
            if topic == f'{NS}/{T.JOINT_STATES}':   # joints by index: the label names the joint
                assert JOINT_NAMES[index].replace('_', ' ') in series['label'], series
            if series.get('timestampMethod') == 'headerStamp':
                type_name = ALL_TOPICS[topic[len(NS) + 1:]].type_name
                assert message_class(type_name).get_fields_and_field_types().get('header') \
                    == 'std_msgs/Header', series
        if config.get('xAxisVal') == 'currentCustom':   # y against x of the latest message
            x_topic, _ = _check_path(config['xAxisPath']['value'])
            assert all(_check_path(s['value'])[0] == x_topic for s in config['paths'])
        if kind == '3D':   # the simulator's markers and the view's frames (no tf tree)
            assert set(config['topics']) == {MARKERS, FRAMES}
            assert config['followTf'] == T.MARKER_FRAME
        if kind == 'CallService':
            services.add(config['serviceName'])
            json.loads(config['requestPayload'])
    assert services == {f'{SIM_NAME}/reset', f'{SIM_NAME}/pause'}
    wanted = {'joint_states', 'bit/wrench', 'bit/depth_of_cut', 'bit/regime', 'bit/severity',
              'bit/stick_fraction', 'profile'}
    assert {resolved(t) for t in wanted} <= drawn, sorted(drawn)
    kinds = {panel.split('!')[0] for panel in configs}
    assert {'Plot', 'StateTransitions', '3D', 'Parameters', 'CallService', 'DiagnosticSummary',
            'DiagnosticStatusPanel'} <= kinds
    for panel, config in configs.items():   # the diagnostics panels read the simulator's
        if panel.startswith('Diagnostic'):
            assert config['topicToRender'] == T.DIAGNOSTICS, panel


def _value(msg, path):
    for part in path.split('.'):
        m = re.fullmatch(r'([a-z_0-9]+)(?:\[(\d+|:)\])?', part)
        msg = getattr(msg, m.group(1))
        if m.group(2) is not None:
            msg = list(msg) if m.group(2) == ':' else msg[int(m.group(2))]
    return msg


def test_every_layout_series_has_data_in_a_running_twin(twin, client):
    """Every series the sim feeds has data; the estimator's (not running here) are checked
    field by field by the test above and live by test_estimator_node."""
    layout = json.loads(LAYOUT.read_text())
    series = [s['value'] for c in layout['configById'].values()
              for s in [*c.get('paths', []), *([c['xAxisPath']] if 'xAxisPath' in c else [])]]
    estimated = {resolved(name) for name in T.ESTIMATE_TOPICS}
    routes = [(topic, path) for topic, path in ((_check_path(p)[0], p) for p in series)
              if topic not in estimated]
    assert len(routes) < len(series)   # the layout draws the estimate too
    watched = sorted({topic for topic, _ in routes} - {MARKERS})
    client.subscribe(watched)   # the metrics topics publish once a window is full: wait for it
    # (seen once in a clean CI: one topic of 25 without a message in 30 s; the view's log says
    # whether it served and subscribed it)
    assert client.pump(lambda: all(client.messages[t] for t in watched), 30.0), \
        ([t for t in watched if not client.messages[t]], twin.view.output(3000))
    kinds = {**T.TOPICS, **T.COMMAND_TOPICS}
    for topic, path in routes:
        cls = message_class(kinds[topic[len(NS) + 1:]].type_name)
        value = _value(deserialize_message(client.messages[topic][-1][1], cls),
                       path[len(topic) + 1:])
        for v in value if isinstance(value, list) else [value]:
            assert isinstance(v, (int, float)) and math.isfinite(v), (path, v)
        if isinstance(value, list):
            assert len(value) > 100, path   # every grid point
    client.subscribe([MARKERS])   # the 3-D panel's markers, in the frame the panel follows
    assert client.pump(lambda: client.messages[MARKERS], 10.0)
    (_, markers), = client.decoded(MARKERS)[-1:]
    assert {m.header.frame_id for m in markers.markers} == {T.MARKER_FRAME}


# -- clients that offer foxglove.websocket.v1; frames -------------------------------------------
def test_the_legacy_subprotocol_is_accepted_and_named_back(twin):
    legacy = SUBPROTOCOLS[1]
    old = FoxgloveClient(twin.port, subprotocol=legacy)
    try:
        assert old.ws.subprotocol == legacy   # a client refuses a name it did not offer
        assert old.pump(lambda: old.info is not None and f'{NS}/{T.JOINT_STATES}' in
                        old.channels, 10.0)
        old.subscribe([f'{NS}/{T.JOINT_STATES}'])
        assert old.pump(lambda: len(old.messages[f'{NS}/{T.JOINT_STATES}']) > 5, 5.0)
    finally:
        old.close()


def test_frames_put_the_top_drive_and_the_bit_in_the_markers_tree(twin, client):
    client.subscribe([FRAMES])
    assert client.pump(lambda: len(client.messages[FRAMES]) > 5, 10.0)
    channel = client.channels[FRAMES]
    assert (channel['encoding'], channel['schemaName']) == ('protobuf', 'foxglove.FrameTransforms')
    stamps = [t for t, _, _ in client.messages[FRAMES]]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)   # one per state
    assert set(round((b - a) * 1e-6) for a, b in zip(stamps, stamps[1:])) == {10}   # 100 Hz


def _npm_client():
    """[node, client.js] with the npm packages installed once into NPM_CACHE, or skip."""
    node, npm = shutil.which('node'), shutil.which('npm')
    if not node or not npm:
        pytest.skip('node and npm are not installed: the npm Foxglove client cannot run')
    wanted = (NPM_DIR / 'package.json').read_text()
    stamp = NPM_CACHE / 'package.json'
    if not stamp.is_file() or stamp.read_text() != wanted or not (
            NPM_CACHE / 'node_modules' / '@foxglove' / 'ws-protocol').is_dir():
        NPM_CACHE.mkdir(parents=True, exist_ok=True)
        stamp.write_text(wanted)
        try:
            done = subprocess.run([npm, 'install', '--no-audit', '--no-fund', '--no-save'],
                                  cwd=NPM_CACHE, capture_output=True, text=True, timeout=300)
        except subprocess.TimeoutExpired:
            stamp.unlink()
            pytest.skip('npm install of the Foxglove client took over 300 s (no registry?)')
        if done.returncode != 0:
            stamp.unlink()
            pytest.skip('npm install of the Foxglove client failed: '
                        + (done.stderr.strip().splitlines() or ['?'])[-1])
    shutil.copy(NPM_DIR / 'client.js', NPM_CACHE / 'client.js')
    return [node, str(NPM_CACHE / 'client.js')]


def test_foxglove_npm_client_decodes_every_channel_and_sets_a_parameter(twin):
    command = _npm_client()
    name = f'{SIM_NAME}.publish_rate'
    expected = {resolved(n) for n in T.TOPICS} | {FRAMES, resolved(T.SPEED_COMMAND)}
    done = subprocess.run(command + [str(twin.port), name, '50', '100', '60',
                                     ','.join(sorted(expected))],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report['httpStatus'] is None and report['protocol'] == SUBPROTOCOLS[1], report
    assert report['errors'] == [], report['errors']
    channels = report['channels']
    assert expected <= set(channels), sorted(expected - set(channels))
    for topic, channel in channels.items():   # every advertised channel decodes
        assert channel['decodeError'] is None, channel
    # every one that carried messages: all but the controller's weight command (a constant
    # speed law sends no W0, yet its publisher exists)
    silent = {t for t, c in channels.items() if c['messages'] == 0}
    print(f'\nnpm @foxglove/ws-protocol 0.8.0 over {report["protocol"]}: {len(channels)} '
          f'channels advertised, {len(channels) - len(silent)} decoded '
          f'({sum(c["messages"] for c in channels.values())} messages), silent: {sorted(silent)}')
    assert silent <= {resolved(T.WEIGHT_COMMAND)}, silent
    assert channels[f'{NS}/{T.JOINT_STATES}']['sample'] == list(JOINT_NAMES)
    p = load_params()
    assert channels[FRAMES]['sample'] == [[T.MARKER_FRAME, 'top_drive', 0],
                                          [T.MARKER_FRAME, 'bit', -(p.L1 + p.L2)]]
    assert report['replies']['set'] == [{'name': name, 'type': 'float64', 'value': 50.0}]
    assert report['replies']['restore'] == [{'name': name, 'type': 'float64', 'value': 100.0}]
    assert report['status'] == []            # no warning for a successful set
    assert report['pushes'] == [50.0, 100.0]   # each new value pushed once


def test_the_speed_command_is_stamped_with_simulated_time(twin, client):
    """The layout plots top_drive/command by header stamp: a repeated command carries the time it
    was sent (it carried the first one's, 0, for ever)."""
    command = resolved(T.SPEED_COMMAND)
    client.subscribe([command, T.CLOCK])
    assert client.pump(lambda: len(client.messages[command]) >= 3, 10.0)   # heartbeat: 0.2 s
    client.pump(lambda: False, 0.3)
    cls = message_class(T.COMMAND_TOPICS[T.SPEED_COMMAND].type_name)
    stamps = [stamp_ns(deserialize_message(data, cls)) for _, data, _ in client.messages[command]]
    clock = max(t for t, _ in client.decoded(T.CLOCK))
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps), stamps
    assert stamps[-1] > 1e9 and clock - stamps[-1] < 1e9, (stamps, clock)   # within 0.2 s + load

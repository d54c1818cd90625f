"""The sim node's behaviour that needs no traffic, in-process and fast: parameters, refusals,
descriptors derived from the schema, failure states.

A real rclpy node (no mock) in a context of its own; nothing is subscribed, so each check takes
milliseconds.
"""
import time

import pytest
from rclpy.parameter import Parameter

from drill_twin.model.params import SPECS, load_params
from drill_twin.nodes.sim import NODE_SPECS, SimNode


@pytest.fixture
def node_factory(ros_context):
    made = []

    def make(**overrides):
        node = SimNode(context=ros_context, parameter_overrides=[
            Parameter('start_paused', value=True),
            *(Parameter(k, value=v) for k, v in overrides.items())])
        made.append(node)
        return node
    yield make
    for node in made:
        node.destroy_node()


def _set(node, **values):
    return [(r.successful, r.reason) for r in node.set_parameters(
        [Parameter(k, value=v) for k, v in values.items()])]


def test_every_descriptor_is_the_schema_range(node_factory):
    node = node_factory()
    for key, spec in SPECS.items():
        d = node.describe_parameter(key)
        assert spec.description in d.description, key
        if spec.kind == 'float':
            (r,) = d.floating_point_range
            assert (r.from_value, r.to_value) == (spec.low, spec.high), key
        elif spec.kind == 'int':
            (r,) = d.integer_range
            assert (r.from_value, r.to_value) == (spec.low, spec.high), key
    for key, (default, spec) in NODE_SPECS.items():
        assert node.get_parameter(key).value == default, key
    assert node.get_parameter('W0').value == load_params().W0


def test_values_are_refused_with_the_schema_reason_and_accepted_at_its_ends(node_factory):
    node = node_factory()
    ok, reason = _set(node, W0=100e3)[0]   # in the descriptor's range, below the cutting weight
    assert not ok and 'W0=100000.0 is invalid' in reason and 'cannot cut' in reason
    ok, reason = _set(node, N1=5000)[0]    # outside the descriptor: rclpy names the range
    assert not ok and 'Min: 2, Max: 4096' in reason
    ok, reason = _set(node, start='middle')[0]
    assert not ok and 'paper | nominal' in reason
    assert _set(node, alpha=0.01, N1=4096) == [(True, ''), (True, '')]
    assert _set(node, publish_rate=1000.0) == [(True, '')]
    # structural keys wait for the reset; the simulator still runs the old model
    assert node._sim.params.alpha == 1.0


def test_a_model_error_fails_the_node_with_an_error_diagnostic(node_factory):
    # 16 blades (sector 0.39 rad) at 50 rad/s with 10 ms steps: the first step turns 0.5 rad
    node = node_factory(model='M1', nb=16, W0=600e3, Omega0=50.0, dt=0.01)
    node._loop.set_paused(False)
    end = time.monotonic() + 5.0
    while not node.state.startswith('failed') and time.monotonic() < end:
        time.sleep(0.01)
    assert node.state.startswith('failed: simulation stopped at t = 0.01'), node.state
    status = node.diagnostics().status[0]
    assert status.level == bytes([2]) and status.message == node.state
    assert all(kv.value != 'nan' for kv in status.values)   # never the string nan


def test_an_exception_in_the_stepping_thread_is_a_failed_state_until_reset(node_factory):
    node = node_factory()
    node._loop_error(RuntimeError('boom'))      # what SteppingLoop calls when advance raises
    assert node.state == 'failed: stepping thread: RuntimeError: boom'
    assert node.diagnostics().status[0].level == bytes([2])
    from std_srvs.srv import Trigger
    reply = node._reset_callback(Trigger.Request(), Trigger.Response())
    assert reply.success and node.state in ('running', 'paused')


def test_paused_diagnostics_are_ok_and_finite_strings(node_factory):
    node = node_factory()
    status = node.diagnostics().status[0]
    assert node.state == 'paused' and status.level == bytes([0])
    assert 'nan' not in [kv.value for kv in status.values]


def test_diagnostics_as_diagnostic_updater_writes_them(node_factory):
    from drill_twin.interface import qos as Q, topics as T
    node = node_factory()
    status = node.diagnostics().status[0]
    arr = node.diagnostics()
    assert status.name == 'sim: stepping'   # '<node name>: <task>', no leading slash
    assert status.hardware_id == 'none'
    assert {kv.key: kv.value for kv in status.values}['model'] == 'M2'
    stamp = arr.header.stamp.sec * 10**9 + arr.header.stamp.nanosec
    assert stamp == round(node._sim.t * 1e9)   # simulated time, like every topic (issue 22)
    assert Q.DIAGNOSTICS_QOS.depth == 1
    assert node._diag_pub.qos_profile.depth == 1   # the graph does not carry the depth
    assert node._diag_pub.topic_name == T.DIAGNOSTICS


def _diagnostic_values(node):
    return {kv.key: kv.value for kv in node.diagnostics().status[0].values}


def test_torque_commands_need_the_inertia_drive_and_finite_values(node_factory):
    import math

    from drill_twin.interface.messages import torque_command_msg
    ideal = node_factory()                    # the paper's imposed speed: no drive loop
    ideal._torque_callback(torque_command_msg(1e4, 0.0))
    assert _diagnostic_values(ideal)['commands_rejected'] == '1'
    assert _diagnostic_values(ideal)['drive_loop'] == 'off'
    node = node_factory(top_drive='inertia', control_period=0.005)
    for tau, W0 in ((math.nan, None), (math.inf, None), (1e4, -5.0), (1e4, math.inf)):
        node._torque_callback(torque_command_msg(tau, 0.0, W0))
    values = _diagnostic_values(node)
    assert values['commands_rejected'] == '4' and values['torque_commands'] == '0'
    # a valid command, but paused at the start the node has published no measurement for it to
    # answer: not filed (so an answer in flight across a reset cannot shadow the new run)
    node._torque_callback(torque_command_msg(1e4, 0.0, 2e5))
    values = _diagnostic_values(node)
    assert values['commands_rejected'] == '4' and values['torque_commands'] == '0'
    # the period is moved to a whole number of wave steps: 5 of 0.994608 ms
    assert values['drive_loop'] == 'free-running'
    assert float(values['control_period']) == pytest.approx(5 * 0.000994608, rel=1e-6)

"""The simulator node in a child process: topics and rates, same physics, real-time factor,
windowed stick-slip metrics, latched parameters, parameters and commands rejected with reasons,
services, and clean exits on SIGINT and SIGTERM.

Each test runs real nodes on its own ROS_DOMAIN_ID with discovery on localhost (conftest.py).
"""
import math
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import TwistStamped, Vector3Stamped, WrenchStamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from drill_twin.analysis.metrics import sliding_severity
from drill_twin.analysis.regimes import regime_flags
from drill_twin.apps.live import Monitor, node_command
from drill_twin.interface.sim_params import SIM_NODE_SPECS as NODE_SPECS
from drill_twin.model.params import Params, load_params
from drill_twin.model.simulator import Simulator
from drill_twin.interface import messages as msgs, qos as Q, topics as T
from drill_twin.model.signals import JOINT_NAMES
from drill_twin.nodes._pacing import SteppingLoop
from conftest import (SIM_STATS_PERIOD, sim_ready, sim_values, watch_diagnostics,
                      watch_written)

SIM, CONTROLLER = 'drill_twin.nodes.sim', 'drill_twin.nodes.controller'
START_TIMEOUT = 30.0   # [s] two node processes importing rclpy + numba on a loaded 2-core machine


def all_topics(ns=''):
    """Monitor spec of every per-state output and /clock (_ros_T.STATE_TOPICS, CLOCK)."""
    out = {}
    for name in [*T.STATE_TOPICS, T.CLOCK]:
        cls = msgs.PUBLICATIONS[name][0]
        qos = Q.CLOCK_QOS if name == T.CLOCK else Q.MONITOR_QOS
        out[name if name.startswith('/') else f'{ns}/{name}'.lstrip('/')] = (cls, qos, None)
    return out


def params_of(msg):
    """The Params of a ``params`` message (YAML text)."""
    return Params.from_dict(yaml.safe_load(msg.data))


def stamp(msg):
    """Seconds of a stamped message or a Clock [s]."""
    return msgs.seconds_of(msg.clock if isinstance(msg, Clock) else msg.header.stamp)


def resume(mon, name='/sim/pause'):
    reply = mon.call(SetBool, name, SetBool.Request(data=False))
    assert reply is not None and reply.success, reply


def set_params(mon, **values):
    """Set simulator parameters one by one through its service; [(successful, reason)]."""
    req = SetParameters.Request(parameters=[
        ParameterMsg(name=k, value=Parameter(k, value=v).get_parameter_value())
        for k, v in values.items()])
    reply = mon.call(SetParameters, '/sim/set_parameters', req)
    assert reply is not None
    return [(r.successful, r.reason) for r in reply.results]


def finite_values(msg):
    """Every number a state message carries."""
    if isinstance(msg, JointState):
        return list(msg.position) + list(msg.velocity) + list(msg.effort)
    if isinstance(msg, WrenchStamped):
        w = msg.wrench
        return [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
    if isinstance(msg, Float64):
        return [msg.data]
    if isinstance(msg, Vector3Stamped):
        return [msg.vector.x, msg.vector.y, msg.vector.z]
    return [0.0]


# -- the stepping loop alone (no ROS) -----------------------------------------------------------
def test_loop_counts_overruns_and_slips():
    calls = []

    def advance(period):
        calls.append(period)
        if len(calls) % 10 == 0:
            time.sleep(0.025)   # 2.5 periods late: an overrun, caught up after
        return len(calls)

    loop = SteppingLoop(advance, lambda payload: None, period=0.01, rtf=1.0, max_catch_up=0.1)
    loop.start()
    time.sleep(0.6)
    loop.set_timing(max_catch_up=0.0)   # now every late tick drops the backlog instead
    time.sleep(0.4)
    assert loop.stop()
    s = loop.stats()
    # ~100 ticks and ~10 slow ones; a loaded machine may add late ticks of its own, never fewer
    assert s.overruns_total >= 5 and s.slips_total >= 2, s
    assert 0.8 < s.achieved_rtf_total <= 1.01, s


def test_loop_as_fast_as_possible_and_pause():
    loop = SteppingLoop(lambda period: period, lambda payload: None, period=0.01, rtf=0.0)
    loop.start()
    time.sleep(0.3)
    loop.set_paused(True)
    time.sleep(0.05)
    ticks = loop.stats().ticks_total
    time.sleep(0.2)
    assert loop.stats().ticks_total == ticks   # paused: nothing steps
    assert loop.stop()
    assert ticks > 300   # > 10x real time even on a loaded machine (a tick costs microseconds)


# -- topics, rates, units, real time ------------------------------------------------------------
RTF_WINDOW = 20.0   # [s] wall, the real-time check


def test_topics_rates_units_and_real_time(ros_context, child_process):
    child = child_process(node_command(SIM, params={'start_paused': True,
                                                    'stats_period': SIM_STATS_PERIOD}))
    topics = all_topics()
    mon = Monitor(topics, context=ros_context)
    diag = watch_diagnostics(mon)
    written = watch_written(mon.node, 'joint_states', JointState)
    try:
        # resumed once every writer of the sim has matched the monitor, as the sim says (the
        # monitor's own match may come first: the first samples of a topic then never arrive,
        # and the stamps of joint_states and bit/wrench below pair up wrongly)
        assert mon.spin_until(lambda: sim_ready(diag, list(topics)), START_TIMEOUT), \
            sim_values(diag)
        resume(mon)
        mon.spin_for(RTF_WINDOW + 1.0)
        code, out = child.stop(signal.SIGINT)
    finally:
        mon.close()
    assert code == 0, out
    p = load_params()
    # rates: arrivals inside a 19-s wall window well after the start (edges cost 1 message)
    joint = mon.records['joint_states']
    w0, w1 = joint[0][0] + 1.0, joint[0][0] + RTF_WINDOW
    rates = {}
    for name, rec in mon.records.items():
        rates[name] = sum(1 for w, _ in rec if w0 <= w < w1) / (w1 - w0)
        values = [x for _, m in rec for x in finite_values(m)]
        assert np.all(np.isfinite(values)), name
    for name in ('joint_states', 'bit/wrench', '/clock'):
        stamps = np.array([stamp(m) for _, m in mon.records[name]])
        steps = np.diff(stamps)
        assert np.all(steps > 0), name                              # stamps increase
        if name != '/clock':   # best effort: /clock may skip a message, never go back
            # uniform sampling to the nanosecond the stamps are rounded to
            np.testing.assert_allclose(steps, 0.01, atol=2e-9, err_msg=name)
    assert stamp(mon.records['/clock'][-1][1]) > RTF_WINDOW          # /clock advanced
    # SI units: the top drive turns at Omega0 [rad/s] (prescribed exactly, not rpm), its angle
    # is Omega0 t [rad] from the untwisted 'paper' start; depth of cut in metres (~d0 = 1 mm)
    speeds = [m.data for _, m in mon.records['top_drive/speed']]
    assert np.allclose(speeds, p.Omega0, rtol=1e-12)
    for _, m in joint[::100]:
        assert m.name == list(JOINT_NAMES)
        assert m.position[0] == pytest.approx(p.Omega0 * stamp(m), rel=1e-9)
    d = np.array([m.data for _, m in mon.records['bit/depth_of_cut']])
    assert 0.2 * p.derived.d0 < d.mean() < 5 * p.derived.d0 and d.max() < 0.05
    # rates and real-time factor 1 over >= 20 s, measured at this end. They hold when the node
    # kept its deadlines; a node that slipped (a host too busy) is said so, and not judged here
    # (test_same_physics_as_batch_and_factor_five judges the pacing by the node's own account)
    slips = re.search(r'(\d+) overruns, (\d+) slips', out)
    assert slips, out
    if int(slips[2]):
        pytest.skip(f'host saturated: the node slipped {slips[2]} times ({slips[1]} overruns); '
                    'the arrival rates are not judged')
    for name, rate in rates.items():   # best-effort /clock (depth 1) may lose a message
        if name == '/clock':
            assert 0.5 * 100.0 < rate <= 105.0, name
        else:
            assert rate == pytest.approx(100.0, rel=0.05), name   # the 5 %
    # the real-time factor by when the sim wrote its states (DDS source timestamps), not when
    # this process's executor got to them: that lagged 130 ms at the end of the 20 s once on a
    # busy host (0.9936) while the node kept every deadline; 0.5 % is the bound
    (wa, ma), (wb, mb) = written[0], written[-1]
    assert wb - wa >= RTF_WINDOW - 0.5
    assert (stamp(mb) - stamp(ma)) / (wb - wa) == pytest.approx(1.0, abs=0.005)
    W = np.array([m.data for _, m in mon.records['bit/weight']])
    assert 0.5 * p.W0 < W.mean() < 1.5 * p.W0
    rop = np.array([m.data for _, m in mon.records['bit/rop']])
    assert 0.2 * p.derived.V0 < rop.mean() < 5 * p.derived.V0
    U = np.array([m.data for _, m in mon.records['bit/position']])
    assert U[-1] > U[0] >= 0.0
    for (_, js), (_, wr) in zip(joint[:50], mon.records['bit/wrench'][:50]):
        assert stamp(js) == stamp(wr)
        assert (wr.wrench.force.z, wr.wrench.torque.z) == (js.effort[2], js.effort[1])
    assert {m.data for _, m in mon.records['bit/regime']} <= set(range(8))
    # every quantity also travels stamped: d and W0 in their stamped homes, same stamps
    for (_, js), (_, cut), (_, sp), (_, d), (_, w0) in zip(
            joint[:50], mon.records[T.DEPTH_OF_CUT], mon.records[T.WEIGHT_SETPOINT],
            mon.records['bit/depth_of_cut'], mon.records['bit/weight_setpoint']):
        assert stamp(js) == stamp(cut) == stamp(sp)
        assert cut.header.frame_id == sp.header.frame_id == 'bit'
        assert (cut.vector.z, sp.wrench.force.z) == (d.data, w0.data)


# -- the same physics as the core; factor 5; windowed metrics; latched parameters -----------------
def test_same_physics_as_batch_and_factor_five(ros_context, child_process, tmp_path):
    duration, window = 15.0, 5.0   # [s] simulated: 3 s of wall time at factor 5
    config = tmp_path / 'config.yaml'   # a 5 s severity window: metrics at t = 6, 7, ... 15 s
    config.write_text(yaml.safe_dump(dict(load_params().as_dict(), severity_window=window)))
    child = child_process(node_command(SIM, params={
        'config_file': str(config), 'model': 'M1', 'real_time_factor': 5.0,
        'start_paused': True, 'duration': duration, 'stats_period': SIM_STATS_PERIOD}))
    topics = {'joint_states': (JointState, Q.MONITOR_QOS, None),
              'params': (msgs.PUBLICATIONS['params'][0], Q.PARAMS_QOS, params_of),
              **{name: (Float64, Q.MONITOR_QOS, lambda m: m.data) for name in T.METRICS_TOPICS}}
    mon = Monitor(topics, context=ros_context)
    diag = watch_diagnostics(mon)
    due = np.arange(window + 1.0, duration + 0.5)
    try:
        # joined after the node published its parameters: TRANSIENT_LOCAL delivers them; the
        # rest is counted to the last sample: resumed once the sim's writers matched the monitor
        assert mon.spin_until(lambda: sim_ready(diag, list(topics))
                              and mon.records['params'], START_TIMEOUT), sim_values(diag)
        resume(mon)
        rec = mon.records['joint_states']
        assert mon.spin_until(lambda: rec and stamp(rec[-1][1]) >= duration - 1e-6
                              and all(len(mon.records[t]) >= due.size for t in T.METRICS_TOPICS),
                              duration / 5 + 10)
        code, out = child.stop(signal.SIGINT)
    finally:
        mon.close()
    assert code == 0, out
    t = np.array([stamp(m) for _, m in rec])
    omega = np.array([m.velocity[1] for _, m in rec])
    params = load_params(config, {'model': 'M1'})
    assert [p for _, p in mon.records['params']] == [params]   # once; nothing was reset
    traj = Simulator(params, start='paper').run(duration, 0.01)
    idx = np.rint(t / 0.01).astype(int) - 1
    np.testing.assert_allclose(t, traj.t[idx], rtol=0, atol=1e-9)   # stamps rounded to 1 ns
    # step(0.01) and run(sample_period=0.01) take the same sub-steps in the same kernel: the
    # node reproduces the batch run to the last bit (allow 1e-9 rad/s for any reordering)
    np.testing.assert_allclose(omega, traj['omega'][idx], rtol=0, atol=1e-9)
    assert len(rec) == int(round(duration / 0.01))   # reliable QoS, nothing lost
    # the windowed metrics, once per simulated second from a full window on, are those of the
    # analysis functions over the batch run's [t - 5, t] (the same samples to 1e-9 rad/s)
    metrics = {name: np.array([v for _, v in mon.records[name]]) for name in T.METRICS_TOPICS}
    assert {name: v.size for name, v in metrics.items()} == {n: due.size for n in metrics}
    k = np.rint(due / 0.01).astype(int) - 1
    ssi = sliding_severity(traj.t, traj['omega'], window)
    np.testing.assert_allclose(metrics['bit/severity'], ssi[k], rtol=1e-6)
    stick = regime_flags(traj['omega'], traj['W'], traj['W0'], omega_stick=traj.params.omega_stick,
                         bounce_W=traj.params.bounce_W)[0]
    for name, series in (('bit/stick_fraction', stick), ('bit/angular_speed_mean', traj['omega']),
                         ('bit/rop_mean', traj['v'])):
        expected = [series[i - 500:i + 1].mean() for i in k]   # the 501 samples [t - 5, t]
        np.testing.assert_allclose(metrics[name], expected, rtol=1e-6, atol=1e-9, err_msg=name)
    assert np.all(np.isfinite(np.concatenate(list(metrics.values()))))
    # factor 5: what the node controls is its deadlines, tick k at anchor + k * 2 ms. Never
    # ahead of them (at most 0.2 % for the timer's resolution); behind them only by the catch-up
    # bound (max_catch_up, 0.1 s of the 3 s) unless it slipped; with no tick late by more than a
    # period, 5 to within 0.5 %. A slip (the host too busy to catch up) is the host's, not the
    # pacing's: then the test says so and skips this one check. Figures: the node's own account.
    figures = re.search(r'(\d+) ticks, (\d+) overruns, (\d+) slips, achieved real-time factor '
                        r'([\d.]+)', out)
    assert figures, out
    ticks, overruns, slips, achieved = (int(figures[1]), int(figures[2]), int(figures[3]),
                                        float(figures[4]))
    assert ticks == len(rec) and achieved <= 5.0 * 1.002
    if slips:
        pytest.skip(f'host saturated: {slips} slips ({overruns} of {ticks} ticks late by more '
                    f'than a period; achieved factor {achieved:.4f}); the pacing is not judged')
    wall = duration / 5.0
    assert achieved >= 5.0 * wall / (wall + NODE_SPECS['max_catch_up'][0])
    if not overruns:
        assert achieved == pytest.approx(5.0, rel=0.005)


# -- bad parameters and commands, live changes, services -----------------------------------------
def test_rejections_live_changes_and_services(ros_context, child_process):
    child = child_process(node_command(SIM))
    topics = dict(all_topics(), params=(msgs.PUBLICATIONS['params'][0], Q.PARAMS_QOS, params_of))
    mon = Monitor(topics, context=ros_context)
    joint = mon.records['joint_states']
    speed_pub = mon.node.create_publisher(TwistStamped, 'top_drive/command', Q.COMMAND_QOS)
    weight_pub = mon.node.create_publisher(WrenchStamped, 'bit/weight_command', Q.COMMAND_QOS)
    try:
        assert mon.spin_until(lambda: len(joint) > 10, START_TIMEOUT)
        results = set_params(mon, alpha=0.0, W0=1000.0, model='M3', start='nowhere',
                             publish_rate=5000.0, real_time_factor='fast', N1=5000)
        keys = ('alpha', 'W0', 'model', 'start', 'publish_rate', 'real_time_factor', 'N1')
        for (ok, reason), key in zip(results, keys):
            assert not ok and reason, key
        # outside a descriptor's range rclpy refuses with that range (the schema's, as the
        # descriptors derive from it); within it, ours name key, value and the rule
        for (ok, reason), key, allowed in zip(results, keys, (
                'Min: 0.01, Max: 1.0', 'the bit cannot cut', 'M1 | M2', 'paper | nominal',
                'Min: 1.0, Max: 1000.0', 'type', 'Min: 2, Max: 4096')):
            assert allowed in reason and (key in reason or allowed == 'type'), (key, reason)
        n = len(joint)
        assert mon.spin_until(lambda: len(joint) > n + 20, 5.0)   # still publishing
        assert mon.spin_until(lambda: speed_pub.get_subscription_count() > 0
                              and weight_pub.get_subscription_count() > 0, 5.0)
        for bad in (math.nan, math.inf, -math.inf, 1e6):
            speed_pub.publish(msgs.speed_command_msg(bad, 0.0))
        for bad in (math.nan, math.inf, -1.0, 1e12):
            weight_pub.publish(msgs.weight_command_msg(bad, 0.0))
        mon.spin_for(0.3)
        speed_pub.publish(msgs.speed_command_msg(10.0, 0.0))
        weight_pub.publish(msgs.weight_command_msg(160e3, 0.0))
        speeds = mon.records['top_drive/speed']
        assert mon.spin_until(lambda: speeds[-1][1].data == 10.0, 3.0)   # the sim follows
        # live: W0 and the publish rate apply at once; the model waits for a reset
        assert set_params(mon, W0=150e3, publish_rate=50.0, model='M1') == [(True, '')] * 3
        # the new rate's states arrive (a fixed 0.5 s assumed they did on a busy host)
        assert mon.spin_until(lambda: stamp(joint[-1][1]) - stamp(joint[-2][1])
                              == pytest.approx(0.02, abs=1e-6), 5.0)
        # pause: nothing new (judged by the stamps against the time the sim paused at, not by
        # arrivals within a fixed wait, which a busy host delays); resume: more
        reply = mon.call(SetBool, '/sim/pause', SetBool.Request(data=True))
        assert reply.success
        paused_at = float(re.search(r'paused at t = ([\d.]+) s', reply.message)[1])
        mon.spin_for(0.8)
        assert stamp(joint[-1][1]) <= paused_at + 0.02 + 1e-9   # a tick under way: one period
        n = len(joint)
        resume(mon)
        assert mon.spin_until(lambda: len(joint) > n + 5, 3.0)
        reply = mon.call(Trigger, '/sim/reset', Trigger.Request())
        assert reply.success and 'M1' in reply.message, reply
        assert mon.spin_until(lambda: stamp(joint[-1][1]) < 1.0, 3.0)   # time restarted
        assert mon.spin_until(lambda: stamp(joint[-1][1]) > 0.3, 3.0)
        # the parameters travel again after the reset: the new model, the same rest
        assert mon.spin_until(lambda: len(mon.records['params']) == 2, 3.0)
        before, after = (p for _, p in mon.records['params'])
        assert (before.model, after.model) == ('M2', 'M1')
        assert after == before.replace(model='M1', W0=150e3)
        code, out = child.stop(signal.SIGINT)
    finally:
        mon.close()
    assert code == 0, out
    for name, rec in mon.records.items():   # nothing non-finite was ever published
        assert np.all(np.isfinite([x for _, m in rec for x in finite_values(m)])), name
    assert 'top-drive speed command nan rejected' in out, out
    assert 'weight on bit command nan rejected' in out, out
    assert 'parameters rejected: W0=1000.0 is invalid' in out, out
    assert 'no command for' in out, out   # commands stopped after the last valid one
    assert 'will apply at the next reset' in out, out


# -- SIGINT and SIGTERM end both nodes cleanly ------------------------------------------------
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signals_end_both_nodes(sig, ros_context, child_process):
    ns = '/drill'   # with the shipped parameter file: it must load in a namespace
    params_file = Path(__file__).resolve().parents[1] / 'config' / 'sim_node.yaml'
    sim = child_process(node_command(SIM, ns, ros_args=['--params-file', str(params_file)]))
    ctl = child_process(node_command(CONTROLLER, ns, {'use_sim_time': True}))
    mon = Monitor({f'{ns}/joint_states': (JointState, Q.MONITOR_QOS, None),
                   f'{ns}/top_drive/command': (TwistStamped, Q.COMMAND_QOS, None)},
                  context=ros_context)
    try:
        assert mon.spin_until(lambda: len(mon.records[f'{ns}/joint_states']) > 20
                              and mon.records[f'{ns}/top_drive/command'], START_TIMEOUT)
    finally:
        mon.close()
    start = time.monotonic()
    sim.proc.send_signal(sig)
    ctl.proc.send_signal(sig)
    for child in (sim, ctl):   # one signal each, no escalation: both must end by themselves
        try:
            child.proc.wait(timeout=max(0.1, 5.0 - (time.monotonic() - start)))
        except subprocess.TimeoutExpired:
            pass
    elapsed = time.monotonic() - start
    for child in (sim, ctl):
        code, out = child.stop()   # already ended: collects the output, sends nothing
        assert code == 0, out
        assert 'Traceback' not in out, out
    assert elapsed < 5.0   # the bound

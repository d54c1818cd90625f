"""The controller node drives the simulator node: a schedule step changes the bit's mean speed.

Real nodes in child processes on this test's domain; the controller runs on the simulator's
/clock (use_sim_time), here at real-time factor 5.
"""
import signal

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from drill_twin.control import RPM
from drill_twin.apps.live import Monitor, node_command
from drill_twin.interface import messages as msgs, qos as Q
from conftest import SIM_STATS_PERIOD, sim_ready

SIM, CONTROLLER = 'drill_twin.nodes.sim', 'drill_twin.nodes.controller'
START_TIMEOUT = 30.0   # [s] two node processes importing rclpy + numba on a loaded 2-core machine
T_STEP, DURATION = 10.0, 20.0   # [s] simulated


def test_schedule_step_changes_mean_speed(ros_context, child_process, tmp_path):
    schedule = tmp_path / 'step.yaml'
    schedule.write_text(f'top_drive_speed:\n  initial_rpm: 120\n  segments:\n'
                        f'    - step: {{at: {T_STEP}, to_rpm: 80}}\n')
    sim = child_process(node_command(SIM, params={
        'real_time_factor': 5.0, 'start_paused': True, 'duration': DURATION,
        'stats_period': SIM_STATS_PERIOD}))
    ctl = child_process(node_command(CONTROLLER, params={
        'use_sim_time': True, 'schedule_file': str(schedule)}))
    mon = Monitor({'joint_states': (JointState, Q.MONITOR_QOS, None),
                   'top_drive/command': (TwistStamped, Q.COMMAND_QOS, None),
                   '/diagnostics': (DiagnosticArray, Q.MONITOR_QOS, None)},
                  context=ros_context)
    rec = mon.records['joint_states']
    try:
        # the controller's heartbeat sends the t = 0 command while the simulator is paused; it
        # resumes only once the sim's own /diagnostics say it filed that command and its
        # joint_states writer matched the monitor (the monitor seeing the command and two
        # subscribers did not prove the controller's writer had matched the sim's reader: seen
        # once on two workers, the sim then ran 2.9 s at its default Omega0)
        assert mon.spin_until(lambda: sim_ready(mon.records['/diagnostics'], ('joint_states',),
                                                speed=120 * RPM), START_TIMEOUT)
        assert mon.call(SetBool, '/sim/pause', SetBool.Request(data=False)).success
        assert mon.spin_until(lambda: rec and msgs.seconds_of(rec[-1][1].header.stamp)
                              >= DURATION - 1e-6, DURATION / 5 + 15)
        results = [child.stop(signal.SIGINT) for child in (sim, ctl)]
    finally:
        mon.close()
    for code, out in results:
        assert code == 0, out
    t = np.array([msgs.seconds_of(m.header.stamp) for _, m in rec])
    top = np.array([m.velocity[0] for _, m in rec])
    phi = np.array([m.position[1] for _, m in rec])
    before, after = 120 * RPM, 80 * RPM
    # what the controller controls: each command carries the schedule's value at its simulated
    # time stamp (on the simulator's /clock); both values were sent (how soon after 10 s its
    # timer runs on a loaded host is not its doing)
    sent = [(msgs.seconds_of(m.header.stamp), m.twist.angular.z)
            for _, m in mon.records['top_drive/command']]
    assert sent and all(v == pytest.approx(before if ts < T_STEP else after, rel=1e-12)
                        for ts, v in sent)
    first_after = min(ts for ts, v in sent if v < 0.5 * (before + after))
    assert first_after >= T_STEP and any(ts < T_STEP for ts, _ in sent)
    # what the simulator controls: it holds each command exactly, and applies the new one from
    # the tick after it arrived (never before it was sent); how late it arrives is the host's
    switch = t[np.argmax(top < 0.5 * (before + after))]
    assert first_after <= switch + 1e-9
    np.testing.assert_allclose(top[t < first_after], before, rtol=1e-12)
    np.testing.assert_allclose(top[t >= switch], after, rtol=1e-12)

    def mean_speed(t1, t2):   # bit angle over the window: the exact mean of omega [rad/s]
        i, j = np.searchsorted(t, [t1, t2 - 1e-9])
        return (phi[j] - phi[i]) / (t[j] - t[i])
    # M2 at these speeds is in stick-slip: the string's twist changes between window ends by
    # up to ~3 % of the angle turned (a batch run of the core shows 2.9 % and 0.8 %); 6 % covers
    # that. The second window starts 3 s after the step took effect, however late that was.
    assert mean_speed(2.0, T_STEP) == pytest.approx(before, rel=0.06)
    if switch + 3.0 > DURATION - 4.0:
        pytest.skip(f'host saturated: the command of t = {first_after:.2f} s reached the '
                    f'simulator only at t = {switch:.2f} s (5x real time); no window is left')
    assert mean_speed(switch + 3.0, DURATION) == pytest.approx(after, rel=0.06)

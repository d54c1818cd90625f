"""The drive loop over ROS: a drive law in its own node closes the loop on the simulator node.

Real nodes in child processes on this test's domain. In lockstep the simulator steps a control
period only once the torque command stamped for it has arrived, so the loop over DDS must give
the in-process batch run of the same law (`ControlledRun`) to round-off, at any speed; when the
controller goes away, the simulator warns, holds the last torque and steps on.
"""
import math
import signal

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from drill_twin.errors import ConfigError
from drill_twin.interface import messages as msgs, qos as Q
from drill_twin.interface.topics import DIAGNOSTICS, DRIVE_MEASUREMENT
from drill_twin.apps.live import Monitor, node_command
from drill_twin.model.params import load_params
from drill_twin.model.simulator import Simulator
from drill_twin.model.top_drive import ControlledRun
from drill_twin.nodes._drive_link import DriveLink
from drill_twin.nodes.drive_controller import build_law
from conftest import sim_values

SIM, DRIVE = 'drill_twin.nodes.sim', 'drill_twin.nodes.drive_controller'
START_TIMEOUT = 30.0   # [s] a node process importing rclpy + numba on a loaded 2-core machine
DURATION = 1.0         # [s] simulated: 503 control periods of 1.989 ms
#: Z-Torque (filters, an estimator, an integrator: every part of a law's state) on a set-point
#: step at 0.5 s, from the paper's untwisted start: the torque swings over the whole run.
DRIVE_LAW = {'law': 'z_torque', 'period': 0.002,
             'setpoint': {'top_drive_speed': {'initial': 14.42,
                                              'segments': [{'step': {'at': 0.5, 'to': 10.0}}]}}}
SIM_PARAMS = {'top_drive': 'inertia', 'lockstep': True, 'real_time_factor': 0.0,
              'duration': DURATION, 'profile_rate': 0.0}


def _measurement(msg):
    t, m = msgs.drive_measurement_values(msg)
    return t, m['theta_dot'], m['motor_torque'], m['surface_torque']


def _start(child_process, tmp_path, ros_context, sim_extra=None):
    """Start the simulator and a monitor; return them once the monitor hears the simulator."""
    sim = child_process(node_command(SIM, params={**SIM_PARAMS, **(sim_extra or {})}))
    mon = Monitor({DRIVE_MEASUREMENT: (JointState, Q.MONITOR_QOS, _measurement),
                   DIAGNOSTICS: (DiagnosticArray, Q.DIAGNOSTICS_QOS, None)},
                  context=ros_context)
    drive_file = tmp_path / 'drive.yaml'
    drive_file.write_text(yaml.safe_dump(DRIVE_LAW))
    # lockstep: the simulator waits at t = 0 (re-sending its measurement) until a command comes
    assert mon.spin_until(lambda: mon.records[DRIVE_MEASUREMENT], START_TIMEOUT)
    ctl = child_process(node_command(DRIVE, params={'drive_file': str(drive_file)}))
    return sim, ctl, mon


def _batch(duration):
    p = load_params(overrides={'top_drive': 'inertia'})
    sim = Simulator(p, 'paper')
    first = sim.state()
    run = ControlledRun(sim, build_law(DRIVE_LAW, p, 0.002))
    traj = run.run(duration)
    t = np.concatenate(([0.0], traj.t))
    rows = np.column_stack([traj[k] for k in ('theta_dot', 'motor_torque', 'surface_torque')])
    rows = np.vstack(([first.theta_dot, first.motor_torque, first.surface_torque], rows))
    return t, rows, run.period


def _first_of_each_stamp(records):
    """(stamps, rows) of measurement records, each stamp once (t = 0 is re-sent while waiting)."""
    got = {}
    for _, row in records:
        got.setdefault(row[0], row[1:])
    stamps = np.array(sorted(got))
    return stamps, np.array([got[t] for t in stamps])


def _runs(records):
    """Split measurement records where time goes back (a reset): one list per run."""
    runs, last = [[]], -1.0
    for record in records:
        if record[1][0] < last - 1e-9:
            runs.append([])
        runs[-1].append(record)
        last = record[1][0]
    return runs


def test_lockstep_over_dds_equals_the_batch_run_also_after_a_reset(child_process, tmp_path,
                                                                   ros_context):
    sim, ctl, mon = _start(child_process, tmp_path, ros_context)
    rec = mon.records[DRIVE_MEASUREMENT]
    reached = lambda t: lambda: rec and rec[-1][1][0] >= t  # noqa: E731
    try:
        assert mon.spin_until(reached(0.5), 60.0), f'{len(rec)} measurements'
        # a reset in the middle of the run, with a measurement and its answer in flight: the
        # answer stamped with the old time must not shadow the new run's commands
        assert mon.call(Trigger, '/sim/reset', Trigger.Request()).success
        assert mon.spin_until(lambda: len(_runs(rec)) == 2 and reached(DURATION - 0.01)(), 60.0)
        mon.spin_for(0.3)
        results = [child.stop(signal.SIGINT) for child in (sim, ctl)]
    finally:
        mon.close()
    for code, out in results:
        assert code == 0, out
    t, batch, period = _batch(DURATION)
    first, second = _runs(rec)
    for records, until in ((first, 0.5), (second, DURATION - 0.01)):
        t_ros, ros = _first_of_each_stamp(records)
        n = len(t_ros)
        assert t_ros[-1] >= until
        np.testing.assert_allclose(t_ros, t[:n], rtol=0, atol=1e-9)   # stamps: ns rounding
        # the same law and solver, the same operations in the same order (ControlledRun.
        # command_step on both sides), doubles carried exactly by CDR: bit-identical
        np.testing.assert_array_equal(ros, batch[:n])
    # and the law did something: the set-point step at 0.5 s moved the drive by 4.4 rad/s
    assert np.ptp(ros[:, 0]) > 3.0 and np.ptp(ros[:, 1]) > 1e3
    assert ' 0 missed' in results[0][1]
    assert 'drive law reset' in results[1][1]


def test_lockstep_timeout_holds_the_last_torque_and_says_so(child_process, tmp_path,
                                                            ros_context):
    # 0.25 s: long enough that a live controller on a loaded host does not miss one (the
    # comparison with the batch run below needs the loop to be the law's own until the kill)
    sim, ctl, mon = _start(child_process, tmp_path, ros_context,
                           {'lockstep_timeout': 0.25, 'duration': 0.0, 'stats_period': 0.2})
    rec, diag = mon.records[DRIVE_MEASUREMENT], mon.records[DIAGNOSTICS]
    try:
        assert mon.spin_until(lambda: rec and rec[-1][1][0] >= 0.2, 60.0)
        ctl.proc.kill()          # the controller dies: no more commands
        ctl.proc.wait(5)
        n_dead = len(rec)
        assert mon.spin_until(lambda: len(rec) >= n_dead + 12, 20.0)
        # the sim's /diagnostics (every 0.2 s) count the missed periods: wait for one that has
        # them (a fixed 0.5 s assumed its timer ran on time on a busy host)
        assert mon.spin_until(lambda: int(sim_values(diag).get('missed_periods_total', 0))
                              >= 10, 20.0)
        code, out = sim.stop(signal.SIGINT)
    finally:
        mon.close()
    assert code == 0, out
    # Where the hold began is read from the data, not from the monitor's count at the kill (the
    # monitor lags the sim by a few measurements on a busy host): a live law's torque changes
    # every period, a held one repeats exactly, so the hold is the trailing run of one torque.
    stamps, rows = _first_of_each_stamp(rec)
    torque = rows[:, 1]
    changed = np.flatnonzero(torque != torque[-1])
    assert changed.size, 'the motor torque never changed: the law did not run'
    first_held = changed[-1] + 1      # the first measurement carrying the last command
    assert len(torque) - first_held >= 10, f'{len(torque) - first_held} held periods'
    # up to it the loop is the law's own, bit-identical to the batch run (as in the test above):
    # the torque held is the law's last command, not a default or a clipped value
    t, batch, _ = _batch(stamps[first_held] + 0.01)
    np.testing.assert_allclose(stamps[:first_held + 1], t[:first_held + 1], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(rows[:first_held + 1], batch[:first_held + 1])
    assert 'lockstep: no torque command' in out
    assert f'holding {torque[-1]:.6g} N m' in out
    last = {kv.key: kv.value for kv in diag[-1][1].status[0].values}
    assert int(last['missed_periods_total']) >= 10
    assert diag[-1][1].status[0].level == b'\x01' or any(
        d[1].status[0].level == b'\x01' for d in diag[-5:])


# -- the pure parts -----------------------------------------------------------------------------
def test_drive_link_lockstep_decisions():
    link = DriveLink(0.002, lockstep=True, timeout=0.5)
    link.measured(0.0, wall=10.0)
    assert link.decide(0.0, now=20.0)[0] == 'no_controller'   # no timeout before a controller
    link.received(0.0, 5000.0, None, wall=10.001)
    action, cmd = link.decide(0.0, now=10.002)
    assert action == 'step' and cmd.torque == 5000.0
    link.measured(0.002, wall=10.003)
    assert link.decide(0.002, now=10.1)[0] == 'wait'
    assert link.decide(0.002, now=10.6)[0] == 'timeout' and link.missed_total == 1
    p50, p99, n = link.latency()
    assert n == 1 and p50 == pytest.approx(1e-3)


def test_drive_link_free_running_counts_periods_without_a_fresh_command():
    link = DriveLink(0.002, lockstep=False, timeout=0.5)
    assert link.decide(0.0) == ('step', None) and link.missed_total == 0
    link.measured(0.0)
    link.received(0.0, 1.0, None)
    assert link.decide(0.002)[1].torque == 1.0 and link.missed_total == 0   # one period late
    assert link.decide(0.006)[1].torque == 1.0 and link.missed_total == 1   # three: missed


def test_a_command_in_flight_across_a_reset_is_dropped():
    # the controller answers t = 1.5 s while the simulator resets to 0: filed, that stale stamp
    # would shadow every fresh command (older than the newest) for 1.5 s of simulated time
    link = DriveLink(0.002, lockstep=True, timeout=0.5)
    link.measured(1.5)
    link.reset()
    link.measured(0.0)
    assert not link.received(1.5, 9e3, None)          # answers no measurement since the reset
    assert link.received(0.0, 1e3, None)
    assert link.decide(0.0)[0] == 'step' and link.newest.torque == 1e3
    assert link.received(0.0, 1e3, None) and link.latency()[2] == 1   # a repeat: no 2nd sample


def test_impedance_matching_is_refused_by_the_drive_controller():
    with pytest.raises(ConfigError, match='impedance_matching'):
        build_law({'law': 'impedance_matching'}, load_params(), 0.002)
    law = build_law(None, load_params(), 0.002)
    assert law.name == 'stiff_pi' and math.isclose(law.period, 2 * 0.000994608, rel_tol=1e-5)

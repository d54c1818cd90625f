"""The state along the string (``profile``) from a real simulator node: the nominal state and a
torsional front after a top-drive speed step, travelling at c.

The simulator runs in a child process on this test's ROS domain (conftest.py); a `Monitor`
subscribes to ``profile`` and ``joint_states``.
"""

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from conftest import record_sim_run, sim_ready, sim_values
from drill_twin.interface import messages as msgs, qos as Q, topics as T
from drill_twin.model.params import load_params

RATE = 20.0            # [Hz] profile_rate (the default)


def stamp(msg):
    return msgs.seconds_of(msg.header.stamp)


def run_node(ros_context, child_process, duration, command=None):
    """Run the sim from the nominal state for `duration` s; (profiles, joint_states messages).

    `command` (rad/s), if given, is published while the node is paused, before it steps.
    """
    def publish_command(mon):
        pub = mon.node.create_publisher(type(msgs.speed_command_msg(0.0, 0.0)),
                                        T.SPEED_COMMAND, Q.COMMAND_QOS)
        assert mon.spin_until(lambda: pub.get_subscription_count() > 0, 5.0)
        pub.publish(msgs.speed_command_msg(command, 0.0))
        # resumed once the sim's /diagnostics say it filed the command (a fixed wait assumed
        # its callback ran within 0.5 s on a busy host)
        assert mon.spin_until(lambda: sim_ready(mon.records[T.DIAGNOSTICS], speed=command),
                              10.0), sim_values(mon.records[T.DIAGNOSTICS])
    got = record_sim_run(ros_context, child_process, duration,
                         {'start': 'nominal', 'profile_rate': RATE}, {T.PROFILE: JointState},
                         None if command is None else publish_command)
    return got[T.PROFILE], got[T.JOINT_STATES]


def test_the_nominal_state_along_the_string(ros_context, child_process):
    p = load_params()
    profiles, _ = run_node(ros_context, child_process, 1.0)
    assert len(profiles) == pytest.approx(RATE * 1.0, abs=1)
    stamps = np.array([stamp(m) for m in profiles])
    # one profile every 1 / rate of simulated time, at the grid time of that tick (< 1 wave step
    # after the multiple of 1 / rate)
    grid_dt = (p.L1 + p.L2) / 384 / p.derived.wave_speed
    k = np.rint(stamps * RATE)
    assert np.all(np.diff(k) == 1)
    assert np.all((stamps - k / RATE >= -1e-9) & (stamps - k / RATE < grid_dt + 1e-9))
    for msg in profiles:
        t, x, omega, torque = msgs.profile_values(msg)
        assert x[0] == 0.0 and x[-1] == pytest.approx(p.L1 + p.L2, rel=1e-12)
        assert np.all(np.diff(x) > 0) and x.size == 385   # dx = 3.125 m: 384 cells
        assert list(msg.name) == msgs.profile_names(x)
        # the nominal state: the string turns at Omega0 and carries T0 all along (the torque the
        # top drive delivers, -G J dPhi/dx > 0; anchors section 6)
        np.testing.assert_allclose(omega, p.Omega0, rtol=1e-9)
        np.testing.assert_allclose(torque, p.derived.T0, rtol=1e-6)


def test_a_top_speed_step_travels_down_at_c(ros_context, child_process):
    p = load_params()
    L, c = p.L1 + p.L2, p.derived.wave_speed
    step = 2.0   # [rad/s] above Omega0
    profiles, joints = run_node(ros_context, child_process, 0.8, p.Omega0 + step)
    # when the top drive took the new speed: the tick before the first state that shows it
    top = [(stamp(m), m.velocity[0]) for m in joints]
    first = next(i for i, (_, w) in enumerate(top) if w == pytest.approx(p.Omega0 + step))
    assert first == 0 or top[first - 1][1] == pytest.approx(p.Omega0)
    t_step = top[first][0] - 0.01   # publish_rate 100 Hz: the tick in which the command applied
    assert t_step == pytest.approx(0.0, abs=1e-9)   # the command waited for the first tick
    thr = 0.1 * step
    fronts, arrival = [], None
    for msg in profiles:
        t, x, omega, _ = msgs.profile_values(msg)
        moved = np.abs(omega - p.Omega0) > thr
        if arrival is None and moved[-1]:
            arrival = t
        if moved.any() and not moved[-1]:
            fronts.append((t - t_step, x[np.flatnonzero(moved)[-1]]))
        # ahead of the front the string is untouched (the nominal state to round-off)
        ahead = x > c * (t - t_step) + 2 * (x[1] - x[0])
        np.testing.assert_allclose(omega[ahead], p.Omega0, rtol=1e-9)
    print(f'\nfront: L/c = {L / c:.4f} s, reached the bit in the profile at '
          f'{arrival - t_step:.4f} s (profiles every {1 / RATE:g} s)')
    assert L / c == pytest.approx(0.382, abs=5e-4)   # 1200 m at 3141.9 m/s
    assert arrival is not None
    assert L / c <= arrival - t_step <= L / c + 1 / RATE + 1e-3   # within one sample
    # the front's depth is c t to within two cells at every profile before it arrives
    assert len(fronts) >= 6
    dx = L / 384
    for tau, depth in fronts:
        assert abs(depth - c * tau) <= 2 * dx, (tau, depth, c * tau)
    taus, depths = np.array(fronts).T
    speed = np.polyfit(taus, depths, 1)[0]
    print(f'front speed fitted over {len(fronts)} profiles: {speed:.1f} m/s (c = {c:.1f} m/s)')
    assert speed == pytest.approx(c, rel=0.01)

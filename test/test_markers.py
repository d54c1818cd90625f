"""The 3-D schematic (``markers``): the builder alone, and what a real simulator node publishes.

The node runs in a child process on this test's ROS domain (conftest.py); a `Monitor`
subscribes to ``markers``, ``profile`` and ``joint_states``.
"""
import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from conftest import record_sim_run
from drill_twin.interface import messages as msgs, topics as T
from drill_twin.model.params import load_params
from drill_twin.model.simulator import Simulator


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def by_ns(array):
    return {m.ns: m for m in array.markers}


def test_the_builder_colours_segments_and_turns_the_arrows():
    p = load_params()
    x = np.linspace(0.0, p.L1 + p.L2, 385)
    markers = msgs.StringMarkers(x, p)
    assert markers.segments == 384
    omega = np.linspace(-p.Omega0, 4.0 * p.Omega0, 385)
    msg = markers.message(1.5, omega, math.pi / 2, -7.0)
    m = by_ns(msg)
    assert set(m) == {'string', 'bit', 'top_drive', 'bit_body', 'top_drive_body'}
    string = m['string']
    assert string.type == Marker.LINE_LIST and len(string.points) == 2 * 384
    assert len(string.colors) == len(string.points)
    assert [p_.z for p_ in string.points[::2]] == pytest.approx(-x[:-1])
    assert [p_.z for p_ in string.points[1::2]] == pytest.approx(-x[1:])
    # blue at 0 and backward, red at 3 Omega0 and beyond, one colour per segment
    first, last = string.colors[0], string.colors[-1]
    assert (first.r, first.g, first.b) == (0.0, 0.0, 1.0)
    assert (last.r, last.g, last.b) == (1.0, 0.0, 0.0)
    assert all(a == b for a, b in zip(string.colors[::2], string.colors[1::2]))
    cells = 0.5 * (omega[1:] + omega[:-1])
    r = np.array([c.r for c in string.colors[::2]])
    np.testing.assert_allclose(r, np.clip(cells / (3 * p.Omega0), 0, 1), atol=0.5 / 255)
    q = m['bit'].pose.orientation
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0.0, 0.0, math.sin(math.pi / 4),
                                                  math.cos(math.pi / 4)))
    q = m['top_drive'].pose.orientation
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0.0, 0.0, math.sin(-3.5), math.cos(-3.5)))
    assert m['bit'].pose.position.z == pytest.approx(-(p.L1 + p.L2))
    assert all(mk.header.frame_id == T.MARKER_FRAME for mk in msg.markers)
    with pytest.raises(ValueError, match='non-finite'):
        markers.message(0.0, np.full(385, math.nan), 0.0, 0.0)
    with pytest.raises(ValueError, match='385 grid points'):
        markers.message(0.0, omega[:-1], 0.0, 0.0)


def test_the_elements_scheme_has_its_own_cells():
    p = load_params().replace(torsion_scheme='elements')
    t, x, omega, tau = msgs.sampled_profile(Simulator(p))
    assert msgs.StringMarkers(x, p).segments == x.size - 1 == p.N1


def test_the_node_publishes_the_schematic(ros_context, child_process):
    p = load_params()
    duration = 1.0
    got = record_sim_run(ros_context, child_process, duration,
                         topics={T.MARKERS: MarkerArray, T.PROFILE: JointState})
    states = {stamp_ns(m): m for m in got[T.JOINT_STATES]}
    profiles, arrays = got[T.PROFILE], got[T.MARKERS]
    assert len(arrays) == len(profiles) == 20   # 20 Hz (the default profile_rate) over 1 s
    grid_dt = (p.L1 + p.L2) / 384 / p.derived.wave_speed
    for array, profile in zip(arrays, profiles):
        m = by_ns(array)
        assert {mk.header.frame_id for mk in array.markers} == {T.MARKER_FRAME}
        t = stamp_ns(array.markers[0])
        assert {stamp_ns(mk) for mk in array.markers} == {t}
        state = states[t]   # stamped with the tick's state: the same stamp as joint_states
        # the profile of the same tick: the grid state, at most one wave step later
        assert 0 <= stamp_ns(profile) - t < grid_dt * 1e9 + 1
        string = m['string']
        assert string.type == Marker.LINE_LIST
        assert len(string.points) == 2 * (len(profile.position) - 1)   # a segment per cell
        assert len(string.colors) == len(string.points)
        rgba = np.array([(c.r, c.g, c.b, c.a) for c in string.colors])
        assert np.all(np.isfinite(rgba)) and np.all((rgba >= 0) & (rgba <= 1))
        omega = np.asarray(profile.velocity)
        level = np.clip(0.5 * (omega[1:] + omega[:-1]) / (3 * p.Omega0), 0, 1)
        np.testing.assert_allclose(rgba[::2, 0], level, atol=0.5 / 255)
        z = np.array([pt.z for pt in string.points])
        assert z[0] == 0.0 and z[-1] == pytest.approx(-(p.L1 + p.L2))
        assert string.scale.x == pytest.approx(2 * p.r_po * T.MARKER_WIDTH_SCALE)
        phi, theta = state.position[1], state.position[0]   # joints top_drive, bit
        for ns, angle, depth in (('bit', phi, p.L1 + p.L2), ('top_drive', theta, 0.0)):
            arrow = m[ns]
            assert arrow.type == Marker.ARROW
            q = arrow.pose.orientation
            assert (q.x, q.y, q.z, q.w) == pytest.approx(
                (0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)), abs=1e-12)
            assert arrow.pose.position.z == pytest.approx(-depth)

"""A well config in the live twin unchanged: Well B's start-up through the sim, a bag, a report.

The simulator node steps the `well` scheme with the well's own PI drive (no drive loop: the PI
runs in the kernel), the recorder writes the usual topics and ``profile/stuck``, and the report
reads the bag. The numbers checked are those the physics and the batch path fix: the bit at rest
(speed exactly 0, the set-valued side friction) while the surface torque stays below the
string's breakaway torque int f_s dx; the live samples equal the batch run's; the points the
drive's first wave has not reached yet are all stuck.
"""
from pathlib import Path

import numpy as np
import pytest

from drill_twin.apps.live import run_live
from drill_twin.apps.report import make_report
from drill_twin.bag import BagReader, deserialize
from drill_twin.errors import ConfigError
from drill_twin.interface import messages as msgs, topics as T
from drill_twin.model.params import load_params
from drill_twin.model.simulator import Simulator
from drill_twin.model.well import static_torque

ROOT = Path(__file__).resolve().parents[1]
WELL_B = ROOT / 'config' / 'well_b.yaml'
NS = T.NAMESPACE


def _read(bag):
    rows, stuck, markers, motor = [], [], [], {}
    with BagReader(bag) as reader:
        counts = {name: t.message_count for name, t in reader.topics.items()}
        for r in reader:
            if r.topic == f'{NS}/{T.JOINT_STATES}':
                msg = deserialize(r.data, r.type_name)
                v = msgs.joint_values(msg)
                rows.append((msgs.seconds_of(msg.header.stamp), v['omega'], v['theta_dot'],
                             v['surface_torque']))
            elif r.topic == f'{NS}/{T.DRIVE_MEASUREMENT}':
                when, m = msgs.drive_measurement_values(deserialize(r.data, r.type_name))
                motor[round(when * 100)] = m['motor_torque']
            elif r.topic == f'{NS}/{T.PROFILE_STUCK}':
                stuck.append(msgs.stuck_values(deserialize(r.data, r.type_name)))
            elif r.topic == f'{NS}/{T.MARKERS}' and len(markers) < 40:
                markers.append(deserialize(r.data, r.type_name))
    rows = np.array([(*row, motor[round(row[0] * 100)]) for row in rows])
    return counts, rows, stuck, markers


def test_well_b_runs_live_into_a_bag_and_a_report(ros_domain, tmp_path):
    duration = 6.5   # [s] past the bit's first motion (5.98 s, docs/well.md)
    summary = run_live(duration=duration, config=WELL_B, real_time_factor=0.0,
                       record=tmp_path / 'bag', log_dir=tmp_path / 'logs',
                       domain_id=int(ros_domain))
    assert summary.exit_codes == {'sim': 0, 'controller': 0, 'recorder': 0}, summary.format()
    assert summary.samples == int(duration * 100) and not summary.missing(), summary.format()
    counts, rows, stuck, markers = _read(tmp_path / 'bag')
    for topic in (T.JOINT_STATES, T.DRIVE_MEASUREMENT, T.WRENCH, T.PROFILE, T.MARKERS,
                  T.PROFILE_STUCK):
        assert counts[f'{NS}/{topic}'] > 0, topic
    t, omega, theta_dot, surface, motor = rows.T
    # the node steps the batch model unchanged: the samples of one `Simulator.run`
    p = load_params(WELL_B)
    batch = Simulator(p).run(duration, 0.01)
    np.testing.assert_allclose(t, batch.t, rtol=0, atol=1e-9)   # stamps: whole ns
    for name, got in (('omega', omega), ('theta_dot', theta_dot),
                      ('surface_torque', surface), ('motor_torque', motor)):
        np.testing.assert_array_equal(got, batch[name], err_msg=name)
    # the well's PI drives the top (no drive loop, no external command): the top turns up
    # towards 40 rpm while the bit, held by the set-valued friction, stays exactly at rest and
    # the surface torque stays below the breakaway torque of the whole string
    rest = t < 5.0
    breakaway = static_torque(p.well)
    assert breakaway == pytest.approx(19531, abs=1.0)
    assert np.all(omega[rest] == 0.0)
    assert 0.0 < surface[rest].max() < breakaway
    assert np.all(motor[rest] >= 0.0) and 1.0 < theta_dot[rest][-1] < 1.2 * 4.18879
    first = t[np.argmax(np.abs(omega) > 1e-3)]
    assert first == pytest.approx(5.98, abs=0.015)   # the well_study table at 1116 cells
    # profile/stuck: at 0.05 s the drive's wave has reached c t = 140 m, above the 500 m of
    # vertical hole: every point with side friction is still held; before 5 s the bit is
    grid = Simulator(p).scheme.grid
    t0, x0, held0 = stuck[0]
    assert t0 < 0.06 and x0.size == grid.n + 1
    np.testing.assert_array_equal(held0, grid.F_s > 0.0)
    assert all(held[-1] for ts, _, held in stuck if ts < 5.0)
    # the markers draw the held cells white
    white = [c for m in markers for mk in m.markers if mk.ns == 'string' for c in mk.colors
             if c.r == c.g == c.b == 1.0]
    assert white
    report = make_report(tmp_path / 'bag', tmp_path / 'report')
    assert report.metrics.window[1] == pytest.approx(duration, abs=1e-6)
    assert report.paths['space_time'].stat().st_size > 10_000


def test_a_drive_law_beside_the_wells_own_drive_is_refused(tmp_path):
    with pytest.raises(ConfigError, match='drive'):
        run_live(duration=1.0, config=WELL_B, drive=ROOT / 'config' / 'drive_soft_torque.yaml')

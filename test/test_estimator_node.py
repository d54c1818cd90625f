"""The estimator node beside the simulator node: the bit from ``top_drive/measurement`` alone, live.

Real nodes in child processes on this test's domain. The simulator runs the paper's string in
real time (the ideal top drive, measurement at 100 Hz); the estimator node must take every
sample (one estimate per measurement published), give what the pure core gives on the same
samples (to round-off: the node adds nothing), and match the truth (the simulator's bit speed,
``joint_states`` bit velocity, stamped home of ``bit/angular_speed``) within the benchmark's
figures for this case (docs/estimator.md: 100 Hz, α = 1, RMS 13.5 % of Ω0 for the nowcast, 13.1 %
for the hindcast over 10 .. 60 s). A second test checks the measurement's rate and sensors.
"""
import math
import signal

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Int8
from std_srvs.srv import SetBool

from drill_twin.apps.live import Monitor, node_command
from drill_twin.estimation.estimator import EstimatorConfig
from drill_twin.estimation.online import OnlineEstimator
from drill_twin.estimation.score import score
from drill_twin.interface import messages as msgs, qos as Q, topics as T
from drill_twin.interface.sim_params import measurement_sensors
from drill_twin.model.params import load_params
from drill_twin.model.simulator import Simulator
from drill_twin.nodes._measurement import SurfaceSensors
from conftest import SIM_STATS_PERIOD, sim_ready, sim_values, status_values

SIM, EST = 'drill_twin.nodes.sim', 'drill_twin.nodes.estimator'
START_TIMEOUT = 40.0   # [s] node processes importing rclpy + numba on a loaded 2-core machine
DURATION = 5.0         # [s] simulated, in real time
#: [% of Omega0] bound on the bit-speed RMS error of nowcast and hindcast: the benchmark's
#: 13.5 / 13.1 % at 100 Hz on this string, with room for a short run scored from 2 T + 0.5 s
RMS_BOUND = 20.0


def _values(msg):
    """(t, position, velocity, effort) of a two-joint estimate message."""
    return (msgs.seconds_of(msg.header.stamp), list(msg.position), list(msg.velocity),
            list(msg.effort))


def _truth(msg):
    """(t, bit speed) of a joint_states message."""
    return msgs.seconds_of(msg.header.stamp), msgs.joint_values(msg)['omega']


def _measurement(msg):
    index = {n: i for i, n in enumerate(msg.name)}
    i, j = index['top_drive'], index['torque_sub']
    return (msgs.seconds_of(msg.header.stamp), msg.position[i], msg.velocity[i], msg.effort[i],
            msg.effort[j])


def _diag(msg):
    for status in msg.status:
        if status.name.endswith('estimator: estimating'):
            return {kv.key: kv.value for kv in status.values}
    return None


def _resume(mon):
    reply = mon.call(SetBool, '/sim/pause', SetBool.Request(data=False))
    assert reply is not None and reply.success


def test_estimator_node_follows_the_bit_live(child_process, ros_context):
    sim = child_process(node_command(SIM, params={
        'start_paused': True, 'duration': DURATION, 'real_time_factor': 1.0,
        'profile_rate': 0.0, 'stats_period': SIM_STATS_PERIOD}))
    est = child_process(node_command(EST, params={'estimate_stats_period': 0.2}))
    mon = Monitor({T.JOINT_STATES: (JointState, Q.MONITOR_QOS, _truth),
                   T.DRIVE_MEASUREMENT: (JointState, Q.MONITOR_QOS, _measurement),
                   T.ESTIMATE_BIT: (JointState, Q.MONITOR_QOS, _values),
                   T.ESTIMATE_STD: (JointState, Q.MONITOR_QOS, _values),
                   T.ESTIMATE_REGIME: (Int8, Q.MONITOR_QOS, lambda m: m.data),
                   T.ESTIMATE_PROFILE: (JointState, Q.MONITOR_QOS, msgs.profile_values),
                   T.DIAGNOSTICS: (DiagnosticArray, Q.MONITOR_QOS, None)}, context=ros_context)
    diag = mon.records[T.DIAGNOSTICS]

    def ready():
        # each writer has matched its readers, as its own node sees it: the sim's measurement
        # the monitor and the estimator, its joint_states the monitor, the estimator's outputs
        # the monitor (graph counts did not prove the writers had matched: samples are lost)
        return (sim_ready(diag, {T.DRIVE_MEASUREMENT: 2, T.JOINT_STATES: 1})
                and msgs.readers_matched(status_values(diag, 'estimator: estimating'),
                                         (T.ESTIMATE_BIT, T.ESTIMATE_STD, T.ESTIMATE_REGIME)))
    try:
        assert mon.spin_until(ready, START_TIMEOUT), (est.proc.poll(), sim_values(diag),
                                                      status_values(diag, 'estimator: '
                                                                    'estimating'))
        _resume(mon)
        meas, bit = mon.records[T.DRIVE_MEASUREMENT], mon.records[T.ESTIMATE_BIT]
        assert mon.spin_until(lambda: meas and meas[-1][1][0] >= DURATION - 1e-6,
                              DURATION + 20.0)
        # every sample published has its estimate (the node keeps up, nothing is lost)
        mon.spin_until(lambda: len(bit) >= len(meas), 20.0)
        # and the estimator's /diagnostics counted them all (a fixed 0.5 s assumed its 0.2 s
        # timer ran on time on a busy host)
        mon.spin_until(lambda: int(status_values(diag, 'estimator: estimating').get(
            'received', 0)) >= len(meas), 10.0)
        code, out = est.stop(signal.SIGINT)
        sim.stop(signal.SIGINT)
    finally:
        mon.close()
    assert code == 0, out
    n = len(meas)
    assert n == round(DURATION * 100.0)   # 100 Hz of simulated time, t = 0.01 .. 5
    assert len(bit) == n
    # std and regime: the monitor's reader may fall more than the writers' KEEP_LAST 10 behind
    # in a burst (seen once: 494 of 500 regimes); every estimate/bit arrived (above)
    assert n - 10 <= len(mon.records[T.ESTIMATE_STD]) <= n
    assert n - 10 <= len(mon.records[T.ESTIMATE_REGIME]) <= n
    diags = [d for d in (_diag(m) for _, m in diag) if d]
    assert diags and int(diags[-1]['received']) == n and int(diags[-1]['restarts']) == 0
    lag = float(diags[-1]['lag'])

    # the node gives the pure core's numbers on the samples it was sent
    m = np.array([r for _, r in meas])
    t = m[:, 0]
    p = load_params()
    core = OnlineEstimator(p, EstimatorConfig())
    expected = [core.update(*row[:3], row[4]) for row in m]
    got = np.array([[r[2][0], r[2][1], r[3][0], r[3][1]] for _, r in bit])
    want = np.array([[e['now_omega'], e['hind_omega'], e['now_T'], e['hind_T']]
                     for e in expected])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9, equal_nan=True)
    assert np.array_equal([r[0] for _, r in bit], t)
    valid = np.isfinite(got[:, 0])
    assert valid.sum() > 0.6 * n and np.all(valid[np.flatnonzero(valid)[0]:])
    # the hindcast describes t - lag to within one wave step
    t_hind = np.array([e['t_hind'] for e in expected])
    dt = core.stream.grid.dt
    assert np.all(np.abs(t - lag - t_hind)[valid] <= dt + 1e-9)

    # against the truth, the simulator's own bit
    js = np.array([v for _, v in mon.records[T.JOINT_STATES]])
    truth_t, truth_w = js[:, 0], js[:, 1]
    settle = 2.0 * lag + 0.5
    kw = dict(omega_nominal=p.Omega0, omega_stick=p.omega_stick, settle=settle,
              window=p.severity_window)
    now = score(t, t, got[:, 0], truth_t, truth_w, **kw)
    hind = score(t, t_hind, got[:, 1], truth_t, truth_w, **kw)
    surface = score(t, t, m[:, 2], truth_t, truth_w, **kw)
    print(f'nowcast {now.rms_pct:.2f} %, hindcast {hind.rms_pct:.2f} %, surface speed '
          f'{surface.rms_pct:.2f} % of Omega0 RMS over {now.samples} samples')
    assert now.samples > 300 and hind.samples > 300
    assert now.rms_pct < RMS_BOUND and hind.rms_pct < RMS_BOUND, (now, hind)
    assert surface.rms_pct > 3.0 * max(now.rms_pct, hind.rms_pct)   # far better than a driller
    # the profile is the string at the hindcast's time, top to bit
    profiles = [v for _, v in mon.records[T.ESTIMATE_PROFILE]]
    assert profiles
    t_p, x, omega, tau = profiles[-1]
    assert x[0] == 0.0 and x[-1] == pytest.approx(p.L1 + p.L2) and np.all(np.diff(x) > 0)
    assert np.all(np.isfinite(omega)) and np.all(np.isfinite(tau))
    assert t[-1] - lag - 0.06 <= t_p <= t[-1] - lag + dt   # 20 Hz, T behind the newest sample


def test_measurement_at_its_rate_through_the_sensors_with_the_ideal_drive(
        ros_context, child_process):
    """measurement_rate 50 Hz at publish_rate 100 Hz: every other tick, read through the seeded
    sensor model (noise, quantum, a 2-period delay) exactly as in-process."""
    from conftest import record_sim_run
    cfg = {'measurement_rate': 50.0, 'measurement_torque_noise': 100.0,
           'measurement_torque_quantum': 0.0, 'measurement_speed_noise': 0.0,
           'measurement_speed_quantum': 0.01, 'measurement_delay': 0.04, 'measurement_seed': 3}
    got = record_sim_run(ros_context, child_process, 1.0, params={
        **cfg, 'real_time_factor': 0.0, 'profile_rate': 0.0},
        topics={T.DRIVE_MEASUREMENT: JointState})[T.DRIVE_MEASUREMENT]
    stamps = np.array([msgs.seconds_of(m.header.stamp) for m in got])
    np.testing.assert_allclose(stamps, 0.01 + 0.02 * np.arange(50), atol=1e-9)
    sim = Simulator(load_params(), 'paper')
    sensors = SurfaceSensors(measurement_sensors(cfg, 0.02))
    want = []
    for k in range(100):
        state = sim.step(0.01)
        if k % 2 == 0:
            want.append(sensors.message(state))
    assert got == want
    # the readings are the truth two periods late, with the noise asked for
    true = np.array([m.effort[1] for m in want])
    plain = SurfaceSensors()
    sim = Simulator(load_params(), 'paper')
    clean = [plain.message(sim.step(0.01)).effort[1] for _ in range(100)][::2]
    noise = true[2:] - np.array(clean[:-2])
    assert 60.0 < np.std(noise) < 140.0   # 100 N m asked; 48 draws
    assert all(v == pytest.approx(0.01 * round(v / 0.01), abs=1e-12) for m in got
               for v in m.velocity)


def test_a_bad_stream_marks_the_estimate_invalid_and_goes_on():
    """A NaN, a republication, a stamp going back: one note each but the republication (quiet),
    the estimate invalid (NaN) for 2 T after each, then valid again; nothing raises."""
    p = load_params()
    est = OnlineEstimator(p, EstimatorConfig(members=0))
    sim = Simulator(p, 'paper')
    rows = []
    for k in range(300):
        s = sim.step(0.01)
        rows.append((s.t, s.theta, s.theta_dot, s.surface_torque))
    out = [est.update(*r) for r in rows[:100]]
    assert est.update(*rows[99]) is None and est.repeats == 1   # the same sample again: quiet
    bad = list(rows[100])
    bad[3] = math.nan
    out.append(est.update(*bad))
    assert out[-1]['note'] and not out[-1]['valid']
    out += [est.update(*r) for r in rows[101:200]]
    back = est.update(*rows[150])                              # a stamp going back (a reset)
    assert back['note'] and not back['valid']
    out += [est.update(*r) for r in rows[151:251]]   # and on from there
    valid = np.array([o['valid'] for o in out])
    lag = 2 * est.lag
    assert valid[:int(lag / 0.01) - 1].sum() == 0 and valid[90:100].all()
    assert not valid[100:100 + int(lag / 0.01) - 1].any() and valid[180:199].all()
    assert not valid[200:200 + int(lag / 0.01) - 1].any() and valid[-20:].all()
    assert all(math.isnan(o['now_omega']) for o, v in zip(out, valid) if not v)
    assert len(est.stream.notes) == 2


def test_live_estimate_runs_the_estimator_beside_the_sim_and_scores_it(ros_domain, tmp_path):
    """`drill-twin live --estimate --record`: the estimator's topics in the bag, one estimate per
    measurement, its error against the truth in the summary (the bound of the first test)."""
    from drill_twin.apps.live import run_live
    from drill_twin.bag import bag_info
    duration = 4.0
    summary = run_live(duration=duration, real_time_factor=2.0, estimate=True,
                       record=tmp_path / 'bag', log_dir=tmp_path / 'logs',
                       domain_id=int(ros_domain))
    assert set(summary.exit_codes.values()) == {0}, summary.format()
    e = summary.estimate
    assert e['measurements'] == e['estimates'] == round(duration * 100.0), summary.format()
    assert e['nowcast'] < RMS_BOUND and e['hindcast'] < RMS_BOUND, summary.format()
    assert e['surface_speed'] > 3.0 * max(e['nowcast'], e['hindcast'])
    assert 'estimator: bit-speed RMS error' in summary.format()
    counts = {t.name: t.message_count for t in bag_info(tmp_path / 'bag').topics}
    for topic in (T.ESTIMATE_BIT, T.ESTIMATE_STD, T.ESTIMATE_REGIME):
        assert counts[f'{T.NAMESPACE}/{topic}'] == e['estimates'], (topic, counts)
    assert counts[f'{T.NAMESPACE}/{T.ESTIMATE_PROFILE}'] > 0

"""`drill-twin report` (drill_twin.apps.report): a bag, live or batch, to figures and metrics."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from drill_twin.analysis.metrics import summarize
from drill_twin.pipeline.batch import json_ready, metrics_of, run_batch
from drill_twin.errors import BagError
from drill_twin.apps.report import RUN_FILE, load_run, make_report

REFERENCE = Path(__file__).resolve().parents[1] / 'bags' / 'paper_M2_alpha1.00'
FIGURES = ('omega', 'omega_zoom', 'spectrum', 'spectrum_low', 'forces')


@pytest.fixture(scope='module')
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp('report')
    calls = []
    rep = make_report(REFERENCE, out, progress=lambda done, total: calls.append((done, total)))
    return rep, out, calls


def _direct(run):
    """The metrics computed directly from the bag's signals, without drill_twin.apps.report."""
    p = run.params
    return summarize(run.t, run.signals, omega_nominal=p.Omega0, W0=p.W0, a=p.a,
                     omega_stick=p.omega_stick, bounce_W=p.bounce_W, settle_time=p.settle_time,
                     severity_window=p.severity_window)


def test_reference_bag_is_small_and_names_its_run():
    size = sum(f.stat().st_size for f in REFERENCE.iterdir())
    assert size < 5e6
    run = load_run(REFERENCE)
    assert run.params_source == 'bag' and (run.params.model, run.params.alpha) == ('M2', 1.0)
    assert run.title.startswith('M2 (alpha = 1.00')
    assert run.t.size == 10000 and run.sample_period == pytest.approx(0.01, rel=1e-9)
    assert run.t[-1] == pytest.approx(100.0, abs=1e-6)
    assert run.sources['omega'].startswith('/drill/joint_states bit velocity')
    assert run.sources['d'] == '/drill/bit/depth_of_cut (log time)'


def test_report_writes_figures_and_tables(report):
    rep, out, calls = report
    for key in FIGURES:
        path = out / f'{key}.png'
        assert rep.paths[key] == path
        assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and path.stat().st_size > 10_000
    assert (out / 'metrics.md').is_file() and (out / 'metrics.json').is_file()
    assert calls[-1] == (7, 7) and [c[0] for c in calls] == list(range(1, 8))
    assert 'M2 (alpha = 1.00' in rep.format()
    json.dumps(rep.as_dict())


def test_metrics_table_equals_summarize_on_the_same_signals(report):
    rep, out, _ = report
    direct = json_ready(_direct(load_run(REFERENCE)).as_dict())
    written = json.loads((out / 'metrics.json').read_text())
    assert written['metrics'] == direct           # exactly: the same arrays, the same function
    assert json_ready(rep.metrics.as_dict()) == direct
    rows = {}
    for line in (out / 'metrics.md').read_text().splitlines():
        cells = [c.strip() for c in line.strip('|').split('|')]
        if len(cells) == 3 and cells[0] in direct:
            rows[cells[0]] = cells[1]
    assert set(rows) == set(direct)
    for key, value in direct.items():
        if isinstance(value, list):
            assert rows[key] == ' .. '.join(f'{v:.6g}' for v in value)
        else:
            assert rows[key] == ('undefined' if value is None else f'{value:.6g}')


def test_bag_metrics_close_to_a_batch_run_at_100_hz():
    """The bag holds 100 Hz point samples of a chaotic run. A fresh batch run of the same
    scenario sampled at 100 Hz agrees in its statistics, not point by point (NOTES.md: any
    change of step or platform parts the trajectories within seconds). Tolerances: the
    dominant frequency within two bins (2 x 0.02 Hz), mean speed 1 %, stick fraction 0.02,
    severity 15 % (an extreme-value statistic that scatters +-4 % between equally valid runs,
    README convergence table)."""
    run = load_run(REFERENCE)
    bag = _direct(run)
    batch = metrics_of(run_batch(run.params, 100.0, sample_period=0.01).trajectory)
    assert abs(bag.dominant_frequency_hz - batch.dominant_frequency_hz) <= 2 * 0.02
    assert bag.omega_mean == pytest.approx(batch.omega_mean, rel=0.01)
    assert abs(bag.stick_fraction - batch.stick_fraction) <= 0.02
    assert bag.severity == pytest.approx(batch.severity, rel=0.15)


def _write_bag(path, t, d_times=None, topics=('joint_states', 'bit/depth_of_cut'), params=None):
    """A small bag of JointState and depth-of-cut messages at times `t` [s] (and `params`, a
    YAML text, on the params topic)."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String

    from drill_twin.bag import MessageWriter
    from drill_twin.interface.messages import stamp_of
    from drill_twin.interface.qos import PARAMS_QOS
    from drill_twin.model.signals import JOINT_NAMES

    d_times = t if d_times is None else d_times
    with MessageWriter(path) as bag:
        if params is not None:
            bag.add_topic('/drill/params', String, PARAMS_QOS)
            bag.write_message('/drill/params', String(data=params), 0)
        bag.add_topic('/drill/joint_states', JointState)
        bag.add_topic('/drill/bit/depth_of_cut', Float64)
        for i, (ti, td) in enumerate(zip(t, d_times)):
            w = 10.0 + np.sin(2 * math.pi * 1.5 * ti)
            if 'joint_states' in topics:
                msg = JointState(name=list(JOINT_NAMES))
                msg.header.stamp = stamp_of(ti)
                msg.position, msg.velocity = [14.0 * ti, w * ti, 1e-3 * ti], [14.0, w, 1e-3]
                msg.effort = [5e3, 1e4 + i, 1.7e5]
                bag.write_message('/drill/joint_states', msg, int(round(ti * 1e9)))
            if 'bit/depth_of_cut' in topics:
                bag.write_message('/drill/bit/depth_of_cut', Float64(data=1e-3 + 1e-6 * i),
                                  int(round(td * 1e9)))
    return path


def test_float64_topics_align_by_log_time_and_params_are_assumed(tmp_path):
    t = np.arange(1, 201) * 0.01
    jitter = t + 0.003 * np.cos(np.arange(t.size))   # receive times up to 0.3 steps late/early
    run = load_run(_write_bag(tmp_path / 'b', t, jitter))
    np.testing.assert_array_equal(run['d'], 1e-3 + 1e-6 * np.arange(t.size))
    np.testing.assert_array_equal(run['T'], 1e4 + np.arange(t.size))
    assert run.params_source.startswith('assumed') and 'assumed' in run.title
    assert not (tmp_path / 'b' / RUN_FILE).exists()


def test_params_come_from_the_bags_params_topic_first(tmp_path):
    """A bag with a params topic (every batch bag, and live recordings) names its parameters
    there, before its drill_twin_run.yaml; the caller's Params still win."""
    from drill_twin.pipeline.recording import write_trajectory_bag
    from drill_twin.model.params import load_params
    from drill_twin.apps.report import write_run_info

    params = load_params(None, {'model': 'M1', 'W0': 150e3})
    traj = run_batch(params, 0.2, sample_period=0.01).trajectory
    bag = write_trajectory_bag(traj, tmp_path / 'batch')
    write_run_info(bag, load_params(), run='stale')   # disagrees with the topic: not used
    run = load_run(bag)
    assert (run.params, run.params_source) == (params, 'bag')
    assert run.sources['params'] == '/drill/params' and 'M1' in run.title
    assert run.info['run'] == 'stale'   # the file's other provenance is still read
    assert load_run(bag, params=load_params()).params_source == 'caller'
    (bag / RUN_FILE).unlink()
    assert load_run(bag).params == params


@pytest.mark.parametrize('text, error, message', [
    ('alpha', 'config', r'/drill/params: alpha=2.0 is invalid'),
    ('[1, 2]', 'bag', '/drill/params: not a mapping'),
    ('a: [', 'bag', '/drill/params: not readable YAML'),
])
def test_bad_params_topic_is_a_one_line_error(tmp_path, text, error, message):
    from drill_twin.errors import ConfigError
    from drill_twin.model.params import load_params

    if text == 'alpha':
        text = yaml.safe_dump(dict(load_params().as_dict(), alpha=2.0))
    path = _write_bag(tmp_path / 'b', np.arange(1, 101) * 0.01, params=text)
    with pytest.raises(ConfigError if error == 'config' else BagError, match=message) as info:
        load_run(path)
    assert '\n' not in str(info.value)


@pytest.mark.parametrize('case, message', [
    ('missing', 'does not exist'),
    ('not a bag', 'is not a bag'),
    ('no drill topics', 'holds no drill_twin bit topics'),
    ('no depth of cut', 'lacks d'),
    ('gap', 'not uniformly sampled'),
])
def test_bad_bags_give_one_line_bag_errors(tmp_path, case, message):
    t = np.arange(1, 101) * 0.01
    if case == 'missing':
        path = tmp_path / 'nothing'
    elif case == 'not a bag':
        path = tmp_path / 'empty'
        path.mkdir()
    elif case == 'no drill topics':
        from std_msgs.msg import String

        from drill_twin.bag import MessageWriter
        path = tmp_path / 'chatter'
        with MessageWriter(path) as bag:
            bag.add_topic('/chatter', String)
            bag.write_message('/chatter', String(data='hi'), 1)
    elif case == 'no depth of cut':
        path = _write_bag(tmp_path / 'b', t, topics=('joint_states',))
    else:
        path = _write_bag(tmp_path / 'b', np.delete(t, 50))
    with pytest.raises(BagError) as info:
        load_run(path)
    assert message in str(info.value) and '\n' not in str(info.value)


def test_a_recorder_that_joined_mid_run_still_aligns(tmp_path):
    """A live recorder logs un-stamped messages at its /clock time: mostly the tick's own time,
    sometimes one tick early (a /clock not yet received). With d missing for 3 ticks at the start
    and 2 at the end (subscriptions that came up later), the run keeps the common ticks and every
    d lands on its own tick (by order, not by the nearest time)."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64

    from drill_twin.bag import MessageWriter
    from drill_twin.interface.messages import stamp_of
    from drill_twin.model.signals import JOINT_NAMES

    t = np.arange(1, 101) * 0.01
    with MessageWriter(tmp_path / 'mid') as bag:
        bag.add_topic('/drill/joint_states', JointState)
        bag.add_topic('/drill/bit/depth_of_cut', Float64)
        for i, ti in enumerate(t):
            msg = JointState(name=list(JOINT_NAMES))
            msg.header.stamp = stamp_of(ti)
            msg.position, msg.velocity = [0.0, 0.0, 0.0], [14.0, 14.0, 1e-3]
            msg.effort = [0.0, 1e4 + i, 1.7e5]
            bag.write_message('/drill/joint_states', msg, int(round(ti * 1e9)))
            if 3 <= i < t.size - 2:
                stale = 0.01 if i % 7 == 0 else 0.0
                bag.write_message('/drill/bit/depth_of_cut', Float64(data=1e-3 + 1e-6 * i),
                                  int(round((ti - stale) * 1e9)))
    run = load_run(tmp_path / 'mid')
    np.testing.assert_allclose(run.t, t[3:-2])
    np.testing.assert_array_equal(run['d'], 1e-3 + 1e-6 * np.arange(3, t.size - 2))
    np.testing.assert_array_equal(run['T'], 1e4 + np.arange(3, t.size - 2))


def test_space_time_picture_from_the_profile_topic(tmp_path):
    """A bag with the string gets omega(x, t); one without (the reference) does not."""
    from drill_twin.model.params import load_params
    from drill_twin.model.simulator import Simulator
    from drill_twin.pipeline.recording import run_profiled, write_trajectory_bag
    from drill_twin.pipeline.runs import load_profiles
    p = load_params()
    traj, profiles = run_profiled(Simulator(p), 3.0, 1e-2, 20.0)
    bag = write_trajectory_bag(traj, tmp_path / 'string', profiles=profiles)
    got = load_profiles(bag)
    assert got.omega.shape == got.torque.shape == (61, 385) and got.stride == 1
    np.testing.assert_allclose(got.t, [t for t, *_ in profiles], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got.omega[-1], profiles[-1][2])
    np.testing.assert_array_equal(got.torque[-1], -profiles[-1][3])
    assert load_profiles(bag, max_profiles=10).stride == 7   # thinned evenly: 9 of 61
    assert load_profiles(bag, max_profiles=10).t.size == 9
    calls = []
    rep = make_report(bag, tmp_path / 'out', progress=lambda d, n: calls.append((d, n)))
    path = rep.paths['space_time']
    assert path == tmp_path / 'out' / 'space_time.png'
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and path.stat().st_size > 10_000
    assert calls[-1] == (8, 8) and [c[0] for c in calls] == list(range(1, 9))
    doc = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert doc['sources']['omega(x, t)'] == '/drill/profile'
    assert load_profiles(REFERENCE) is None


def test_no_space_time_picture_without_profiles(report):
    rep, out, _ = report
    assert 'space_time' not in rep.paths and not (out / 'space_time.png').exists()

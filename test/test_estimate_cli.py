"""drill-twin estimate on bags and rig CSVs: the stripped bag, units, errors, bad input."""
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from drill_twin.bag import BagReader, BagWriter
from drill_twin.estimation.rig import RPM, RigSensors, rig_data
from drill_twin.model.params import load_params

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'paper.yaml'


def drill_twin(*args, cwd=None):
    return subprocess.run([sys.executable, '-m', 'drill_twin.cli', *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def _read(path):
    lines = Path(path).read_text().splitlines()
    names = [c.split(' [')[0] for c in lines[0].split(',')]
    return dict(zip(names, np.loadtxt(path, delimiter=',', skiprows=1, ndmin=2).T))


@pytest.fixture(scope='module')
def first_mode(tmp_path_factory):
    """A config of the first-mode case (alpha = 0.05) and a 100 Hz batch bag of it."""
    root = tmp_path_factory.mktemp('estimate')
    raw = yaml.safe_load(CONFIG.read_text())
    raw['alpha'] = 0.05
    config = root / 'alpha005.yaml'
    config.write_text(yaml.safe_dump(raw))
    bag = root / 'full'
    out = drill_twin('simulate', str(config), '--duration', '8', '--sample-period', '0.01',
                     '--bag', str(bag), '--out', str(root / 'sim'))
    assert out.returncode == 0, out.stderr
    return config, bag


def _strip(bag, target, keep):
    with BagReader(bag) as reader, BagWriter(target) as writer:
        for name, info in reader.topics.items():
            if name.endswith(keep):
                writer.add_topic(name, info.type_name, definition=info.definition or None)
        for rec in reader.records([n for n in reader.topics if n.endswith(keep)]):
            writer.write(rec.topic, rec.data, rec.log_time_ns)
    return target


def test_a_stripped_bag_gives_the_same_estimate_as_the_full_one(first_mode, tmp_path):
    config, bag = first_mode
    stripped = _strip(bag, tmp_path / 'stripped', '/top_drive/measurement')
    with BagReader(stripped) as reader:
        assert list(reader.topics) == ['/drill/top_drive/measurement']
    full = drill_twin('estimate', str(bag), '--config', str(config), '--out',
                      str(tmp_path / 'a'), '--json')
    alone = drill_twin('estimate', str(stripped), '--config', str(config), '--out',
                       str(tmp_path / 'b'), '--json')
    assert full.returncode == 0 and alone.returncode == 0, full.stderr + alone.stderr
    a = (tmp_path / 'a' / 'estimate.csv').read_bytes()
    assert a == (tmp_path / 'b' / 'estimate.csv').read_bytes()
    assert (tmp_path / 'a' / 'estimate.png').read_bytes()[:4] == b'\x89PNG'
    import json
    report = json.loads(full.stdout)
    assert set(report['errors']) == {'nowcast', 'hindcast'}    # the full bag holds the truth
    assert report['errors']['hindcast']['rms_pct'] < 2.0       # 100 Hz, no noise, alpha 0.05
    assert json.loads(alone.stdout)['errors'] == {}
    est = _read(tmp_path / 'a' / 'estimate.csv')
    assert est['valid'][-1] == 1 and est['valid'][0] == 0       # no estimate before 2 T
    assert set(np.unique(est['regime'])) <= {-1, 0, 1, 2}


def test_a_bag_without_the_measurement_is_one_error_line(first_mode, tmp_path):
    _, bag = first_mode
    other = _strip(bag, tmp_path / 'speed_only', '/bit/angular_speed')
    out = drill_twin('estimate', str(other), '--out', str(tmp_path / 'o'))
    assert out.returncode == 2
    assert 'has no top_drive/measurement' in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and 'Traceback' not in out.stderr


def _rig_csv(path, units=('rad/s', 'N m'), bad=False):
    p = load_params(overrides={'alpha': 0.05})
    truth, s = rig_data(p, 6.0, RigSensors())
    w = s.theta_dot / (RPM if units[0] == 'rpm' else 1.0)
    q = s.surface_torque / (1e3 if units[1] == 'kN m' else 1.0)
    t = s.t.copy()
    omega = np.interp(s.t, truth.t, truth['omega'])
    if bad:
        w[200] = np.nan
        t[400] = t[399]
    rows = ['t [s],theta_dot [%s],surface_torque [%s],omega [rad/s]' % units]
    rows += [','.join(repr(float(x)) for x in r) for r in zip(t, w, q, omega)]
    path.write_text('\n'.join(rows) + '\n')
    return path


def test_a_rig_csv_in_rpm_and_kN_m_gives_the_si_estimate(tmp_path):
    si = _rig_csv(tmp_path / 'si.csv')
    rig = _rig_csv(tmp_path / 'rig.csv', ('rpm', 'kN m'))
    cfg = tmp_path / 'alpha005.yaml'
    raw = yaml.safe_load(CONFIG.read_text())
    raw['alpha'] = 0.05
    cfg.write_text(yaml.safe_dump(raw))
    for name in ('si', 'rig'):
        out = drill_twin('estimate', str(tmp_path / f'{name}.csv'), '--config', str(cfg),
                         '--delay', '0.02', '--out', str(tmp_path / name))
        assert out.returncode == 0, out.stderr
        assert 'nowcast' in out.stdout and 'RMS' in out.stdout    # the CSV's omega: the truth
    a, b = _read(tmp_path / 'si' / 'estimate.csv'), _read(tmp_path / 'rig' / 'estimate.csv')
    ok = a['valid'] == 1
    assert ok.sum() > 400 and np.array_equal(ok, b['valid'] == 1)
    # the hindcast is linear in the readings: the units' conversion only rounds
    np.testing.assert_allclose(b['hind_omega'][ok], a['hind_omega'][ok], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(b['hind_T'][ok], a['hind_T'][ok], rtol=1e-9, atol=1e-6)
    assert si.exists() and rig.exists()


def test_a_csv_with_a_nan_and_a_repeated_stamp_warns_and_marks_them(tmp_path):
    path = _rig_csv(tmp_path / 'bad.csv', bad=True)
    out = drill_twin('estimate', str(path), '--out', str(tmp_path / 'o'))
    assert out.returncode == 0, out.stderr
    warnings = out.stderr.strip().splitlines()
    assert len(warnings) == 2 and all(w.startswith('drill-twin estimate: warning:')
                                      for w in warnings)
    est = _read(tmp_path / 'o' / 'estimate.csv')
    assert est['valid'][200] == 0 and est['valid'][400:420].sum() == 0


@pytest.mark.parametrize('header, message', [
    ('t [s],theta_dot [deg/s],surface_torque [N m]', 'CSV column theta_dot'),
    ('t [s],theta_dot [rad/s]', 'CSV columns'),
    ('time,theta_dot [rad/s],surface_torque [N m]', 'CSV columns'),
])
def test_a_bad_csv_is_one_error_line(tmp_path, header, message):
    path = tmp_path / 'x.csv'
    path.write_text(header + '\n0.0,1.0,2.0\n0.01,1.0,2.0\n')
    out = drill_twin('estimate', str(path), '--out', str(tmp_path / 'o'))
    assert out.returncode == 2
    assert message in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and 'Traceback' not in out.stderr


def test_a_latency_beyond_the_travel_time_is_refused(tmp_path):
    path = _rig_csv(tmp_path / 'ok.csv')
    out = drill_twin('estimate', str(path), '--delay', '0.5', '--out', str(tmp_path / 'o'))
    assert out.returncode == 2
    assert 'delay=0.5 is invalid; allowed: a latency below the travel time' in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_bench_estimator_quick_json_ranks_the_estimates(tmp_path):
    import json
    out = drill_twin('bench-estimator', '--quick', '--duration', '20', '--out', str(tmp_path),
                     '--json')
    assert out.returncode == 0, out.stderr
    cases = json.loads(out.stdout)
    assert [c['model'] for c in cases] == ['true model'] * 3
    first_mode = cases[1]['scores']
    assert 'alpha = 0.05' in cases[1]['case']
    # the nowcast within a few % of Omega0, the surface speed off by most of the swing, and
    # never a stick seen at the surface (the imposed top-drive speed)
    assert first_mode['nowcast']['rms_pct'] < 3.0
    assert first_mode['surface speed']['rms_pct'] > 50.0
    assert first_mode['surface speed']['recall'] == 0.0
    assert first_mode['nowcast']['recall'] > 0.9
    assert Path(cases[1]['figure']).read_bytes()[:4] == b'\x89PNG'
    # Well B from rest: the replay nowcast follows the bit through its stuck stretches; the
    # marching hindcast exists only while the string slides (about 0.5 s of each 7 s cycle),
    # close to the truth there (measured 0.76 % and 3.1 % on 8.6 % of the samples)
    assert 'Well B' in cases[2]['case']
    well = cases[2]['scores']
    assert well['nowcast']['rms_pct'] < 3.0 and well['nowcast']['coverage'] == 1.0
    assert well['nowcast']['recall'] > 0.9
    assert 0.02 < well['hindcast']['coverage'] < 0.3
    assert well['hindcast']['rms_pct'] < 6.0
    assert well['surface speed']['rms_pct'] > 50.0


def test_the_truth_is_read_at_its_stamps_not_its_log_time(first_mode, tmp_path):
    """bit/angular_speed logged 20 ms late (a live recording's jitter) scores the same: the
    truth is joint_states' bit at its stamps; without joint_states it is the late Float64."""
    import json
    config, bag = first_mode
    late, late_only = tmp_path / 'late', tmp_path / 'late_only'
    for target, keep_joints in ((late, True), (late_only, False)):
        with BagReader(bag) as reader, BagWriter(target) as writer:
            names = [n for n in reader.topics if keep_joints or not n.endswith('joint_states')]
            for name in names:
                info = reader.topics[name]
                writer.add_topic(name, info.type_name, definition=info.definition or None)
            for rec in reader.records(names):
                shift = 20_000_000 if rec.topic.endswith('bit/angular_speed') else 0
                writer.write(rec.topic, rec.data, rec.log_time_ns + shift)
    errors = {}
    for name, source in (('full', bag), ('late', late), ('late_only', late_only)):
        r = drill_twin('estimate', str(source), '--config', str(config), '--out',
                       str(tmp_path / name), '--json')
        assert r.returncode == 0, r.stderr
        errors[name] = json.loads(r.stdout)['errors']['hindcast']['rms_pct']
    assert errors['late'] == errors['full']
    assert errors['late_only'] != errors['full']

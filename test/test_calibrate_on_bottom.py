"""drill-twin calibrate on bottom: the paper's string drilling, fitted to a log's statistics.

The synthetic logs are the twin's own (`bench.calibrate.make_on_bottom_log`: the paper's string
with one key changed, settled, then read through the rig sensor model with the ROP), so a fit of
that key must find the truth within the statistics' spread. 30 s logs and few runs keep each
test fast; the 20-log recovery table is docs/calibration.md's (``bench-calibrate --on-bottom``).
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drill_twin.apps.estimate import noise_level
from drill_twin.bench.calibrate import ON_BOTTOM_TRUTH, make_on_bottom_log, write_csv
from drill_twin.calibration import OnBottomLog, calibrate_on_bottom, fit_keys
from drill_twin.model.params import load_params

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / 'config' / 'paper.yaml'
FAST = ('--runs', '4', '--spread', '8')


def drill_twin(*args):
    return subprocess.run([sys.executable, '-m', 'drill_twin.cli', *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


@pytest.fixture(scope='module')
def drilling(tmp_path_factory):
    """A rig CSV of 30 s of drilling with W0 = 180.6 kN (the paper's 172 kN + 5 %), and its fit."""
    root = tmp_path_factory.mktemp('on_bottom')
    stream, _ = make_on_bottom_log(0, 'W0', 30.0)
    csv = write_csv(root / 'drilling.csv', stream)
    out = root / 'fit'
    r = drill_twin('calibrate', str(csv), '--config', str(PAPER), '--fit', 'W0', *FAST,
                   '--out', str(out), '--json')
    return root, csv, stream, out, r


def test_the_weight_on_bit_is_found_within_its_interval(drilling):
    """W0 moves the mean torque by 2.2 % and the ROP by 4.4 % per 1 %: within 1 % and covered."""
    _, _, _, out, r = drilling
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    key, truth = summary['keys']['W0'], ON_BOTTOM_TRUTH['W0']
    assert key['value'] == pytest.approx(truth, rel=0.01)
    assert key['low95'] <= truth <= key['high95']
    assert key['identifiable']
    assert key['high95'] - key['low95'] < 0.04 * truth      # an interval, not the bounds
    assert [s['statistics'] for s in summary['statistics']] == [
        ['mean surface torque', 'mean ROP']]
    for name in ('calibration.yaml', 'calibration.json', 'calibration.png'):
        assert (out / name).stat().st_size > 100, name


def test_the_fitted_yaml_runs_in_simulate_and_estimate(drilling, tmp_path):
    _, csv, stream, out, _ = drilling
    config = str(out / 'calibration.yaml')
    r = drill_twin('simulate', config, '--duration', '1', '--out', str(tmp_path / 'sim'))
    assert r.returncode == 0, r.stderr
    fitted = json.loads((out / 'calibration.json').read_text())['keys']['W0']['value']
    assert load_params(out / 'calibration.yaml').W0 == pytest.approx(fitted, rel=1e-12)
    est = drill_twin('estimate', str(csv), '--config', config, '--out', str(tmp_path / 'est'),
                     '--json')
    assert est.returncode == 0, est.stderr
    assert json.loads(est.stdout)['samples'] == stream.t.size


def test_two_logs_fit_one_value_with_a_narrower_interval(drilling, tmp_path):
    """Two independent 30 s logs: the statistics' error falls by about sqrt 2, the interval too."""
    root, csv, _, out, _ = drilling
    stream, _ = make_on_bottom_log(2, 'W0', 30.0)
    second = write_csv(root / 'drilling_2.csv', stream)
    r = drill_twin('calibrate', str(csv), str(second), '--config', str(PAPER), '--fit', 'W0',
                   *FAST, '--out', str(tmp_path / 'two'), '--json')
    assert r.returncode == 0, r.stderr
    two = json.loads(r.stdout)
    one = json.loads((out / 'calibration.json').read_text())['keys']['W0']
    key, truth = two['keys']['W0'], ON_BOTTOM_TRUTH['W0']
    assert key['value'] == pytest.approx(truth, rel=0.01)
    assert key['low95'] <= truth <= key['high95']
    assert len(two['statistics']) == 2
    assert key['high95'] - key['low95'] < 0.9 * (one['high95'] - one['low95'])


def test_eps1_needs_the_rop():
    """eps1 hardly moves the mean torque (T = a/2 (W0/zeta - W_f (1/zeta - mu gamma))): without
    the ROP its interval is several times wider than with it."""
    stream, _ = make_on_bottom_log(1, 'eps1', 30.0)
    paper, truth = load_params(PAPER), ON_BOTTOM_TRUTH['eps1']
    widths = []
    for rop in (stream.rop, None):
        log = OnBottomLog(stream.t, stream.theta_dot, stream.surface_torque,
                          noise_level(stream.surface_torque), rop,
                          0.0 if rop is None else noise_level(rop), 'seed 0')
        c = calibrate_on_bottom(paper, [log], fit_keys('eps1'), runs=4, spread=8, iterations=4)
        widths.append(c.high95[0] - c.low95[0])
        assert c.low95[0] <= truth <= c.high95[0]
    assert widths[1] > 4.0 * widths[0], widths


def _write(path, stream, **change):
    cols = {'t [s]': stream.t, 'theta_dot [rad/s]': stream.theta_dot,
            'surface_torque [N m]': stream.surface_torque, 'rop [m/s]': stream.rop}
    cols.update(change)
    cols = {k: v for k, v in cols.items() if v is not None}
    np.savetxt(path, np.column_stack(list(cols.values())), delimiter=',', fmt='%.9g',
               comments='', header=','.join(cols))
    return path


@pytest.mark.parametrize('case, message', [
    ('three keys from torque and ROP', 'at most 2 key(s)'),
    ('a varying speed', 'steady top-drive speed'),
    ('10 s long', 'at least 20 s'),
    ('a NaN in the rop', 'rop column without gaps or NaN'),
    ('rop in furlongs', 'm/h'),
    ('a well key', 'a config with a well'),
])
def test_bad_input_is_one_line_exit_2_and_nothing_written(drilling, tmp_path, case, message):
    _, _, stream, _, _ = drilling
    fit, change, cut = 'W0', {}, slice(None)
    if case.startswith('three'):
        fit = 'eps1,sigma1,W0'
    elif case == 'a varying speed':
        change['theta_dot [rad/s]'] = stream.theta_dot * (1.0 + 0.5 * np.sin(stream.t))
    elif case == '10 s long':
        cut = slice(0, 1000)
    elif case.startswith('a NaN'):
        rop = stream.rop.copy()
        rop[500] = np.nan
        change['rop [m/s]'] = rop
    elif case == 'rop in furlongs':
        change = {'rop [m/s]': None, 'rop [furlong/h]': stream.rop}
    else:
        fit = 'mu_s'
    log = _write(tmp_path / 'log.csv', stream, **change)
    if cut.stop:
        rows = log.read_text().splitlines()
        log.write_text('\n'.join(rows[:cut.stop + 1]) + '\n')
    out = tmp_path / 'out'
    r = drill_twin('calibrate', str(log), '--config', str(PAPER), '--fit', fit, *FAST,
                   '--out', str(out))
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert message.lower() in lines[0].lower(), lines[0]
    assert not out.exists()


def test_ctrl_c_writes_the_point_reached_and_exits_130(drilling, tmp_path):
    from conftest import interrupt_calibrate
    _, csv, _, _, _ = drilling
    out = tmp_path / 'out'
    # while the fit runs: 64 runs per point take longer than the first progress line's 5 s
    code, stderr = interrupt_calibrate(
        [str(csv), '--config', str(PAPER), '--fit', 'W0', '--runs', '64', '--out', str(out)],
        'fit')
    assert code == 130, stderr
    assert 'interrupted' in stderr and 'Traceback' not in stderr
    summary = json.loads((out / 'calibration.json').read_text())
    assert summary['converged'] is False and summary['reason'].startswith('interrupted')
    reached = summary['keys']['W0']['value']
    assert load_params(out / 'calibration.yaml').W0 == pytest.approx(reached, rel=1e-12)

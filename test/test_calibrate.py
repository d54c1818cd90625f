"""drill-twin calibrate: recovery on a synthetic Well B start-up, the command end to end, bad input.

The synthetic logs are the twin's own (`bench.calibrate.make_log`: Well B, the inertia drive and
its PI from rest, read through the rig sensor model), so a fit of the right keys must find the
truth to the sensor noise; short windows keep each test fast. The 20-log recovery table is
docs/calibration.md's (`drill-twin bench-calibrate`).
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drill_twin.apps.estimate import noise_level
from drill_twin.bench.calibrate import make_downhole_log, make_log, write_csv
from drill_twin.calibration import Log, calibrate, fit_keys
from drill_twin.model.params import load_params

ROOT = Path(__file__).resolve().parents[1]
WELL_B = ROOT / 'config' / 'well_b.yaml'


def drill_twin(*args, cwd=ROOT):
    return subprocess.run([sys.executable, '-m', 'drill_twin.cli', *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_a_synthetic_start_up_gives_back_mu_s_and_ratio_within_their_intervals():
    """Seed 0, mu_s 0.33 and ratio 0.6 (config 0.3, 0.65), 4 s: within 5 %, the 95 % covers."""
    truth = {'well.mu_s': 0.33, 'well.ratio': 0.6}
    stream, _ = make_log(0, 4.5, truth)
    log = Log(stream.t, stream.theta_dot, stream.surface_torque,
              noise_level(stream.surface_torque), 'seed 0')
    keys = fit_keys('mu_s,ratio')
    c = calibrate(load_params(WELL_B), [log], keys, window=4.0, generations=15, mcmc_steps=10)
    assert c.converged, c.reason
    for name, value, low, high, ok in zip(c.keys, c.values, c.low95, c.high95, c.identifiable):
        true = truth[name]
        assert value == pytest.approx(true, rel=0.05), name
        assert low <= true <= high, (name, low, high)
        assert ok, name
        # the interval is an interval, not the bounds: narrower than +-10 %
        assert high - low < 0.2 * true, (name, low, high)
    # mu_s and ratio are told apart: not one combination of them
    assert abs(c.correlation[0][1]) < 0.99
    # the runs the intervals are drawn from (region.png): the fit is one of them, inside the
    # region, and the runs inside the 95 % region lie inside the intervals (each spans them)
    assert c.evaluated.shape == (c.runs, 3)
    assert np.min(np.abs(c.evaluated[:, 0] - c.cost)) <= 1e-9 * c.cost < c.region_limit
    inside = c.evaluated[c.evaluated[:, 0] <= c.region_limit]
    assert len(inside) >= 10
    for j in range(2):
        assert c.low95[j] <= inside[:, 1 + j].min() <= c.values[j] <= inside[:, 1 + j].max() \
            <= c.high95[j]


@pytest.fixture(scope='module')
def fitted(tmp_path_factory):
    """A rig CSV of one start-up (seed 1, 4.5 s) and `drill-twin calibrate` of mu_s on it."""
    root = tmp_path_factory.mktemp('calibrate')
    stream, _ = make_log(1, 4.5, {'well.mu_s': 0.33})
    csv = write_csv(root / 'startup.csv', stream)
    out = root / 'fit'
    r = drill_twin('calibrate', str(csv), '--config', str(WELL_B), '--fit', 'mu_s',
                   '--window', '3', '--generations', '3', '--mcmc-steps', '4', '--out', str(out),
                   '--json')
    return root, csv, out, r


def test_the_command_writes_the_yaml_json_and_figure(fitted):
    _, csv, out, r = fitted
    assert r.returncode == 0, r.stderr
    for name in ('calibration.yaml', 'calibration.json', 'calibration.png', 'region.png'):
        assert (out / name).is_file(), name
    summary = json.loads(r.stdout)
    assert summary == json.loads((out / 'calibration.json').read_text())
    assert summary['files']['region'] == str(out / 'region.png')
    key = summary['keys']['well.mu_s']
    assert key['value'] == pytest.approx(0.33, rel=0.05)
    assert key['low95'] <= key['value'] <= key['high95']
    assert summary['converged'] is True and summary['runs'] > 0
    assert summary['logs'][0]['samples'] == 450
    # the yaml is the config with the fitted value: a parameter file
    p = load_params(out / 'calibration.yaml')
    assert p.well.mu_s == pytest.approx(key['value'], rel=1e-12)
    base = load_params(WELL_B)
    assert p.replace(**{'well.mu_s': base.well.mu_s}).as_dict() == base.as_dict()


def test_the_fitted_yaml_runs_in_simulate_and_estimate(fitted, tmp_path):
    _, csv, out, _ = fitted
    config = str(out / 'calibration.yaml')
    sim = drill_twin('simulate', config, '--duration', '1', '--out', str(tmp_path / 'sim'))
    assert sim.returncode == 0, sim.stderr
    est = drill_twin('estimate', str(csv), '--config', config, '--out', str(tmp_path / 'est'),
                     '--json')
    assert est.returncode == 0, est.stderr
    assert json.loads(est.stdout)['samples'] == 450


def test_the_fitted_yaml_runs_live_with_the_estimator(fitted, tmp_path, ros_domain):
    """`drill-twin live DIR/calibration.yaml --estimate`: the sim and the estimator take it."""
    from drill_twin.apps.live import run_live
    _, _, out, _ = fitted
    summary = run_live(duration=2.0, config=out / 'calibration.yaml', real_time_factor=2.0,
                       estimate=True, log_dir=tmp_path / 'logs', domain_id=int(ros_domain))
    assert set(summary.exit_codes.values()) == {0}, summary.format()
    assert summary.estimate['measurements'] == summary.estimate['estimates'] == 200


def test_two_start_ups_fit_one_parameter_set(fitted, tmp_path):
    root, csv, _, _ = fitted
    stream, _ = make_log(3, 4.5, {'well.mu_s': 0.33})
    second = write_csv(root / 'startup_3.csv', stream)
    out = tmp_path / 'out'
    r = drill_twin('calibrate', str(csv), str(second), '--config', str(WELL_B), '--fit', 'mu_s',
                   '--window', '3', '--generations', '3', '--mcmc-steps', '0', '--out', str(out),
                   '--json')
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    assert [g['name'] for g in summary['logs']] == [str(csv), str(second)]
    key = summary['keys']['well.mu_s']
    assert key['value'] == pytest.approx(0.33, rel=0.05)
    assert key['low95'] <= 0.33 <= key['high95']


def _csv(path, header, rows):
    np.savetxt(path, rows, delimiter=',', fmt='%.9g', comments='', header=header)
    return path


@pytest.fixture(scope='module')
def clean_rows():
    stream, _ = make_log(2, 4.5)
    return np.column_stack([stream.t, stream.theta_dot, stream.surface_torque])


HEADER = 't [s],theta_dot [rad/s],surface_torque [N m]'


@pytest.mark.parametrize('case, message', [
    ('no torque column', 'surface_torque'),
    ('torque in lbf ft', 'lbf ft'),
    ('0.5 s long', 'at least 1 s'),
    ('a NaN', 'NaN'),
    ('a gap', 'gap'),
    ('--fit friction', 'a parameter key'),
    ('--fit N1', 'structural'),
    ('--bounds ratio=0.5:1.5', 'ratio'),
    ('--downhole without an omega column', 'downhole bit speed'),
    ('--downhole with a NaN in omega', 'downhole omega'),
])
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, clean_rows, case, message):
    rows, header, fit, extra = clean_rows.copy(), HEADER, 'mu_s', []
    if case == 'no torque column':
        rows, header = rows[:, :2], 't [s],theta_dot [rad/s]'
    elif case == 'torque in lbf ft':
        header = 't [s],theta_dot [rad/s],surface_torque [lbf ft]'
    elif case == '0.5 s long':
        rows = rows[:50]
    elif case == 'a NaN':
        rows[200, 2] = math.nan
    elif case == 'a gap':
        rows = np.concatenate([rows[:200], rows[260:]])
    elif case.startswith('--fit'):
        fit = case.split()[1]
    elif case.startswith('--downhole'):
        extra = ['--downhole']
        if 'NaN' in case:
            rows = np.column_stack([rows, np.full(len(rows), 4.0)])
            rows[300, 3] = math.nan
            header += ',omega [rad/s]'
    else:
        fit, extra = 'ratio', case.split()
    log = _csv(tmp_path / 'log.csv', header, rows)
    out = tmp_path / 'out'
    r = drill_twin('calibrate', str(log), '--config', str(WELL_B), '--fit', fit, *extra,
                   '--generations', '1', '--mcmc-steps', '0', '--out', str(out))
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert message.lower() in lines[0].lower(), lines[0]
    assert 'Traceback' not in r.stderr
    assert not out.exists()


def test_a_fit_stopped_by_its_run_budget_exits_1_and_writes_its_best_point(fitted, tmp_path):
    _, csv, _, _ = fitted
    out = tmp_path / 'out'
    r = drill_twin('calibrate', str(csv), '--config', str(WELL_B), '--fit', 'mu_s,ratio',
                   '--window', '3', '--max-runs', '10', '--mcmc-steps', '0', '--out', str(out))
    assert r.returncode == 1, r.stderr
    assert 'did not converge' in r.stderr and '10 runs' in r.stderr
    summary = json.loads((out / 'calibration.json').read_text())
    assert summary['converged'] is False and 'stopped after 10 runs' in summary['reason']
    assert summary['runs'] >= 10      # the budget, then the intervals at the best point
    best = summary['keys']['well.mu_s']['value']
    assert load_params(out / 'calibration.yaml').well.mu_s == pytest.approx(best, rel=1e-12)
    assert 'NOT converged' in (out / 'calibration.yaml').read_text()


def test_ctrl_c_writes_the_best_point_so_far_and_exits_130(fitted, tmp_path):
    from conftest import interrupt_calibrate
    _, csv, _, _ = fitted
    out = tmp_path / 'out'
    code, stderr = interrupt_calibrate(  # while the search runs
        [str(csv), '--config', str(WELL_B), '--fit', 'mu_s,ratio', '--window', '3',
         '--generations', '200', '--out', str(out)], 'search', pause=0.5)
    assert code == 130, stderr
    assert 'interrupted' in stderr and 'Traceback' not in stderr
    summary = json.loads((out / 'calibration.json').read_text())
    assert summary['converged'] is False and summary['reason'].startswith('interrupted')
    best = summary['keys']['well.mu_s']['value']
    assert load_params(out / 'calibration.yaml').well.mu_s == pytest.approx(best, rel=1e-12)


def test_a_downhole_bit_speed_is_fitted_too_and_narrows_c_v(tmp_path):
    """Seed 0, c_v = 0.12, a memory tool's bit speed (noise 1 % of Omega0) in the CSV.

    --downhole reads it (its noise estimated within 15 %) and fits it too: c_v's interval is
    less than half as wide as from the surface alone on the same log and search (the bit's
    speed shows the damping the surface torque mixes with friction).
    """
    stream, p, omega = make_downhole_log(0, 10.5, 0.01, {'well.c_v': 0.12})
    csv = write_csv(tmp_path / 'startup.csv', stream, omega)
    fits = {}
    for mode in ('--downhole', '--surface'):
        out = tmp_path / mode.strip('-')
        r = drill_twin('calibrate', str(csv), '--config', str(WELL_B), '--fit', 'c_v',
                       '--generations', '3', '--mcmc-steps', '0', '--out', str(out), '--json',
                       *([mode] if mode == '--downhole' else []))
        assert r.returncode == 0, r.stderr
        fits[mode] = json.loads(r.stdout)
        assert (out / 'calibration.png').is_file()
    down, surface = fits['--downhole'], fits['--surface']
    assert down['logs'][0]['omega_noise'] == pytest.approx(0.01 * p.Omega0, rel=0.15)
    assert 'omega_noise' not in surface['logs'][0]

    def width(fit):
        key = fit['keys']['well.c_v']
        return key['high95'] - key['low95']
    assert 0.0 < width(down) < 0.5 * width(surface)

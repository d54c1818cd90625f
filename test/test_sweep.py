"""drill-twin sweep (issue 11): engines agree, resume after SIGKILL, Ctrl-C, a known map, bad specs.

Short runs (4-20 s of simulated time) keep the file well under a minute on 2 cores; every Dask
scheduler and worker binds 127.0.0.1.
"""
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml

from drill_twin.apps.sweep import main
from drill_twin.apps.sweep.spec import (SpecError, axis_values, load_spec, parse_spec,
                                        perturbation_of)
from drill_twin.apps.sweep.table import COST_COLUMNS, Journal

ROOT = Path(__file__).resolve().parents[1]

# 2 x 2 points x 2 runs of M2 at alpha = 1 (chaotic: any difference in arithmetic would show)
SMALL = {'name': 'small', 'set': {'model': 'M2'},
         'axes': {'W0': [150.0e3, 190.0e3], 'Omega0': [10.0, 36.0]},
         'runs': 2, 'duration': 4.0, 'settle_time': 2.0, 'maps': ['Omega0', 'W0']}
# 2 x 2 points x 3 runs of 120 s of M1 (about 0.4 s each): long enough to be stopped half way
RESUMABLE = {'name': 'resumable', 'set': {'model': 'M1'},
             'axes': {'W0': [160.0e3, 200.0e3], 'Omega0': [12.0, 20.0]},
             'runs': 3, 'duration': 120.0, 'settle_time': 60.0}


def write_spec(directory, spec, name='spec.yaml'):
    path = Path(directory) / name
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


def table(out):
    return pd.read_parquet(Path(out) / 'sweep.parquet')


def results_only(df):
    """The table without how and where each run ran (wall times, worker names)."""
    return df.drop(columns=list(COST_COLUMNS))


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'drill_twin.apps.sweep', *map(str, args)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)


@pytest.fixture(scope='module')
def small_reference(tmp_path_factory):
    """The SMALL sweep run serially (with its maps and summary)."""
    d = tmp_path_factory.mktemp('small')
    spec = write_spec(d, SMALL)
    assert main([str(spec), '--out', str(d / 'serial'), '--serial', '--quiet']) == 0
    return spec, d / 'serial'


def test_serial_sweep_writes_table_maps_and_summary(small_reference):
    _, out = small_reference
    df = table(out)
    runs, points = df[df.kind == 'run'], df[df.kind == 'point']
    assert len(runs) == 8 and len(points) == 4
    assert (runs.status == 'ok').all()
    assert (points.n_ok == 2).all() and (points.n_runs == 2).all()
    # one row per point: mean, spread, min, max of every metric over its runs
    for _, p in points.iterrows():
        mine = runs[runs.point == p.point]
        assert p.omega_mean == pytest.approx(mine.omega_mean.mean())
        assert p.omega_max_std == pytest.approx(mine.omega_max.std(ddof=1))
        assert p.omega_max_sem == pytest.approx(mine.omega_max.std(ddof=1) / 2 ** 0.5)
        assert p.stick_fraction_max == mine.stick_fraction.max()
        assert p.rop_mean_min == mine.rop_mean.min()
        assert p.n_stick == (mine.stick_fraction > 0).sum()
    # the linear growth rate of the nominal state: unstable at 10 rad/s, stable at 36 rad/s
    assert (points[points.Omega0 == 10.0].growth_rate > 0).all()
    assert (points[points.Omega0 == 36.0].growth_rate < 0).all()
    journal = list(csv.DictReader(open(out / 'runs.csv')))
    assert len(journal) == 8 and {r['key'] for r in journal} == set(runs.key)
    assert (out / 'map_small.png').stat().st_size > 10_000
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['runs_ok'] == 8 and summary['complete'] is True
    assert '| W0 | Omega0 |' in (out / 'summary.md').read_text()


@pytest.mark.parametrize('engine', [['--workers', '2'], ['--scheduler', 'local:2']],
                         ids=['process-pool', 'dask-localcluster'])
def test_engines_give_identical_tables(small_reference, tmp_path, engine, capsys):
    spec, serial = small_reference
    out = tmp_path / 'out'
    assert main([str(spec), '--out', str(out), '--no-maps', '--quiet', '--json'] + engine) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['computed'] == 8 and summary['reused'] == 0
    expected = ('local process pool, 2 workers' if engine[0] == '--workers'
                else 'dask LocalCluster on 127.0.0.1 (tcp://127.0.0.1:')
    assert summary['engine'].startswith(expected)
    pd.testing.assert_frame_equal(results_only(table(out)), results_only(table(serial)))
    workers = set(table(out).query('kind == "run"').worker)
    assert len(workers) >= 1 and all(':' in w for w in workers)


def test_resume_after_sigkill_recomputes_nothing_finished(tmp_path):
    spec = write_spec(tmp_path, RESUMABLE)
    out = tmp_path / 'killed'
    cmd = [sys.executable, '-m', 'drill_twin.apps.sweep', str(spec), '--out', str(out),
           '--workers', '1', '--batch', '1', '--quiet']
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    journal = out / 'runs.csv'
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:   # header + 3 runs
            if journal.exists() and journal.read_bytes().count(b'\n') >= 4:
                break
            time.sleep(0.01)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    before = journal.read_bytes()
    finished = before[:before.rfind(b'\n') + 1].count(b'\n') - 1
    assert 3 <= finished < 12, 'killed too late: the test did not interrupt the sweep'

    again = run_cli(spec, '--out', out, '--workers', '1', '--quiet', '--json')
    assert again.returncode == 0, again.stderr
    summary = json.loads(again.stdout)
    assert summary['reused'] == finished and summary['computed'] == 12 - finished
    after = journal.read_bytes()
    assert after.startswith(before[:before.rfind(b'\n') + 1])   # finished lines untouched
    keys = [r['key'] for r in csv.DictReader(open(journal))]
    assert len(keys) == len(set(keys)) == 12                    # no run computed twice

    whole = tmp_path / 'whole'
    assert main([str(spec), '--out', str(whole), '--serial', '--no-maps', '--quiet']) == 0
    pd.testing.assert_frame_equal(results_only(table(out)), results_only(table(whole)))


def test_ctrl_c_stops_quickly_keeps_runs_and_says_how_to_resume(tmp_path):
    spec = write_spec(tmp_path, {**RESUMABLE, 'runs': 6})
    out = tmp_path / 'interrupted'
    proc = subprocess.Popen([sys.executable, '-m', 'drill_twin.apps.sweep', str(spec), '--out',
                             str(out), '--workers', '2', '--batch', '1'], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,   # SIGINT as a terminal has it (CI may not)
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    journal = out / 'runs.csv'
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (
            journal.exists() and journal.read_bytes().count(b'\n') >= 2):
        time.sleep(0.01)
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGINT)   # as a terminal's Ctrl-C: the whole process group
    _, err = proc.communicate(timeout=20)
    stopped_in = time.monotonic() - t0
    assert proc.returncode == 130, err
    assert stopped_in < 3.0
    assert 'Traceback' not in err
    last = err.strip().splitlines()[-1]
    assert 'interrupted' in last and f'resume with: drill-twin sweep {spec} --out {out}' in last
    done = len(list(csv.DictReader(open(journal))))
    assert 1 <= done < 24
    assert len(table(out).query('kind == "run"')) == done   # the table holds what is done


def test_known_map_stable_point_stays_smooth_unstable_one_sticks(tmp_path, capsys):
    """From the exact nominal state plus 1e-6: stick-slip grows only where Re(s) > 0 (M1)."""
    spec = write_spec(tmp_path, {
        'name': 'known', 'set': {'model': 'M1'}, 'start': 'nominal', 'perturbation': 1e-6,
        'axes': {'W0': [160.0e3, 220.0e3], 'Omega0': [14.42, 36.0]},
        'runs': 2, 'duration': 12.0, 'settle_time': 6.0})
    assert main([str(spec), '--out', str(tmp_path / 'o'), '--serial', '--no-maps',
                 '--quiet']) == 0
    points = table(tmp_path / 'o').query('kind == "point"')
    unstable, stable = points[points.Omega0 == 14.42], points[points.Omega0 == 36.0]
    assert (unstable.growth_rate > 4.0).all()     # s = 8.1 + 41.9i /s: well inside
    assert (stable.growth_rate < -4.0).all()      # s = -7.7 + 62.4i /s: well outside
    assert (stable.n_stick == 0).all() and (stable.stick_fraction_max == 0.0).all()
    assert (stable.severity_max < 1e-3).all()     # the perturbation decays
    assert (unstable.n_stick == 2).all() and (unstable.stick_fraction_min > 0.05).all()


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


BAD = {
    'unknown top-level key': ({'axis': {'W0': [150e3]}}, "unknown key 'axis'"),
    'unknown parameter key': ({'axes': {'WOB': [150e3, 160e3]}}, 'WOB'),
    'empty axis list': ({'axes': {'W0': []}}, 'empty axis'),
    'empty axis range': ({'axes': {'W0': {'start': 1.5e5, 'stop': 2e5, 'num': 0}}},
                         'empty axis'),
    'refused value at a late point': ({'axes': {'W0': [150e3, 200e3, 100e3]}},
                                      'W0=100000.0 is invalid'),
    'refused override': ({'set': {'alpha': 2.0}}, 'alpha'),
    'bad start': ({'start': 'middle'}, "start: 'middle'"),
    'axis as a scalar': ({'axes': {'W0': 150e3}}, 'axes.W0'),
    'zero duration': ({'duration': 0}, 'duration'),
}


@pytest.mark.parametrize('case', list(BAD), ids=list(BAD))
def test_bad_spec_is_one_line_and_exit_2_before_any_run(tmp_path, capsys, case):
    raw, expected = BAD[case]
    spec = write_spec(tmp_path, {'duration': 4.0, **raw})
    out = tmp_path / 'out'
    assert main([str(spec), '--out', str(out), '--serial']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('drill-twin sweep: error: '), err
    assert expected in err[0]
    assert not out.exists()   # nothing ran, nothing was written


def test_unreachable_scheduler_is_one_line_before_any_run(tmp_path, capsys):
    spec = write_spec(tmp_path, SMALL)
    address = f'tcp://127.0.0.1:{free_port()}'
    out = tmp_path / 'out'
    assert main([str(spec), '--out', str(out), '--scheduler', address,
                 '--connect-timeout', '1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f'--scheduler {address}: unreachable' in err[0]
    assert not out.exists()


def test_missing_or_malformed_spec_file(tmp_path, capsys):
    assert main([str(tmp_path / 'nope.yaml')]) == 2
    (tmp_path / 'bad.yaml').write_text('axes: [unclosed\n')
    assert main([str(tmp_path / 'bad.yaml')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and 'cannot read' in err[0] and 'not valid YAML' in err[1]


def test_spec_forms_expand_and_seed_the_runs(tmp_path):
    assert axis_values('a', {'start': 1.0, 'stop': 0.01, 'num': 3, 'log': True}) == \
        pytest.approx([1.0, 0.1, 0.01])
    assert axis_values('a', {'start': 10, 'stop': 20, 'step': 5}) == [10, 15, 20]
    assert axis_values('a', {'start': 0, 'stop': 1, 'num': 3}) == [0.0, 0.5, 1.0]
    spec = parse_spec({'points': [{'W0': 150e3}, {'W0': 160e3, 'Omega0': 20.0}],
                       'cases': {'M2': {'model': 'M2'}, 'M1': {'model': 'M1'}},
                       'runs': 3, 'seed': 5, 'perturbation': '1e-6'}, tmp_path / 's.yaml')
    assert len(spec.points) == 4 and len(spec.runs) == 12
    assert spec.varied == ['W0', 'Omega0', 'model']
    assert [p.case for p in spec.points] == ['M2', 'M2', 'M1', 'M1']
    assert spec.points[0].values['Omega0'] == 14.42           # from the base config
    seeds = [r.seed for r in spec.runs[:3]]
    assert seeds == [5, 6, 7]
    for r in spec.runs:   # the perturbation is a function of the seed alone, never below half
        assert r.perturbation == perturbation_of(r.seed, 1e-6)
        assert 0.5e-6 <= abs(r.perturbation) <= 1e-6
    assert len({r.task.key for r in spec.runs}) == 12
    with pytest.raises(SpecError, match='identical'):
        parse_spec({'runs': 2, 'perturbation': 0})


def test_failed_run_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch, capsys):
    import drill_twin.pipeline.batch
    from drill_twin.errors import ModelError

    real = drill_twin.pipeline.batch.run_batch

    def flaky(params, *args, **kwargs):
        if params.W0 == 190e3 and params.Omega0 == 36.0:
            raise ModelError(1.25, 'omega', 'is no longer finite')
        return real(params, *args, **kwargs)

    monkeypatch.setattr(drill_twin.pipeline.batch, 'run_batch', flaky)
    spec = write_spec(tmp_path, SMALL)
    out = tmp_path / 'out'
    assert main([str(spec), '--out', str(out), '--serial', '--no-maps', '--quiet']) == 0
    df = table(out)
    bad = df[(df.kind == 'run') & (df.status == 'failed')]
    assert len(bad) == 2 and bad.error.str.startswith('ModelError: simulation stopped').all()
    point = df[(df.kind == 'point') & (df.W0 == 190e3) & (df.Omega0 == 36.0)].iloc[0]
    assert point.n_failed == 2 and point.n_ok == 0
    assert (df[df.kind == 'run'].status == 'ok').sum() == 6
    assert 'ModelError' in (out / 'summary.md').read_text()
    capsys.readouterr()
    # the same command again: nothing to do (a failure is a result); --retry-failed reruns them
    assert main([str(spec), '--out', str(out), '--serial', '--no-maps', '--quiet',
                 '--json']) == 0
    assert json.loads(capsys.readouterr().out)['computed'] == 0
    monkeypatch.setattr(drill_twin.pipeline.batch, 'run_batch', real)
    assert main([str(spec), '--out', str(out), '--serial', '--no-maps', '--quiet', '--json',
                 '--retry-failed']) == 0
    assert json.loads(capsys.readouterr().out)['computed'] == 2
    assert (table(out).query('kind == "run"').status == 'ok').all()


def test_a_lost_task_is_not_journalled_and_a_rerun_retries_it(tmp_path, monkeypatch, capsys):
    import drill_twin.apps.sweep.run as core

    real = core.run_tasks

    def broken_worker(tasks):
        if any(t.params.W0 == 190e3 for t in tasks):
            raise ModuleNotFoundError("No module named 'drill_twin'")
        return real(tasks)

    monkeypatch.setattr(core, 'run_tasks', broken_worker)
    spec = write_spec(tmp_path, SMALL)
    out = tmp_path / 'out'
    argv = [str(spec), '--out', str(out), '--serial', '--no-maps', '--quiet', '--batch', '1']
    assert main(argv + ['--json']) == 1
    summary = json.loads(capsys.readouterr().out)
    assert summary['lost'] == 4 and summary['computed'] == 4 and not summary['complete']
    assert "ModuleNotFoundError: No module named 'drill_twin'" in summary['lost_errors'][0]
    assert len(list(csv.DictReader(open(out / 'runs.csv')))) == 4
    monkeypatch.setattr(core, 'run_tasks', real)
    assert main(argv + ['--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['computed'] == 4 and summary['reused'] == 4 and summary['complete']


def test_batches_hold_about_a_second_of_work_and_shrink_at_the_end():
    from drill_twin.apps.sweep.engines import BatchSizer

    spec = parse_spec({'runs': 400, 'duration': 10.0})
    front = spec.runs[0].task
    sizer = BatchSizer(slots=2)
    assert sizer.next(400, front) >= 1                          # from the static estimate
    sizer.observe([{'wall_time_s': 0.01}] * 10)                 # runs of 10 ms came back
    assert sizer.next(400, front) == 100                        # 1 s of work per task
    assert sizer.next(40, front) == 10                          # the tail: 2 tasks per slot
    assert sizer.next(3, front) == 1
    assert BatchSizer(slots=2, size=7).next(400, front) == 7    # --batch 7


def test_journal_drops_a_torn_last_line(tmp_path):
    j = Journal(tmp_path)
    j.open()
    j.record([{'key': 'a' * 16, 'status': 'ok', 'error': '', 'wall_time_s': 0.1,
               'kernel_time_s': 0.1, 'worker': 'w:1', 'severity': 1.5}], {'a' * 16: (0, 1e-6)})
    j.close()
    with open(tmp_path / 'runs.csv', 'a') as f:
        f.write('bbbbbbbbbbbbbbbb,1,1e-06,ok,,0.1')   # what a SIGKILL mid-write could leave
    again = Journal(tmp_path)
    assert list(again.rows) == ['a' * 16] and again.rows['a' * 16]['severity'] == '1.5'
    again.open()
    again.close()
    assert (tmp_path / 'runs.csv').read_text().count('\n') == 2


def test_shipped_specs_are_valid():
    for name, points, runs in (('sweep_smoke', 4, 8), ('sweep_w0_omega', 160, 640),
                               ('sweep_alpha', 9, 36)):
        spec = load_spec(ROOT / 'config' / f'{name}.yaml')
        assert (len(spec.points), len(spec.runs)) == (points, runs), name


def test_out_dir_that_is_not_a_sweep_is_refused(tmp_path, capsys):
    spec = write_spec(tmp_path, SMALL)
    (tmp_path / 'busy').mkdir()
    (tmp_path / 'busy' / 'thesis.tex').write_text('x')
    assert main([str(spec), '--out', str(tmp_path / 'busy'), '--serial']) == 2
    assert 'not a sweep output directory' in capsys.readouterr().err


def test_the_table_and_the_summary_carry_their_units(small_reference):
    import pyarrow.parquet as pq
    _, out = small_reference
    schema = pq.read_schema(Path(out) / 'sweep.parquet')
    units = json.loads(schema.metadata[b'drill_twin.units'])
    assert units['rop_mean'] == 'm/s' and units['rop_mean_sem'] == 'm/s'
    assert units['W0'] == 'N' and units['Omega0'] == 'rad/s' and units['mse_mean'] == 'Pa'
    assert schema.field('stick_fraction').metadata == {b'unit': b'-'}
    assert table(out).rop_mean.max() < 0.1   # m/s, as said (m/h would read ~30)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['units']['rop_mean'] == 'm/s' and summary['units']['W0'] == 'N'

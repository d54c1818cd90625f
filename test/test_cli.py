"""The drill-twin command: figures and JSON out, and bad input as one line and exit code 2."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def drill_twin(*args, cwd=None):
    return subprocess.run([sys.executable, '-m', 'drill_twin.cli', *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_modes_json_lists_the_frequencies_lowest_first():
    out = drill_twin('modes', '--json', '--count', '6')
    assert out.returncode == 0, out.stderr
    freqs = json.loads(out.stdout)['frequencies_hz']
    assert len(freqs) == 6 and freqs == sorted(freqs)
    assert freqs[5] == pytest.approx(7.4014, rel=5e-3)
    m1 = json.loads(drill_twin('modes', '--model', 'M1', '--set', 'C=896.1', '--json').stdout)
    assert m1['frequencies_hz'] == [pytest.approx(0.4488, abs=1e-4)]


def test_simulate_writes_series_metrics_and_plot(tmp_path):
    out = drill_twin('simulate', '--model', 'M1', '--duration', '4', '--out', str(tmp_path),
                     '--json')
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    files = report['files']
    rows = (tmp_path / 'simulate_M1_paper.csv').read_text().splitlines()
    assert rows[0].startswith('t [s],omega [rad/s],T [N m]')
    assert len(rows) == 1 + 4000                       # 1 ms samples
    saved = json.loads((tmp_path / 'simulate_M1_paper.json').read_text())
    assert saved['metrics'] == report['metrics']
    assert saved['metrics']['window'] == [pytest.approx(2.001), pytest.approx(4.0)]  # 2nd half
    assert (tmp_path / 'simulate_M1_paper.png').read_bytes()[:4] == b'\x89PNG'
    assert set(files) == {'csv', 'json', 'png'}


@pytest.mark.parametrize('args, message', [
    (['modes', '--set', 'alpha=2'], 'alpha=2.0 is invalid; allowed: a number in [0.01, 1]'),
    (['modes', '--set', 'N1=100000000'], 'N1=100000000 is invalid; allowed: an integer in [2, 40'),
    (['modes', '--set', 'N1=.nan'], 'N1=nan is invalid; allowed: a finite number'),
    (['simulate', '--duration', '1', '--set', 'dt=1e-12'], 'dt=1e-12 is invalid'),
    (['simulate', '--duration', '1', '--set', 'alpha=1e-300'], 'alpha=1e-300 is invalid'),
    (['simulate', '--duration', '1', '--set', 'M=1e-6'], 'M=1e-06 is invalid'),
    (['simulate', '--duration', '1e7', '--set', 'dt=1e-6'], 'at most 1e+10 physics steps'),
    (['modes', '--set', 'W0=1e5'], 'the bit cannot cut'),
    (['modes', 'no/such/file.yaml'], "config='no/such/file.yaml' is invalid"),
    (['simulate', '--duration', '-1'], 'duration=-1.0 is invalid'),
    (['modes', '--set', 'N1'], "--set='N1' is invalid; allowed: KEY=VALUE"),
    (['modes', '--count', '0'], 'count=0 is invalid; allowed: an integer >= 1'),
    (['bench', '--runs', '1'], 'runs=1 is invalid'),
    (['simulate', '--duration', '1', '--sample-period', '10'], 'sample_period=10.0 is invalid'),
    (['simulate', '--duration', '2e6', '--sample-period', '2e-4'], 'do not fit in memory'),
    (['live', '--rtf', '-1'], 'real_time_factor=-1.0 is invalid'),
    (['live', '--free-running'], '--free-running=True is invalid; allowed: only with --drive'),
    (['live', '--drive', 'no/such/law.yaml'], "drive='no/such/law.yaml' is invalid"),
    (['live', '--drive', str(CONFIG / 'controllers.yaml')], 'is invalid'),   # not a drive law
    (['bench-drive', '--set', 'W0=2e5'], 'allowed: a parameter file (both nodes read it)'),
    (['report', 'no/such/bag'], 'no/such/bag'),
    (['sweep', 'no/such/spec.yaml'], 'no/such/spec.yaml'),
])
def test_bad_input_is_one_line_and_exit_code_2(args, message, tmp_path):
    out = drill_twin(*args, cwd=tmp_path)
    assert out.returncode == 2
    assert message in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and 'Traceback' not in out.stderr


def test_a_refused_run_writes_nothing(tmp_path):
    """Everything is checked before anything runs or is written (issue 13)."""
    (tmp_path / 'taken').mkdir()
    out = drill_twin('simulate', '--model', 'M1', '--duration', '2', '--out', str(tmp_path / 'o'),
                     '--bag', str(tmp_path / 'taken'), cwd=tmp_path)
    assert out.returncode == 2 and 'already exists' in out.stderr, out.stderr
    assert not (tmp_path / 'o').exists() or not any((tmp_path / 'o').iterdir())
    out = drill_twin('live', '--duration', '1', '--record', str(tmp_path / 'taken'), cwd=tmp_path)
    assert out.returncode == 2 and 'already exists' in out.stderr, out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ['o', 'taken'] or \
        sorted(p.name for p in tmp_path.iterdir()) == ['taken']
    (tmp_path / 'schedule.yaml').write_text('top_drive_speed:\n  initial_rpm: 100000\n')
    out = drill_twin('live', '--duration', '1', '--schedule', str(tmp_path / 'schedule.yaml'),
                     cwd=tmp_path)
    assert out.returncode == 2 and 'top_drive_speed.initial' in out.stderr, out.stderr
    assert not (tmp_path / 'out').exists()   # no out/live_*_params.yaml left behind


@pytest.mark.parametrize('make, expected', [
    (lambda d: (d / 'file').write_text('x') and d / 'file', 'a directory (this is a file)'),
    (lambda d: (d / 'file').write_text('x') and d / 'file' / 'sub', 'can be created'),
])
def test_an_output_directory_that_cannot_be_made_is_one_line(tmp_path, make, expected):
    out = drill_twin('simulate', '--model', 'M1', '--duration', '1', '--out', str(make(tmp_path)))
    assert out.returncode == 2 and expected in out.stderr, out.stderr
    assert 'Traceback' not in out.stderr


def test_modes_says_when_fewer_modes_exist_than_asked():
    out = drill_twin('modes', '--count', '1000', '--json', '--set', 'torsion_scheme=elements')
    assert out.returncode == 0
    assert len(json.loads(out.stdout)['frequencies_hz']) == 64   # one per element (N1 = 64)
    assert 'has 64 modes, not 1000' in out.stderr


def test_ctrl_c_stops_a_long_batch_run_within_a_second(tmp_path):
    import signal
    import time
    # compile first (a fresh checkout has no numba cache; a signal waits out a compilation)
    assert drill_twin('simulate', '--duration', '0.1', '--out', str(tmp_path)).returncode == 0
    # a background job of a non-interactive shell (CI) inherits SIGINT ignored: restore it, as
    # a terminal would have it
    proc = subprocess.Popen([sys.executable, '-m', 'drill_twin.cli', 'simulate', '--duration',
                             '100000', '--sample-period', '0.1', '--out', str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    from conftest import first_progress_line
    first = first_progress_line(proc)
    assert 'simulated' in first and proc.poll() is None, first
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=10)
    assert time.monotonic() - sent < 1.0
    assert proc.returncode == 130 and 'interrupted' in err and 'Traceback' not in err, err


BAG = Path(__file__).resolve().parents[1] / 'bags' / 'paper_M1'


@pytest.mark.parametrize('command', [['modes'], ['paper', '--scenario'], ['live', '--schedule'],
                                     ['report', str(BAG), '--config']])
def test_a_file_that_is_not_text_is_one_line(tmp_path, command):
    junk = tmp_path / 'junk.yaml'
    junk.write_bytes(bytes(range(256)))
    out = drill_twin(*command, str(junk), cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and 'Traceback' not in out.stderr
    assert 'UTF-8' in out.stderr, out.stderr


def test_params_lists_every_key_with_its_rule():
    from drill_twin.model.params import SPECS
    out = drill_twin('params', '--json')
    assert out.returncode == 0, out.stderr
    table = json.loads(out.stdout)
    assert list(table) == list(SPECS)
    assert table['alpha']['allowed'] == 'a number in [0.01, 1]' and table['alpha']['default'] == 1.0
    assert table['W0']['live'] is True and table['N1']['live'] is False


def test_controllers_has_its_own_options_and_one_line_errors():
    out = drill_twin('controllers', '--help')
    assert out.returncode == 0 and '--quick' in out.stdout
    assert 'drill-twin controllers' in out.stdout
    out = drill_twin('controllers', '--runs', 'many')   # argparse: its usage, then one error line
    assert out.returncode == 2 and out.stderr.strip().splitlines()[-1] == (
        "drill-twin controllers: error: argument --runs: invalid int value: 'many'")
    assert 'Traceback' not in out.stderr


def test_a_live_runs_files_stay_in_its_bag_so_report_takes_the_glob(ros_domain, tmp_path):
    """``./run.sh report out/live_*`` failed on the params file beside the bag (issue 22)."""
    import yaml
    out = drill_twin('live', '--duration', '2', '--rtf', '4', '--set', 'model=M1', cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    runs = sorted((tmp_path / 'out').glob('live_*'))
    assert len(runs) == 1 and runs[0].is_dir(), runs   # the bag directory alone
    kept = yaml.safe_load((runs[0] / 'drill_twin_run.yaml').read_text())
    assert kept['start'] == 'live' and kept['params']['model'] == 'M1'
    report = drill_twin('report', *map(str, runs), '--out', str(tmp_path / 'rep'), '--json',
                        cwd=tmp_path)
    assert report.returncode == 0, report.stderr
    assert json.loads(report.stdout)


def test_a_long_command_shows_progress_in_a_log_too(tmp_path):
    """`controllers` writes its progress lines on stderr when it is no terminal (a log, CI)."""
    done = subprocess.run([sys.executable, '-m', 'drill_twin.apps.controllers', '--quick',
                           '--no-figures'], capture_output=True, text=True, timeout=600,
                          cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith('controllers: ')]
    assert lines and lines[-1].startswith('controllers: 48/48 runs done, 0 running, 0 failed')
    assert 'ETA 0 s' in lines[-1] and 'M1_series' in done.stdout


def test_report_writes_into_a_directory_named_after_its_bag(tmp_path):
    done = subprocess.run([sys.executable, '-m', 'drill_twin.cli', 'report', str(BAG)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    out = tmp_path / 'out' / f'report_{Path(BAG).name}'
    assert (out / 'metrics.json').is_file() and (out / 'omega.png').stat().st_size > 10_000


def test_bench_and_convergence_report_each_run_done():
    """`bench` and `convergence` call their progress (a line in a log) after every run."""
    from drill_twin.bench.simulate import bench_model, convergence
    from drill_twin.model.params import load_params
    p = load_params(None, {'model': 'M1'})
    calls = []
    bench_model(p, duration=0.2, runs=2, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 4), (2, 4), (3, 4), (4, 4)]   # 2 runs at dt, 2 at dt/4
    calls.clear()
    convergence(p, duration=0.2, runs=2, dts=(2e-4,), n2s=(64,),
                progress=lambda done, total: calls.append((done, total)))
    assert calls == [(k, 8) for k in range(1, 9)]   # dt, N2, and two upwind settings, 2 runs each

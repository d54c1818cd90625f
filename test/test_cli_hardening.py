"""The last tracebacks and the small things of issue 21, with the real command in a process.

A full disk under `simulate --out` (a real one: a small tmpfs, as root), `report --out` on a
file, under a file or in /proc, `live --record /proc/x`: one line each, no traceback. SIGTERM is
Ctrl-C for `simulate` (exit 130). `live --no-record` writes nothing under out/, a busy view port
is refused before anything starts (naming --view-port), and 0.0.0.0 is warned.
"""
import contextlib
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / 'bags' / 'paper_M1'


def drill_twin(*args, cwd=ROOT, timeout=300):
    return subprocess.run([sys.executable, '-m', 'drill_twin.cli', *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def _one_line(err):
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'Traceback' not in err, err
    return lines[0]


@contextlib.contextmanager
def tmpfs(path: Path, size: str):
    """Mount a tmpfs of `size` on `path`; skip the test if that is impossible."""
    if os.geteuid() != 0:
        pytest.skip('needs root to mount a small tmpfs (a real full file system)')
    path.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(path)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {done.stderr.strip()}')
    try:
        yield path
    finally:
        subprocess.run(['umount', '-l', str(path)], check=False)


def test_simulate_onto_a_full_disk_is_one_line_and_leaves_nothing_half_written(tmp_path):
    with tmpfs(tmp_path / 'disk', '64k') as disk:
        # 20 s at 1 ms: 20 000 rows of 13 columns, about 3 MB of CSV for 64 kB of disk
        done = drill_twin('simulate', '--model', 'M1', '--duration', 20, '--out', disk / 'run')
        left = sorted(p.name for p in (disk / 'run').iterdir())
    assert done.returncode == 1, done.stderr
    line = _one_line(done.stderr)
    assert line.startswith('drill-twin simulate: error: ') and 'No space left on device' in line
    assert not any(name.endswith('.csv') or '.tmp' in name or name.endswith('.tail')
                   for name in left), left


@pytest.mark.parametrize('where', ['file', 'file/sub', '/proc/x'])
def test_report_out_that_cannot_be_a_directory_is_one_line(tmp_path, where):
    (tmp_path / 'file').write_text('not a directory\n')
    out = where if where.startswith('/') else tmp_path / where
    done = drill_twin('report', BAG, '--out', out)
    assert done.returncode == 2 and '--out' in _one_line(done.stderr), done.stderr


def test_live_record_in_proc_is_one_line():
    done = drill_twin('live', '--duration', 1, '--record', '/proc/x')
    assert done.returncode == 2, done.stderr
    assert "--record='/proc/x' is invalid" in _one_line(done.stderr)


def test_simulate_on_sigterm_stops_like_ctrl_c(tmp_path):
    assert drill_twin('simulate', '--duration', '0.1', '--out', tmp_path).returncode == 0
    proc = subprocess.Popen([sys.executable, '-m', 'drill_twin.cli', 'simulate', '--duration',
                             '100000', '--sample-period', '0.1', '--out', str(tmp_path)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    from conftest import first_progress_line
    first = first_progress_line(proc)
    assert 'simulated' in first and proc.poll() is None, first
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 130 and 'interrupted' in err and 'Traceback' not in err, err


def test_a_speed_factor_below_one_keeps_its_digits():
    from drill_twin.cli import _factor
    assert _factor(0.106) == '0.106x' and _factor(12.34) == '12.3x' and _factor(1234.4) == '1234x'


def test_a_busy_view_port_is_refused_before_anything_starts(tmp_path, ros_domain):
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        done = drill_twin('live', '--duration', 1, '--no-record', '--view', '--view-port', port,
                          cwd=tmp_path)
        wide = drill_twin('live', '--duration', 1, '--no-record', '--view', '--view-address',
                          '0.0.0.0', '--view-port', port, cwd=tmp_path)
    assert done.returncode == 2
    line = _one_line(done.stderr)
    assert f'--view-port={port} is invalid' in line and 'pick another with --view-port' in line
    assert 'Foxglove: open' not in done.stderr          # nothing promised that cannot be kept
    assert wide.returncode == 2
    assert 'anyone who can reach this host can set parameters and reset the twin' in wide.stderr
    assert not (tmp_path / 'out').exists()


def test_live_no_record_writes_nothing_under_out(tmp_path, ros_domain):
    done = drill_twin('live', '--duration', 0.5, '--rtf', 0, '--no-record', cwd=tmp_path,
                      timeout=120)
    assert done.returncode == 0, done.stderr
    assert 'live run: 0.50 s simulated' in done.stdout
    assert not (tmp_path / 'out').exists()

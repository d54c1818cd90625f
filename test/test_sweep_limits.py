"""Sweeps bounded before they start (issue 21), each with the real command in a process.

A spec is counted before anything is built and refused past --max-runs (with the count); a point
whose run the simulator would refuse is refused before the first run; a spec that is not UTF-8
or has a key twice is one line; a peer that is no Dask scheduler (silent, or answering junk) is
one line within the connect timeout; --workers is bounded; a second sweep into the same --out is
refused, naming the first one's PID, and the journal holds every run once.
"""
import csv
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


#: runs the command from a small interpreter of its own and prints the command's peak RSS [kB]
#: (measured from here, a fork of pytest would count pytest's pages before the exec)
_LAUNCHER = ('import resource, subprocess, sys; code = subprocess.call(sys.argv[1:]); '
             'print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(code)')


def _sweep(*args, timeout=300):
    """Run `drill-twin sweep ARGS` in a process: (exit code, stderr, its peak RSS [MB])."""
    done = subprocess.run([sys.executable, '-c', _LAUNCHER, sys.executable, '-m',
                           'drill_twin.cli', 'sweep', *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)
    rss = float(done.stdout.split()[-1]) / 1024.0
    return done.returncode, done.stderr, rss


def _spec(tmp_path, text, name='spec.yaml'):
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


def _one_line_error(err):
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and 'Traceback' not in err, err
    return lines[0]


@pytest.mark.parametrize('axes, count', [
    ('W0: {start: 140.0e+3, stop: 210.0e+3, num: 10000000}', '1e+07 runs'),
    ('W0: {start: 140.0e+3, stop: 210.0e+3, num: 3000}\n  Omega0: {start: 5, stop: 30, num: 3000}',
     '9e+06 runs'),
    ('W0: {start: 140.0e+3, stop: 210.0e+3, step: 1.0e-3}', '7e+07 runs'),
])
def test_a_huge_spec_is_refused_with_its_count_before_anything_is_built(tmp_path, axes, count):
    spec = _spec(tmp_path, f'axes:\n  {axes}\nduration: 10\n')
    code, err, _ = _sweep(spec, '--out', tmp_path / 'out')
    line = _one_line_error(err)
    assert code == 2 and count in line and 'more than the 10000 allowed' in line
    assert '--max-runs' in line and not (tmp_path / 'out').exists()


def test_runs_1e9_is_refused_and_max_runs_moves_the_limit(tmp_path):
    spec = _spec(tmp_path, 'axes: {W0: [150.0e+3, 160.0e+3]}\nruns: 1.0e+9\nduration: 10\n')
    code, err, rss = _sweep(spec, '--out', tmp_path / 'out')
    assert code == 2 and '2e+09 runs (2 points x 1000000000 runs' in _one_line_error(err)
    assert rss < 600.0    # counted, not built (the report: 3.2 GB)
    small = _spec(tmp_path, 'axes: {W0: [150.0e+3, 160.0e+3]}\nruns: 2\nduration: 10\n', 's.yaml')
    code, err, _ = _sweep(small, '--out', tmp_path / 'out', '--max-runs', 3)
    assert code == 2 and '4 runs (2 points x 2 runs' in err and 'than the 3 allowed' in err


def test_parse_spec_takes_any_size_with_no_limit():
    from drill_twin.apps.sweep.spec import SpecError, parse_spec
    raw = {'axes': {'W0': {'start': 150e3, 'stop': 160e3, 'num': 3}}, 'runs': 4, 'duration': 1}
    assert len(parse_spec(raw, max_runs=float('inf')).runs) == 12
    with pytest.raises(SpecError, match='12 runs'):
        parse_spec(raw, max_runs=11)


@pytest.mark.parametrize('duration, needs', [('1.0e+6', '1e+12 steps'),
                                             ('1.0e+12', 'at most 1e+10 physics steps')])
def test_an_unaffordable_point_is_refused_before_the_first_run(tmp_path, duration, needs):
    spec = _spec(tmp_path, 'set: {torsion_scheme: elements, N1: 4096, dt: 1.0e-6}\n'
                           f'axes: {{W0: [150.0e+3]}}\nduration: {duration}\n')
    code, err, _ = _sweep(spec, '--out', tmp_path / 'out')
    line = _one_line_error(err)
    assert code == 2 and 'point 0 (W0=150000.0)' in line and needs in line
    assert not (tmp_path / 'out').exists()       # no run started, nothing written


@pytest.mark.parametrize('content, message', [
    (b'name: \xff\xfe\naxes: {W0: [150.0e+3]}\n', 'not a UTF-8 text file (byte 6'),
    (b'name: a\nname: b\naxes: {W0: [150.0e+3]}\n', "duplicate key 'name'"),
    (b'axes: {W0: [150.0e+3], W0: [160.0e+3]}\n', "duplicate key 'W0'"),
])
def test_a_spec_not_utf8_or_with_a_key_twice_is_one_line(tmp_path, content, message):
    code, err, _ = _sweep(_spec(tmp_path, content), '--out', tmp_path / 'out')
    assert code == 2 and message in _one_line_error(err)


class _Peer:
    """A TCP server on 127.0.0.1 that is no Dask scheduler: silent, or answering junk."""

    def __init__(self, junk: bool) -> None:
        self.sock = socket.socket()
        self.sock.bind(('127.0.0.1', 0))
        self.sock.listen()
        self.port, self.junk, self.conns = self.sock.getsockname()[1], junk, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            if self.junk:
                conn.sendall(b'\xff' * 64)   # a frame count / length of exabytes

    def close(self) -> None:
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize('junk, message', [(False, 'no Dask scheduler answered within 2 s'),
                                           (True, 'not a Dask scheduler')])
def test_a_peer_that_is_no_scheduler_is_one_line(tmp_path, junk, message):
    peer = _Peer(junk)
    try:
        t0 = time.monotonic()
        code, err, _ = _sweep(ROOT / 'config' / 'sweep_smoke.yaml', '--out', tmp_path / 'out',
                              '--scheduler', f'tcp://127.0.0.1:{peer.port}',
                              '--connect-timeout', 2, timeout=120)
        took = time.monotonic() - t0
    finally:
        peer.close()
    assert code == 2 and message in _one_line_error(err), err
    assert took < 110   # bounded by the connect timeout, not distributed's 30 s retries x N
    assert not (tmp_path / 'out').exists()


def test_workers_are_bounded(tmp_path):
    from drill_twin.apps.sweep.engines import max_workers
    code, err, _ = _sweep(ROOT / 'config' / 'sweep_smoke.yaml', '--out', tmp_path / 'out',
                          '--workers', 500)
    assert code == 2 and f'--workers 500: at most {max_workers()}' in _one_line_error(err)
    code, err, _ = _sweep(ROOT / 'config' / 'sweep_smoke.yaml', '--out', tmp_path / 'out',
                          '--scheduler', 'local:500')
    assert code == 2 and f'at most {max_workers()}' in _one_line_error(err)


def test_a_second_sweep_into_the_same_out_is_refused_naming_the_first(tmp_path):
    spec = _spec(tmp_path, 'set: {model: M2}\naxes: {W0: [150.0e+3, 160.0e+3, 170.0e+3, '
                           '180.0e+3]}\nruns: 3\nduration: 20\nsettle_time: 5\n')
    out = tmp_path / 'out'
    first = subprocess.Popen([sys.executable, '-m', 'drill_twin.cli', 'sweep', str(spec),
                              '--out', str(out), '--serial', '--quiet', '--no-maps'],
                             cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        lock = out / '.sweep.lock'
        end = time.monotonic() + 120
        while time.monotonic() < end and not (lock.exists() and lock.read_text().strip()):
            time.sleep(0.05)
        assert lock.read_text().strip() == str(first.pid)
        code, err, _ = _sweep(spec, '--out', out, '--serial', '--quiet', '--no-maps')
        if first.poll() is None:   # the second came while the first ran (the usual case)
            line = _one_line_error(err)
            assert code == 2 and f'another sweep (pid {first.pid}) is writing there' in line
        _, first_err = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, first_err
    with open(out / 'runs.csv', newline='') as f:
        keys = [row['key'] for row in csv.DictReader(f)]
    assert len(keys) == 12 and len(set(keys)) == 12      # every run once, none twice
    assert not lock.exists()
    code, err, _ = _sweep(spec, '--out', out, '--serial', '--quiet', '--no-maps')
    assert code == 0, err         # the lock went with the first: the same command resumes

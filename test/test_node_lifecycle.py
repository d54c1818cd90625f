"""Every node's life as a process: a signal at any moment of start-up ends it quietly (exit 0),
and a bad argument is one line with exit code 2 (`drill_twin.nodes.runtime`)."""
import signal
import sys
import time

import pytest

ENTRY = 'import sys; from drill_twin.nodes import entry; entry.{}()'


def _start(child_process, node, *ros_args):
    return child_process([sys.executable, '-c', ENTRY.format(node), '--ros-args',
                          '-r', '__ns:=/lifecycle', *ros_args])


@pytest.mark.parametrize('node', ['sim', 'controller'])
@pytest.mark.parametrize('delay', [0.05, 0.3, 0.8, 1.5, 3.0])
def test_a_signal_during_start_up_ends_the_node_quietly(child_process, ros_domain, node, delay):
    sig = signal.SIGINT if delay < 1.0 else signal.SIGTERM
    child = _start(child_process, node, '-p', 'start_paused:=true' if node == 'sim' else
                   'period:=0.01')
    time.sleep(delay)
    code, out = child.stop(sig, timeout=15.0)
    if code != 0 and 'KeyboardInterrupt' in out and 'drill_twin' not in out:
        # on a saturated host 50 ms may not reach the node's first line: the interpreter was still
        # starting (site, the -c line's first import), where nothing of the node can catch it
        pytest.skip('the signal landed before any of the node\'s code ran: ' + out.strip()[-80:])
    assert code == 0, out
    assert 'Traceback' not in out and 'context is invalid' not in out, out


@pytest.mark.parametrize('args, message', [
    (['-p'], 'bad arguments'),
    (['-p', 'alpha:=0.0'], 'alpha'),
    (['-p', 'model:=M3'], 'M1 | M2'),
])
def test_a_bad_argument_is_one_line_and_exit_code_2(child_process, ros_domain, args, message):
    child = _start(child_process, 'sim', *args)
    out, _ = child.proc.communicate(timeout=30)
    code = child.proc.returncode
    assert code == 2, out
    errors = [line for line in out.splitlines() if line.startswith('sim: error: ')]
    assert len(errors) == 1 and message in errors[0], out
    assert 'Traceback' not in out


@pytest.mark.parametrize('node, key', [('sim', 'config_file'), ('controller', 'config_file'),
                                       ('controller', 'schedule_file')])
def test_a_file_that_is_not_text_is_refused_in_one_line(child_process, ros_domain, tmp_path,
                                                        node, key):
    junk = tmp_path / 'junk.yaml'
    junk.write_bytes(bytes(range(256)))
    child = _start(child_process, node, '-p', f'{key}:={junk}')
    out, _ = child.proc.communicate(timeout=30)
    assert child.proc.returncode == 2, out
    assert f'{node}: error: ' in out and 'UTF-8' in out and 'Traceback' not in out, out

"""The main job's launcher: simulator + controller as child processes, summary, clean stop."""
import math

import pytest

from drill_twin.errors import ConfigError
from drill_twin.apps.live import run_live


def test_live_run_summarises_and_stops_cleanly(ros_domain, tmp_path):
    reports = []
    duration, rate = 8.0, 100.0   # [s] simulated at factor 4: 2 s of wall time
    summary = run_live(duration=duration, real_time_factor=4.0, publish_rate=rate,
                       progress=reports.append, log_dir=tmp_path, domain_id=int(ros_domain))
    assert summary.exit_codes == {'sim': 0, 'controller': 0}, summary.format()
    assert not summary.interrupted
    # reliable QoS and a paused start: every tick from t = 0.01 s to the end arrives
    assert summary.samples == int(duration * rate) and summary.lost == 0, summary.format()
    assert summary.sim_time == pytest.approx(duration, abs=1e-6)
    m = summary.metrics
    assert m is not None, summary.note
    assert m.window[1] == pytest.approx(duration, abs=1e-6)
    for value in (m.omega_mean, m.T_mean, m.W_mean, m.d_mean, m.rop_mean):
        assert math.isfinite(value) and value > 0
    assert 'ticks_total' in summary.diagnostics   # the simulator's /diagnostics arrived
    assert reports and reports[-1].t <= duration and reports[-1].format()
    assert 'omega mean' in summary.format()
    assert (tmp_path / 'sim.log').read_text()
    # factor 4: the pacing's own account (never ahead of its deadlines; behind them by at most
    # max_catch_up, 0.1 s of the 2 s, unless it slipped: a host too busy, said and not judged)
    d = summary.diagnostics
    achieved = float(d['achieved_rtf_total'])
    assert achieved <= 4.0 * 1.002
    if int(d['slips_total']):
        pytest.skip(f'host saturated: {d["slips_total"]} slips, {d["overruns_total"]} overruns '
                    f'(achieved factor {achieved:.3f}); the pacing is not judged')
    assert achieved >= 4.0 * 2.0 / (2.0 + 0.1)


def test_bad_inputs_fail_before_anything_starts(tmp_path):
    with pytest.raises(ConfigError, match='duration'):
        run_live(duration=0.0)
    with pytest.raises(ConfigError, match='model'):
        run_live(duration=1.0, model='M3')
    with pytest.raises(ConfigError, match='schedule_file'):
        run_live(duration=1.0, schedule=tmp_path / 'missing.yaml')


def test_a_recording_as_fast_as_possible_is_complete(ros_domain, tmp_path):
    """At real-time factor 0 the simulator steps only as fast as the recorder writes (flow
    control on the recorder's ~/ack): the bag holds every state the run published (issue 13)."""
    from drill_twin.bag import bag_info
    duration, rate = 5.0, 100.0
    summary = run_live(duration=duration, real_time_factor=0.0, publish_rate=rate,
                       record=tmp_path / 'bag', log_dir=tmp_path / 'logs',
                       domain_id=int(ros_domain), sim_params={'model': 'M1'})
    assert summary.exit_codes == {'sim': 0, 'controller': 0, 'recorder': 0}, summary.format()
    counts = {t.name: t.message_count for t in bag_info(tmp_path / 'bag').topics}
    assert summary.samples == int(duration * rate)
    assert counts['/drill/joint_states'] == summary.samples
    assert counts['/drill/bit/depth_of_cut'] == summary.samples


def test_live_writes_a_progress_line_every_few_seconds_into_a_log(ros_domain, tmp_path):
    """Not a terminal (a log, CI): `drill-twin live` still says where it is, every 5 s."""
    import os
    import subprocess
    import sys
    env = {**os.environ, 'ROS_DOMAIN_ID': ros_domain}
    done = subprocess.run([sys.executable, '-m', 'drill_twin.cli', 'live', '--duration', '8',
                           '--no-record'], capture_output=True, text=True, timeout=120,
                          cwd=tmp_path, env=env)
    assert done.returncode == 0, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.startswith('live: t = ')]
    assert 1 <= len(lines) <= 2, done.stderr   # 8 s of real time, a line every 5 s
    assert 'omega mean' in done.stdout

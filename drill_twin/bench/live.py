"""Real-time benchmark of the simulator node (``drill-twin bench-live``): figures, not a test.

The simulator runs in a child process as in use (``python -m drill_twin.nodes.sim``), paused
until this process subscribes, then for `duration` seconds of simulated time. Figures:

- achieved real-time factor: the node's own (simulated time / wall time stepping) and the
  subscriber's (span of stamps / span of arrival times);
- overruns (ticks emitted more than one period late) and slips, from the node's /diagnostics;
- publish-interval jitter |interval - period / rtf|, p50 / p99 over the run (the node's
  histogram, 4.7 % bins) and p99 of the arrival intervals seen here;
- CPU % of one core of the simulator process (/proc/<pid>/stat), over the stepping time;
- resident size at 10 % of the run and at the end (/proc/<pid>/status), and their difference.
"""
from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

__all__ = ['BenchResult', 'run_benchmark']


@dataclass(frozen=True)
class BenchResult:
    """Figures of one benchmark run (SI units; percentages in %)."""

    duration: float               # simulated time run [s]
    model: str
    target_rtf: float
    publish_rate: float           # [Hz]
    achieved_rtf: float           # node: simulated / wall time stepping [-]
    achieved_rtf_subscriber: float  # subscriber: span of stamps / span of arrivals [-]
    ticks: int
    overruns: int
    overrun_percent: float
    slips: int
    jitter_p50: float             # node publish-interval jitter [s]
    jitter_p99: float             # [s]
    arrival_jitter_p99: float     # subscriber arrival-interval jitter [s]
    cpu_percent: float            # of one core, simulator process
    rss_start_mb: float           # at 10 % of the run [MB]
    rss_end_mb: float             # [MB]
    rss_growth_mb: float          # [MB]
    samples: int                  # joint_states received
    exit_code: Optional[int]

    def as_dict(self) -> dict:
        """Field names to values."""
        return asdict(self)

    def format(self) -> str:
        """Format a short report with the issue's goals."""
        ok = lambda good: 'ok' if good else 'MISSED'  # noqa: E731
        rtf_goal = abs(self.achieved_rtf - self.target_rtf) <= 0.005 * max(self.target_rtf, 1)
        rows = [
            ('run', f'{self.model}, {self.duration:g} s simulated at factor '
                    f'{self.target_rtf:g}, {self.publish_rate:g} Hz', ''),
            ('achieved real-time factor', f'{self.achieved_rtf:.4f} (subscriber '
                                          f'{self.achieved_rtf_subscriber:.4f})',
             f'goal +-0.005: {ok(rtf_goal)}'),
            ('overruns', f'{self.overruns} of {self.ticks} ticks ({self.overrun_percent:.3f} %), '
                         f'{self.slips} slips', f'goal < 0.1 %: {ok(self.overrun_percent < 0.1)}'),
            ('publish jitter p50 / p99', f'{1e3 * self.jitter_p50:.3f} / '
                                         f'{1e3 * self.jitter_p99:.3f} ms '
                                         f'(arrivals p99 {1e3 * self.arrival_jitter_p99:.3f} ms)',
             ''),
            ('CPU', f'{self.cpu_percent:.1f} % of one core',
             f'goal < 25 %: {ok(self.cpu_percent < 25)}'),
            ('resident size', f'{self.rss_start_mb:.1f} -> {self.rss_end_mb:.1f} MB '
                              f'({self.rss_growth_mb:+.2f} MB)',
             f'goal < 5 MB growth: {ok(self.rss_growth_mb < 5)}'),
            ('exit code', str(self.exit_code), ''),
        ]
        w = max(len(r[0]) for r in rows)
        return '\n'.join(f'{a:<{w}}  {b}' + (f'  [{c}]' if c else '') for a, b, c in rows)


def _cpu_seconds(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')   # utime + stime


def _rss_mb(pid: int) -> float:
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) * 1024 / 1e6
    return math.nan


def run_benchmark(duration: float = 60.0, real_time_factor: float = 1.0,
                  publish_rate: float = 100.0, model: Optional[str] = None,
                  config: Optional[str] = None,
                  progress: Optional[Callable[[float, float], None]] = None,
                  domain_id: Optional[int] = None, log_dir: Optional[str] = None,
                  startup_timeout: float = 30.0) -> BenchResult:
    """Run the simulator node for `duration` [s] of simulated time and measure it.

    Parameters
    ----------
    duration : float
        Simulated time [s]; 60 for the README figures, 600 for the memory check.
    real_time_factor : float
        Target factor (> 0) [-].
    publish_rate : float
        [Hz].
    model : {'M1', 'M2'}, optional
        Default: the config's (M2).
    config : path, optional
        Simulator parameter file.
    progress : callable, optional
        ``progress(t_sim, duration)`` about once per second.
    domain_id : int, optional
        DDS domain (default ROS_DOMAIN_ID); discovery stays on localhost.
    log_dir : path, optional
        Where the node log goes (default: a temporary directory).
    startup_timeout : float
        [s].

    Returns
    -------
    BenchResult
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from drill_twin.errors import ConfigError
    from drill_twin.interface.qos import MONITOR_QOS
    from drill_twin.model.params import load_params
    from drill_twin.pipeline.session import LiveError, LiveSession
    if not (math.isfinite(real_time_factor) and real_time_factor > 0):
        raise ConfigError('real_time_factor', real_time_factor, '> 0 for a real-time benchmark')
    params = {'start_paused': True, 'duration': float(duration),
              'real_time_factor': float(real_time_factor), 'publish_rate': float(publish_rate)}
    if model:
        params['model'] = model
    if config:
        params['config_file'] = str(Path(config).resolve())
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix='drill_twin_bench_'))
    stamp = lambda m: m.header.stamp.sec + m.header.stamp.nanosec * 1e-9  # noqa: E731
    diag = lambda m: {kv.key: kv.value for s in m.status for kv in s.values}  # noqa: E731
    watched = {'/bench/joint_states': (JointState, MONITOR_QOS, stamp),
               '/diagnostics': (DiagnosticArray, 10, diag)}
    with LiveSession([('sim', 'drill_twin.nodes.sim', params)], watched, namespace='/bench',
                     log_dir=log_dir, domain_id=domain_id) as session:
        mon, child = session.monitor, session.child('sim')
        rows = mon.records['/bench/joint_states']
        session.wait_ready(lambda: mon.matched('/bench/joint_states'), startup_timeout)
        cpu0 = _cpu_seconds(child.pid)
        session.resume()
        wall0 = session.t_resume
        rss_start, next_report = [math.nan], [wall0]

        def tick() -> None:
            t_sim = rows[-1][1] if rows else 0.0
            if math.isnan(rss_start[0]) and t_sim >= 0.1 * duration:
                rss_start[0] = _rss_mb(child.pid)
            if progress is not None and time.monotonic() >= next_report[0]:
                next_report[0] += 1.0
                progress(t_sim, duration)

        try:
            session.wait(lambda: bool(rows) and rows[-1][1] >= duration - 0.5 / publish_rate,
                         duration / real_time_factor * 1.2 + 30, tick)
        except LiveError as exc:
            raise LiveError(f'the run did not finish: {exc}') from None
        wall1 = rows[-1][0]
        cpu = _cpu_seconds(child.pid) - cpu0
        rss_end = _rss_mb(child.pid)
        rss_start = rss_start[0]
        n_diag = len(mon.records['/diagnostics'])
        mon.spin_until(lambda: len(mon.records['/diagnostics']) > n_diag + 1, 5.0)
        code = session.stop()['sim']
    d = mon.records['/diagnostics'][-1][1]
    walls = np.array([w for w, _ in rows])
    stamps = np.array([s for _, s in rows])
    arrival = np.abs(np.diff(walls) - 1.0 / (publish_rate * real_time_factor))
    ticks, overruns = int(d['ticks_total']), int(d['overruns_total'])
    return BenchResult(
        duration=duration, model=model or load_params(config).model, target_rtf=real_time_factor,
        publish_rate=publish_rate, achieved_rtf=float(d['achieved_rtf_total']),
        achieved_rtf_subscriber=float((stamps[-1] - stamps[0]) / (walls[-1] - walls[0])),
        ticks=ticks, overruns=overruns, overrun_percent=100.0 * overruns / max(ticks, 1),
        slips=int(d['slips_total']), jitter_p50=float(d['jitter_p50_total']),
        jitter_p99=float(d['jitter_p99_total']),
        arrival_jitter_p99=float(np.percentile(arrival, 99)),
        cpu_percent=100.0 * cpu / (wall1 - wall0), rss_start_mb=rss_start, rss_end_mb=rss_end,
        rss_growth_mb=rss_end - rss_start, samples=len(rows), exit_code=code)


if __name__ == '__main__':
    import sys
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
    print(run_benchmark(seconds, progress=lambda t, d: print(f'\r{t:7.1f} / {d:g} s', end='',
                                                             flush=True)).format())

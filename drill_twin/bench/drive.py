"""The drive loop over DDS (``drill-twin bench-drive``): latency and missed periods; figures.

The simulator (inertia drive) and the drive-controller node run in child processes as in use,
the simulator paused until everything is connected, then for `duration` seconds of simulated
time. Free-running at real time, the controller must answer each measurement within one control
period (the command of t_k holds from t_(k+1)); lockstep at real-time factor 0 shows how fast the
loop can go when the simulator waits for every command. Figures:

- control-loop latency p50 / p99: wall time from a measurement's publication in the simulator to
  the arrival of the command stamped for it (the simulator's own clock, both ends in one process);
- missed periods: free-running, periods whose newest command was older than one period; lockstep,
  periods stepped on a timeout;
- achieved real-time factor (span of stamps / span of arrivals of the measurements seen here) and
  the rate of control periods [1/s wall].
"""
from __future__ import annotations

import math
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable, Optional

import yaml

__all__ = ['DriveBenchResult', 'run_drive_benchmark']


@dataclass(frozen=True)
class DriveBenchResult:
    """Figures of one run of the drive loop (SI units)."""

    duration: float             # simulated time [s]
    law: str
    lockstep: bool
    target_rtf: float           # 0 = as fast as possible
    control_period: float       # [s]
    periods: int                # control periods stepped
    commands: int               # torque commands the simulator received
    missed: int                 # periods without a timely command
    latency_p50: float          # [s wall]
    latency_p99: float          # [s wall]
    achieved_rtf: float         # [-]
    periods_per_second: float   # [1/s wall]
    exit_codes: dict

    def as_dict(self) -> dict:
        """Field names to values."""
        return asdict(self)

    def format(self) -> str:
        """Format a short report."""
        mode = 'lockstep' if self.lockstep else 'free-running'
        rtf = 'as fast as possible' if self.target_rtf == 0 else f'at factor {self.target_rtf:g}'
        missed = 100.0 * self.missed / max(self.periods, 1)
        rows = [
            ('run', f'{self.law}, {mode}, {self.duration:g} s simulated {rtf}, control period '
                    f'{1e3 * self.control_period:.4g} ms'),
            ('control periods', f'{self.periods} stepped, {self.commands} commands received'),
            ('latency p50 / p99', f'{1e3 * self.latency_p50:.3f} / {1e3 * self.latency_p99:.3f} '
                                  'ms (measurement out -> its command in)'),
            ('missed periods', f'{self.missed} ({missed:.3f} %)'),
            ('achieved real-time factor', f'{self.achieved_rtf:.4f} '
                                          f'({self.periods_per_second:.0f} periods per second)'),
            ('exit codes', ', '.join(f'{k} {v}' for k, v in self.exit_codes.items())),
        ]
        w = max(len(r[0]) for r in rows)
        return '\n'.join(f'{a:<{w}}  {b}' for a, b in rows)


def run_drive_benchmark(duration: float = 20.0, lockstep: bool = False,
                        real_time_factor: float = 1.0, law: str = 'stiff_pi',
                        control_period: Optional[float] = None, config: Optional[str] = None,
                        progress: Optional[Callable[[float, float], None]] = None,
                        domain_id: Optional[int] = None, log_dir: Optional[str] = None,
                        startup_timeout: float = 30.0) -> DriveBenchResult:
    """Run the simulator and a drive controller for `duration` [s] simulated; measure the loop.

    `law` is a name of `control.laws.TORQUE_LAWS` with its published tuning;
    `real_time_factor` 0 runs as fast as the loop goes (lockstep only makes sense there);
    `control_period` [s] defaults to the simulator's. Everything is checked before a node starts.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from drill_twin.errors import ConfigError
    from drill_twin.interface.qos import MONITOR_QOS
    from drill_twin.interface.sim_params import SIM_NODE_SPECS
    from drill_twin.apps.live import check_drive
    from drill_twin.model.params import load_params
    from drill_twin.pipeline.session import LiveError, LiveSession
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError('duration', duration, 'a simulated time > 0 s')
    if not (math.isfinite(real_time_factor) and real_time_factor >= 0):
        raise ConfigError('real_time_factor', real_time_factor, '>= 0 (0: as fast as possible)')
    if control_period is None:
        control_period = SIM_NODE_SPECS['control_period'][0]
    SIM_NODE_SPECS['control_period'][1].check('control_period', control_period)
    SIM_NODE_SPECS['real_time_factor'][1].check('real_time_factor', real_time_factor)
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix='drill_twin_bench_drive_'))
    drive_file = log_dir / 'drive.yaml'
    drive_file.write_text(yaml.safe_dump({'law': law}))
    check_drive(drive_file, load_params(config), control_period)
    common = {'config_file': str(Path(config).resolve())} if config else {}
    sim = {**common, 'top_drive': 'inertia', 'lockstep': bool(lockstep), 'start': 'nominal',
           'start_paused': True, 'duration': float(duration), 'profile_rate': 0.0,
           'real_time_factor': float(real_time_factor), 'control_period': float(control_period),
           'stats_period': 0.5}
    ctl = {**common, 'drive_file': str(drive_file), 'control_period': float(control_period)}
    stamp = lambda m: m.header.stamp.sec + m.header.stamp.nanosec * 1e-9  # noqa: E731
    diag = lambda m: {kv.key: kv.value for s in m.status for kv in s.values}  # noqa: E731
    measurement, torque = '/bench/top_drive/measurement', '/bench/top_drive/torque_command'
    watched = {measurement: (JointState, MONITOR_QOS, stamp),
               '/diagnostics': (DiagnosticArray, 10, diag)}
    specs = [('sim', 'drill_twin.nodes.sim', sim),
             ('drive_controller', 'drill_twin.nodes.drive_controller', ctl)]
    with LiveSession(specs, watched, namespace='/bench', log_dir=log_dir,
                     domain_id=domain_id) as session:
        mon = session.monitor
        rows = mon.records[measurement]
        session.wait_ready(lambda: mon.matched(measurement)
                           and mon.node.count_subscribers(measurement) >= 2
                           and mon.node.count_publishers(torque) >= 1, startup_timeout)
        session.resume()
        next_report = [time.monotonic()]

        def tick() -> None:
            if progress is not None and time.monotonic() >= next_report[0]:
                next_report[0] += 1.0
                progress(rows[-1][1] if rows else 0.0, duration)

        limit = (duration / real_time_factor if real_time_factor else 10 * duration) * 1.5 + 30
        try:
            session.wait(lambda: bool(rows) and rows[-1][1] >= duration - control_period,
                         limit, tick)
        except LiveError as exc:
            raise LiveError(f'the run did not finish: {exc}') from None
        n_diag = len(mon.records['/diagnostics'])
        mon.spin_until(lambda: len(mon.records['/diagnostics']) > n_diag + 1, 5.0)
        codes = session.stop()
    d = next((r for _, r in reversed(mon.records['/diagnostics']) if 'control_periods' in r),
             None)
    if d is None:
        raise LiveError('the simulator sent no drive-loop diagnostics; logs: '
                        + ', '.join(session.logs.values()))
    num = lambda key: float(d[key]) if d[key] != 'n/a' else math.nan  # noqa: E731
    first = {}
    for wall, t in rows:
        first.setdefault(t, wall)
    stamps = sorted(first)
    span = first[stamps[-1]] - first[stamps[0]]
    periods = int(d['control_periods'])
    return DriveBenchResult(
        duration=duration, law=law, lockstep=bool(lockstep), target_rtf=real_time_factor,
        control_period=float(d['control_period']), periods=periods,
        commands=int(d['torque_commands']), missed=int(d['missed_periods_total']),
        latency_p50=num('control_latency_p50'), latency_p99=num('control_latency_p99'),
        achieved_rtf=(stamps[-1] - stamps[0]) / span if span > 0 else math.nan,
        periods_per_second=(len(stamps) - 1) / span if span > 0 else math.nan,
        exit_codes=codes)

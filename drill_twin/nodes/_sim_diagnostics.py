"""The simulator node's /diagnostics: one status, honest about what the stepping thread does.

ERROR when the node failed; WARN on overruns or slips, missed drive-loop periods, torque
commands dropped (a flood), a second publisher of a command topic or of the state, or a
lockstep drive loop that has waited more than `STUCK_AFTER` for a torque command (the message
then says so: "running" alone would hide a run that does not advance). Stamped with simulated
time, like every other topic of the twin. Its values also say what the node has heard and who
hears it: the last speed command filed (``speed_command_last``, also while paused) and, per topic
with any, the readers its writer has matched (``readers <topic>``): a client that must not miss
the first samples resumes the simulator once these show it.
"""
from __future__ import annotations

import math
import os
import time
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray

from drill_twin.interface import messages
from drill_twin.nodes._commands import PER_PERIOD

__all__ = ['SimDiagnostics', 'STUCK_AFTER']

STUCK_AFTER = 1.0   # [s wall] a lockstep wait longer than this is reported


class SimDiagnostics:
    """Build the simulator's /diagnostics message (module docstring).

    Parameters
    ----------
    node : rclpy.node.Node
        For its name and logger.
    parts : callable
        ``parts()`` -> dict with the node's pieces now: ``loop`` (`SteppingLoop`), ``drive``
        (`DriveLoop`), ``inbox`` (`CommandInbox`), ``flow`` (`FlowControl`), ``sim``
        (`Simulator`), ``state`` (str), ``rtf`` (the factor asked) [-] and ``readers`` (the
        values ``readers <topic>``, `StatePublisher.readers`).
    """

    def __init__(self, node: Any, parts: Callable[[], dict]) -> None:
        self._node, self._parts = node, parts
        self._mark = (time.monotonic(), time.process_time())
        self._dropped_mark = 0

    def message(self) -> DiagnosticArray:
        """Build the /diagnostics message now (its window: since the previous call)."""
        p = self._parts()
        loop, drive, inbox, sim, state = p['loop'], p['drive'], p['inbox'], p['sim'], p['state']
        s = loop.stats()
        wall, cpu = time.monotonic(), time.process_time()
        dwall, dcpu = wall - self._mark[0], cpu - self._mark[1]
        self._mark = (wall, cpu)
        missed = drive.missed_since()
        dropped, self._dropped_mark = inbox.dropped - self._dropped_mark, inbox.dropped
        conflicts = inbox.conflicts()
        stuck = drive.stuck(STUCK_AFTER) if state == 'running' else None
        warn = s.overruns or s.slips or missed or dropped or conflicts or stuck
        level = 2 if state.startswith('failed') else 1 if warn else 0
        text = state
        if stuck is not None:
            t_k, waited = stuck
            text = (f'running: lockstep waits at t = {t_k:.6f} s for a torque command since '
                    f'{waited:.1f} s ({inbox.rejected} commands rejected)')
        elif conflicts:
            text = f'{state}: more than one publisher on ' + ', '.join(conflicts)
        values = {
            'sim_time': sim.t, 'real_time_factor': p['rtf'],
            'achieved_rtf': s.achieved_rtf, 'achieved_rtf_total': s.achieved_rtf_total,
            'ticks': s.ticks, 'ticks_total': s.ticks_total, 'overruns': s.overruns,
            'overruns_total': s.overruns_total, 'slips_total': s.slips_total,
            'jitter_p50': s.jitter_p50, 'jitter_p99': s.jitter_p99, 'jitter_max': s.jitter_max,
            'jitter_p50_total': s.jitter_p50_total, 'jitter_p99_total': s.jitter_p99_total,
            'late_max': s.late_max, 'cpu_percent': 100.0 * dcpu / dwall if dwall > 0 else 0.0,
            'rss_mb': rss_mb(), 'node': self._node.get_fully_qualified_name(),
            'pid': os.getpid(), **inbox.values(),
            'ack_waits': p['flow'].waits, 'model': sim.params.model,
            **drive.values(),
            **p['readers'],
        }
        if s.overruns or s.slips:
            self._node.get_logger().warning(
                f'{s.overruns} overruns, {s.slips} slips in the last {dwall:.1f} s (late by up '
                f'to {1e3 * s.late_max:.1f} ms); achieved real-time factor {s.achieved_rtf:.4f}')
        if dropped:
            self._node.get_logger().warning(
                f'{dropped} torque commands dropped in the last {dwall:.1f} s (more than '
                f'{PER_PERIOD} for one control period: a flood)')
        # as diagnostic_updater: '<node name>: <task>', hardware_id 'none'; simulated time
        return messages.diagnostics_msg(f'{self._node.get_name()}: stepping', 'none', level,
                                        text, values, messages.stamp_of(sim.t))


def rss_mb() -> float:
    """Resident set size of this process [MB] (Linux /proc; NaN elsewhere)."""
    try:
        with open('/proc/self/statm') as f:
            pages = int(f.read().split()[1])
        import resource
        return pages * resource.getpagesize() / 1e6
    except (OSError, ValueError, IndexError):
        return math.nan

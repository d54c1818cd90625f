"""summary.md and summary.json of a sweep, and the progress line on stderr."""
from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Mapping

from drill_twin.apps.sweep.table import column_units
from drill_twin.pipeline.batch import json_ready

__all__ = ['Progress', 'write_summary', 'format_duration', 'KEY_METRICS']

KEY_METRICS = ('severity', 'stick_fraction', 'backward_fraction', 'bounce_fraction', 'rop_mean',
               'mse_mean', 'omega_mean', 'dominant_frequency_hz')


def format_duration(seconds: float) -> str:
    """E.g. '42 s', '3 min 05 s', '2 h 07 min'."""
    if not math.isfinite(seconds):
        return '?'
    s = int(round(seconds))
    if s < 60:
        return f'{s} s'
    if s < 3600:
        return f'{s // 60} min {s % 60:02d} s'
    return f'{s // 3600} h {s % 3600 // 60:02d} min'


class Progress:
    """Runs done, running and failed, with the rate and an ETA, on stderr.

    On a terminal the line is redrawn in place at most every 0.5 s; otherwise (a log file, CI) a
    line is written every `every` seconds and at the end.
    """

    def __init__(self, total: int, reused: int, enabled: bool = True, every: float = 10.0,
                 stream=None, label: str = 'sweep') -> None:
        self.stream = stream or sys.stderr
        self.label = label
        self.total, self.reused, self.enabled = total, reused, enabled
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.every = 0.5 if self.tty else every
        self.t0 = time.monotonic()
        self._last = -math.inf
        self.done = self.failed = self.running = self.lost = 0

    def line(self) -> str:
        """Return the progress text now."""
        elapsed = time.monotonic() - self.t0
        finished = self.reused + self.done
        rate = self.done / elapsed if elapsed > 0 and self.done else math.nan
        left = self.total - finished
        eta = left / rate if rate > 0 else math.nan
        earlier = f' ({self.reused} from before)' if self.reused else ''
        speed = f'{rate:.3g} runs/s' if math.isfinite(rate) else 'starting'
        lost = f', {self.lost} lost (task errors)' if self.lost else ''
        left -= self.lost
        return (f'{self.label}: {finished}/{self.total} runs done{earlier}, '
                f'{self.running} running, '
                f'{self.failed} failed{lost}; {speed}, elapsed {format_duration(elapsed)}, '
                f'ETA {format_duration(eta) if left > 0 else "0 s"}')

    def update(self, done: int, failed: int, running: int, lost: int = 0,
               force: bool = False) -> None:
        """Record the counts; redraw if it is time (or `force`)."""
        self.done, self.failed, self.running, self.lost = done, failed, running, lost
        now = time.monotonic()
        if not self.enabled or (not force and now - self._last < self.every):
            return
        self._last = now
        if self.tty:
            self.stream.write('\r' + self.line() + '\x1b[K')
        else:
            self.stream.write(self.line() + '\n')
        self.stream.flush()

    def finish(self) -> None:
        """Write the last line (and end the redrawn one)."""
        if not self.enabled:
            return
        self.update(self.done, self.failed, 0, self.lost, force=True)
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()


def _num(value: Any, spec: str = '.4g') -> str:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return str(value)
    return '–' if not math.isfinite(v) else format(v, spec)


def write_summary(spec, df, info: Mapping[str, Any], directory: str | Path) -> dict[str, Any]:
    """Write summary.json and summary.md into `directory`; return the JSON object."""
    directory = Path(directory)
    points = df[df['kind'] == 'point']
    runs = df[df['kind'] == 'run']
    failed = runs[runs['status'] == 'failed']
    metric_ranges = {}
    for m in KEY_METRICS:
        if m in points and points[m].notna().any():
            metric_ranges[m] = {'min': float(points[m].min()), 'max': float(points[m].max())}
    cols = (['case'] if spec.cases else []) + list(spec.varied)
    point_list = []
    for _, row in points.iterrows():
        item = {c: (row[c].item() if hasattr(row[c], 'item') else row[c]) for c in cols}
        item.update(point=int(row['point']), n_ok=int(row['n_ok']),
                    n_failed=int(row['n_failed']), n_stick=int(row['n_stick']),
                    growth_rate=float(row['growth_rate']))
        item.update({m: float(row[m]) for m in KEY_METRICS if m in row})
        point_list.append(item)
    summary = {
        'name': spec.name, 'spec': str(spec.path), 'spec_resolved': spec.resolved(),
        'points': len(spec.points), 'runs_per_point': spec.runs_per_point,
        'runs_total': len(spec.runs), **dict(info),
        'runs_in_table': int(len(runs)), 'runs_ok': int((runs['status'] == 'ok').sum()),
        'runs_failed': int(len(failed)),
        'run_wall_time_total_s': float(runs['wall_time_s'].sum()),
        'run_cpu_time_total_s': float(runs['cpu_time_s'].sum()),
        'failures': [{'point': int(r['point']), 'run': int(r['run']), 'error': r['error']}
                     for _, r in failed.head(50).iterrows()],
        'units': column_units(['case', *spec.varied, *KEY_METRICS, 'growth_rate']),
        'metric_ranges_over_points': metric_ranges,
        'point_means': point_list,
    }
    (directory / 'summary.json').write_text(json.dumps(json_ready(summary), indent=2) + '\n')
    lines = [f'# Sweep: {spec.name}', '']
    if spec.description:
        lines += [spec.description, '']
    lines += [
        f'- spec: `{spec.path}`, {len(spec.points)} points x {spec.runs_per_point} runs = '
        f'{len(spec.runs)} runs of {spec.duration:g} s from the {spec.start} state '
        f'(relative perturbation {spec.perturbation:g}, seeds {spec.seed}..'
        f'{spec.seed + spec.runs_per_point - 1})',
        f'- engine: {info.get("engine", "?")}',
        f'- this session: {info.get("computed", 0)} runs computed, {info.get("reused", 0)} '
        f'reused from earlier sessions, wall time {format_duration(info.get("wall_time_s", 0))}'
        + (f', {info["runs_per_s"]:.3g} runs/s, {info["sim_s_per_wall_s"]:.3g} simulated s per '
           'wall s' if info.get('runs_per_s') else ''),
        f'- in the table: {len(runs)} runs, {len(failed)} failed; their own wall time adds up '
        f'to {format_duration(float(runs["wall_time_s"].sum()))} '
        f'(CPU {format_duration(float(runs["cpu_time_s"].sum()))}) over all sessions'
        + ('' if info.get('complete') else ' (**incomplete**: run the same command to resume)'),
        *([f'- **{info["lost"]} runs lost** to task errors (not journalled; a rerun retries '
           f'them): {"; ".join(info.get("lost_errors", []))}'] if info.get('lost') else []),
        f'- table: `{info.get("table", "sweep.parquet")}` — '
        f'`pandas.read_parquet("{info.get("table", "sweep.parquet")}")`; journal `runs.csv`',
        '',
    ]
    if metric_ranges:
        lines += ['| metric (point means) | min | max |', '|---|---|---|']
        lines += [f'| {m} | {_num(r["min"])} | {_num(r["max"])} |'
                  for m, r in metric_ranges.items()]
        lines.append('')
    if len(point_list):
        shown = point_list[:200]
        head = cols + ['runs ok', 'stick runs', 'severity', 'stick fraction', 'ROP [m/h]',
                       'MSE [MPa]', 'growth rate [1/s]']
        lines += ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
        for p in shown:
            lines.append('| ' + ' | '.join(
                [_num(p[c]) for c in cols]
                + [f'{p["n_ok"]}', f'{p["n_stick"]}', _num(p.get('severity')),
                   _num(p.get('stick_fraction')), _num(3600 * p.get('rop_mean', math.nan)),
                   _num(1e-6 * p.get('mse_mean', math.nan)), _num(p['growth_rate'], '.3g')])
                + ' |')
        if len(point_list) > len(shown):
            lines.append(f'\n({len(point_list) - len(shown)} more points in the table)')
        lines.append('')
    if len(failed):
        lines += ['## Failed runs', '']
        lines += [f'- point {int(r["point"])}, run {int(r["run"])}: {r["error"]}'
                  for _, r in failed.head(50).iterrows()]
        lines.append('')
    for path in info.get('maps', []):
        lines += [f'![{Path(path).stem}]({Path(path).name})', '']
    (directory / 'summary.md').write_text('\n'.join(lines))
    return summary

"""The sweep's results on disk: an append-only journal of runs, and the tidy table built from it.

`runs.csv` (the journal) gets one line per finished run, flushed and fsync'd as the run comes back,
keyed by the run's content hash: it is what makes a sweep resumable (a run whose key is in it is not
run again) and what survives a SIGKILL (a torn last line is dropped on the next start). Floats are
written with repr, so they read back bit for bit.

`sweep.parquet` (the table) is rebuilt from the journal and the spec, never from memory, so a
resumed sweep and an uninterrupted one give equal tables: one row per run (``kind == 'run'``) and
one per point (``kind == 'point'``) with the mean (in the metric's own column), ``_std`` (sample
standard deviation), ``_sem`` (standard error), ``_min`` and ``_max`` of every metric over the
point's successful runs, and the regime counts. Open it with
``pandas.read_parquet('DIR/sweep.parquet')``.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from pathlib import Path
from typing import Any, Iterable, Mapping

from drill_twin.apps.sweep import run as core
from drill_twin.apps.sweep.spec import SweepSpec, SpecError

__all__ = ['Journal', 'build_table', 'write_table', 'column_units', 'JOURNAL', 'TABLE', 'REGIMES',
           'STAT_SUFFIXES', 'regime_of']

JOURNAL = 'runs.csv'
TABLE = 'sweep.parquet'
_FIXED = ['key', 'seed', 'perturbation', 'status', 'error', 'wall_time_s', 'cpu_time_s',
          'kernel_time_s', 'worker', 'finished_at']
REGIMES = ('stick', 'backward', 'bounce')   # a run is in a regime when its fraction is > 0
STAT_SUFFIXES = ('', '_std', '_sem', '_min', '_max')
# columns that say how and where a run ran, not what it gave (they differ between engines)
COST_COLUMNS = ('wall_time_s', 'cpu_time_s', 'kernel_time_s', 'worker', 'finished_at')


def _text(value: Any) -> str:
    if isinstance(value, float):
        return repr(value)
    return '' if value is None else str(value)


def _float(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


class Journal:
    """The append-only CSV of finished runs in an output directory.

    Creating it reads what earlier sessions finished (dropping a torn last line, as a SIGKILL can
    leave) and writes nothing; `open` repairs the file if needed and opens it for appending;
    `record` writes a batch of results and fsyncs.
    """

    def __init__(self, directory: Path) -> None:
        self.path = Path(directory) / JOURNAL
        self.columns = _FIXED + core.metric_names()
        self.rows: dict[str, dict[str, str]] = {}
        self._file = None
        self._repair = False
        if self.path.exists():
            self._load()

    def open(self) -> None:
        """Open for appending (creating the file with its header, or repairing it, first)."""
        if self._repair:
            self._rewrite()
        self._file = open(self.path, 'a', newline='', encoding='utf-8')
        if self.path.stat().st_size == 0:
            self._write([self.columns])

    def _load(self) -> None:
        data = self.path.read_bytes()
        keep = data if data.endswith(b'\n') or not data else data[:data.rfind(b'\n') + 1]
        reader = csv.reader(io.StringIO(keep.decode('utf-8', errors='replace')))
        header = next(reader, None)
        good: list[list[str]] = []
        for line in reader:
            if header and len(line) == len(header):
                good.append(line)
        if header is None:
            self._repair = True
            return
        for line in good:
            row = dict(zip(header, line))
            if row.get('key'):
                self.rows[row['key']] = row
        self._repair = (header != self.columns or len(keep) != len(data)
                        or len(good) != keep.count(b'\n') - 1)

    def _rewrite(self) -> None:
        """Write the journal again in the current columns (after a torn line or a new metric)."""
        tmp = self.path.with_suffix('.csv.tmp')
        with open(tmp, 'w', newline='', encoding='utf-8') as f:
            w = csv.writer(f)
            w.writerow(self.columns)
            for row in self.rows.values():
                w.writerow([row.get(c, '') for c in self.columns])
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)

    def _write(self, lines: Iterable[list[str]]) -> None:
        buf = io.StringIO()
        csv.writer(buf).writerows(lines)
        self._file.write(buf.getvalue())
        self._file.flush()
        os.fsync(self._file.fileno())

    def done(self, retry_failed: bool = False) -> set[str]:
        """Keys of the runs already finished (failed ones too unless `retry_failed`)."""
        return {k for k, r in self.rows.items() if not (retry_failed and r['status'] != 'ok')}

    def record(self, results: list[Mapping[str, Any]], seeds: Mapping[str, tuple[int, float]]):
        """Append finished runs (result dicts of `run.run_tasks`) and fsync."""
        lines, now = [], time.time()
        for result in results:
            seed, pert = seeds[result['key']]
            row = {**{k: result.get(k) for k in self.columns}, 'seed': seed,
                   'perturbation': pert, 'finished_at': now}
            text = {c: _text(row.get(c)) for c in self.columns}
            text['error'] = text['error'].replace('\n', ' ')
            self.rows[result['key']] = text
            lines.append([text[c] for c in self.columns])
        if lines:
            self._write(lines)

    def close(self) -> None:
        """Close the file (everything recorded is already on disk)."""
        if self._file is not None:
            self._file.close()
            self._file = None


def regime_of(row: Mapping[str, float]) -> str:
    """'smooth', or the regimes a run visited joined by '+', e.g. 'stick+backward'."""
    found = [r for r in REGIMES if row.get(f'{r}_fraction', 0.0) > 0.0]
    return '+'.join(found) if found else 'smooth'


def build_table(spec: SweepSpec, journal: Journal, growth: Mapping[int, float] | None = None):
    """Build the tidy table (a DataFrame): the spec's runs found in the journal, and its points."""
    import pandas as pd

    metrics = core.metric_names()
    rows = []
    by_point: dict[int, list[dict[str, Any]]] = {}
    for r in spec.runs:
        found = journal.rows.get(r.task.key)
        if found is None:
            continue
        row = _run_row(spec, r, found, metrics)
        rows.append(row)
        by_point.setdefault(r.point, []).append(row)
    point_rows = [_point_row(spec, point, by_point[point.index], metrics, growth)
                  for point in spec.points if by_point.get(point.index)]
    front = ['kind', 'point', 'run'] + (['case'] if spec.cases else []) + list(spec.varied)
    counts = ['n_runs', 'n_done', 'n_ok', 'n_failed'] + [f'n_{r}' for r in REGIMES] + ['n_smooth']
    stats = [m + s for m in metrics for s in STAT_SUFFIXES]
    columns = front + ['key', 'seed', 'perturbation', 'status', 'error', 'regime'] + counts + \
        stats + ['growth_rate'] + list(COST_COLUMNS)
    df = pd.DataFrame(rows + point_rows, columns=columns)
    for c in ['run', 'seed'] + counts:
        df[c] = df[c].astype('Int64')
    for c in ['kind', 'case', 'key', 'status', 'error', 'regime', 'worker']:
        if c in df:
            df[c] = df[c].astype('string')
    return df


def _run_row(spec: SweepSpec, r, found: dict[str, str], metrics: list[str]) -> dict[str, Any]:
    """Build the table row of one finished run (`found`: its journal line)."""
    point = spec.points[r.point]
    row: dict[str, Any] = {'kind': 'run', 'point': r.point, 'run': r.run}
    if spec.cases:
        row['case'] = point.case
    row.update(point.values)
    ok = found['status'] == 'ok'
    row.update(key=r.task.key, seed=r.seed, perturbation=r.perturbation,
               status=found['status'], error=found['error'] or None)
    for m in metrics:
        row[m] = _float(found.get(m, '')) if ok else math.nan
    row['regime'] = regime_of(row) if ok else None
    for c in ('wall_time_s', 'cpu_time_s', 'kernel_time_s'):
        row[c] = _float(found.get(c, ''))
    row['worker'] = found.get('worker') or None
    row['finished_at'] = _float(found.get('finished_at', ''))
    return row


def _point_row(spec: SweepSpec, point, done: list[dict[str, Any]], metrics: list[str],
               growth: dict[int, float] | None) -> dict[str, Any]:
    """Build the table row of one point: counts and statistics over its finished runs `done`."""
    ok = [r for r in done if r['status'] == 'ok']
    row: dict[str, Any] = {'kind': 'point', 'point': point.index, 'run': None}
    if spec.cases:
        row['case'] = point.case
    row.update(point.values)
    row.update(n_runs=spec.runs_per_point, n_done=len(done), n_ok=len(ok),
               n_failed=len(done) - len(ok))
    for regime in REGIMES:
        row[f'n_{regime}'] = sum(1 for r in ok if regime in r['regime'].split('+'))
    row['n_smooth'] = sum(1 for r in ok if r['regime'] == 'smooth')
    for m in metrics:
        row.update(_stats(m, [r[m] for r in ok]))
    row['growth_rate'] = (growth or {}).get(point.index, math.nan)
    row['wall_time_s'] = float(sum(r['wall_time_s'] for r in done))
    row['cpu_time_s'] = float(sum(r['cpu_time_s'] for r in done))
    return row


def _stats(m: str, values: list[float]) -> dict[str, float]:
    """Mean (as `m`), sample std, sem, min and max of the finite `values` (NaN without)."""
    import numpy as np

    x = np.array(values, dtype=float)
    x = x[np.isfinite(x)]
    n = x.size
    std = float(x.std(ddof=1)) if n > 1 else math.nan
    return {m: float(x.mean()) if n else math.nan, m + '_std': std,
            m + '_sem': std / math.sqrt(n) if n > 1 else math.nan,
            m + '_min': float(x.min()) if n else math.nan,
            m + '_max': float(x.max()) if n else math.nan}


def column_units(columns) -> dict[str, str]:
    """Return the SI unit of each table column that has one.

    Metrics (and their _std, _sem, _min, _max), parameters (the axes), times, the growth rate.
    """
    from drill_twin.analysis.results import METRIC_UNITS
    from drill_twin.model.params import SPECS

    out = {}
    for c in columns:
        base = c
        for suffix in ('_std', '_sem', '_min', '_max'):
            if c.endswith(suffix) and c[:-len(suffix)] in METRIC_UNITS:
                base = c[:-len(suffix)]
        if base in METRIC_UNITS:
            out[c] = METRIC_UNITS[base]
        elif c in SPECS and SPECS[c].unit:
            out[c] = SPECS[c].unit
        elif c.endswith('_time_s'):
            out[c] = 's'
        elif c == 'growth_rate':
            out[c] = '1/s'
    return out


def write_table(df, directory: Path) -> Path:
    """Write the table as Parquet, atomically (a reader never sees half a file).

    The units go into the schema: each field's metadata ``unit`` and the table's
    ``drill_twin.units`` (a JSON object column -> unit), read back by
    ``pyarrow.parquet.read_schema(path)``.
    """
    path = Path(directory) / TABLE
    tmp = path.with_name(path.name + '.tmp')
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq

        units = column_units(df.columns)
        table = pa.Table.from_pandas(df, preserve_index=False)
        fields = [f.with_metadata({'unit': units[f.name]}) if f.name in units else f
                  for f in table.schema]
        meta = {**(table.schema.metadata or {}), b'drill_twin.units': json.dumps(units).encode()}
        pq.write_table(table.cast(pa.schema(fields, metadata=meta)), tmp)
    except ImportError as exc:
        raise SpecError(f'writing {path} needs pandas and pyarrow ({exc})') from None
    os.replace(tmp, path)
    return path

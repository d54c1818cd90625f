"""Run a validated sweep: what is missing from the journal, on an engine, into the output directory.

Order of business: the spec is already valid and every point's parameters built (spec.py); then
the output directory is checked, the journal read, the engine started (a scheduler that cannot be
reached is an error here, before any run), and only the runs whose keys the journal lacks are sent.
Results are journalled as they come back; the table is rewritten every few seconds and at the end,
then the maps and the summary. Ctrl-C (or SIGTERM) stops the workers at once, keeps what is done,
writes the table and raises `Interrupted`.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from drill_twin.apps.sweep import run as core
from drill_twin.apps.sweep.engines import BatchSizer, Engine
from drill_twin.apps.sweep.spec import Spec, SpecError
from drill_twin.apps.sweep.summary import Progress, write_summary
from drill_twin.apps.sweep.table import JOURNAL, Journal, build_table, write_table

__all__ = ['Interrupted', 'check_out_dir', 'run_sweep', 'TABLE_EVERY']

TABLE_EVERY = 5.0   # [s] between rewrites of the table while the sweep runs
_TICK = 0.5         # [s] the longest wait for a result before the progress line is redrawn


class Interrupted(KeyboardInterrupt):
    """The sweep was stopped; `done` of `total` runs are on disk."""

    def __init__(self, done: int, total: int, out: Path) -> None:
        super().__init__(f'{done} of {total} runs are in {out / JOURNAL}')
        self.done, self.total, self.out = done, total, out


def check_out_dir(out: Path) -> None:
    """Refuse a directory that holds something other than a sweep's output."""
    if out.exists() and not out.is_dir():
        raise SpecError(f'--out {out}: exists and is not a directory')
    if out.is_dir() and any(out.iterdir()) and not (out / JOURNAL).exists():
        raise SpecError(f'--out {out}: exists, is not empty and holds no {JOURNAL} (not a sweep '
                        'output directory); pick another --out')


def _write_spec(spec: Spec, out: Path) -> None:
    import yaml

    text = yaml.safe_dump(spec.resolved(), sort_keys=False, default_flow_style=None, width=100)
    (out / 'spec.yaml').write_text(f'# the sweep as last run into this directory ({spec.path})\n'
                                   + text)


def run_sweep(spec: Spec, out: str | Path, engine: Engine, *, batch: int | None = None,
              retry_failed: bool = False, maps: bool = True, progress: bool = True
              ) -> dict[str, Any]:
    """Compute what `out` lacks of `spec` on `engine`; return the summary (as summary.json).

    Raises
    ------
    SpecError
        The output directory is not a sweep's, or the engine cannot start.
    Interrupted
        Ctrl-C or SIGTERM: the workers are stopped, the finished runs kept, the table written.
    """
    import pandas  # noqa: F401 (fail before any run if the table cannot be written)
    import pyarrow  # noqa: F401

    out = Path(out)
    check_out_dir(out)
    journal = Journal(out)   # reads what is done; writes nothing yet
    seeds = {r.task.key: (r.seed, r.perturbation) for r in spec.runs}
    done_keys = journal.done(retry_failed)
    todo, seen = [], set()
    for r in spec.runs:
        if r.task.key not in done_keys and r.task.key not in seen:
            seen.add(r.task.key)
            todo.append(r.task)
    total = len(seeds)
    reused = total - len(todo)
    growth = {p.index: core.growth_rate(p.params) for p in spec.points}
    t_start = time.monotonic()
    computed = failed = lost = 0
    lost_errors: list[str] = []
    bar = Progress(total, reused, enabled=progress)
    info: dict[str, Any] = {'out': str(out), 'table': str(out / 'sweep.parquet'),
                            'journal': str(out / JOURNAL)}
    started = False
    try:
        if todo:
            engine.start()   # an engine that cannot start fails here, before anything is written
            started = True
        t_compute = last_result = time.monotonic()
        info['startup_s'] = t_compute - t_start
        out.mkdir(parents=True, exist_ok=True)
        journal.open()
        info['engine'] = engine.describe() if started else 'none (nothing to compute)'
        _write_spec(spec, out)
        slots = engine.slots if started else 0
        sizer = BatchSizer(slots, batch or spec.batch)
        queue = list(reversed(todo))   # taken from the end: pop() is cheap
        tasks_sent = biggest = 0

        def feed() -> None:   # keep every worker slot busy, plus one task queued for each
            nonlocal tasks_sent, biggest
            while queue and engine.in_flight() < 2 * slots:
                size = sizer.next(len(queue), queue[-1])
                engine.submit([queue.pop() for _ in range(size)])
                tasks_sent += 1
                biggest = max(biggest, size)

        failed_before = sum(1 for r in spec.runs if r.task.key in journal.rows
                            and journal.rows[r.task.key]['status'] != 'ok'
                            and r.task.key in done_keys)
        bar.update(0, failed_before, 0, force=True)
        last_table = time.monotonic()
        feed()
        while engine.in_flight():
            for tasks, results in engine.finished(_TICK):
                if isinstance(results, BaseException):
                    # the task, not a run, failed (a worker that cannot import drill_twin, a
                    # task that killed its workers): nothing is journalled, a rerun retries
                    text = str(results).strip().splitlines()
                    lost += len(tasks)
                    lost_errors.append(f'{type(results).__name__}: {text[0]}' if text
                                       else type(results).__name__)
                else:
                    journal.record(results, seeds)
                    sizer.observe(results)
                    computed += len(results)
                    failed += sum(1 for r in results if r['status'] != 'ok')
                last_result = time.monotonic()
            feed()
            bar.update(computed, failed_before + failed, engine.running(), lost)
            if time.monotonic() - last_table > TABLE_EVERY:
                write_table(build_table(spec, journal, growth), out)
                last_table = time.monotonic()
    except KeyboardInterrupt:
        engine.close(interrupted=True)
        bar.finish()
        journal.close()
        if out.is_dir():
            df = build_table(spec, journal, growth)
            write_table(df, out)
            info.update(computed=computed, reused=reused, complete=False, interrupted=True,
                        lost=lost, wall_time_s=time.monotonic() - t_start, maps=[])
            info.setdefault('engine', engine.describe())
            write_summary(spec, df, info, out)
        raise Interrupted(reused + computed, total, out) from None
    except BaseException:
        engine.close(interrupted=True)
        journal.close()
        raise
    if started:
        engine.close()
    bar.finish()
    journal.close()
    wall = time.monotonic() - t_start
    df = build_table(spec, journal, growth)
    info['table'] = str(write_table(df, out))
    info['compute_s'] = last_result - t_compute
    info.update(tasks=tasks_sent, batch=biggest, slots=slots)
    info.update(computed=computed, reused=reused, failed_this_session=failed, wall_time_s=wall,
                runs_per_s=computed / wall if computed and wall > 0 else None,
                sim_s_per_wall_s=computed * spec.duration / wall if computed and wall > 0
                else None, complete=lost == 0, interrupted=False, lost=lost,
                lost_errors=sorted(set(lost_errors))[:10])
    info['maps'] = [str(p) for p in (_draw(spec, df, out) if maps else [])]
    return write_summary(spec, df, info, out)


def _draw(spec: Spec, df, out: Path) -> list[Path]:
    from drill_twin.apps.sweep.maps import draw_maps

    return draw_maps(spec, df, out)

"""Run a validated sweep: what is missing from the journal, on an engine, into the output directory.

Order of business: the spec is already valid and every point's parameters built (spec.py); then
the output directory is checked, the journal read, the engine started (a scheduler that cannot be
reached is an error here, before any run), and only the runs whose keys the journal lacks are sent.
Results are journalled as they come back; the table is rewritten every few seconds and at the end,
then the maps and the summary. Ctrl-C (or SIGTERM) stops the workers at once, keeps what is done,
writes the table and raises `Interrupted`. The output directory is locked for the whole session
(`OutLock`): a second sweep into it is refused, naming the first one's PID.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from drill_twin.apps.sweep import run as core
from drill_twin.apps.sweep.engines import BatchSizer, Engine
from drill_twin.apps.sweep.spec import SweepSpec, SpecError
from drill_twin.apps.sweep.summary import Progress, write_summary
from drill_twin.apps.sweep.table import JOURNAL, Journal, build_table, write_table

__all__ = ['Interrupted', 'check_out_dir', 'run_sweep', 'OutLock', 'TABLE_EVERY', 'LOCK']

TABLE_EVERY = 5.0   # [s] between rewrites of the table while the sweep runs
_TICK = 0.5         # [s] the longest wait for a result before the progress line is redrawn


class Interrupted(KeyboardInterrupt):
    """The sweep was stopped; `done` of `total` runs are on disk."""

    def __init__(self, done: int, total: int, out: Path) -> None:
        super().__init__(f'{done} of {total} runs are in {out / JOURNAL}')
        self.done, self.total, self.out = done, total, out


LOCK = '.sweep.lock'   # in the output directory: held (flock) by the sweep writing there


def check_out_dir(out: Path) -> None:
    """Refuse a directory that holds something other than a sweep's output."""
    if out.exists() and not out.is_dir():
        raise SpecError(f'--out {out}: exists and is not a directory')
    if (out.is_dir() and any(p.name != LOCK for p in out.iterdir())
            and not (out / JOURNAL).exists()):
        raise SpecError(f'--out {out}: exists, is not empty and holds no {JOURNAL} (not a sweep '
                        'output directory); pick another --out')


class OutLock:
    """An exclusive lock on an output directory: a second sweep into it is refused, by PID.

    ``fcntl.flock`` on DIR/.sweep.lock, which holds the owner's PID: the kernel releases it when
    the owner ends, however it ends (SIGKILL included), so a stale file never blocks a resume.
    A directory created only for the lock is removed again if nothing else was written.
    """

    def __init__(self, out: Path) -> None:
        import fcntl
        import os

        self.out, self._created = out, not out.exists()
        try:
            out.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise SpecError(f'--out {out}: cannot be written ({exc.strerror})') from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            owner = os.pread(self._fd, 32, 0).decode(errors='replace').strip() or '?'
            os.close(self._fd)
            raise SpecError(f'--out {out}: another sweep (pid {owner}) is writing there; wait '
                            'for it to finish (then the same command resumes) or pick another '
                            '--out') from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f'{os.getpid()}\n'.encode(), 0)

    def release(self) -> None:
        """Unlock; remove the lock file (and the directory if the lock alone made it)."""
        import os

        if self._fd < 0:
            return
        (self.out / LOCK).unlink(missing_ok=True)
        os.close(self._fd)
        self._fd = -1
        if self._created:
            try:
                self.out.rmdir()   # only if empty
            except OSError:
                pass


def _write_spec(spec: SweepSpec, out: Path) -> None:
    import yaml

    text = yaml.safe_dump(spec.resolved(), sort_keys=False, default_flow_style=None, width=100)
    (out / 'spec.yaml').write_text(f'# the sweep as last run into this directory ({spec.path})\n'
                                   + text)


def run_sweep(spec: SweepSpec, out: str | Path, engine: Engine, *, batch: int | None = None,
              retry_failed: bool = False, maps: bool = True, progress: bool = True
              ) -> dict[str, Any]:
    """Compute what `out` lacks of `spec` on `engine`; return the summary (as summary.json).

    Raises
    ------
    SpecError
        The output directory is not a sweep's, another sweep writes there, or the engine cannot
        start.
    Interrupted
        Ctrl-C or SIGTERM: the workers are stopped, the finished runs kept, the table written.
    """
    import pandas  # noqa: F401 (fail before any run if the table cannot be written)
    import pyarrow  # noqa: F401

    out = Path(out)
    check_out_dir(out)
    lock = OutLock(out)
    try:
        return _Session(spec, out, engine, batch, retry_failed, progress).run(maps)
    finally:
        lock.release()


class _Session:
    """One sweep session into a locked output directory (`run_sweep`)."""

    def __init__(self, spec: SweepSpec, out: Path, engine: Engine, batch: int | None,
                 retry_failed: bool, progress: bool) -> None:
        self.spec, self.out, self.engine, self.batch = spec, out, engine, batch
        self.journal = Journal(out)   # reads what is done; writes nothing yet
        self.seeds = {r.task.key: (r.seed, r.perturbation) for r in spec.runs}
        self.done_keys = self.journal.done(retry_failed)
        self.todo, seen = [], set()
        for r in spec.runs:
            if r.task.key not in self.done_keys and r.task.key not in seen:
                seen.add(r.task.key)
                self.todo.append(r.task)
        self.total = len(self.seeds)
        self.reused = self.total - len(self.todo)
        self.growth = {p.index: core.growth_rate(p.params) for p in spec.points}
        self.t_start = time.monotonic()
        self.computed = self.failed = self.lost = 0
        self.lost_errors: list[str] = []
        self.bar = Progress(self.total, self.reused, enabled=progress)
        self.info: dict[str, Any] = {'out': str(out), 'table': str(out / 'sweep.parquet'),
                                     'journal': str(out / JOURNAL)}
        self.started = False
        self.tasks_sent = self.biggest = self.slots = 0
        self.t_compute = self.last_result = self.t_start

    def run(self, maps: bool) -> dict[str, Any]:
        """Compute, then write the table, the maps and the summary."""
        try:
            self._compute()
        except KeyboardInterrupt:
            self._interrupted()
        except BaseException:
            self.engine.close(interrupted=True)
            self.journal.close()
            raise
        return self._finish(maps)

    def _compute(self) -> None:
        spec, engine, journal = self.spec, self.engine, self.journal
        if self.todo:
            engine.start()   # an engine that cannot start fails here, before anything is written
            self.started = True
        self.t_compute = self.last_result = time.monotonic()
        self.info['startup_s'] = self.t_compute - self.t_start
        journal.open()
        self.info['engine'] = engine.describe() if self.started else 'none (nothing to compute)'
        _write_spec(spec, self.out)
        self.slots = engine.slots if self.started else 0
        sizer = BatchSizer(self.slots, self.batch or spec.batch)
        queue = list(reversed(self.todo))   # taken from the end: pop() is cheap

        def feed() -> None:   # keep every worker slot busy, plus one task queued for each
            while queue and engine.in_flight() < 2 * self.slots:
                size = sizer.next(len(queue), queue[-1])
                engine.submit([queue.pop() for _ in range(size)])
                self.tasks_sent += 1
                self.biggest = max(self.biggest, size)

        failed_before = sum(1 for r in spec.runs if r.task.key in journal.rows
                            and journal.rows[r.task.key]['status'] != 'ok'
                            and r.task.key in self.done_keys)
        self.bar.update(0, failed_before, 0, force=True)
        last_table = time.monotonic()
        feed()
        while engine.in_flight():
            for tasks, results in engine.finished(_TICK):
                self._take(tasks, results, sizer)
            feed()
            self.bar.update(self.computed, failed_before + self.failed, engine.running(),
                            self.lost)
            if time.monotonic() - last_table > TABLE_EVERY:
                write_table(build_table(spec, journal, self.growth), self.out)
                last_table = time.monotonic()

    def _take(self, tasks, results, sizer: BatchSizer) -> None:
        if isinstance(results, BaseException):
            # the task, not a run, failed (a worker that cannot import drill_twin, a task that
            # killed its workers): nothing is journalled, a rerun retries
            text = str(results).strip().splitlines()
            self.lost += len(tasks)
            self.lost_errors.append(f'{type(results).__name__}: {text[0]}' if text
                                    else type(results).__name__)
        else:
            self.journal.record(results, self.seeds)
            sizer.observe(results)
            self.computed += len(results)
            self.failed += sum(1 for r in results if r['status'] != 'ok')
        self.last_result = time.monotonic()

    def _interrupted(self) -> None:
        spec, out = self.spec, self.out
        self.engine.close(interrupted=True)
        self.bar.finish()
        self.journal.close()
        if (out / JOURNAL).exists():
            df = build_table(spec, self.journal, self.growth)
            write_table(df, out)
            self.info.update(computed=self.computed, reused=self.reused, complete=False,
                             interrupted=True, lost=self.lost,
                             wall_time_s=time.monotonic() - self.t_start, maps=[])
            self.info.setdefault('engine', self.engine.describe())
            write_summary(spec, df, self.info, out)
        raise Interrupted(self.reused + self.computed, self.total, out) from None

    def _finish(self, maps: bool) -> dict[str, Any]:
        spec, out, info = self.spec, self.out, self.info
        if self.started:
            self.engine.close()
        self.bar.finish()
        self.journal.close()
        wall = time.monotonic() - self.t_start
        computed = self.computed
        df = build_table(spec, self.journal, self.growth)
        info['table'] = str(write_table(df, out))
        info['compute_s'] = self.last_result - self.t_compute
        info.update(tasks=self.tasks_sent, batch=self.biggest, slots=self.slots)
        info.update(computed=computed, reused=self.reused, failed_this_session=self.failed,
                    wall_time_s=wall,
                    runs_per_s=computed / wall if computed and wall > 0 else None,
                    sim_s_per_wall_s=computed * spec.duration / wall if computed and wall > 0
                    else None, complete=self.lost == 0, interrupted=False, lost=self.lost,
                    lost_errors=sorted(set(self.lost_errors))[:10])
        info['maps'] = [str(p) for p in (_draw(spec, df, out) if maps else [])]
        return write_summary(spec, df, info, out)


def _draw(spec: SweepSpec, df, out: Path) -> list[Path]:
    from drill_twin.apps.sweep.maps import draw_maps

    return draw_maps(spec, df, out)

"""Work on a few local worker processes that never outlive the command (controllers, benches).

`pooled_map(func, tasks, jobs)` runs ``func(task)`` for each task on `jobs` processes, in order.
The workers die with this process (`lifeline.die_with_parent`: a SIGKILL of the command ends
them too); SIGTERM is taken like Ctrl-C: the workers are ended at once, the tasks not started are
cancelled and KeyboardInterrupt goes on up within a fraction of a second (the command exits 130
with what is done kept).
"""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable, Iterable, Optional

from drill_twin.nodes.lifeline import die_with_parent, sigterm_as_interrupt

__all__ = ['pooled_map']

_POLL = 0.2   # [s] the longest a signal waits for the main thread (a result's wait is not woken)


def _end_workers(procs: list) -> None:
    """End the workers: SIGTERM, then SIGKILL after `_POLL` s.

    A worker takes SIGTERM as KeyboardInterrupt (the lifeline's clean stop), which the pool's
    worker loop catches as the task's exception and goes on to the next task: a worker in a 20 s
    task stayed 20 s. The tasks hold nothing to save.
    """
    for proc in procs:
        proc.terminate()
    for proc in procs:
        proc.join(_POLL)
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)


def _result(future):
    """Return the future's result, waking every `_POLL` s so that a signal's handler runs.

    A wait without a timeout sleeps in the kernel until the result comes: a SIGTERM during a
    20 s task was handled 20 s late.
    """
    while True:
        try:
            return future.result(timeout=_POLL)
        except TimeoutError:
            continue


def pooled_map(func: Callable[[Any], Any], tasks: Iterable, jobs: int, results: list,
               progress: Optional[Callable[[int, int], None]] = None) -> list:
    """Append ``func(task)`` of every task to `results` (in order); `progress(done, total)`.

    `func` must be picklable (a module-level function). Returns `results`, which holds what
    finished when an exception (or Ctrl-C, SIGTERM) goes up.
    """
    tasks = list(tasks)
    with sigterm_as_interrupt():
        pool = ProcessPoolExecutor(max_workers=jobs, initializer=die_with_parent,
                                   initargs=(os.getpid(),))
        try:
            futures = [pool.submit(func, task) for task in tasks]
            for future in futures:
                results.append(_result(future))
                if progress:
                    progress(len(results), len(tasks))
        except BaseException:
            _end_workers(list((getattr(pool, '_processes', None) or {}).values()))
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    return results

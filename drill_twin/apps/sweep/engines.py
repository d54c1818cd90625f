"""Where the runs execute: in this process, a local process pool, or a Dask cluster.

Every engine takes batches of `RunTask` (several runs per task, so the cost of sending one stays a
small fraction of its work): `submit(batch)`, then `finished(timeout)` returns the batches that
finished, as ``(batch, results)``, in any order, waiting at most `timeout` seconds for one. A batch
whose task itself failed (not a run: a run's exception is a result) comes back with the exception.
`BatchSizer` cuts the work into batches of about a second each, from the run times it observes.

- `SerialEngine`: one after the other in this process (tests, debugging).
- `PoolEngine`: `concurrent.futures.ProcessPoolExecutor` over N local processes (forkserver), each
  loading the compiled kernel once (numba's disk cache) when it starts, ignoring SIGINT (the parent
  stops them) and exiting by itself if the parent dies (SIGKILL).
- `DaskEngine`: a `distributed.Client` of a running scheduler (``tcp://HOST:PORT``) or of a
  `LocalCluster` of N worker processes on 127.0.0.1 (``local:N``); the kernel is loaded on every
  worker before the first task (`Client.run`); a worker lost mid-task has its task rerun elsewhere
  by the scheduler.
"""
from __future__ import annotations

import logging
import math
import os
import signal
import threading
import time
from typing import Iterator

from drill_twin.apps.sweep import run as core
from drill_twin.apps.sweep.spec import SpecError, SweepError

__all__ = ['Engine', 'SerialEngine', 'PoolEngine', 'DaskEngine', 'BatchSizer', 'make_engine',
           'default_workers']

_POOL_RESTARTS = 2   # a pool whose processes die is restarted this often, then the sweep stops
Finished = tuple  # (batch, list of result dicts | exception)


def max_workers() -> int:
    """Return the most worker processes a sweep starts here: 4 per core (each loads the kernels)."""
    return 4 * default_workers()


def check_workers(option: str, n: int) -> int:
    """Refuse a worker count below 1 or above `max_workers` (SpecError naming `option`)."""
    if n < 1:
        raise SpecError(f'{option} {n}: at least 1')
    if n > max_workers():
        raise SpecError(f'{option} {n}: at most {max_workers()} (4 per core of the '
                        f'{default_workers()} this process may use)')
    return n


def default_workers() -> int:
    """Return how many cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class BatchSizer:
    """How many runs the next task holds: about `target` seconds of work, from observed run times.

    Until a run has come back the estimate is `run.estimated_cost`; a fixed `size` overrides it.
    Near the end the batches shrink so that every worker slot still gets work (no long tail).
    """

    def __init__(self, slots: int, size: int | None = None, target: float = 1.0) -> None:
        self.slots, self.size, self.target = max(1, slots), size, target
        self._time = self._runs = 0.0

    def observe(self, results: list[dict]) -> None:
        """Learn from finished runs (their own wall times)."""
        for r in results:
            t = r.get('wall_time_s')
            if isinstance(t, float) and math.isfinite(t):
                self._time += t
                self._runs += 1

    def next(self, remaining: int, front: core.RunTask) -> int:
        """Return the size of the next batch, `front` being the first of `remaining` runs."""
        if remaining <= 0:
            return 0
        if self.size is not None:
            return min(self.size, remaining)
        cost = (self._time / self._runs if self._runs else
                core.estimated_cost(front.params, front.duration))
        size = max(1, round(self.target / max(cost, 1e-6)))
        tail = max(1, math.ceil(remaining / (2 * self.slots)))
        return min(size, tail, remaining)


class Engine:
    """The interface of the engines (see the module docstring)."""

    name = 'engine'
    slots = 1

    def start(self) -> None:
        """Connect or start workers (raise SpecError if that is impossible)."""

    def submit(self, batch: list[core.RunTask]) -> None:
        """Send one task: the runs of `batch`, one after the other, on one worker."""
        raise NotImplementedError

    def finished(self, timeout: float) -> list[Finished]:
        """Return the batches that finished, waiting up to `timeout` [s] for at least one."""
        raise NotImplementedError

    def in_flight(self) -> int:
        """Return how many submitted batches have not come back."""
        raise NotImplementedError

    def running(self) -> int:
        """Return the runs in flight now (an estimate where the engine cannot tell)."""
        return 0

    def map(self, batches: list[list[core.RunTask]]) -> Iterator[Finished]:
        """Submit every batch at once and yield them as they finish."""
        for batch in batches:
            self.submit(batch)
        while self.in_flight():
            yield from self.finished(0.5)

    def close(self, interrupted: bool = False) -> None:
        """Stop the workers; `interrupted`: now, dropping the runs in flight."""

    def describe(self) -> str:
        """One line: the engine and its workers."""
        return self.name


class SerialEngine(Engine):
    """Every run in this process, in order."""

    name = 'serial'

    def __init__(self) -> None:
        self._queue: list[list[core.RunTask]] = []
        self._current = 0

    def start(self) -> None:
        core.warm_up()

    def submit(self, batch):
        self._queue.append(batch)

    def finished(self, timeout):
        if not self._queue:
            return []
        batch = self._queue.pop(0)
        self._current = len(batch)
        try:
            results = core.run_tasks(batch)
        except Exception as exc:  # the task failed (not one of its runs), as on a worker
            results = exc
        finally:
            self._current = 0
        return [(batch, results)]

    def in_flight(self):
        return len(self._queue)

    def running(self) -> int:
        return self._current

    def describe(self) -> str:
        return 'serial (this process)'


def _watch_parent(parent: int, ppid: int) -> None:
    while True:
        time.sleep(1.0)
        gone = os.getppid() != ppid
        if not gone:
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                gone = True
            except PermissionError:
                pass
        if gone:
            os._exit(3)


def _init_pool_worker(parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C reaches the parent, which stops us
    threading.Thread(target=_watch_parent, args=(parent, os.getppid()), daemon=True).start()
    core.warm_up()


def _pool_ready() -> str:
    time.sleep(0.2)   # long enough that each of the first tasks lands on a process of its own
    return core.worker_name()


class PoolEngine(Engine):
    """A `ProcessPoolExecutor` of `workers` local processes."""

    name = 'pool'

    def __init__(self, workers: int) -> None:
        self.slots = workers
        self._executor = None
        self._pending: dict = {}
        self._restarts = 0

    def _new_executor(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        try:
            ctx = multiprocessing.get_context('forkserver')
            ctx.set_forkserver_preload(['drill_twin.apps.sweep.run', 'drill_twin.pipeline.batch'])
        except ValueError:  # no forkserver on this platform
            ctx = multiprocessing.get_context('spawn')
        return ProcessPoolExecutor(max_workers=self.slots, mp_context=ctx,
                                   initializer=_init_pool_worker, initargs=(os.getpid(),))

    def start(self) -> None:
        """Start every worker process and load the kernel in each (before any run)."""
        self._executor = self._new_executor()
        for future in [self._executor.submit(_pool_ready) for _ in range(self.slots)]:
            future.result()

    def submit(self, batch):
        self._pending[self._executor.submit(core.run_tasks, batch)] = batch

    def finished(self, timeout):
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        if not self._pending:
            return []
        done, _ = wait(list(self._pending), timeout=timeout, return_when=FIRST_COMPLETED)
        out, broken = [], False
        for future in done:
            batch = self._pending.pop(future)
            try:
                out.append((batch, future.result()))
            except BrokenProcessPool:
                broken = True
                self._pending[future] = batch
            except Exception as exc:  # the task itself failed: reported, not journalled
                out.append((batch, exc))
        if broken:
            self._restarts += 1
            if self._restarts > _POOL_RESTARTS:
                raise SweepError(f'worker processes died {self._restarts} times (killed, out of '
                                 'memory, or a crash in the kernel); the finished runs are '
                                 'kept: run the same command again to resume')
            logging.getLogger(__name__).warning('a worker process died; restarting the pool')
            left = list(self._pending.values())
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = self._new_executor()
            self._pending = {}
            for batch in left:
                self.submit(batch)
        return out

    def in_flight(self):
        return len(self._pending)

    def running(self) -> int:
        busy = [b for f, b in self._pending.items() if f.running()][:self.slots]
        return sum(len(b) for b in busy)

    def close(self, interrupted: bool = False) -> None:
        ex, self._executor = self._executor, None
        if ex is None:
            return
        if interrupted:
            processes = list(getattr(ex, '_processes', {}).values())
            ex.shutdown(wait=False, cancel_futures=True)
            for p in processes:   # stop the runs in flight now (the kernel does not poll)
                p.terminate()
            for p in processes:
                p.join(timeout=1.0)
        else:
            ex.shutdown(wait=True)

    def describe(self) -> str:
        return f'local process pool, {self.slots} worker{"s" if self.slots > 1 else ""}'


class DaskEngine(Engine):
    """A Dask `distributed` client: of a scheduler address, or of a LocalCluster ('local:N')."""

    name = 'dask'

    def __init__(self, address: str, connect_timeout: float = 10.0,
                 worker_timeout: float = 30.0) -> None:
        self.address = address
        self.connect_timeout, self.worker_timeout = connect_timeout, worker_timeout
        self.cluster = self.client = None
        self._pending: dict = {}
        self._finished = None
        self._count = 0
        self._local = None
        if address.startswith('local:') or address == 'local':
            text = address.partition(':')[2]
            try:
                self._local = int(text) if text else default_workers()
            except ValueError:
                raise SpecError(f'--scheduler {address}: local:N needs a number of '
                                'workers N') from None
            check_workers(f'--scheduler {address}: local:N with N =', self._local)
        elif '://' not in address:
            raise SpecError(f'--scheduler {address}: expected tcp://HOST:PORT (a running '
                            'dask scheduler) or local:N (N workers here)')

    def start(self) -> None:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:
            raise SpecError(f'--scheduler needs dask and distributed ({exc}); '
                            'pip install -r requirements.txt') from None
        if self._local is not None:
            old = signal.signal(signal.SIGINT, signal.SIG_IGN)   # the workers inherit it
            try:
                self.cluster = LocalCluster(
                    n_workers=self._local, threads_per_worker=1, processes=True,
                    host='127.0.0.1', dashboard_address='127.0.0.1:0',
                    scheduler_kwargs={'dashboard': False}, worker_dashboard_address=None,
                    silence_logs=logging.ERROR)
            finally:
                signal.signal(signal.SIGINT, old)
            self.client = Client(self.cluster, timeout=self.connect_timeout)
        else:
            self.client = _connect(Client, self.address, self.connect_timeout)
        try:
            self.client.wait_for_workers(1, timeout=self.worker_timeout)
        except (TimeoutError, OSError):
            self.close()
            raise SpecError(f'--scheduler {self.address}: no worker joined within '
                            f'{self.worker_timeout:g} s (start some: dask worker '
                            f'{self.address} --nthreads 1)') from None
        self.client.run(core.warm_up)
        from distributed import as_completed

        self._finished = as_completed()

    @property
    def slots(self) -> int:
        try:
            return max(1, sum(self.client.nthreads().values()))
        except Exception:  # a client that went away: say one, the count is only for batching
            return 1

    def submit(self, batch):
        future = self.client.submit(core.run_tasks, batch, pure=False, priority=-self._count)
        self._count += 1
        self._pending[future] = batch
        self._finished.add(future)

    def finished(self, timeout):
        deadline = time.monotonic() + timeout
        ready = self._finished.next_batch(block=False)
        while not ready and self._pending and time.monotonic() < deadline:
            time.sleep(0.01)
            ready = self._finished.next_batch(block=False)
        out = []
        for future in ready:
            batch = self._pending.pop(future)
            try:
                out.append((batch, future.result()))
            except Exception as exc:  # e.g. KilledWorker: the task killed workers 3 times
                out.append((batch, exc))
            future.release()
        return out

    def in_flight(self):
        return len(self._pending)

    def running(self) -> int:
        sizes = sorted((len(b) for b in self._pending.values()), reverse=True)
        return sum(sizes[:self.slots])

    def close(self, interrupted: bool = False) -> None:
        client, cluster = self.client, self.cluster
        self.client = self.cluster = None
        try:
            if client is not None:
                if interrupted and self._pending:
                    client.cancel(list(self._pending), force=True)
                client.close(timeout=2 if interrupted else 10)
        except Exception:  # closing a client whose scheduler is gone: nothing to keep
            pass
        try:
            if cluster is not None:
                cluster.close(timeout=2 if interrupted else 10)
        except Exception:
            pass

    def describe(self) -> str:
        where = (f'LocalCluster on 127.0.0.1 ({self.cluster.scheduler_address})'
                 if self.cluster is not None else self.address)
        try:
            return f'dask {where}, {self.slots} worker threads'
        except Exception:
            return f'dask {where}'


def _connect(client_class, address: str, timeout: float):
    """Connect a Client to the scheduler at `address`, or raise SpecError within `timeout` [s].

    The connection runs in a thread of its own with a deadline: a peer that accepts and never
    answers (not a Dask scheduler) cannot hold the sweep, and one that answers junk (a frame
    length of exabytes: numpy's ArrayMemoryError) is one line, not a traceback.
    """
    import dask

    box: dict = {}

    def connect() -> None:
        try:
            with dask.config.set({'distributed.comm.timeouts.connect': f'{timeout}s'}):
                box['client'] = client_class(address, timeout=timeout)
        except BaseException as exc:  # noqa: BLE001 (any failure is the peer's: one line)
            box['error'] = exc

    thread = threading.Thread(target=connect, name='dask-connect', daemon=True)
    thread.start()
    thread.join(timeout + 2.0)
    if 'client' in box:
        return box['client']
    exc = box.get('error')
    if exc is None:
        raise SpecError(f'--scheduler {address}: no Dask scheduler answered within '
                        f'{timeout:g} s (is it one? see --connect-timeout)')
    text = str(exc).strip().splitlines()
    what = ('unreachable' if isinstance(exc, (OSError, TimeoutError))
            else 'not a Dask scheduler (its answer could not be read)')
    raise SpecError(f'--scheduler {address}: {what} ({type(exc).__name__}: '
                    f'{text[0][:160] if text else "no detail"})')


def make_engine(serial: bool = False, workers: int | None = None,
                scheduler: str | None = None, connect_timeout: float = 10.0) -> Engine:
    """Build the engine the command line asks for (default: a pool over all cores)."""
    if scheduler:
        return DaskEngine(scheduler, connect_timeout=connect_timeout,
                          worker_timeout=max(30.0, connect_timeout))
    if serial:
        return SerialEngine()
    workers = default_workers() if workers is None else check_workers('--workers', workers)
    return PoolEngine(workers)

"""Simulate batches of robots on worker processes that survive crashes and hangs.

Each worker is a spawned process with its own engine clients, fed one job at a time
(chunksize 1, so a slow robot never holds others back) over a pipe. A worker that dies
(segfault, ``os._exit``) or runs past ``timeout`` seconds on one job is killed and
replaced; its job is retried once and then recorded as failed measures (``valid``
False, the reason in ``failure``), so a batch always completes.

``workers=0`` evaluates in the calling process: handy for debugging and profiling, but a
crash then takes the caller down and ``timeout`` is not enforced.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import threading
import time
from collections.abc import Sequence
from multiprocessing.connection import Connection, wait
from types import TracebackType
from typing import Any

from revolt.errors import ConfigError, RevoltError
from revolt.executors.task import (
    EvaluateFn,
    Ledger,
    OnResult,
    Simulated,
    run_safely,
    simulate_job,
)
from revolt.sim import Job, warm_up
from revolt.sim.engine import remove_scratch

__all__ = ["READY", "EvaluationPool"]

#: What a worker sends once it can take jobs.
READY = "ready"


def _worker_main(conn: Connection, evaluate_fn: EvaluateFn) -> None:
    """A worker's loop: receive ``(index, job)``, send back ``(index, answer)``.

    It first opens its engines and says it is ready, so that neither start-up nor the
    clients' creation counts against the first evaluation's timeout. A parent that is
    gone ends the worker quietly: at once if it dies, or at the next message.
    """
    # Ctrl-C and SIGTERM may reach the whole process group; the parent alone decides what
    # stops (it kills its workers itself).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _exit_with_parent()
    warm_up()
    try:
        conn.send(READY)
        while True:
            message = conn.recv()
            if message is None:
                return
            index, job = message
            conn.send((index, run_safely(evaluate_fn, job)))
    except (EOFError, OSError):  # BrokenPipeError, ConnectionResetError: the parent is gone
        return


def _exit_with_parent() -> None:
    """End this worker as soon as its parent process ends, even in mid-evaluation.

    A driver killed with SIGKILL cannot stop its workers; each one watches its parent
    from a thread, which runs between physics steps.
    """
    parent = mp.parent_process()
    if parent is None:
        return

    def watch() -> None:
        wait([parent.sentinel])
        remove_scratch(os.getpid())  # os._exit skips the atexit clean-up
        os._exit(0)

    threading.Thread(target=watch, name="revolt-parent-watch", daemon=True).start()


class _Worker:
    """A worker process, its end of the pipe and the job it is running, if any."""

    def __init__(self, context: Any, evaluate_fn: EvaluateFn) -> None:
        self.conn, child = mp.Pipe(duplex=True)
        self.process = context.Process(
            target=_worker_main, args=(child, evaluate_fn), daemon=True, name="revolt-eval"
        )
        self.process.start()
        child.close()  # so the parent sees EOF when the worker dies
        self.ready = False
        self.task: int | None = None
        self.started = 0.0

    def send(self, index: int, job: Job) -> None:
        self.task = index
        self.started = time.monotonic()
        self.conn.send((index, job))

    def stop(self) -> None:
        """Ask the worker to leave; kill it if it does not within a second."""
        with contextlib.suppress(BrokenPipeError, OSError):
            self.conn.send(None)
        self.process.join(timeout=1.0)
        self.kill()

    def kill(self) -> None:
        """End the process and clean up what it could not (its URDF scratch folder)."""
        if self.process.is_alive():
            self.process.kill()
        self.process.join(timeout=5.0)
        self.conn.close()
        if self.process.pid is not None:
            # A killed worker (and any multiprocessing child) skips atexit handlers.
            remove_scratch(self.process.pid)


class EvaluationPool:
    """Simulate batches of jobs on ``workers`` processes; a context manager.

    ``timeout`` (s, or None for no limit) bounds one evaluation's wall time.
    ``evaluate_fn`` is what a worker runs on a job; it must be a module-level function
    (it is pickled to the workers). Results come back in input order.
    """

    def __init__(
        self,
        workers: int,
        timeout: float | None = None,
        evaluate_fn: EvaluateFn = simulate_job,
    ) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
            raise ConfigError("workers", f"must be an integer >= 0 (got {workers!r})")
        if timeout is not None and not _positive_number(timeout):
            raise ConfigError("timeout", f"must be a positive number of seconds (got {timeout!r})")
        self.workers = workers
        self.timeout = timeout
        self.evaluate_fn = evaluate_fn
        self._context = mp.get_context("spawn")
        self._pool: list[_Worker] = []

    def __enter__(self) -> EvaluationPool:
        self._start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _start(self) -> None:
        """Replace dead workers and start missing ones."""
        alive = [w for w in self._pool if w.process.is_alive()]
        for worker in self._pool:
            if worker not in alive:
                worker.kill()
        while len(alive) < self.workers:
            alive.append(_Worker(self._context, self.evaluate_fn))
        self._pool = alive

    def close(self) -> None:
        """Stop all workers (a closed pool restarts them if used again)."""
        for worker in self._pool:
            worker.stop()
        self._pool = []

    def worker_pids(self) -> list[int]:
        """Process ids of the current workers (to watch their memory)."""
        return [w.process.pid for w in self._pool if w.process.pid is not None]

    def map(
        self,
        jobs: Sequence[Job],
        on_result: OnResult | None = None,
        costs: Sequence[float] | None = None,
    ) -> list[Simulated]:
        """Simulate all jobs, the costliest first; ``on_result(index, answer)`` is called
        as each finishes."""
        ledger = Ledger(jobs, on_result, costs)
        if self.workers == 0:
            while ledger.pending:
                index = ledger.take()
                ledger.finish(index, run_safely(self.evaluate_fn, ledger.jobs[index]))
            return ledger.answers()
        self._start()
        return _Batch(self, ledger).run()


def _positive_number(value: object) -> bool:
    """True for an int or float above 0 (NaN is not; a bool is a mistake, not 1 s)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and value > 0


class _Batch:
    """One call of :meth:`EvaluationPool.map`: dispatch, collect, recover."""

    def __init__(self, pool: EvaluationPool, ledger: Ledger) -> None:
        self.pool = pool
        self.ledger = ledger

    def run(self) -> list[Simulated]:
        while not self.ledger.complete:
            self._dispatch()
            watched = [w for w in self.pool._pool if w.task is not None or not w.ready]
            handles = [w.conn for w in watched] + [w.process.sentinel for w in watched]
            ready = wait(handles, self._wait())
            for worker in watched:
                self._collect(worker, ready)
        return self.ledger.answers()

    def _dispatch(self) -> None:
        ledger = self.ledger
        for worker in list(self.pool._pool):
            if worker.ready and worker.task is None and ledger.pending:
                index = ledger.take()
                try:
                    worker.send(index, ledger.jobs[index])
                except OSError:  # BrokenPipeError, ConnectionResetError
                    # It died while idle: the job never ran, so it goes back to the queue
                    # without using up its retry, and a fresh worker takes the place.
                    ledger.give_back(index)
                    self._replace(worker)

    def _wait(self) -> float | None:
        """Seconds until the earliest running evaluation times out."""
        timeout = self.pool.timeout
        running = [w.started for w in self.pool._pool if w.task is not None]
        if timeout is None or not running:
            return None
        return max(0.0, min(running) + timeout - time.monotonic())

    def _collect(self, worker: _Worker, ready: list[Any]) -> None:
        """Take a message, or recover from a dead or overdue worker."""
        if worker.conn in ready or worker.conn.poll():
            try:
                message = worker.conn.recv()
            except (EOFError, OSError):
                worker.process.join(timeout=1.0)
                self._lost(worker, f"worker crashed (exit code {worker.process.exitcode})")
                return
            if message == READY:
                worker.ready = True
                return
            index, answer = message
            worker.task = None
            self.ledger.finish(index, answer)
        elif worker.process.sentinel in ready or not worker.process.is_alive():
            worker.process.join(timeout=1.0)
            self._lost(worker, f"worker crashed (exit code {worker.process.exitcode})")
        elif self._overdue(worker):
            self._lost(worker, f"timed out after {self.pool.timeout:g} s")

    def _overdue(self, worker: _Worker) -> bool:
        timeout = self.pool.timeout
        if timeout is None or worker.task is None:
            return False
        return time.monotonic() - worker.started >= timeout

    def _lost(self, worker: _Worker, reason: str) -> None:
        """Replace the worker; the ledger retries its job once, then records it as failed."""
        index = worker.task
        if index is None:
            worker.kill()
            # It died before taking any job: a broken installation, not a robot.
            raise RevoltError(f"an evaluation worker could not start: {reason}")
        self._replace(worker)
        self.ledger.lost(index, reason)

    def _replace(self, worker: _Worker) -> None:
        """Kill ``worker`` and start a fresh one in its place."""
        worker.kill()
        pool = self.pool
        pool._pool[pool._pool.index(worker)] = _Worker(pool._context, pool.evaluate_fn)

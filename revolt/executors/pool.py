"""Simulate batches of robots on worker processes that survive crashes and hangs.

Each worker is a spawned process with its own engine clients, fed one batch at a time
over a pipe: as many jobs as their engine takes at once (one for PyBullet and MuJoCo, so
a slow robot never holds others back). A worker opens an engine when its first job for
that engine arrives, and only that one. A worker that dies (segfault, ``os._exit``) or
runs past ``timeout`` seconds per job of its batch is killed and replaced; its jobs are
retried once and then recorded as failed measures (``valid`` False, the reason in
``failure``), so a batch always completes.

``workers=0`` evaluates in the calling process: handy for debugging and profiling, but a
crash then takes the caller down and ``timeout`` is not enforced.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import os
import threading
import time
from collections.abc import Sequence
from multiprocessing import resource_tracker
from multiprocessing.connection import Connection, wait
from types import TracebackType
from typing import Any

from revolt import interrupts
from revolt.errors import ConfigError, EngineUnavailable, RevoltError
from revolt.executors.task import (
    EvaluateFn,
    Ledger,
    OnResult,
    Simulated,
    run_safely,
    simulate_jobs,
)
from revolt.sim import Job, registry, warm_up
from revolt.sim.registry import remove_scratch

__all__ = ["READY", "WARM", "EvaluationPool"]

#: What a worker sends once it can take jobs.
READY = "ready"
#: What a worker sends once it has opened the engines of the batch it was given.
WARM = "warm"


def _worker_main(conn: Connection, evaluate_fn: EvaluateFn) -> None:
    """A worker's loop: receive ``(indices, jobs, entries)``, send back ``(indices,
    answers)``.

    ``entries`` are the registry entries of the jobs' engines, so that an engine the
    driver registered (one outside revolt) is known here too. The worker says it is ready
    once started, and before simulating a batch of an engine it has not used yet it opens
    that engine and says so (``WARM``, or ``(WARM, error)`` if the
    engine cannot start), so that neither start-up nor the engine's imports count
    against the batch's timeout. A parent that is gone ends the worker quietly: at once
    if it dies, or at the next message.
    """
    # Ctrl-C, SIGTERM and SIGHUP may reach the whole process group; the parent alone
    # decides what stops (it kills its workers itself). They were blocked since the spawn.
    interrupts.ignore_in_child()
    _exit_with_parent()
    opened: set[str] = set()
    try:
        conn.send(READY)
        while True:
            message = conn.recv()
            if message is None:
                return
            indices, jobs, entries = message
            for known in entries:
                registry.register(known)
            engines = {job.settings.engine for job in jobs} - opened
            if engines:
                try:
                    warm_up(sorted(engines))
                except EngineUnavailable as exc:
                    conn.send((WARM, str(exc)))
                    return
                opened |= engines
                conn.send(WARM)
            conn.send((indices, run_safely(evaluate_fn, jobs)))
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
    """A worker process, its end of the pipe and the batch it is running, if any."""

    def __init__(self, context: Any, evaluate_fn: EvaluateFn) -> None:
        self.conn, child = mp.Pipe(duplex=True)
        self.process = context.Process(
            target=_worker_main, args=(child, evaluate_fn), daemon=True, name="revolt-eval"
        )
        # Started first: starting it unblocks SIGINT and SIGTERM, which must stay blocked
        # while the worker is spawned (it inherits them blocked and never sees one while it
        # imports).
        resource_tracker.ensure_running()
        with interrupts.blocked():
            self.process.start()
        child.close()  # so the parent sees EOF when the worker dies
        self.ready = False
        self.task: list[int] | None = None
        self.started = 0.0

    def send(self, indices: list[int], jobs: list[Job]) -> None:
        self.task = indices
        self.started = time.monotonic()
        engines = sorted({job.settings.engine for job in jobs})
        self.conn.send((indices, jobs, [registry.entry(name) for name in engines]))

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

    ``timeout`` (s, or None for no limit) bounds one evaluation's wall time (a batch
    gets ``timeout`` per job). ``evaluate_fn`` is what a worker runs on a batch; it must
    be a module-level function (it is pickled to the workers). Results come back in
    input order.
    """

    def __init__(
        self,
        workers: int,
        timeout: float | None = None,
        evaluate_fn: EvaluateFn = simulate_jobs,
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
                indices = ledger.take()
                ledger.finish_all(indices, run_safely(self.evaluate_fn, ledger.batch(indices)))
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
                indices = ledger.take()
                try:
                    worker.send(indices, ledger.batch(indices))
                except OSError:  # BrokenPipeError, ConnectionResetError
                    # It died while idle: the jobs never ran, so they go back to the queue
                    # without using up their retry, and a fresh worker takes the place.
                    ledger.give_back(indices)
                    self._replace(worker)

    def _wait(self) -> float | None:
        """Seconds until the earliest running batch times out."""
        ends = [w.started + self._allowed(w) for w in self.pool._pool if w.task is not None]
        if self.pool.timeout is None or not ends:
            return None
        return max(0.0, min(ends) - time.monotonic())

    def _allowed(self, worker: _Worker) -> float:
        """The wall time a worker's batch may take: ``timeout`` per job."""
        timeout = self.pool.timeout
        return math.inf if timeout is None else timeout * len(worker.task or ())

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
            if message == WARM:  # the batch's clock starts once its engines are open
                worker.started = time.monotonic()
                return
            if message[0] == WARM:
                worker.kill()
                raise EngineUnavailable(message[1])
            indices, answers = message
            worker.task = None
            self.ledger.finish_all(indices, answers)
        elif worker.process.sentinel in ready or not worker.process.is_alive():
            worker.process.join(timeout=1.0)
            self._lost(worker, f"worker crashed (exit code {worker.process.exitcode})")
        elif self._overdue(worker):
            self._lost(worker, f"timed out after {self._allowed(worker):g} s")

    def _overdue(self, worker: _Worker) -> bool:
        if worker.task is None:
            return False
        return time.monotonic() - worker.started >= self._allowed(worker)

    def _lost(self, worker: _Worker, reason: str) -> None:
        """Replace the worker; the ledger retries its jobs once, then records them as failed."""
        indices = worker.task
        if indices is None:
            worker.kill()
            # It died before taking any job: a broken installation, not a robot.
            raise RevoltError(f"an evaluation worker could not start: {reason}")
        self._replace(worker)
        self.ledger.lost(indices, reason)

    def _replace(self, worker: _Worker) -> None:
        """Kill ``worker`` and start a fresh one in its place."""
        worker.kill()
        pool = self.pool
        pool._pool[pool._pool.index(worker)] = _Worker(pool._context, pool.evaluate_fn)

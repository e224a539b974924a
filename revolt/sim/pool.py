"""Evaluate batches of robots on worker processes that survive crashes and hangs.

Each worker is a spawned process with its own PyBullet client, fed one task at a time
(chunksize 1, so a slow robot never holds others back) over a pipe. A worker that dies
(segfault, ``os._exit``) or runs past ``timeout`` seconds on one evaluation is killed and
replaced; its task is retried once and then recorded as failed measures (``valid``
False, the reason in ``failure``), so a batch always completes.

``workers=0`` evaluates in the calling process: handy for debugging and profiling, but a
crash then takes the caller down and ``timeout`` is not enforced.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import shutil
import signal
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from types import TracebackType
from typing import Any

from revolt.body import BodyLimits, descriptors, develop
from revolt.errors import ConfigError, RevoltError
from revolt.genotype import from_json
from revolt.sim.evaluate import evaluate
from revolt.sim.measures import Measures, failed
from revolt.sim.settings import SimSettings
from revolt.sim.world import get_world, scratch_dir

#: Retries of a task whose worker crashed or hung, before it is recorded as failed.
RETRIES = 1
#: What a worker sends once it can take tasks.
READY = "ready"


@dataclass(frozen=True)
class EvalTask:
    """One evaluation to run: a genotype's JSON form and how to develop and simulate it."""

    genotype_json: str
    settings: SimSettings
    limits: BodyLimits
    iterations: int = 3  # L-system rewriting iterations (GenotypeSettings.iterations)


EvaluateFn = Callable[[EvalTask], Measures]


def evaluate_task(task: EvalTask) -> Measures:
    """The default work of a worker: :func:`revolt.sim.evaluate` on one task."""
    return evaluate(task.genotype_json, task.settings, task.limits, task.iterations)


def task_failed(task: EvalTask, reason: str) -> Measures:
    """Failed measures for ``task``, keeping its body's descriptors when it develops.

    A failed robot still has a body: the analysis counts its joints and bricks like any
    other member of the population. A genotype that cannot even develop keeps none.
    """
    try:
        robot = develop(from_json(task.genotype_json), task.limits, task.iterations)
        body: dict[str, float] | None = descriptors(robot.body)
    except Exception:
        body = None
    return failed(reason, task.settings.capacity, descriptors=body)


def run_safely(evaluate_fn: EvaluateFn, task: EvalTask) -> Measures:
    """Run one task; a Python exception becomes failed measures instead of a crash.

    Exceptions are deterministic for the same input, so they are not retried.
    """
    try:
        return evaluate_fn(task)
    except Exception as exc:
        return task_failed(task, f"error: {type(exc).__name__}: {exc}")


def _worker_main(conn: Connection, evaluate_fn: EvaluateFn) -> None:
    """A worker's loop: receive ``(index, task)``, send back ``(index, measures)``.

    It first opens its PyBullet client and says it is ready, so that neither start-up
    nor the client's creation counts against the first evaluation's timeout.
    """
    # Ctrl-C reaches the whole process group; the parent alone decides what stops.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    get_world()
    conn.send(READY)
    while True:
        message = conn.recv()
        if message is None:
            return
        index, task = message
        conn.send((index, run_safely(evaluate_fn, task)))


class _Worker:
    """A worker process, its end of the pipe and the task it is running, if any."""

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

    def send(self, index: int, task: EvalTask) -> None:
        self.task = index
        self.started = time.monotonic()
        self.conn.send((index, task))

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
            shutil.rmtree(scratch_dir(self.process.pid), ignore_errors=True)


class EvaluationPool:
    """Evaluate batches of :class:`EvalTask` on ``workers`` processes; a context manager.

    ``timeout`` (s, or None for no limit) bounds one evaluation's wall time.
    ``evaluate_fn`` is what a worker runs on a task; it must be a module-level function
    (it is pickled to the workers). Results come back in input order.
    """

    def __init__(
        self,
        workers: int,
        timeout: float | None = None,
        evaluate_fn: EvaluateFn = evaluate_task,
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
        tasks: Sequence[EvalTask],
        on_result: Callable[[int, Measures], None] | None = None,
    ) -> list[Measures]:
        """Evaluate all tasks; ``on_result(index, measures)`` is called as each finishes."""
        if self.workers == 0:
            results = []
            for index, task in enumerate(tasks):
                results.append(run_safely(self.evaluate_fn, task))
                if on_result is not None:
                    on_result(index, results[-1])
            return results
        self._start()
        return _Batch(self, list(tasks), on_result).run()


def _positive_number(value: object) -> bool:
    """True for an int or float above 0 (NaN is not; a bool is a mistake, not 1 s)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and value > 0


class _Batch:
    """One call of :meth:`EvaluationPool.map`: dispatch, collect, recover."""

    def __init__(
        self,
        pool: EvaluationPool,
        tasks: list[EvalTask],
        on_result: Callable[[int, Measures], None] | None,
    ) -> None:
        self.pool = pool
        self.tasks = tasks
        self.on_result = on_result
        self.pending = deque(range(len(tasks)))
        self.attempts = [0] * len(tasks)
        self.results: list[Measures | None] = [None] * len(tasks)
        self.done = 0

    def run(self) -> list[Measures]:
        while self.done < len(self.tasks):
            self._dispatch()
            watched = [w for w in self.pool._pool if w.task is not None or not w.ready]
            handles = [w.conn for w in watched] + [w.process.sentinel for w in watched]
            ready = wait(handles, self._wait())
            for worker in watched:
                self._collect(worker, ready)
        return [m for m in self.results if m is not None]

    def _dispatch(self) -> None:
        for worker in list(self.pool._pool):
            if worker.ready and worker.task is None and self.pending:
                index = self.pending.popleft()
                try:
                    worker.send(index, self.tasks[index])
                except OSError:  # BrokenPipeError, ConnectionResetError
                    # It died while idle: the task never ran, so it goes back to the queue
                    # without using up its retry, and a fresh worker takes the place.
                    self.pending.appendleft(index)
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
            index, measures = message
            worker.task = None
            self._finish(index, measures)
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
        """Replace the worker; retry its task once, then record it as failed."""
        index = worker.task
        if index is None:
            worker.kill()
            # It died before taking any task: a broken installation, not a robot.
            raise RevoltError(f"an evaluation worker could not start: {reason}")
        self._replace(worker)
        self.attempts[index] += 1
        if self.attempts[index] <= RETRIES:
            self.pending.appendleft(index)
            return
        self._finish(index, task_failed(self.tasks[index], f"{reason}, retried {RETRIES}x"))

    def _replace(self, worker: _Worker) -> None:
        """Kill ``worker`` and start a fresh one in its place."""
        worker.kill()
        pool = self.pool
        pool._pool[pool._pool.index(worker)] = _Worker(pool._context, pool.evaluate_fn)

    def _finish(self, index: int, measures: Measures) -> None:
        self.results[index] = measures
        self.done += 1
        if self.on_result is not None:
            self.on_result(index, measures)

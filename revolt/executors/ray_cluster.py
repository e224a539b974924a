"""Evaluate batches of robots on a Ray cluster, with the process pool's guarantees.

:class:`RayExecutor` gives the evolution the same ``map`` as
:class:`revolt.executors.EvaluationPool`: answers in input order, every job answered. A
batch (as many jobs as their engine takes at once: one for PyBullet) is a Ray remote
function call; Ray reuses its worker processes, so each one keeps its own engine clients,
opened for the engines the jobs use and no other. Simulation is a pure function of the
job, which is why the same seed gives the same results here as on the pool.

At most one task per cluster CPU is in flight, so a task's clock starts when it starts
running, not when it joins a queue. A task that runs past ``timeout`` is cancelled (its
worker process is killed) and one whose worker dies is lost; either is retried once and
then recorded as failed measures, exactly as the pool does. Python exceptions inside an
evaluation are deterministic and become failed measures without a retry.

Only evaluation happens on the cluster: the driver keeps the database connection.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Sequence
from types import TracebackType
from typing import Any

from revolt.errors import ConfigError, EngineUnavailable, RevoltError, UsageError
from revolt.executors.settings import ExecutorSettings
from revolt.executors.task import (
    EvaluateFn,
    Ledger,
    OnResult,
    Simulated,
    run_safely,
    simulate_jobs,
)
from revolt.sim import Job, registry
from revolt.sim.registry import EngineEntry

__all__ = ["RayExecutor"]

_INSTALL_HINT = "the Ray executor needs ray: pip install 'revolt[ray]'"


def _warm_worker(entries: Sequence[EngineEntry]) -> int:
    """Import the simulation and open the engines of ``entries`` (registered here too,
    for an engine the driver registered) in a Ray worker process."""
    from revolt.sim import registry, warm_up

    for known in entries:
        registry.register(known)
    warm_up([known.name for known in entries])
    return os.getpid()


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise UsageError(_INSTALL_HINT) from None
    return ray


class RayExecutor:
    """Simulate batches of jobs on Ray; a context manager.

    Without ``settings.address`` a local cluster with ``settings.workers`` CPUs starts on
    entry and stops on exit. With an address (``"auto"``, ``"HOST:6379"`` or
    ``"ray://HOST:10001"``) the executor joins that cluster and uses all its CPUs. If Ray
    is already initialised in this process (a test session, a notebook), it is used as it
    is and left running. ``evaluate_fn`` must be importable on the workers.
    """

    def __init__(self, settings: ExecutorSettings, evaluate_fn: EvaluateFn = simulate_jobs) -> None:
        if settings.address is None and settings.workers < 1:
            problem = f"at least 1 for the Ray executor (got {settings.workers})"
            raise ConfigError("workers", problem)
        self.settings = settings
        self.evaluate_fn = evaluate_fn
        self._ray: Any = None
        self._remote: Any = None
        self._warm: Any = None
        self._owns_ray = False
        self._engines: list[str] = []  # the engines the workers have opened

    def __enter__(self) -> RayExecutor:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def start(self) -> None:
        """Connect to (or start) the cluster; done by ``with`` and by the first ``map``."""
        if self._remote is not None:
            return
        ray = _import_ray()
        if not ray.is_initialized():
            self._init(ray)
            self._owns_ray = True
        self._ray = ray
        # Ray's own retries are off: crashes and hangs are retried here, once, like the pool.
        self._remote = ray.remote(num_cpus=1, max_retries=0)(run_safely)
        # One warm worker per CPU before any clock runs (the pool's workers likewise say
        # "ready" first), so a timeout measures an evaluation, not start-up and imports.
        self._warm = ray.remote(num_cpus=1)(_warm_worker)
        self.warm_workers(self.slots())

    def warm_workers(self, count: int) -> None:
        """Wait until ``count`` workers have started and opened the engines used so far."""
        try:
            entries = [registry.entry(name) for name in self._engines]
            self._ray.get([self._warm.remote(entries) for _ in range(count)])
        except self._ray.exceptions.RayTaskError as exc:
            cause = exc.cause if isinstance(exc.cause, RevoltError) else exc
            raise EngineUnavailable(str(cause).strip().splitlines()[-1]) from None

    def _open_engines(self, jobs: Sequence[Job]) -> None:
        """Open the engines of ``jobs`` on every worker before any of their clocks runs."""
        new = sorted({job.settings.engine for job in jobs} - set(self._engines))
        if new:
            self._engines += new
            self.warm_workers(self.slots())

    def _init(self, ray: Any) -> None:
        address = self.settings.address
        options: dict[str, Any] = {"logging_level": logging.WARNING, "log_to_driver": False}
        if address is None:
            # A new local cluster of exactly ``workers`` CPUs, without the dashboard's web
            # server. "local" keeps Ray from joining a cluster that `ray start` left
            # running on this machine instead.
            options.update(num_cpus=self.settings.workers, include_dashboard=False)
        try:
            ray.init(address=address or "local", **options)
        except (OSError, RuntimeError, ValueError) as exc:
            where = address or "a local cluster"
            text = str(exc).strip()
            first = text.splitlines()[0] if text else type(exc).__name__
            raise RevoltError(f"cannot start Ray on {where} ({first})") from None

    def close(self) -> None:
        """Stop the local cluster this executor started, or leave the one it joined.

        A joined cluster keeps running; Ray that was initialised by the caller is untouched.
        """
        if self._owns_ray and self._ray is not None:
            self._ray.shutdown()
        self._ray = None
        self._remote = None
        self._owns_ray = False

    def slots(self) -> int:
        """How many evaluations run at once: the cluster's CPUs (at least one)."""
        self.start()
        cpus = self._ray.cluster_resources().get("CPU", 1)
        return max(1, int(cpus))

    def map(
        self,
        jobs: Sequence[Job],
        on_result: OnResult | None = None,
        costs: Sequence[float] | None = None,
    ) -> list[Simulated]:
        """Simulate all jobs, the costliest first; ``on_result(index, answer)`` is called
        as each finishes."""
        if not jobs:
            return []
        self.start()
        self._open_engines(jobs)
        return _RayBatch(self, Ledger(jobs, on_result, costs)).run()


class _RayBatch:
    """One call of :meth:`RayExecutor.map`: submit, wait, recover."""

    def __init__(self, executor: RayExecutor, ledger: Ledger) -> None:
        self.executor = executor
        self.ray = executor._ray
        self.slots = executor.slots()
        self.ledger = ledger
        self.running: dict[Any, tuple[list[int], float]] = {}  # ref -> (job indices, start)
        self.workers_lost = 0  # killed or crashed since the last replacement

    def run(self) -> list[Simulated]:
        ledger = self.ledger
        while not ledger.complete:
            if self.workers_lost:
                # Ray starts a fresh process for each lost worker; on a loaded machine that
                # alone can outlast a timeout, so the next job's clock waits for it.
                self.executor.warm_workers(self.workers_lost)
                self.workers_lost = 0
            while ledger.pending and len(self.running) < self.slots:
                self._submit(ledger.take())
            ready, _ = self.ray.wait(list(self.running), num_returns=1, timeout=self._wait())
            for ref in ready:
                self._collect(ref)
            self._cancel_overdue()
        return ledger.answers()

    def _submit(self, indices: list[int]) -> None:
        jobs = self.ledger.batch(indices)
        ref = self.executor._remote.remote(self.executor.evaluate_fn, jobs)
        self.running[ref] = (indices, time.monotonic())

    def _allowed(self, indices: list[int]) -> float:
        """The wall time a batch may take: ``timeout`` per job."""
        return self.executor.settings.timeout * len(indices)

    def _wait(self) -> float | None:
        """Seconds until the earliest running batch times out."""
        ends = [start + self._allowed(ix) for ix, start in self.running.values()]
        return max(0.0, min(ends) - time.monotonic())

    def _collect(self, ref: Any) -> None:
        indices, _ = self.running.pop(ref)
        try:
            answers = self.ray.get(ref)
        except self.ray.exceptions.RayError as exc:
            # The worker died (segfault, os._exit, out of memory) or the node was lost.
            self.workers_lost += 1
            self.ledger.lost(indices, f"worker crashed ({type(exc).__name__})")
            return
        self.ledger.finish_all(indices, answers)

    def _cancel_overdue(self) -> None:
        now = time.monotonic()
        for ref, (indices, started) in list(self.running.items()):
            allowed = self._allowed(indices)
            if now - started >= allowed:
                # force=True kills the worker process: a hung simulation never returns.
                self.ray.cancel(ref, force=True)
                del self.running[ref]
                self.workers_lost += 1
                self.ledger.lost(indices, f"timed out after {allowed:g} s")

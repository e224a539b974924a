"""Where evaluations run: the executor section of an experiment's config."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from revolt.errors import ConfigError

__all__ = ["EXECUTOR_KINDS", "ExecutorSettings"]

EXECUTOR_KINDS = ("pool", "ray")


#: The most worker processes one driver starts: each is a Python process with its own
#: engine, so far more than the machine's cores only slows it down (or exhausts memory).
MAX_WORKERS = 512


@dataclass(frozen=True)
class ExecutorSettings:
    """Where evaluations run. None of it changes results, so it is not compared on resume.

    ``workers`` defaults to a fixed 2 rather than the machine's core count, so that the
    resolved config reads the same on every machine. ``timeout`` is the wall-clock limit of
    one evaluation in seconds; ``address`` is the Ray cluster to join (``None`` starts a
    local one) and is ignored by the process pool. ``cache``: simulate each distinct robot
    once and reuse its outcome (:mod:`revolt.executors.cache`); the results are the same
    bit for bit either way, only the work differs.
    """

    kind: Literal["pool", "ray"] = "pool"
    workers: int = 2
    timeout: float = 300.0
    address: str | None = None
    cache: bool = True

    def __post_init__(self) -> None:
        if self.kind not in EXECUTOR_KINDS:
            raise ConfigError("kind", f"one of 'pool', 'ray' (got {self.kind!r})")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int):
            raise ConfigError("workers", f"an integer >= 0 (got {self.workers!r})")
        if self.workers < 0:
            raise ConfigError("workers", f"an integer >= 0 (got {self.workers})")
        if self.workers > MAX_WORKERS:
            raise ConfigError("workers", f"at most {MAX_WORKERS} (got {self.workers})")
        if not isinstance(self.cache, bool):
            raise ConfigError("cache", f"true or false (got {self.cache!r})")
        timeout = self.timeout
        if isinstance(timeout, bool) or not isinstance(timeout, int | float) or not timeout > 0:
            raise ConfigError("timeout", f"seconds > 0 (got {timeout!r})")

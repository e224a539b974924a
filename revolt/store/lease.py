"""Run leases: one driver per run at a time, with a heartbeat.

A driver takes a run's lease before it changes anything about the run, refreshes it while
it works (every few seconds from a background thread, and in the same transaction as each
committed generation), and gives it back when it stops. A second driver finds the lease
held and is refused, without touching the run. A lease whose owner is gone can be taken
over: its heartbeat is older than its ``stale_after`` seconds (the owner was killed on
another machine, or is frozen), or its owner ran on this machine and its process no
longer exists (killed with SIGKILL: no need to wait).

Heartbeats are the writers' clocks (UTC): drivers on several machines need clocks that
agree to well within ``stale_after`` (NTP does).
"""

from __future__ import annotations

import contextlib
import os
import secrets
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from revolt.errors import LeaseLost, RunBusy, UsageError
from revolt.store.models import ExperimentModel, LeaseModel, RunModel

__all__ = ["DEFAULT_STALE_AFTER", "Heartbeat", "Lease", "Owner", "check", "release", "take"]

#: Seconds without a heartbeat after which a lease may be taken over.
DEFAULT_STALE_AFTER = 60.0
# The background heartbeat's period: often enough that a lease never looks stale while
# its owner lives, rarely enough to cost nothing.
_MAX_INTERVAL = 5.0


@dataclass(frozen=True)
class Owner:
    """A driver process: where it runs and the pid that tells whether it still does."""

    host: str
    pid: int
    pid_space: str

    @classmethod
    def current(cls) -> Owner:
        """This process."""
        return cls(socket.gethostname(), os.getpid(), _pid_space())

    def describe(self) -> str:
        """``pid 123 on host``, for messages."""
        return f"pid {self.pid} on {self.host}"


@dataclass(frozen=True)
class Lease:
    """A run's lease as its holder knows it."""

    run_id: int
    token: str
    owner: Owner
    stale_after: float

    @property
    def interval(self) -> float:
        """Seconds between two background heartbeats."""
        return min(_MAX_INTERVAL, self.stale_after / 4)


def take(session: Session, run_id: int, owner: Owner, stale_after: float) -> Lease:
    """Take the run's lease for ``owner``, or raise :class:`RunBusy` naming its holder.

    Runs inside the caller's write transaction, with the run's row locked (PostgreSQL;
    SQLite writers hold the whole file), so two drivers cannot both take it.
    """
    if not stale_after > 0:
        raise UsageError(f"stale_after must be a number of seconds > 0 (got {stale_after})")
    if session.get(RunModel, run_id, with_for_update=True) is None:
        raise UsageError(f"no run with id {run_id}")
    holder = session.get(LeaseModel, run_id, with_for_update=True)
    now = _now()
    if holder is not None and not _gone(holder, now, owner):
        raise RunBusy(
            f"{_where(session, run_id)} is being run by {_owner(holder).describe()} (last "
            f"heartbeat {_age(holder, now):.0f} s ago); resume it once that driver has "
            f"stopped, or {holder.stale_after:g} s after its last heartbeat"
        )
    lease = Lease(run_id, secrets.token_hex(16), owner, float(stale_after))
    if holder is None:
        holder = LeaseModel(run_id=run_id)
        session.add(holder)
    holder.token = lease.token
    holder.host, holder.pid, holder.pid_space = owner.host, owner.pid, owner.pid_space
    holder.taken = holder.heartbeat = now
    holder.stale_after = lease.stale_after
    return lease


def check(session: Session, lease: Lease) -> None:
    """Refresh the heartbeat if ``lease`` is still held, else raise :class:`LeaseLost`.

    Called in the transaction of every write a holder makes to its run, so a driver that
    lost its lease (it was frozen past ``stale_after``) stores nothing more.
    """
    holder = session.get(LeaseModel, lease.run_id, with_for_update=True)
    if holder is None or holder.token != lease.token:
        taker = "another driver" if holder is None else _owner(holder).describe()
        raise LeaseLost(
            f"{_where(session, lease.run_id)} was taken over by {taker}, which found no "
            f"heartbeat from this driver for {lease.stale_after:g} s; this driver stops "
            "without changing the run"
        )
    holder.heartbeat = _now()


def release(session: Session, lease: Lease) -> None:
    """Give the lease back (nothing happens if it was taken over meanwhile)."""
    session.execute(
        delete(LeaseModel).where(LeaseModel.run_id == lease.run_id, LeaseModel.token == lease.token)
    )


class Heartbeat:
    """Calls ``renew`` every ``interval`` seconds on a daemon thread until stopped.

    A renewal that fails because the database is busy or unreachable is tried again at the
    next beat; one that finds the lease lost ends the thread (the next commit says so).
    """

    def __init__(self, renew: Callable[[], None], interval: float) -> None:
        self._renew = renew
        self._interval = interval
        self._stopped = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="revolt-lease", daemon=True)

    def start(self) -> None:
        """Start beating."""
        self._thread.start()

    def stop(self) -> None:
        """Stop beating; returns once a renewal in progress is done."""
        self._stopped.set()
        if self._thread.is_alive():
            self._thread.join()

    def _beat(self) -> None:
        while not self._stopped.wait(self._interval):
            try:
                self._renew()
            except LeaseLost:
                return
            except Exception:
                # Busy or unreachable: try at the next beat. The check made with every
                # commit is what guards the run; this only keeps the lease fresh.
                continue


def _gone(holder: LeaseModel, now: datetime, me: Owner) -> bool:
    """Whether the holder can no longer be working on the run."""
    if _age(holder, now) > holder.stale_after:
        return True
    here = holder.host == me.host and holder.pid_space == me.pid_space and bool(me.pid_space)
    return here and holder.pid != me.pid and not _alive(holder.pid)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: it exists
        return True
    return True


def _pid_space() -> str:
    """The kernel boot and pid namespace this process's pid belongs to ("" if unknown).

    A pid names a process only on one machine, since its last boot and inside one pid
    namespace (containers have their own), so liveness is asked only within that space.
    """
    parts = []
    with contextlib.suppress(OSError):
        with open("/proc/sys/kernel/random/boot_id", encoding="ascii") as handle:
            parts.append(handle.read().strip())
        parts.append(os.readlink("/proc/self/ns/pid"))
    return "/".join(parts) if len(parts) == 2 else ""


def _owner(holder: LeaseModel) -> Owner:
    return Owner(holder.host, holder.pid, holder.pid_space)


def _age(holder: LeaseModel, now: datetime) -> float:
    beat = holder.heartbeat
    # SQLite gives the stored UTC time back without its zone.
    if beat.tzinfo is None:
        beat = beat.replace(tzinfo=UTC)
    return (now - beat).total_seconds()


def _where(session: Session, run_id: int) -> str:
    row = session.execute(
        select(ExperimentModel.name, RunModel.repetition)
        .join(RunModel, RunModel.experiment_id == ExperimentModel.id)
        .where(RunModel.id == run_id)
    ).first()
    return f"run {run_id}" if row is None else f"{row[0]} rep {row[1]}"


def _now() -> datetime:
    return datetime.now(UTC)

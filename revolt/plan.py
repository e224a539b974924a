"""What a run of ``revolt evolve`` will do and roughly what it costs, before it starts.

The plan counts the evaluations still to do (a resumed run only its missing generations)
and prices them in CPU seconds per evaluation: the database's own stored CPU seconds for
that experiment when it has some, else a per-engine figure measured by the bench on
evolved robots (:data:`BENCH_CPU_S_PER_MINUTE`, less the share the cache reused there,
:data:`BENCH_REUSE`), times :data:`TERRAIN_COST` off flat ground. Evolved robots cost more
than random ones (more joints, more contacts), so the bench figure is the honest guess for
a new run.
Everything here is pure: the CLI reads the store and prints.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from revolt.config import ExperimentConfig

if TYPE_CHECKING:  # pandas is imported by whoever builds the cost frame
    import pandas as pd

__all__ = [
    "BENCH_CPU_S_PER_MINUTE",
    "BENCH_REUSE",
    "CONFIRM_ABOVE_S",
    "TERRAIN_COST",
    "ExperimentPlan",
    "Plan",
    "make_plan",
    "stored_rates",
]

#: CPU seconds one evaluation of 60 simulated seconds costs on an evolved robot, per
#: engine: the bench's ``engines`` part on the 57 robots of ``scripts/evolved.jsonl`` with
#: the current defaults, on a quiet machine (``scripts/bench.py --parts engines --repeats
#: 2``, docs/PERFORMANCE.md "Targets"). Shorter or longer evaluations scale with their
#: simulated time.
BENCH_CPU_S_PER_MINUTE: Mapping[str, float] = {"pybullet": 0.986, "mujoco": 0.156}
#: Share of evaluations the cache answers in a new run, per engine: the bench's short
#: two-experiment run on each (``scripts/bench.py --parts evolved,engines``,
#: ``cache_reuse_share`` and ``cache_reuse_share_mujoco``; docs/PERFORMANCE.md, "The
#: paper's protocol on both engines"); whole runs reused more (docs/PERFORMANCE.md has
#: their shares), so this errs on the long side.
BENCH_REUSE: Mapping[str, float] = {"pybullet": 0.399, "mujoco": 0.457}
#: How many times flat ground's CPU time an evaluation costs on each terrain: rough ground
#: (a heightfield) is about 2.2 times flat ground per simulated second on MuJoCo (the
#: studies of docs/RESULTS.md section 10.3: 0.0098-0.0112 CPU-hours per simulated
#: robot-hour against 0.0046-0.0050 on flat ground, the same experiments and seeds).
TERRAIN_COST: Mapping[str, float] = {"flat": 1.0, "rough": 2.2}
#: A run estimated longer than this (wall seconds) asks for confirmation in a terminal.
CONFIRM_ABOVE_S = 3600.0


@dataclass(frozen=True)
class ExperimentPlan:
    """One experiment's share of a plan."""

    name: str
    engine: str
    repetitions: int
    generations: int
    evaluations: int  # still to do: all of them for a new run, the rest when resuming
    cpu_s_per_eval: float
    source: str  # where cpu_s_per_eval comes from: "database" or "bench"
    reuse: float  # share of evaluations expected from the cache

    @property
    def cpu_s(self) -> float:
        """The CPU seconds the simulated (not reused) evaluations are expected to take."""
        return self.evaluations * (1.0 - self.reuse) * self.cpu_s_per_eval


@dataclass(frozen=True)
class Plan:
    """Every experiment of a run and its total estimated cost on ``workers`` processes."""

    experiments: tuple[ExperimentPlan, ...]
    workers: int

    @property
    def evaluations(self) -> int:
        """Evaluations still to do over all experiments."""
        return sum(e.evaluations for e in self.experiments)

    @property
    def cpu_s(self) -> float:
        """Estimated CPU seconds of all experiments."""
        return sum(e.cpu_s for e in self.experiments)

    @property
    def wall_s(self) -> float:
        """Estimated wall seconds: the CPU time spread over the workers (0 = in-process)."""
        return self.cpu_s / max(1, self.workers)

    @property
    def needs_confirmation(self) -> bool:
        """Whether the run is long enough to ask before starting it (in a terminal)."""
        return self.wall_s > CONFIRM_ABOVE_S

    def lines(self) -> list[str]:
        """The plan in words, one line per experiment and one for the total."""
        out = []
        for e in self.experiments:
            where = "stored CPU time" if e.source == "database" else "bench, evolved robots"
            reuse = f", {100 * e.reuse:.0f}% expected reused" if e.reuse else ""
            runs = f"{e.repetitions} repetition{'' if e.repetitions == 1 else 's'}"
            out.append(
                f"{e.name}: {runs} x {e.generations} generations, "
                f"{e.evaluations} evaluations to do on {e.engine}, "
                f"{e.cpu_s_per_eval:.2f} CPU s each ({where}){reuse}"
            )
        out.append(
            f"total: {self.evaluations} evaluations, about {duration_text(self.cpu_s)} CPU, "
            f"{duration_text(self.wall_s)} wall on {max(1, self.workers)} worker(s)"
        )
        return out


def make_plan(
    configs: Sequence[ExperimentConfig],
    done: Mapping[tuple[str, int], int | None],
    rates: Mapping[str, tuple[float, float]],
) -> Plan:
    """The plan of running ``configs``.

    ``done`` maps (experiment, repetition) to its last committed generation (``None``: the
    run exists but stored nothing yet; missing: not started). ``rates`` maps an experiment
    to its stored (CPU seconds per simulated evaluation, share reused), see
    :func:`stored_rates`. Workers are those of the first config (the executor they share).
    """
    plans = []
    for config in configs:
        evolution = config.evolution
        todo = 0
        for repetition in range(config.repetitions):
            last = done.get((config.name, repetition))
            first = evolution.mu if last is None else 0
            todo += first + (evolution.generations - (last or 0)) * evolution.lam
        engine = config.simulation.engine
        if config.name in rates:
            cpu, reuse = rates[config.name]
            source = "database"
        else:
            minutes = config.simulation.duration / 60.0
            cpu = BENCH_CPU_S_PER_MINUTE[engine] * minutes * TERRAIN_COST[config.task.terrain]
            reuse, source = BENCH_REUSE[engine], "bench"
        if not config.executor.cache:
            reuse = 0.0
        plans.append(
            ExperimentPlan(
                config.name,
                engine,
                config.repetitions,
                evolution.generations,
                todo,
                cpu,
                source,
                reuse,
            )
        )
    workers = configs[0].executor.workers if configs else 1
    return Plan(tuple(plans), workers)


def stored_rates(costs: pd.DataFrame) -> dict[str, tuple[float, float]]:
    """Per experiment of a cost frame (``Store.cost_frame``): mean CPU seconds of its
    simulated evaluations and the share of evaluations reused from the cache.

    Experiments whose evaluations recorded no CPU time (older databases) are left out.
    """
    out: dict[str, tuple[float, float]] = {}
    for name, rows in costs.groupby("experiment"):
        simulated = rows.loc[~rows["reused"], "cpu_s"].dropna()
        if simulated.empty:
            continue
        out[str(name)] = (float(simulated.mean()), float(rows["reused"].mean()))
    return out


def duration_text(seconds: float) -> str:
    """A duration as a person reads it: ``45 s``, ``12 min``, ``14.2 h``."""
    if not math.isfinite(seconds):
        return "unknown"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"

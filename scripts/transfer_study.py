"""Do the findings of robots evolved on one engine hold when they are simulated on the other?

    .venv/bin/python scripts/transfer_study.py --db runs/paper-mujoco.db \\
        --engine pybullet --capacity 3.47 --out docs/results/transfer --workers 2

(``--repetitions N``: only the first N repetitions of each experiment.)

Every finished repetition's final population (the members of its last generation, copies
included) is simulated again on ``--engine`` with the stored config of its experiment,
only the engine and the battery's capacity changed (each engine's own calibration: 3.47 J
on PyBullet, 3.05 J on MuJoCo). Each distinct genotype is simulated once and stands for
all its copies. Per experiment, repetition and engine, from the robots valid on that
engine: the median speed, the median share of the battery left, the share that ran dry
and the median balance.

Tests use the repetition as the unit: on each engine, battery against baseline
(Mann-Whitney U, independent repetitions); per experiment, the stored engine against the
other on the same robots (Wilcoxon signed-rank, paired by repetition). Writes
``per_repetition.csv``, ``tests.csv`` and ``study.md`` under ``--out`` and prints the
Markdown. This asks whether the evolved robots' measures carry over, not what evolution
would find on the other engine: that needs the protocol run there (docs/RESULTS.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pandas as pd
from measure_study import listed, markdown, rank_columns

from revolt.analysis.stats import rank_test
from revolt.config import ExperimentConfig
from revolt.executors import EvalTask
from revolt.measures import Measures
from revolt.sim import simulate
from revolt.store import open_store

SEED = 0
VALUES = ("median_speed", "charge_share", "ran_dry", "median_balance")

#: (experiment, repetition, stored engine's measures of each member, the genotypes).
Population = tuple[str, int, list[Measures], list[str]]


def final_populations(
    db: str, repetitions: int | None = None
) -> tuple[list[Population], dict[str, ExperimentConfig]]:
    """The members of every finished run's last generation (of the first ``repetitions``
    repetitions of each experiment, if given), with the experiments' configs."""
    found: list[Population] = []
    configs: dict[str, ExperimentConfig] = {}
    with open_store(db, create=False) as store:
        for experiment in store.experiments():
            configs[experiment.name] = experiment.config
            for run in store.runs(experiment.id):
                # an unfinished repetition is left out, as by `revolt analyze --finished`
                wanted = repetitions is None or run.repetition < repetitions
                done = run.status == "finished"
                last = store.last_generation(run.id) if done and wanted else None
                if last is None:
                    continue
                members = last[1]
                found.append(
                    (
                        experiment.name,
                        run.repetition,
                        [m.measures for m in members],
                        [m.genotype_json for m in members],
                    )
                )
    return found, configs


def on_engine(config: ExperimentConfig, engine: str, capacity: float) -> ExperimentConfig:
    simulation = dataclasses.replace(config.simulation, engine=engine, capacity=capacity)
    return dataclasses.replace(config, simulation=simulation)


def _simulate(item: tuple[ExperimentConfig, str]) -> Measures:
    config, genotype = item
    task = EvalTask.of(config, genotype)
    return simulate(task.job(task.develop()))


def values(measures: list[Measures], capacity: float) -> dict[str, float]:
    """A repetition's summary on one engine, from the robots valid there."""
    valid = [m for m in measures if m.valid]
    if not valid:
        return dict.fromkeys(VALUES, math.nan)
    return {
        "median_speed": statistics.median(m.speed for m in valid),
        "charge_share": statistics.median(m.remaining_charge / capacity for m in valid),
        "ran_dry": sum(m.depleted for m in valid) / len(valid),
        "median_balance": statistics.median(m.balance for m in valid),
    }


def study(
    populations: list[Population],
    configs: dict[str, ExperimentConfig],
    engine: str,
    capacity: float,
    workers: int,
) -> pd.DataFrame:
    """One row per experiment, repetition and engine (the stored one and ``engine``)."""
    wanted = {
        (name, genotype)
        for name, _rep, _measures, genotypes in populations
        for genotype in genotypes
    }
    jobs = sorted(wanted)
    items = [(on_engine(configs[name], engine, capacity), genotype) for name, genotype in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        simulated = dict(zip(jobs, pool.map(_simulate, items, chunksize=4), strict=True))
    rows = []
    for name, repetition, stored, genotypes in populations:
        own = configs[name].simulation
        other = [simulated[(name, genotype)] for genotype in genotypes]
        for label, measures, cap in ((own.engine, stored, own.capacity), (engine, other, capacity)):
            row = {"experiment": name, "repetition": repetition, "engine": label}
            rows.append({**row, "robots": len(measures), **values(measures, cap)})
    print(f"simulated {len(jobs)} distinct genotypes on {engine}")
    frame = pd.DataFrame(rows)
    order = {label: k for k, label in enumerate(dict.fromkeys(frame["engine"]))}  # stored first
    return frame.sort_values(["engine", "experiment", "repetition"], key=_ordered(order))


def _ordered(order: dict[str, int]) -> Callable[[pd.Series], pd.Series]:
    return lambda column: column.map(order) if column.name == "engine" else column


def tests(summary: pd.DataFrame) -> pd.DataFrame:
    """Battery against baseline on each engine; each experiment's two engines paired."""
    rows = []
    engines = list(dict.fromkeys(summary["engine"]))
    for column in VALUES:
        for engine in engines:
            mine = summary[summary["engine"] == engine].set_index(["experiment", "repetition"])
            x = mine.loc["baseline", column].dropna().tolist() if "baseline" in mine.index else []
            y = mine.loc["battery", column].dropna().tolist() if "battery" in mine.index else []
            rows.append(_row(column, f"baseline vs battery ({engine})", x, y, paired=False))
        for experiment in dict.fromkeys(summary["experiment"]):
            mine = summary[summary["experiment"] == experiment]
            wide = mine.pivot(index="repetition", columns="engine", values=column).dropna()
            x, y = (wide[e].tolist() for e in engines)
            rows.append(_row(column, f"{engines[0]} vs {engines[1]} ({experiment})", x, y, True))
    return pd.DataFrame(rows)


def _row(what: str, pair: str, x: list[float], y: list[float], paired: bool) -> dict[str, object]:
    row: dict[str, object] = {"value": what, "comparison": pair, "first": listed(x)}
    row["second"] = listed(y)
    if not x or not y:
        return {**row, "test": "not computed: a group has no repetition"}
    result = rank_test(x, y, paired=paired, seed=SEED)
    return {**row, "test": result.test, **rank_columns(result)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--db", required=True, help="SQLite file or SQLAlchemy URL")
    parser.add_argument("--engine", default="pybullet", help="the engine to simulate on")
    parser.add_argument("--capacity", type=float, required=True, help="its battery (J)")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--repetitions", type=int, help="only the first N of each experiment")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    populations, configs = final_populations(args.db, args.repetitions)
    if not populations:
        raise SystemExit(f"transfer_study: no finished repetition in {args.db}")
    stored = {config.simulation.engine for config in configs.values()}
    if args.engine in stored:
        raise SystemExit(f"transfer_study: {args.db} was simulated on {args.engine} already")
    summary = study(populations, configs, args.engine, args.capacity, args.workers)
    compared = tests(summary)
    args.out.mkdir(parents=True, exist_ok=True)
    summary.to_csv(args.out / "per_repetition.csv", index=False)
    compared.to_csv(args.out / "tests.csv", index=False)
    text = "\n\n".join((markdown(summary), markdown(compared)))
    (args.out / "study.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()

"""The speed window: what the evaluation time alone does to the measured speed.

    .venv/bin/python studies/window/window.py --db runs/paper-mujoco.db \\
        --out studies/window/results --workers 2

Every distinct genotype of every finished repetition's final population is simulated
again with its experiment's stored config, watched by a trajectory recorder (a row per
control step, 8 per second): the replay must give the stored measures bit for bit, and
the study stops if one does not. From the trajectory of the core:

- the displacement speed over the first 10, 20, 30 and 60 s: the straight-line distance
  from the start to the pose at that time, over that time (a robot that ran dry earlier
  stops where it was, over the time it lived, as the stored speed counts it);
- the path speed: the length of the path the core's position traced (sampled each control
  step) over the time it lived;
- the heading change: how far the core's yaw turned, net, from start to end (degrees).

Each genotype is then evaluated as a whole run of ``--window`` seconds (default 30), with
everything else as stored (the same battery): the same robots before evolution could adapt
to the shorter window. Per experiment and repetition, the medians over the final population
(copies counted, as the stored population counts them).

Tests use the repetition as the unit: within an experiment every value of a repetition
comes from the same robots, so windows are compared pair by pair (Wilcoxon signed-rank);
each experiment's comparisons are one family, Holm-corrected. Writes ``robots.csv``,
``per_repetition.csv``, ``overview.csv`` (per experiment, the median over repetitions),
``tests.csv``, ``window.png`` and ``study.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import cast

import numpy as np
import pandas as pd

from revolt.analysis.data import experiment_config, final_generation
from revolt.analysis.families import adjust, markdown, test_row
from revolt.analysis.queries import load_analysis
from revolt.config import ExperimentConfig
from revolt.executors import EvalTask
from revolt.measures import Measures
from revolt.replay.trajectory import TrajectoryRecorder
from revolt.sim import simulate
from revolt.store import open_store

WINDOWS = (10.0, 20.0, 30.0, 60.0)
STORED = ("speed", "remaining_charge", "energy", "balance", "lifetime")
SEED = 0
#: The paper's battery median speed (cm/s).
PAPER_BATTERY_MEDIAN = 3.95


@dataclasses.dataclass(frozen=True)
class Job:
    experiment: str
    genotype: str
    config: ExperimentConfig
    stored: dict[str, float]
    window: float


def final_robots(
    db: Path, repetitions: int | None
) -> tuple[pd.DataFrame, dict[str, ExperimentConfig]]:
    """The final population of every finished repetition (copies included), with each
    robot's genotype and stored measures, and the experiments' configs."""
    with open_store(db, create=False) as store:
        data = load_analysis(store, finished=True)
        final = final_generation(data)
        if repetitions is not None:
            final = final[final["repetition"] < repetitions]
        genotypes = data.genotypes([str(i) for i in dict.fromkeys(final["robot_id"])])
        configs = {name: experiment_config(data, name) for name in data.experiments}
    missing = [name for name, config in configs.items() if config is None]
    if missing:
        raise SystemExit(f"{db}: no stored config for {', '.join(missing)}")
    final = final.assign(genotype=[genotypes[str(i)] for i in final["robot_id"]])
    return final, cast(dict[str, ExperimentConfig], configs)


def watched(job: Job) -> dict[str, float]:
    """One genotype: its trajectory's window speeds, path speed and heading change at its
    stored duration, and its speed in a run of ``job.window`` seconds."""
    task = EvalTask.of(job.config, job.genotype)
    recorder = TrajectoryRecorder(job.config.simulation.capacity)
    replayed = simulate(task.job(task.develop()), recorder)
    recorder.finish(replayed)  # the row at the end of the run, as a replay's CSV has it
    row = trajectory_figures(np.asarray(recorder.rows, dtype=float), replayed.lifetime)
    row["replay_equal"] = float(_same(replayed, job.stored))
    row["stored_speed"] = job.stored["speed"]
    simulation = dataclasses.replace(job.config.simulation, duration=job.window)
    short = EvalTask.of(dataclasses.replace(job.config, simulation=simulation), job.genotype)
    evaluated = simulate(short.job(short.develop()))
    row["run_speed"] = evaluated.speed if evaluated.valid else math.nan
    row["run_depleted"] = float(evaluated.depleted)
    return row


def _same(replayed: Measures, stored: dict[str, float]) -> bool:
    return all(float(getattr(replayed, name)) == value for name, value in stored.items())


def trajectory_figures(rows: np.ndarray, lifetime: float) -> dict[str, float]:
    """Window speeds (cm/s), path speed (cm/s) and net heading change (degrees) of a
    trajectory whose rows are ``time, x, y, z, roll, pitch, yaw, ...``."""
    time, xy, yaw = rows[:, 0], rows[:, 1:3], rows[:, 6]
    figures: dict[str, float] = {}
    for window in WINDOWS:
        until = min(window, lifetime)
        last = int(np.searchsorted(time, until + 1e-9)) - 1
        span = time[last] - time[0]
        distance = float(np.linalg.norm(xy[last] - xy[0]))
        figures[f"speed_{window:g}s"] = 100.0 * distance / span if span > 0 else 0.0
    steps = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    span = time[-1] - time[0]
    figures["path_speed"] = 100.0 * float(steps.sum()) / span if span > 0 else 0.0
    figures["heading_change"] = abs(math.degrees(float(np.unwrap(yaw)[-1] - yaw[0])))
    return figures


def simulate_all(jobs: Sequence[Job], workers: int) -> list[dict[str, float]]:
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(watched, jobs, chunksize=4))


def per_repetition(final: pd.DataFrame, robots: pd.DataFrame) -> pd.DataFrame:
    """Medians per experiment and repetition over the final population, copies counted."""
    joined = final.merge(robots, on=["experiment", "genotype"], how="left")
    valid = joined[joined["valid"].astype(bool)]
    columns = [c for c in robots.columns if c not in ("experiment", "genotype", "replay_equal")]
    rows = []
    for _, group in valid.groupby(["experiment", "repetition"]):
        first = group.iloc[0]
        row: dict[str, object] = {
            "experiment": str(first["experiment"]),
            "repetition": int(first["repetition"]),
        }
        row["robots"] = len(group)
        for column in columns:
            values = group[column].astype(float).dropna()
            row[column] = float(values.median()) if len(values) else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def tests(summary: pd.DataFrame, window: float) -> pd.DataFrame:
    """Per experiment (a family each): each shorter window's speed against the full run's,
    the path speed against the displacement speed, and the run of ``window`` seconds
    against the full run."""
    rows = []
    full = f"speed_{max(WINDOWS):g}s"
    for experiment, mine in summary.groupby("experiment", sort=True):
        mine = mine.sort_values("repetition")
        pairs = [(f"speed_{w:g}s", full) for w in WINDOWS if w < max(WINDOWS)]
        pairs += [("path_speed", full), ("run_speed", "stored_speed")]
        for first, second in pairs:
            x, y = mine[first].astype(float), mine[second].astype(float)
            keep = ~(x.isna() | y.isna())
            rows.append(
                test_row(
                    str(experiment),
                    f"median {first} - median {second}",
                    f"{first} vs {second}"
                    if first != "run_speed"
                    else f"{window:g} s run vs stored",
                    x[keep].tolist(),
                    y[keep].tolist(),
                    paired=True,
                    seed=SEED,
                )
            )
    return adjust(rows)


def figure(summary: pd.DataFrame, robots: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    for experiment, mine in summary.groupby("experiment", sort=True):
        values = [mine[f"speed_{w:g}s"].astype(float).to_numpy() for w in WINDOWS]
        medians = [float(np.median(v)) for v in values]
        for repetition in range(len(mine)):
            left.plot(WINDOWS, [v[repetition] for v in values], color="0.8", lw=0.7)
        left.plot(WINDOWS, medians, marker="o", lw=2, label=str(experiment))
        right.scatter(
            robots.loc[robots["experiment"] == experiment, "speed_60s"],
            robots.loc[robots["experiment"] == experiment, "path_speed"],
            s=6,
            label=str(experiment),
        )
    left.axhline(PAPER_BATTERY_MEDIAN, color="k", ls="--", lw=0.8, label="paper's battery median")
    left.set(xlabel="window (s)", ylabel="median displacement speed (cm/s)", xticks=WINDOWS)
    left.legend(fontsize=8)
    top = float(np.nanmax(robots[["speed_60s", "path_speed"]].to_numpy()))
    right.plot([0, top], [0, top], color="k", lw=0.8)
    right.set(xlabel="displacement speed over 60 s (cm/s)", ylabel="path speed (cm/s)")
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--db", type=Path, required=True, help="the 60 s protocol's database")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--window", type=float, default=30.0, help="the shorter run (s)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repetitions", type=int, help="only the first N repetitions")
    args = parser.parse_args()
    final, configs = final_robots(args.db, args.repetitions)
    distinct = final.drop_duplicates(["experiment", "genotype"])
    jobs = [
        Job(
            str(row.experiment),
            str(row.genotype),
            configs[str(row.experiment)],
            _stored(row),
            args.window,
        )
        for row in distinct.itertuples(index=False)
    ]
    figures = simulate_all(jobs, args.workers)
    robots = pd.DataFrame(
        [
            {"experiment": j.experiment, "genotype": j.genotype, **f}
            for j, f in zip(jobs, figures, strict=True)
        ]
    )
    unequal = int((robots["replay_equal"] == 0).sum())
    if unequal:
        raise SystemExit(f"{unequal} of {len(robots)} replays differ from their stored measures")
    summary = per_repetition(final, robots)
    compared = tests(summary, args.window)
    args.out.mkdir(parents=True, exist_ok=True)
    robots.drop(columns=["genotype"]).assign(
        genotype_hash=[hash_of(g) for g in robots["genotype"]]
    ).to_csv(args.out / "robots.csv", index=False)
    summary.to_csv(args.out / "per_repetition.csv", index=False)
    _medians(summary).to_csv(args.out / "overview.csv", index=False)
    compared.to_csv(args.out / "tests.csv", index=False)
    figure(summary, robots, args.out / "window.png")
    text = "\n\n".join(
        (
            f"{len(robots)} distinct genotypes replayed, each equal to its stored measures.",
            markdown(_medians(summary)),
            markdown(compared.drop(columns=["id"])),
        )
    )
    (args.out / "study.md").write_text(text + "\n")
    print(text)


def _stored(row: object) -> dict[str, float]:
    """The stored measures the replay must give again, bit for bit."""
    return {name: float(getattr(row, name)) for name in STORED}


def hash_of(genotype: str) -> str:
    import hashlib

    return hashlib.sha256(genotype.encode()).hexdigest()[:16]


def _medians(summary: pd.DataFrame) -> pd.DataFrame:
    """Per experiment (its ``id``): the median over repetitions of each per-repetition
    median."""
    columns = [c for c in summary.columns if c not in ("experiment", "repetition")]
    medians = summary.groupby("experiment")[columns].median().reset_index()
    return medians.rename(columns={"experiment": "id"})


if __name__ == "__main__":
    main()

"""Tables and figures of the studies in docs/RESULTS.md, from their databases.

    .venv/bin/python scripts/studies.py --db studies.db --db reproduction.db \\
        --db reproduction-pybullet.db --out docs/results/studies

Every experiment of every database is summarised at its final stored generation (all
repetitions pooled); an experiment name that occurs in several databases is prefixed
with the database's stem. Writes ``final.md`` / ``final.csv`` (one row per experiment),
``exploration.png`` / ``exploration.csv`` (the fastest valid robot of each generation
against the evaluations spent, mean over repetitions), ``median_speed.png`` (median
speed per generation), ``fronts.png`` / ``fronts.csv`` (every experiment's final robots
and non-dominated front on one plot) and ``costs.md`` / ``costs.csv`` (per experiment:
evaluations, the share reused from the cache, simulated robot-seconds, CPU and wall
hours), and prints the table. ``--repetition R`` keeps only those repetitions (one seed
on two engines, say); ``--generation N`` compares every experiment at generation N at
most (for example a long run against a shorter one of the same seed).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from revolt.analysis.stats import welch_test
from revolt.config import ExperimentConfig
from revolt.evolution.nsga2 import non_dominated_ranks
from revolt.store import open_store

Loaded = tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, dict[str, ExperimentConfig]]


def load(dbs: Sequence[Path]) -> Loaded:
    """Population, cost and generation frames of all databases, and each experiment's config."""
    stored = []
    for db in dbs:
        with open_store(db, create=False) as store:
            tables = (store.population_frame(), store.cost_frame(), store.generation_frame())
            stored.append((db, tables, store.experiment_configs()))
    counts = pd.Series([name for _, _, configs in stored for name in configs]).value_counts()
    merged: dict[str, ExperimentConfig] = {}
    parts: list[list[pd.DataFrame]] = [[], [], []]
    for db, tables, configs in stored:
        rename = {n: f"{db.stem}:{n}" for n in configs if counts[n] > 1}
        for part, frame in zip(parts, tables, strict=True):
            frame["experiment"] = frame["experiment"].replace(rename)
            part.append(frame)
        merged.update({rename.get(n, n): c for n, c in configs.items()})
    population, costs, generations = (pd.concat(p, ignore_index=True) for p in parts)
    return population, costs, generations, merged


def cost_table(costs: pd.DataFrame, generations: pd.DataFrame) -> pd.DataFrame:
    """Per experiment: evaluations, share reused, simulated robot-seconds, CPU and wall hours."""
    costs = costs.assign(simulated_s=costs["lifetime"].where(~costs["reused"], 0.0))
    table = costs.groupby("experiment", sort=False).agg(
        runs=("repetition", "nunique"),
        evaluations=("lifetime", "size"),
        reused_share=("reused", "mean"),
        simulated_robot_hours=("simulated_s", lambda s: s.sum() / 3600),
        cpu_hours=("cpu_s", lambda s: s.sum() / 3600),
    )
    wall = generations.groupby("experiment")["wall_time"].sum() / 3600
    return table.assign(wall_hours=wall).reset_index()


def final_rows(population: pd.DataFrame) -> pd.DataFrame:
    """Each experiment's members at its highest stored generation (valid ones only)."""
    last = population.groupby("experiment")["generation"].transform("max")
    final = population[(population["generation"] == last) & population["valid"].astype(bool)]
    return final.reset_index(drop=True)


def reference_of(name: str, configs: dict[str, ExperimentConfig]) -> str | None:
    """The reference experiment a study is compared with (same database prefix)."""
    prefix = name.rpartition(":")[0]
    formulation = configs[name].evolution.formulation
    wanted = "baseline" if formulation == "speed" else "battery"
    reference = f"{prefix}:{wanted}" if prefix else wanted
    return reference if reference in configs and reference != name else None


def final_table(population: pd.DataFrame, configs: dict[str, ExperimentConfig]) -> pd.DataFrame:
    """One row per experiment: scale, speed, charge, energy, joints, balance, Welch p."""
    final = final_rows(population)
    rows = []
    for name, group in final.groupby("experiment", sort=False):
        config = configs[str(name)]
        reference = reference_of(str(name), configs)
        p = float("nan")
        if reference is not None:
            other = final.loc[final["experiment"] == reference, "speed"]
            p = welch_test(group["speed"].tolist(), other.tolist(), (str(name), reference)).p
        speed = group["speed"]
        rows.append(
            {
                "experiment": name,
                "engine": config.simulation.engine,
                "mu": config.evolution.mu,
                "generation": int(group["generation"].max()),
                "repetitions": int(group["repetition"].nunique()),
                "robots": len(group),
                "speed_median": speed.median(),
                "speed_q1": speed.quantile(0.25),
                "speed_q3": speed.quantile(0.75),
                "speed_max": speed.max(),
                "charge_median": group["remaining_charge"].median(),
                "energy_median": group["energy"].median(),
                "ran_dry": float(group["depleted"].astype(bool).mean()),
                "joints_median": group["joints"].median(),
                "balance_median": group["balance"].median(),
                "vs": reference or "",
                "welch_p_speed": p,
            }
        )
    return pd.DataFrame(rows)


def exploration(population: pd.DataFrame, configs: dict[str, ExperimentConfig]) -> pd.DataFrame:
    """The fastest valid robot per generation, mean over repetitions, by evaluations."""
    valid = population[population["valid"].astype(bool)]
    best = valid.groupby(["experiment", "repetition", "generation"])["speed"].max().reset_index()
    mean = best.groupby(["experiment", "generation"])["speed"].mean().reset_index()
    mu = mean["experiment"].map(lambda n: configs[n].evolution.mu)
    lam = mean["experiment"].map(lambda n: configs[n].evolution.lam)
    mean["evaluations"] = mu + mean["generation"] * lam
    return mean.rename(columns={"speed": "max_speed_mean"})


def fronts_figure(final: pd.DataFrame) -> tuple[Figure, pd.DataFrame]:
    """Every experiment's final robots and its non-dominated front on one plot."""
    figure = Figure(figsize=(8, 5))
    ax = figure.subplots()
    fronts = []
    for name, rows in final.groupby("experiment", sort=True):
        points = rows[["speed", "remaining_charge"]].to_numpy(dtype=float)
        front = rows[non_dominated_ranks(points) == 0].sort_values("speed")
        fronts.append(front.assign(experiment=name))
        dots = ax.scatter(rows["speed"], rows["remaining_charge"], s=8, alpha=0.35)
        colour = tuple(np.asarray(dots.get_facecolor())[0, :3])  # faint dots, a strong front
        ax.plot(front["speed"], front["remaining_charge"], "o-", color=colour, markersize=3,
                linewidth=1.2, label=f"{name} ({len(front)} on the front)")  # fmt: skip
    ax.set_xlabel("speed (cm/s)")
    ax.set_ylabel("remaining charge (J)")
    ax.set_title("Final robots (dots) and non-dominated fronts (lines), repetitions pooled")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    columns = ["experiment", "repetition", "robot_id", "speed", "remaining_charge"]
    return figure, pd.concat(fronts, ignore_index=True)[columns]


def curve_figure(frame: pd.DataFrame, x: str, y: str, title: str, ylabel: str) -> Figure:
    figure = Figure(figsize=(8, 5))
    ax = figure.subplots()
    for name, rows in frame.groupby("experiment", sort=True):
        ax.plot(rows[x], rows[y], label=str(name), linewidth=1.2)
    ax.set_xlabel(x.replace("_", " "))
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return figure


def markdown(table: pd.DataFrame) -> str:
    """The table as Markdown: two decimals, p-values to three significant digits."""

    def cell(column: str, value: object) -> str:
        if not isinstance(value, float):
            return str(value)
        if np.isnan(value):
            return ""
        return f"{value:.3g}" if column == "welch_p_speed" else f"{value:.2f}"

    header = "| " + " | ".join(table.columns) + " |"
    rule = "|" + "---|" * len(table.columns)
    lines = [
        "| " + " | ".join(cell(c, v) for c, v in zip(table.columns, row, strict=True)) + " |"
        for row in table.itertuples(index=False)
    ]
    return "\n".join([header, rule, *lines]) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", type=Path, action="append", required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--experiment", action="append", help="only these (repeatable)")
    parser.add_argument("--generation", type=int, help="compare at this generation at most")
    parser.add_argument("--repetition", type=int, action="append", help="only these")
    args = parser.parse_args()
    population, costs, generations, configs = load(args.db)
    # A cost row belongs to the generation its robot was born in.
    frames = [population, costs.rename(columns={"born": "generation"}), generations]
    for column, wanted in (("experiment", args.experiment), ("repetition", args.repetition)):
        if wanted:
            frames = [frame[frame[column].isin(wanted)] for frame in frames]
    if args.generation is not None:
        frames = [frame[frame["generation"] <= args.generation] for frame in frames]
    population, costs, generations = frames
    args.out.mkdir(parents=True, exist_ok=True)
    spent = cost_table(costs, generations)
    spent.to_csv(args.out / "costs.csv", index=False)
    (args.out / "costs.md").write_text(markdown(spent), encoding="utf-8")
    table = final_table(population, configs)
    table.to_csv(args.out / "final.csv", index=False)
    (args.out / "final.md").write_text(markdown(table), encoding="utf-8")
    curves = exploration(population, configs)
    curves.to_csv(args.out / "exploration.csv", index=False)
    figure = curve_figure(
        curves, "evaluations", "max_speed_mean", "Fastest valid robot per generation",
        "speed (cm/s), mean over repetitions",
    )  # fmt: skip
    figure.savefig(args.out / "exploration.png", dpi=120, bbox_inches="tight")
    medians = population[population["valid"].astype(bool)]
    medians = medians.groupby(["experiment", "generation"])["speed"].median().reset_index()
    figure = curve_figure(
        medians, "generation", "speed", "Median speed per generation (repetitions pooled)",
        "speed (cm/s)",
    )  # fmt: skip
    figure.savefig(args.out / "median_speed.png", dpi=120, bbox_inches="tight")
    figure, fronts = fronts_figure(final_rows(population))
    figure.savefig(args.out / "fronts.png", dpi=120, bbox_inches="tight")
    fronts.to_csv(args.out / "fronts.csv", index=False)
    print(markdown(table))


if __name__ == "__main__":
    main()

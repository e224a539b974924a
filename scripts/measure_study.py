"""Does the energy measure explain the battery experiment's speed and Table 2? (docs/RESULTS.md)

    .venv/bin/python scripts/measure_study.py \\
        --db positive=runs/measure-positive.db --db original=runs/measure-original.db \\
        --out docs/results/energy-measure

Each database holds the paper's two experiments (``baseline`` and ``battery``) run under
one energy measure (profiles ``measure-positive-mujoco`` and ``measure-original-mujoco``).
Per measure and repetition, from the valid robots of the final generation:

- the battery experiment's median speed, its fastest robot and how far its median is from
  the paper's 3.95 cm/s;
- the fast end of its front: the non-dominated robots (speed, remaining charge), how many
  of them ran dry (0 J left: they all tie on charge, so the front keeps one of them), and
  the speed of the fastest front robot;
- Table 2: the mean speed of the robots with the most joints the body allows (9), per
  experiment, and the battery's minus the baseline's;
- the baseline's distinct bodies and the spread (IQR) of its speeds.

Tests use the repetition as the unit: between the two measures, the same experiment's
repetition r shares its random streams (same seed and experiment name, each experiment
its own streams), so they are paired (Wilcoxon signed-rank); between the two experiments
of one measure, repetitions are independent (Mann-Whitney U). Only repetitions finished
in every database given are used; a comparison whose experiment a database lacks is
listed as not computed (the k = 4 study runs only the baseline). Writes
``per_repetition.csv``, ``tests.csv`` and ``study.md`` (both tables in Markdown) under
``--out`` and prints the Markdown.
"""

from __future__ import annotations

import argparse
import itertools
import math
from pathlib import Path
from typing import cast

import numpy as np
import pandas as pd

from revolt.analysis.data import final_generation
from revolt.analysis.queries import load_analysis
from revolt.analysis.repetitions import identities
from revolt.analysis.stats import RankTest, rank_test
from revolt.evolution.nsga2 import non_dominated_ranks
from revolt.measures import valid_mask
from revolt.store import open_store

#: The paper's battery median speed (cm/s) and its Table 2 joint count.
PAPER_BATTERY_MEDIAN = 3.95
MOST_JOINTS = 9
SEED = 0


def summarise(label: str, db: Path) -> pd.DataFrame:
    """One row per experiment and finished repetition of ``db``: the study's values."""
    with open_store(db, create=False) as store:
        data = load_analysis(store, finished=True)  # an unfinished repetition is left out
        final = final_generation(data)
        valid = final[valid_mask(final)]
        keyed = identities(data, valid)
    rows = []
    for key, robots in keyed.groupby(["experiment", "repetition"]):
        experiment, repetition = cast(tuple[str, int], key)
        rows.append(_values(label, str(experiment), int(repetition), robots))
    return pd.DataFrame(rows)


def _values(
    label: str, experiment: str, repetition: int, robots: pd.DataFrame
) -> dict[str, object]:
    speed = robots["speed"].astype(float)
    charge = robots["remaining_charge"].astype(float)
    front = robots[non_dominated_ranks(np.column_stack([speed, charge])) == 0]
    most = robots[robots["joints"].astype(int) == MOST_JOINTS]["speed"].astype(float)
    return {
        "measure": label,
        "experiment": experiment,
        "repetition": repetition,
        "robots": len(robots),
        "median_speed": float(speed.median()),
        "speed_iqr": float(speed.quantile(0.75) - speed.quantile(0.25)),
        "fastest": float(speed.max()),
        "gap_to_paper": abs(float(speed.median()) - PAPER_BATTERY_MEDIAN),
        "ran_dry": float((charge <= 0.0).mean()),
        "front_robots": int(front["robot_id"].nunique()),
        "front_dry": int(
            front.loc[front["remaining_charge"].astype(float) <= 0.0, "robot_id"].nunique()
        ),
        "front_fastest": float(front["speed"].astype(float).max()),
        "nine_joint_robots": len(most),
        "nine_joint_speed": float(most.mean()) if len(most) else math.nan,
        "bodies": int(robots["body"].nunique()),
    }


def _dry(robots: pd.DataFrame) -> pd.Series:
    return robots["remaining_charge"].astype(float) <= 0.0


def tests(summary: pd.DataFrame) -> pd.DataFrame:
    """Every comparison of the study, one row each (see the module's docstring)."""
    measures = list(dict.fromkeys(summary["measure"]))
    rows = []
    for column in ("median_speed", "gap_to_paper", "fastest", "front_fastest", "front_dry"):
        for a, b in itertools.pairwise(measures):
            x, y = _paired(summary, "battery", column, a, b)
            rows.append(_row(f"battery {column}", f"{a} vs {b}", x, y, paired=True))
    for column in ("bodies", "speed_iqr", "median_speed"):
        for a, b in itertools.pairwise(measures):
            x, y = _paired(summary, "baseline", column, a, b)
            rows.append(_row(f"baseline {column}", f"{a} vs {b}", x, y, paired=True))
    for measure in measures:
        mine = summary[summary["measure"] == measure]
        x = mine.loc[mine["experiment"] == "battery", "nine_joint_speed"].dropna().tolist()
        y = mine.loc[mine["experiment"] == "baseline", "nine_joint_speed"].dropna().tolist()
        rows.append(
            _row(
                "Table 2: 9-joint mean speed",
                f"battery vs baseline ({measure})",
                x,
                y,
                paired=False,
            )
        )
    return pd.DataFrame(rows)


def _paired(
    summary: pd.DataFrame, experiment: str, column: str, a: str, b: str
) -> tuple[list[float], list[float]]:
    mine = summary[summary["experiment"] == experiment].set_index(["measure", "repetition"])[column]
    labels = set(mine.index.get_level_values("measure"))
    if not {a, b} <= labels:  # a database without this experiment (k = 4 runs only baseline)
        return [], []
    shared = sorted(set(mine[a].index) & set(mine[b].index))
    return [float(mine[a][r]) for r in shared], [float(mine[b][r]) for r in shared]


def _row(
    what: str, pair: str, x: list[float], y: list[float], *, paired: bool
) -> dict[str, object]:
    row: dict[str, object] = {
        "value": what,
        "comparison": pair,
        "first": listed(x),
        "second": listed(y),
    }
    if not x or not y:
        return {**row, "test": "not computed: a group has no repetition"}
    result = rank_test(x, y, paired=paired, seed=SEED)
    return {**row, "test": result.test, **rank_columns(result)}


def rank_columns(result: RankTest) -> dict[str, object]:
    """A rank test's figures as the columns of a study's ``tests.csv``."""
    low, high = result.ci if result.ci is not None else (math.nan, math.nan)
    return {
        "p": result.p,
        "least_p": result.smallest_p,
        "effect": result.effect,
        "effect_name": result.effect_name,
        "difference": result.difference,
        "ci_low": low,
        "ci_high": high,
    }


def listed(values: list[float]) -> str:
    return ", ".join(f"{v:.3g}" for v in values)


def markdown(frame: pd.DataFrame) -> str:
    """``frame`` as a Markdown table, numbers to 3 significant digits."""

    def cell(value: object) -> str:
        if isinstance(value, float):
            return "-" if math.isnan(value) else f"{value:.3g}"
        return str(value)

    lines = ["| " + " | ".join(frame.columns) + " |", "|" + "---|" * len(frame.columns)]
    lines += [
        "| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)
    ]
    return "\n".join(lines)


def write_study(out: Path, summary: pd.DataFrame, compared: pd.DataFrame) -> None:
    """``per_repetition.csv``, ``tests.csv`` and ``study.md`` (both tables) under ``out``;
    prints the Markdown."""
    out.mkdir(parents=True, exist_ok=True)
    summary.to_csv(out / "per_repetition.csv", index=False)
    compared.to_csv(out / "tests.csv", index=False)
    text = "\n\n".join((markdown(summary), markdown(compared)))
    (out / "study.md").write_text(text + "\n")
    print(text)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--db", action="append", required=True, help="LABEL=PATH, in order")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    parts = []
    for given in args.db:
        label, _, path = given.partition("=")
        if not path:
            parser.error(f"--db {given!r}: expected LABEL=PATH")
        parts.append(summarise(label, Path(path)))
    summary = pd.concat(parts, ignore_index=True)
    compared = tests(summary)
    write_study(args.out, summary, compared)


if __name__ == "__main__":
    main()

"""The studies of the paper's open questions (beyond.toml), tested on repetitions.

    .venv/bin/python scripts/beyond_study.py --db beyond.db --out docs/results/beyond
    .venv/bin/python scripts/beyond_study.py --db a.db --db b.db --out DIR --energy-split

For every experiment and finished repetition, from the valid robots of the final
generation: median speed (the task's objective), remaining charge, joints and bricks,
distinct bodies, and the front on (objective, remaining charge): its distinct robots, how
many of them are faster than ``--fast`` (cm/s) and its fastest robot. Then each question
of the study is a rank test on those per-repetition values between two experiments
(Mann-Whitney U: every experiment of beyond.toml draws its own random streams, so
repetitions are independent samples; exact p where it can be, A12 and a bootstrap CI
from revolt.analysis.stats). Writes ``per_repetition.csv``, ``tests.csv`` and
``study.md`` under ``--out`` and prints the Markdown.

``--db`` may be given more than once (experiments run into separate databases); each
experiment is looked up in the one database that holds it, and one held by two is an
error. A question with an experiment that no database holds is skipped with a note.

``--energy-split`` adds ``holding_share`` to the body questions: the median share of a
robot's electrical energy drawn by servos holding a joint still (revolt.replay.energy_split,
``--holding-speed``, 0.1 rad/s by default), whatever measure the experiment was charged by.
It re-simulates each distinct final robot once: up to mu x repetitions x experiments runs
(1,000 of 60 s for all of beyond.toml), each about as long as an evaluation (0.3-0.4 CPU s
a 60 s MuJoCo run on the study's machine: some 7 minutes for the whole study, serially).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import cast

import numpy as np
import pandas as pd
from measure_study import listed, rank_columns, write_study  # scripts/ is on the path when run

from revolt.analysis.data import AnalysisData, final_generation
from revolt.analysis.queries import load_analysis
from revolt.analysis.repetitions import identities
from revolt.analysis.stats import rank_test
from revolt.evolution.nsga2 import non_dominated_ranks
from revolt.measures import valid_mask
from revolt.replay import HOLDING_SPEED, energy_split
from revolt.store import Store, open_store

SEED = 0
#: Per-repetition values for a question about bodies, and about the front.
BODIES = ("joints", "bricks", "speed")
FRONT = ("front_fast", "front_fastest", "front", "speed")
#: The value ``--energy-split`` adds to every question about bodies.
HOLDING = "holding_share"
#: (question, first experiment, second, per-repetition values compared).
QUESTIONS = (
    ("the battery's effect, flat speed (reference)", "battery", "baseline", BODIES),
    ("the battery's effect, directed", "battery-directed", "baseline-directed", BODIES),
    ("the battery's effect, rough ground", "battery-rough", "baseline-rough", BODIES),
    ("the battery's effect, electrical", "battery-electrical", "baseline-electrical", BODIES),
    (
        "electrical against positive, battery",
        "battery-electrical",
        "battery",
        (*BODIES, "charge_share"),
    ),
    ("electrical against positive, baseline", "baseline-electrical", "baseline", BODIES),
    ("SMS-EMOA against NSGA-II", "battery-smsemoa", "battery", FRONT),
    ("NSGA-III against NSGA-II", "battery-nsga3", "battery", FRONT),
)


class StudyError(Exception):
    """A problem with the databases given, said in one line."""


def locate(dbs: Sequence[Path]) -> dict[str, Path]:
    """Each stored experiment's database; an experiment in two of them is an error."""
    found: dict[str, Path] = {}
    for db in dict.fromkeys(dbs):  # the same database given twice is read once
        with open_store(db, create=False) as store:
            names = sorted(store.experiment_configs())
        for name in names:
            if name in found:
                raise StudyError(f"experiment {name!r} is in both {found[name]} and {db}")
            found[name] = db
    return found


def summarise(
    located: dict[str, Path], fast: float, split: bool = False, threshold: float = HOLDING_SPEED
) -> pd.DataFrame:
    """One row per experiment and finished repetition, from the databases ``located``
    (:func:`locate`): the values the questions compare (and the median holding share with
    ``split``)."""
    dbs = dict.fromkeys(located.values())
    parts = [_summarise_one(db, fast, split, threshold) for db in dbs]
    parts = [part for part in parts if not part.empty]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def _summarise_one(db: Path, fast: float, split: bool, threshold: float) -> pd.DataFrame:
    with open_store(db, create=False) as store:
        data = load_analysis(store)
        if data.population.empty:
            return pd.DataFrame()
        robots = _finished(data)
        shares = _holding_shares(store, robots, threshold) if split else None
    capacity = {name: c.simulation.capacity for name, c in data.configs.items()}
    rows = []
    for key, group in robots.groupby(["experiment", "repetition"]):
        experiment, repetition = cast(tuple[str, int], key)
        name = str(experiment)
        row = _values(name, int(repetition), group, fast, capacity[name])
        if shares is not None:
            row[HOLDING] = float(shares[group.index].median())
        rows.append(row)
    return pd.DataFrame(rows)


def _finished(data: AnalysisData) -> pd.DataFrame:
    """The valid robots of each finished repetition's final generation, with their bodies
    (an unfinished repetition is left out)."""
    last = data.generations.groupby(["experiment", "repetition"])["generation"].max()
    planned = {name: c.evolution.generations for name, c in data.configs.items()}
    final = final_generation(data)
    pairs = zip(final["experiment"], final["repetition"], strict=True)
    done = np.array([last[(e, r)] >= planned[str(e)] for e, r in pairs], dtype=bool)
    chosen = final[valid_mask(final) & done].reset_index(drop=True)
    return identities(data, chosen)


def _holding_shares(store: Store, robots: pd.DataFrame, threshold: float) -> pd.Series:
    """Each robot's holding share of its electrical energy, by replay, row for row."""
    ids = robots["robot_id"].astype(str).tolist()
    runs = len(robots[["experiment", "genotype"]].drop_duplicates())
    started = time.perf_counter()
    splits = energy_split(store, ids, threshold)
    took = time.perf_counter() - started
    note = f"energy split: {runs} runs re-simulated for {len(ids)} robots in {took:.0f} s"
    print(note, file=sys.stderr)
    return pd.Series([splits[i].shares()["holding"] for i in ids], index=robots.index)


def _values(
    experiment: str, repetition: int, robots: pd.DataFrame, fast: float, capacity: float
) -> dict[str, object]:
    speed = robots["speed"].astype(float)
    charge = robots["remaining_charge"].astype(float)
    on_front = non_dominated_ranks(np.column_stack([speed, charge])) == 0
    front = robots[on_front].drop_duplicates(["speed", "remaining_charge"])
    return {
        "experiment": experiment,
        "repetition": repetition,
        "robots": len(robots),
        "speed": float(speed.median()),
        "charge_share": float(charge.median()) / capacity,  # comparable across measures
        "joints": float(robots["joints"].astype(float).median()),
        "bricks": float(robots["bricks"].astype(float).median()),
        "bodies": int(robots["body"].nunique()),
        "front": len(front),
        "front_fast": int((front["speed"].astype(float) > fast).sum()),
        "front_fastest": float(front["speed"].astype(float).max()),
    }


def tests(summary: pd.DataFrame, stored: set[str]) -> tuple[pd.DataFrame, list[str]]:
    """One row per question and value: both experiments' repetitions and the rank test;
    and a note for each question skipped because an experiment is not ``stored``."""
    rows, notes = [], []
    for question, a, b, columns in QUESTIONS:
        missing = [name for name in (a, b) if name not in stored]
        if missing:
            notes.append(f'skipped "{question}": {" and ".join(missing)} not in the databases')
            continue
        for column in _compared(summary, columns):
            rows.append(_test(summary, question, a, b, column))
    return pd.DataFrame(rows), notes


def _compared(summary: pd.DataFrame, columns: tuple[str, ...]) -> tuple[str, ...]:
    """A question's values, and the holding share for a question about bodies if split."""
    if columns[: len(BODIES)] == BODIES and HOLDING in summary.columns:
        return (*columns, HOLDING)
    return columns


def _test(summary: pd.DataFrame, question: str, a: str, b: str, column: str) -> dict[str, object]:
    def values(name: str) -> list[float]:
        if summary.empty:
            return []
        return summary.loc[summary["experiment"] == name, column].astype(float).tolist()

    x, y = values(a), values(b)
    row: dict[str, object] = {
        "question": question,
        "value": column,
        "pair": f"{a} vs {b}",
        "first": listed(x),
        "second": listed(y),
    }
    if not x or not y:
        return {**row, "test": "not computed: a group has no finished repetition"}
    return {**row, **rank_columns(rank_test(x, y, paired=False, seed=SEED))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--db", type=Path, action="append", required=True, help="repeatable")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--fast", type=float, default=1.0, help="cm/s; default 1.0")
    parser.add_argument(
        "--energy-split",
        action="store_true",
        help="add each repetition's median holding share (re-simulates the final robots)",
    )
    parser.add_argument(
        "--holding-speed",
        type=float,
        default=HOLDING_SPEED,
        help=f"rad/s below which a servo holds; default {HOLDING_SPEED}",
    )
    args = parser.parse_args()
    if not args.holding_speed > 0.0:
        parser.error("--holding-speed must be above 0 rad/s")
    try:
        located = locate(args.db)
    except StudyError as exc:
        parser.error(str(exc))
    summary = summarise(located, args.fast, args.energy_split, args.holding_speed)
    compared, notes = tests(summary, set(located))
    write_study(args.out, summary, compared)
    if notes:
        with (args.out / "study.md").open("a") as handle:
            handle.write("\n" + "\n".join(f"- {note}" for note in notes) + "\n")
        print("\n".join(notes))


if __name__ == "__main__":
    main()

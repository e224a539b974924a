"""The repetition as the unit of replication: per-repetition summaries, distinct robots and
the rank test between two experiments' repetitions.

Robots of one repetition share its history, and a converged population is mostly copies
of a few robots, so robots are not independent samples of an experiment: repetitions are.
Everything here is a pure function of the analysis frames; genotypes come through
``AnalysisData.genotypes`` and bodies are developed as the evaluation develops them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from revolt.analysis.data import AnalysisData, experiment_config
from revolt.analysis.stats import RankTest, rank_test

#: The measures that make two evaluations the same outcome when all are equal.
OUTCOME_COLUMNS = ("speed", "remaining_charge", "energy", "balance", "lifetime")
#: Clones dominate a group when it has fewer distinct outcomes than this share of robots.
CLONE_SHARE = 0.5


@dataclass(frozen=True)
class RepetitionComparison:
    """The rank test on one per-repetition value of two experiments.

    ``of`` names the value tested, ``pairing`` says whether the repetitions were paired
    and why; ``test`` is None when a group has no repetition with a value, and
    ``missing`` then says why. The test reads ``pair[0]`` against ``pair[1]``.
    """

    pair: tuple[str, str]
    of: str
    pairing: str
    test: RankTest | None
    missing: str | None = None


def identities(data: AnalysisData, rows: pd.DataFrame) -> pd.DataFrame:
    """``rows`` with each robot's ``genotype`` text and developed ``body`` (as a key).

    Bodies are developed once per distinct genotype and experiment: clones cost nothing.
    """
    from revolt.analysis.bodies import rebuild  # needs the body model; imported late

    ids = [str(i) for i in dict.fromkeys(rows["robot_id"])]
    genotypes = data.genotypes(ids) if ids else {}
    bodies: dict[tuple[str, str], str] = {}

    def body(experiment: str, genotype: str) -> str:
        key = (experiment, genotype)
        if key not in bodies:
            bodies[key] = repr(rebuild(genotype, experiment_config(data, experiment)).body)
        return bodies[key]

    texts = [genotypes[str(i)] for i in rows["robot_id"]]
    keys = [body(str(e), t) for e, t in zip(rows["experiment"], texts, strict=True)]
    return rows.assign(genotype=texts, body=keys)


def distinct_outcomes(rows: pd.DataFrame) -> int:
    """How many different outcomes (every measure equal, bit for bit) ``rows`` hold."""
    return len(rows[list(OUTCOME_COLUMNS)].drop_duplicates())


def distinct_counts(rows: pd.DataFrame, experiment: str) -> dict[str, int]:
    """Robots, distinct genotypes and distinct outcomes of one experiment's ``rows``."""
    mine = rows[rows["experiment"] == experiment]
    return {
        "robots": len(mine),
        "genotypes": int(mine["genotype"].nunique()),
        "outcomes": distinct_outcomes(mine),
    }


def clone_warning(rows: pd.DataFrame, pair: Sequence[str]) -> str | None:
    """A warning when most robots of a group are copies (by outcome) of others."""
    parts = []
    for experiment in pair:
        counts = distinct_counts(rows, experiment)
        if counts["robots"] and counts["outcomes"] < CLONE_SHARE * counts["robots"]:
            parts.append(
                f"{experiment}'s {counts['robots']} robots are {counts['outcomes']} distinct "
                f"outcomes ({counts['genotypes']} genotypes)"
            )
    if not parts:
        return None
    return (
        "clones dominate: " + "; ".join(parts) + ". The robot-level test counts every copy as "
        "a sample; read the repetition-level test"
    )


def per_repetition(
    final: pd.DataFrame, chosen: pd.DataFrame, value: str, threshold: float | None
) -> pd.DataFrame:
    """One row per experiment and repetition of ``final``: the ``chosen`` robots there.

    Columns: ``robots`` (chosen), ``share`` (of the repetition's final robots),
    ``median`` and ``mean`` of ``value`` (NaN for a repetition with no chosen robot),
    ``faster`` (share of the chosen faster than ``threshold``; left out when None) and
    ``bodies`` (distinct developed bodies among the chosen; ``chosen`` needs a ``body``
    column, see :func:`identities`).
    """
    rows = []
    for (experiment, repetition), everyone in final.groupby(["experiment", "repetition"]):
        mine = chosen[(chosen["experiment"] == experiment) & (chosen["repetition"] == repetition)]
        values = mine[value].astype(float).dropna()
        row = {
            "experiment": experiment,
            "repetition": int(everyone["repetition"].iloc[0]),
            "robots": len(mine),
            "share": len(mine) / len(everyone),
            "median": float(values.median()) if len(values) else np.nan,
            "mean": float(values.mean()) if len(values) else np.nan,
        }
        if threshold is not None:
            speeds = mine["speed"].astype(float)
            row["faster"] = float((speeds > threshold).mean()) if len(mine) else np.nan
        row["bodies"] = int(mine["body"].nunique())
        rows.append(row)
    return pd.DataFrame(rows)


def pairing(data: AnalysisData, pair: Sequence[str]) -> tuple[bool, str]:
    """Whether repetition r of one experiment is paired with repetition r of the other,
    and why, in words for the table.

    Experiments share their random streams (``evolution.paired``, which a config stored
    before the key means) and, with the same seed, repetition r of each starts from the
    same initial population: common random numbers, compared pair by pair. Otherwise
    each draws its own streams and the repetitions are independent samples.
    """
    configs = [experiment_config(data, name) for name in pair]
    if any(c is None for c in configs):
        return False, "independent (no stored config to tell whether they share streams)"
    flags = {c.evolution.paired for c in configs if c is not None}
    seeds = {c.seed for c in configs if c is not None}
    if flags == {True} and len(seeds) == 1:
        return True, f"paired (evolution.paired, both on seed {seeds.pop()})"
    if flags == {True}:
        return False, "independent (evolution.paired, but their seeds differ)"
    return False, "independent (each experiment draws its own streams: evolution.paired = false)"


def compare_repetitions(
    summary: pd.DataFrame,
    column: str,
    pair: tuple[str, str],
    paired: tuple[bool, str],
    seed: int,
    what: str,
) -> RepetitionComparison:
    """The rank test of ``summary[column]`` (one row per repetition, the ``what`` of it)
    between ``pair``.

    Repetitions without a value are left out (paired: the pair is left out); ``missing``
    says why there is no test when a group keeps none.
    """
    is_paired, basis = paired
    of = f"{what} per repetition"
    groups = [
        summary[summary["experiment"] == name].set_index("repetition")[column].dropna()
        for name in pair
    ]
    empty = [name for name, g in zip(pair, groups, strict=True) if g.empty]
    if empty:
        why = f"no repetition of {' or '.join(empty)} has a value"
        return RepetitionComparison(pair, of, basis, None, why)
    if is_paired:
        shared = groups[0].index.intersection(groups[1].index)
        if shared.empty:
            why = "no repetition has a value in both experiments"
            return RepetitionComparison(pair, of, basis, None, why)
        groups = [g.loc[shared] for g in groups]
    test = rank_test(groups[0].tolist(), groups[1].tolist(), paired=is_paired, seed=seed)
    return RepetitionComparison(pair, of, basis, test)

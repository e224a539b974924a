"""Why a table group is empty, in one line, and which option to try instead.

A small run (``make run``'s ``quick`` profile) has no robot near the paper's 7 cm/s, and
its bodies may never reach 9 joints; a table of nothing should say so, not print NaN.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from revolt.analysis.threshold import objective_text, passing_text
from revolt.measures import valid_mask

#: Quantiles of the pooled final speeds a note may propose as a threshold, highest first.
QUANTILES = (0.9, 0.75, 0.5, 0.25)


def empty_threshold_notes(
    final: pd.DataFrame,
    fast: pd.DataFrame,
    pair: Sequence[str],
    threshold: float,
    scale: tuple[float | None, str] = (None, "cm/s"),
) -> list[str]:
    """One note per experiment with no final robot above ``threshold`` (on the first
    objective); ``scale`` is how the task states it (start distance of a target, unit)."""
    valid = final[valid_mask(final)]
    passing = passing_text(threshold, *scale)
    # "is faster than 7 cm/s"; "ends with less than 20 cm left to the target"
    passes = f"is {passing}" if scale[0] is None else passing.replace("ending", "ends", 1)
    notes = []
    for name in pair:
        if (fast["experiment"] == name).any():
            continue
        mine = valid[valid["experiment"] == name]
        if mine.empty:
            notes.append(f"{name}: no valid final robot, so none {passes}")
            continue
        best = mine.sort_values("speed", ascending=False).iloc[0]
        value = float(best["speed"])
        # The paper's task keeps its words; another task says "best" and its own unit.
        fastest = "fastest" if scale == (None, "cm/s") else "best"
        reaches = "reaches" if scale[0] is None else "ends with"
        easier = "lower" if scale[0] is None else "higher"
        notes.append(
            f"{name}: no final robot {passes} (its {fastest}, {best['robot_id']}, "
            f"{reaches} {objective_text(value, *scale, digits=3)}); try a {easier} "
            f"--threshold, {_suggestion(valid, value, scale)}"
        )
    return notes


def _suggestion(valid: pd.DataFrame, fastest: float, scale: tuple[float | None, str]) -> str:
    """The highest quantile of the pooled first objectives this group's best robot passes."""
    speeds = valid["speed"].astype(float)
    for q in QUANTILES:
        value = float(speeds.quantile(q))
        if fastest > value:
            return f"e.g. --threshold q{q:g} ({objective_text(value, *scale, digits=3)} here)"
    bound = "below" if scale[0] is None else "above"
    return f"{bound} {objective_text(fastest, *scale, digits=3)}"


def empty_joints_notes(
    final: pd.DataFrame, chosen: pd.DataFrame, pair: Sequence[str], which: str
) -> list[str]:
    """One note per experiment with no final robot of the chosen joints."""
    notes = []
    for name in pair:
        if (chosen["experiment"] == name).any():
            continue
        joints = final.loc[final["experiment"] == name, "joints"].dropna().astype(int)
        if joints.empty:
            notes.append(f"{name}: no final robot has a body with joints counted")
            continue
        counts = joints.value_counts().sort_index()
        spread = ", ".join(f"{count} with {j}" for j, count in counts.items())
        most = int(counts.index.max())
        notes.append(
            f"{name}: no final robot has {which} (its {len(joints)} final robots: {spread}); "
            f"try --joints {most} or --min-joints {most}"
        )
    return notes

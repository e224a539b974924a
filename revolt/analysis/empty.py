"""Why a table group is empty, in one line, and which option to try instead.

A small run (``make run``'s ``quick`` profile) has no robot near the paper's 7 cm/s, and
its bodies may never reach 9 joints; a table of nothing should say so, not print NaN.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from revolt.measures import valid_mask

#: Quantiles of the pooled final speeds a note may propose as a threshold, highest first.
QUANTILES = (0.9, 0.75, 0.5, 0.25)


def empty_threshold_notes(
    final: pd.DataFrame, fast: pd.DataFrame, pair: Sequence[str], threshold: float
) -> list[str]:
    """One note per experiment with no final robot above ``threshold`` (cm/s)."""
    valid = final[valid_mask(final)]
    notes = []
    for name in pair:
        if (fast["experiment"] == name).any():
            continue
        mine = valid[valid["experiment"] == name]
        if mine.empty:
            notes.append(
                f"{name}: no valid final robot, so none is faster than {threshold:.4g} cm/s"
            )
            continue
        best = mine.sort_values("speed", ascending=False).iloc[0]
        notes.append(
            f"{name}: no final robot is faster than {threshold:.4g} cm/s (its fastest, "
            f"{best['robot_id']}, reaches {float(best['speed']):.3g} cm/s); try a lower "
            f"--threshold, {_suggestion(valid, float(best['speed']))}"
        )
    return notes


def _suggestion(valid: pd.DataFrame, fastest: float) -> str:
    """The highest quantile of the pooled speeds that this group's fastest robot passes."""
    speeds = valid["speed"].astype(float)
    for q in QUANTILES:
        value = float(speeds.quantile(q))
        if fastest > value:
            return f"e.g. --threshold q{q:g} ({value:.3g} cm/s here)"
    return f"below {fastest:.3g} cm/s"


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

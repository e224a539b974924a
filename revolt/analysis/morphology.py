"""How the bodies changed: descriptors per generation, and a 2-D morphospace.

The descriptors are the ones stored with every robot (the evaluation computed them from
the developed body), so nothing is developed again here: the population frame says who
was alive in each generation and the robot frame what their bodies measure.
"""

from __future__ import annotations

import math

import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from revolt.analysis.data import AnalysisData, final_generation, require_robots
from revolt.analysis.stats import quartile_summary
from revolt.analysis.style import colours
from revolt.body import DESCRIPTOR_NAMES
from revolt.errors import UsageError

DEFAULT_MORPHOSPACE = ("extensiveness", "coverage")
PANEL_COLUMNS = 4
INITIAL_COLOUR = "0.65"


def member_descriptors(data: AnalysisData) -> tuple[pd.DataFrame, list[str]]:
    """Population rows with every stored descriptor, and the descriptor names found.

    Names follow :data:`revolt.body.DESCRIPTOR_NAMES`; a descriptor that no robot has
    (a database from an older version) is left out.
    """
    robots = require_robots(data, "the morphology")
    names = [n for n in DESCRIPTOR_NAMES if n in robots.columns or n in data.population]
    extra = [n for n in names if n not in data.population.columns]
    lookup = robots.drop_duplicates("robot_id")[["robot_id", *extra]]
    members = data.population.merge(lookup, on="robot_id", how="left", validate="many_to_one")
    for name in names:
        members[name] = members[name].astype(float)
    return members, names


def morphology_summary(data: AnalysisData) -> pd.DataFrame:
    """Median, quartiles and count of each descriptor per experiment and generation.

    Long form: columns ``experiment, generation, descriptor, median, q1, q3, n``, all
    robots of all repetitions pooled per generation, as in the speed figure.
    """
    members, names = member_descriptors(data)
    parts = []
    for name in names:
        part = quartile_summary(members, name, ["experiment", "generation"])
        part.insert(2, "descriptor", name)
        parts.append(part)
    if not parts:
        raise UsageError("figure morphology: the stored robots have no descriptors")
    return pd.concat(parts, ignore_index=True)


def morphology_view(data: AnalysisData) -> tuple[Figure, pd.DataFrame]:
    """One panel per descriptor: per-generation median and 1st-3rd quartile band."""
    summary = morphology_summary(data)
    names = list(dict.fromkeys(summary["descriptor"]))
    experiments = sorted(str(n) for n in summary["experiment"].unique())
    palette = colours(experiments)
    rows = math.ceil(len(names) / PANEL_COLUMNS)
    fig = Figure(figsize=(3.2 * PANEL_COLUMNS, 2.4 * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, PANEL_COLUMNS, squeeze=False, sharex=True).ravel()
    for ax in axes[len(names) :]:
        ax.set_axis_off()
    for ax, name in zip(axes, names, strict=False):
        panel = summary[summary["descriptor"] == name]
        for exp in experiments:
            line = panel[panel["experiment"] == exp]
            ax.plot(line["generation"], line["median"], color=palette[exp], lw=1.4, label=exp)
            ax.fill_between(
                line["generation"], line["q1"], line["q3"], color=palette[exp], alpha=0.2
            )
        ax.set_title(name.replace("_", " "), fontsize=9)
        ax.tick_params(labelsize=7)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.supxlabel("Generation", fontsize=9)
    fig.suptitle("Body descriptors per generation (median, 1st-3rd quartile)")
    return fig, summary


def morphospace_points(
    data: AnalysisData, axes: tuple[str, str], generation: int | None = None
) -> pd.DataFrame:
    """The initial and the final (or given) generation's robots at two descriptors.

    ``robots_here`` counts the robots of the same experiment and generation at the same
    point (descriptors take few values, so many robots share one); it sets the marker size.
    """
    members, names = member_descriptors(data)
    unknown = [name for name in axes if name not in names]
    if unknown:
        raise UsageError(
            f"no descriptor {', '.join(unknown)} for the morphospace (choose from "
            f"{', '.join(names)})"
        )
    final = final_generation(data, generation)[["experiment", "generation"]].drop_duplicates()
    initial = members.groupby("experiment", as_index=False)["generation"].min()
    wanted = pd.concat([initial, final]).drop_duplicates()
    chosen = members.merge(wanted, on=["experiment", "generation"])
    x, y = axes
    columns = ["experiment", "repetition", "generation", "robot_id", x, y]
    points = chosen[columns].dropna(subset=[x, y]).copy()
    points["robots_here"] = points.groupby(["experiment", "generation", x, y])[x].transform("size")
    return points.sort_values(["experiment", "generation", "robot_id"], ignore_index=True)


def morphospace_view(
    data: AnalysisData, axes: tuple[str, str], generation: int | None = None
) -> tuple[Figure, pd.DataFrame]:
    """One panel per experiment: the final generation in colour over the initial in grey."""
    points = morphospace_points(data, axes, generation)
    x, y = axes
    experiments = sorted(str(n) for n in points["experiment"].unique())
    palette = colours(experiments)
    fig = Figure(figsize=(4.2 * len(experiments), 4.0), layout="constrained")
    panels = fig.subplots(1, len(experiments), squeeze=False, sharex=True, sharey=True)[0]
    for ax, exp in zip(panels, experiments, strict=True):
        rows = points[points["experiment"] == exp]
        first, last = int(rows["generation"].min()), int(rows["generation"].max())
        for gen, colour in ((first, INITIAL_COLOUR), (last, palette[exp])):
            shown = rows[rows["generation"] == gen].drop_duplicates([x, y])
            ax.scatter(
                shown[x],
                shown[y],
                s=12 + 10 * shown["robots_here"],
                color=colour,
                alpha=0.6,
                edgecolors="none",
                label=f"generation {gen}",
            )
        ax.set_title(exp)
        ax.set_xlabel(x.replace("_", " "))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    panels[0].set_ylabel(y.replace("_", " "))
    fig.suptitle("Morphospace: initial and final generation (marker area: robots at a point)")
    return fig, points

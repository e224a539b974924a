"""The paper's figures (and a hypervolume plot) as functions of the analysis frames.

Each figure function returns a :class:`FigureResult`: the matplotlib figure and the frame
of exactly what it plots, so the numbers can be checked and saved beside the image.
Figures are built on ``matplotlib.figure.Figure`` directly, never through pyplot, so they
render headless (Agg) and leave no global state behind.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from revolt.analysis.data import (
    AnalysisData,
    battery_experiment,
    final_generation,
    require_experiments,
)
from revolt.analysis.lineage import lineage_view
from revolt.analysis.morphology import DEFAULT_MORPHOSPACE, morphology_view, morphospace_view
from revolt.analysis.stats import quartile_summary
from revolt.analysis.style import colours as _colours
from revolt.analysis.terrain import objective_title, objective_unit
from revolt.analysis.threshold import objective_text
from revolt.config import ExperimentConfig
from revolt.errors import UsageError
from revolt.evolution import hypervolume_2d, non_dominated_ranks
from revolt.measures import valid_mask
from revolt.outputs import Outputs

FIGURE_FORMATS = ("png", "pdf", "svg")
DEFAULT_THRESHOLD = 7.0  # cm/s, the paper's "acceptable speed"
DEFAULT_MAX_BODIES = 40  # per experiment; a larger front is cut to its fastest robots
PARETO_COLOUR = "red"
OTHER_COLOUR = "0.6"


@dataclass(frozen=True)
class FigureOptions:
    """Choices a figure may use; the defaults follow the paper."""

    threshold: float = DEFAULT_THRESHOLD
    generation: int | None = None
    battery: str | None = None
    max_bodies: int = DEFAULT_MAX_BODIES
    copies: bool = False  # bodies: draw every copy of a robot, not one per distinct genotype
    robot: str | None = None  # lineage: this robot instead of each experiment's best
    morphospace: tuple[str, str] = DEFAULT_MORPHOSPACE  # descriptors on x and y
    dpi: int = 150  # resolution of saved raster images (pdf and svg are vector)
    # How the threshold reads in the task's unit (revolt.analysis.threshold.Threshold).
    threshold_start: float | None = None
    threshold_unit: str = "cm/s"


@dataclass(frozen=True)
class FigureResult:
    """A rendered figure, the data it plots, and notes on what was left out."""

    name: str
    figure: Figure
    data: pd.DataFrame
    notes: tuple[str, ...] = ()


def _quartile_plot(
    name: str, summary: pd.DataFrame, ylabel: str, title: str, x: str = "generation"
) -> FigureResult:
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.add_subplot()
    names = sorted(str(n) for n in summary["experiment"].unique())
    colours = _colours(names)
    for exp in names:
        rows = summary[summary["experiment"] == exp]
        ax.plot(rows[x], rows["median"], color=colours[exp], label=f"{exp}: median")
        ax.fill_between(
            rows[x],
            rows["q1"],
            rows["q3"],
            color=colours[exp],
            alpha=0.25,
            label=f"{exp}: 1st-3rd quartile",
        )
    ax.set_xlabel(x.capitalize())
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    return FigureResult(name, fig, summary)


def _lower(title: str) -> str:
    return title[:1].lower() + title[1:]


def speed_figure(data: AnalysisData, options: FigureOptions) -> FigureResult:
    """Median and quartile band of speed per generation, over all robots of all runs."""
    require_experiments(data, "figure speed", minimum=2)
    summary = quartile_summary(data.population, "speed", ["experiment", "generation"])
    title = objective_title(data)
    return _quartile_plot(
        "speed", summary, title, f"{title.split(' (')[0]} per generation (median, 1st-3rd quartile)"
    )


def battery_figure(data: AnalysisData, options: FigureOptions) -> FigureResult:
    """Median and quartile band of remaining charge per generation."""
    require_experiments(data, "figure battery", minimum=2)
    summary = quartile_summary(data.population, "remaining_charge", ["experiment", "generation"])
    return _quartile_plot(
        "battery",
        summary,
        "Remaining charge (J)",
        "Remaining battery per generation (median, 1st-3rd quartile)",
    )


def balance_figure(data: AnalysisData, options: FigureOptions) -> FigureResult:
    """Per-generation median balance (bars: 1st-3rd quartile) against median speed.

    One line per experiment; the bars span each generation's 1st to 3rd quartile of
    balance, as in the paper.
    The dashed vertical line marks the battery experiment's highest median speed: up to
    there, both experiments have generations of comparable speed.
    """
    require_experiments(data, "figure balance", minimum=2)
    frame = _balance_frame(data)
    reference = battery_experiment(data, options.battery)
    notes: tuple[str, ...] = ()
    line = math.nan
    if reference is None:
        notes = ("no NSGA-II experiment: no reference speed line",)
    else:
        line = float(frame.loc[frame["experiment"] == reference, "speed_median"].max())
    frame["reference_speed"] = line
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.add_subplot()
    names = sorted(str(n) for n in frame["experiment"].unique())
    colours = _colours(names)
    for exp in names:
        rows = frame[frame["experiment"] == exp]
        spread = [
            rows["balance_median"] - rows["balance_q1"],
            rows["balance_q3"] - rows["balance_median"],
        ]
        ax.errorbar(
            rows["speed_median"],
            rows["balance_median"],
            yerr=spread,
            fmt="o-",
            ms=3,
            lw=1.5,
            elinewidth=0.8,
            capsize=2,
            color=colours[exp],
            label=f"{exp}: median, 1st-3rd quartile of balance",
        )
    if not math.isnan(line):
        ax.axvline(line, color="black", ls="--", lw=1, label=f"max median speed of {reference}")
    ax.set_xlabel(f"Median {_lower(objective_title(data))}")
    ax.set_ylabel("Balance (1 = core kept flat)")
    ax.set_title("Balance against speed (one point per generation)")
    ax.legend()
    ax.grid(alpha=0.3)
    return FigureResult("balance", fig, frame, notes)


def _balance_frame(data: AnalysisData) -> pd.DataFrame:
    """Per experiment and generation: median speed, median and quartiles of balance."""
    by = ["experiment", "generation"]
    speed = quartile_summary(data.population, "speed", by)
    balance = quartile_summary(data.population, "balance", by)
    frame = speed[[*by, "median"]].rename(columns={"median": "speed_median"})
    quartiles = balance[[*by, "median", "q1", "q3"]].rename(
        columns={"median": "balance_median", "q1": "balance_q1", "q3": "balance_q3"}
    )
    return frame.merge(quartiles, on=by, how="left")


def pareto_points(data: AnalysisData, generation: int | None = None) -> pd.DataFrame:
    """Final-generation robots of all runs with a ``non_dominated`` flag per experiment.

    Speed and remaining charge are both maximised; the front is taken over the pooled
    robots of all repetitions, as in the paper. As in evolution's own front, robots whose
    evaluation failed (``valid`` false) are plotted but never on the front.
    """
    final = final_generation(data, generation)
    columns = ["experiment", "repetition", "generation", "robot_id", "speed", "remaining_charge"]
    extra = [c for c in ("joints", "bricks", "valid") if c in final.columns]
    parts = []
    for _, rows in final.groupby("experiment", sort=True):
        rows = rows[columns + extra].dropna(subset=["speed", "remaining_charge"]).copy()
        valid = pd.Series(valid_mask(rows), index=rows.index)
        objectives = rows.loc[valid, ["speed", "remaining_charge"]].to_numpy(dtype=float)
        rows["non_dominated"] = False
        rows.loc[valid, "non_dominated"] = non_dominated_ranks(objectives) == 0
        parts.append(rows)
    return pd.concat(parts, ignore_index=True)


def pareto_figure(data: AnalysisData, options: FigureOptions) -> FigureResult:
    """Remaining charge against speed of the final robots, non-dominated ones in red."""
    points = pareto_points(data, options.generation)
    names = sorted(str(n) for n in points["experiment"].unique())
    fig = Figure(figsize=(4.5 * len(names), 4.2), layout="constrained")
    axes = fig.subplots(1, len(names), squeeze=False, sharey=True)[0]
    for ax, exp in zip(axes, names, strict=True):
        rows = points[points["experiment"] == exp]
        front = rows[rows["non_dominated"]]
        rest = rows[~rows["non_dominated"]]
        ax.scatter(rest["speed"], rest["remaining_charge"], s=12, color=OTHER_COLOUR, label="other")
        ax.scatter(
            front["speed"],
            front["remaining_charge"],
            s=18,
            color=PARETO_COLOUR,
            label="non-dominated",
        )
        generation = int(rows["generation"].iloc[0])
        ax.set_title(f"{exp}, generation {generation}")
        ax.set_xlabel(objective_title(data))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("Remaining charge (J)")
    axes[0].legend()
    return FigureResult("pareto", fig, points)


def size_speed_figure(data: AnalysisData, options: FigureOptions) -> FigureResult:
    """Joints against speed of the final robots, the speed threshold dashed, rows offset.

    Joints are whole numbers, so the experiments' points would hide each other on the same
    rows; each experiment's row is drawn a little above or below the integer (the CSV keeps
    the true counts).
    """
    require_experiments(data, "figure size-speed", minimum=2)
    final = final_generation(data, options.generation)
    frame = final[["experiment", "repetition", "generation", "robot_id", "speed", "joints"]].copy()
    frame["above_threshold"] = frame["speed"] > options.threshold
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.add_subplot()
    names = sorted(str(n) for n in frame["experiment"].unique())
    colours = _colours(names)
    for exp, offset in zip(names, _row_offsets(len(names)), strict=True):
        rows = frame[frame["experiment"] == exp]
        ax.scatter(
            rows["speed"],
            rows["joints"] + offset,
            s=14,
            alpha=0.5,
            color=colours[exp],
            label=exp,
        )
    line = objective_text(options.threshold, options.threshold_start, options.threshold_unit)
    ax.axvline(options.threshold, color="black", ls="--", lw=1, label=line)
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(objective_title(data))
    ax.set_ylabel("Joints")
    generations = sorted(int(g) for g in frame["generation"].unique())
    which = f"generation {generations[0]}" if len(generations) == 1 else "final generation"
    ax.set_title(f"Joints against speed, {which} (rows offset per experiment)")
    ax.legend()
    ax.grid(alpha=0.3)
    return FigureResult("size-speed", fig, frame)


def _row_offsets(count: int, spread: float = 0.3) -> list[float]:
    """Vertical offsets (in joints) that put ``count`` experiments side by side on a row."""
    if count < 2:
        return [0.0] * count
    step = spread / (count - 1)
    return [-spread / 2 + k * step for k in range(count)]


def hypervolume_frame(data: AnalysisData) -> pd.DataFrame:
    """Hypervolume per run and generation: the stored value, else one computed here.

    A stored value is what evolution measured; where it is missing, the hypervolume of
    the valid members' speed and remaining charge is computed from the experiment's
    ``evolution.hypervolume_reference`` (default (0, 0)), as evolution would have done.
    """
    by = ["experiment", "repetition", "generation"]
    stored = data.generations[[*by, "hypervolume"]]
    members = data.population[valid_mask(data.population)]
    rows = []
    for key, group in members.groupby(by, sort=True):
        reference = _hypervolume_reference(data, str(key[0]))
        objectives = group[["speed", "remaining_charge"]].to_numpy(dtype=float)
        rows.append((*key, hypervolume_2d(objectives, reference)))
    computed = pd.DataFrame(rows, columns=[*by, "computed"])
    merged = computed.merge(stored, on=by, how="outer")
    merged["hypervolume"] = merged["hypervolume"].astype(float).fillna(merged["computed"])
    return merged[[*by, "hypervolume"]].dropna().sort_values(by, ignore_index=True)


def _hypervolume_reference(data: AnalysisData, experiment: str) -> tuple[float, float]:
    config = data.configs.get(experiment)
    reference = (0.0, 0.0) if config is None else config.evolution.hypervolume_reference
    return float(reference[0]), float(reference[1])


def hypervolume_figure(data: AnalysisData, options: FigureOptions) -> FigureResult:
    """Median and quartiles over repetitions of the hypervolume per generation."""
    require_experiments(data, "figure hypervolume")
    summary = quartile_summary(hypervolume_frame(data), "hypervolume", ["experiment", "generation"])
    return _quartile_plot(
        "hypervolume",
        summary,
        f"Hypervolume ({objective_unit(data)} x J)",
        "Hypervolume per generation (median, 1st-3rd quartile over runs)",
    )


def bodies_figure(data: AnalysisData, options: FigureOptions) -> FigureResult:
    """Top-down drawings of each experiment's final Pareto front, fastest first."""
    from revolt.analysis.bodies import draw_front  # needs the body model; imported late

    points = pareto_points(data, options.generation)
    front = points[points["non_dominated"]].sort_values(
        ["experiment", "speed"], ascending=[True, False], ignore_index=True
    )
    notes: list[str] = []
    genotypes = data.genotypes(list(front["robot_id"]))
    if not options.copies:
        front = _distinct_bodies(front, genotypes, data.configs, notes)
    kept = []
    for exp, rows in front.groupby("experiment", sort=True):
        if len(rows) > options.max_bodies:
            notes.append(f"{exp}: drew the {options.max_bodies} fastest of {len(rows)} robots")
        kept.append(rows.head(options.max_bodies))
    front = pd.concat(kept, ignore_index=True)
    front["order"] = front.groupby("experiment").cumcount() + 1
    fig = draw_front(front, genotypes, data.configs)
    return FigureResult("bodies", fig, front, tuple(notes))


def _distinct_bodies(
    front: pd.DataFrame,
    genotypes: Mapping[str, str],
    configs: Mapping[str, ExperimentConfig],
    notes: list[str],
) -> pd.DataFrame:
    """One row per distinct robot (body and brain) of each front, with its ``copies``.

    Small populations often end with many copies of one robot, developed from genotypes
    that differ only in symbols that never take effect; drawing each copy would hide the
    few distinct bodies. The first (fastest) copy stands for the others.
    """
    from revolt.analysis.bodies import rebuild

    def key(row: pd.Series) -> str:
        robot_id = str(row["robot_id"])
        if robot_id not in genotypes:
            return robot_id
        return repr(rebuild(genotypes[robot_id], configs.get(str(row["experiment"]))))

    keyed = front.assign(robot=front.apply(key, axis=1))
    counts = keyed.groupby(["experiment", "robot"])["robot_id"].transform("size")
    keyed = keyed.assign(copies=counts).drop_duplicates(["experiment", "robot"])
    for exp, rows in keyed.groupby("experiment", sort=True):
        total = int(rows["copies"].sum())
        if total > len(rows):
            notes.append(f"{exp}: {total} front robots, {len(rows)} distinct bodies")
    return keyed.drop(columns="robot").reset_index(drop=True)


def lineage_figure(data: AnalysisData, options: FigureOptions) -> FigureResult:
    """The best final robot's ancestry, generation by generation back to the initial population.

    One block per experiment (or only ``options.robot``'s); the line of descent, through
    the parent each child shares most rules with, is framed in red. The CSV lists every
    ancestor, drawn or not.
    """
    figure, frame, notes = lineage_view(data, options.robot)
    return FigureResult("lineage", figure, frame, notes)


def morphology_figure(data: AnalysisData, options: FigureOptions) -> FigureResult:
    """Per-generation median and quartiles of every stored body descriptor."""
    figure, frame = morphology_view(data)
    return FigureResult("morphology", figure, frame)


def morphospace_figure(data: AnalysisData, options: FigureOptions) -> FigureResult:
    """Two body descriptors of the initial and final robots of each experiment."""
    figure, frame = morphospace_view(data, options.morphospace, options.generation)
    return FigureResult("morphospace", figure, frame)


FigureFunction = Callable[[AnalysisData, FigureOptions], FigureResult]

FIGURES: Mapping[str, FigureFunction] = {
    "speed": speed_figure,
    "battery": battery_figure,
    "balance": balance_figure,
    "pareto": pareto_figure,
    "bodies": bodies_figure,
    "size-speed": size_speed_figure,
    "hypervolume": hypervolume_figure,
    "lineage": lineage_figure,
    "morphology": morphology_figure,
    "morphospace": morphospace_figure,
}
#: The figures drawn from one generation (the final one, or ``FigureOptions.generation``);
#: the others plot every generation.
GENERATION_FIGURES = ("pareto", "bodies", "size-speed")


def make_figure(
    name: str, data: AnalysisData, options: FigureOptions | None = None
) -> FigureResult:
    """Build the figure called ``name`` (one of :data:`FIGURES`)."""
    if name not in FIGURES:
        raise UsageError(f"unknown figure {name} (choose from {', '.join(FIGURES)})")
    return FIGURES[name](data, options or FigureOptions())


def save_figure(
    result: FigureResult,
    path: Path,
    fmt: str = "png",
    outputs: Outputs | None = None,
    dpi: int = 150,
) -> tuple[Path, Path]:
    """Write the figure to ``path`` in ``fmt`` and its data as CSV with the same stem.

    Both files go through ``outputs`` (:class:`revolt.outputs.Outputs`: never over the
    database, only over files of the same kind, complete or not at all).
    """
    if fmt not in FIGURE_FORMATS:
        raise UsageError(f"unknown figure format {fmt} (choose from {', '.join(FIGURE_FORMATS)})")
    outputs = outputs or Outputs()
    image, table = figure_files(path, fmt)
    outputs.check(image, fmt)
    outputs.check(table, "csv")
    outputs.write_with(
        image, fmt, lambda temporary: result.figure.savefig(temporary, format=fmt, dpi=dpi)
    )
    outputs.write_with(table, "csv", lambda temporary: result.data.to_csv(temporary, index=False))
    return image, table


def figure_files(path: Path, fmt: str) -> tuple[Path, Path]:
    """The image and the CSV file :func:`save_figure` writes for ``path``."""
    return path.with_suffix(f".{fmt}"), path.with_suffix(".csv")


def describe(options: FigureOptions) -> dict[str, Any]:
    """The options as a plain dict, for the report."""
    return {
        "threshold": options.threshold,
        "generation": options.generation,
        "battery": options.battery,
        "max_bodies": options.max_bodies,
        "robot": options.robot,
        "morphospace": list(options.morphospace),
    }

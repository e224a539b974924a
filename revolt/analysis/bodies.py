"""Drawing a Pareto front's bodies: each robot rebuilt from its stored genotype."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import pandas as pd
from matplotlib.figure import Figure

from revolt.body import Robot, add_key, develop_json, draw_body
from revolt.config import ExperimentConfig
from revolt.errors import UsageError

COLUMNS = 8  # bodies per row; snakes are long, so more would shrink them to lines


def rebuild(genotype_json: str, config: ExperimentConfig | None) -> Robot:
    """The robot a stored genotype develops into in its experiment."""
    if config is None:
        raise UsageError("no stored config to develop the robot with")
    return develop_json(genotype_json, config.genotype, config.body)


def draw_front(
    front: pd.DataFrame, genotypes: Mapping[str, str], configs: Mapping[str, ExperimentConfig]
) -> Figure:
    """One block of drawings per experiment, fastest robot first, titled with its speed.

    ``front`` has columns ``experiment``, ``robot_id`` and ``speed`` in drawing order.
    """
    names = sorted(str(n) for n in front["experiment"].unique())
    if not names:
        raise UsageError("figure bodies: no final-generation robots to draw")
    columns = min(COLUMNS, max(int((front["experiment"] == n).sum()) for n in names))
    heights = [math.ceil(int((front["experiment"] == n).sum()) / columns) for n in names]
    # Room for the figure's title and the key below the blocks.
    fig = Figure(
        figsize=(max(1.6 * columns, 4.0), 1.9 * sum(heights) + 0.5 * len(names) + 1.0),
        layout="constrained",
    )
    fig.suptitle("Bodies of each experiment's final Pareto front, seen from above")
    add_key(fig)
    blocks = fig.subfigures(len(names), 1, squeeze=False, height_ratios=heights)[:, 0]
    for block, exp, rows in zip(blocks, names, heights, strict=True):
        robots = front[front["experiment"] == exp]
        total = int(robots["copies"].sum()) if "copies" in robots else len(robots)
        shown = (
            f"{len(robots)} distinct bodies of {total} robots"
            if total > len(robots)
            else (f"{len(robots)} robots")
        )
        block.suptitle(f"{exp}: final Pareto front ({shown}, fastest first)")
        axes = block.subplots(rows, columns, squeeze=False).ravel()
        for ax in axes:
            ax.set_axis_off()
        for ax, (_, robot) in zip(axes, robots.iterrows(), strict=False):
            robot_id = str(robot["robot_id"])
            if robot_id not in genotypes:
                raise UsageError(f"figure bodies: no genotype stored for robot {robot_id}")
            built = rebuild(genotypes[robot_id], configs.get(exp))
            draw_body(built.body, ax)
            ax.set_aspect("equal")
            ax.set_axis_off()
            copies = int(robot.get("copies", 1))
            label = f"{float(robot['speed']):.2f} cm/s" + (f" (x{copies})" if copies > 1 else "")
            ax.set_title(label, fontsize=8)
    same_scale([ax for block in blocks for ax in block.axes if ax.patches])
    return fig


def same_scale(axes: list[Any]) -> None:
    """Give every axes the span of the largest drawing, each centred on its own body.

    One grid cell then looks the same size in every drawing, so a small robot reads as
    small.
    """
    if not axes:
        return
    width = max(abs(b - a) for a, b in (ax.get_xlim() for ax in axes))
    height = max(abs(b - a) for a, b in (ax.get_ylim() for ax in axes))
    for ax in axes:
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        ax.set_xlim(cx - width / 2, cx + width / 2)
        ax.set_ylim(cy - height / 2, cy + height / 2)

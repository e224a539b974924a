"""What the figures share in looks: one colour per experiment, the same in every figure."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")


def colours(names: Sequence[str]) -> dict[str, str]:
    """A colour per experiment name; the same sorted names get the same colours everywhere."""
    return {name: PALETTE[i % len(PALETTE)] for i, name in enumerate(names)}


#: The lineage's line of descent: its frames, titles and joins.
LINE_COLOUR = "tab:red"


def line_key() -> list[Any]:
    """Key entries for the line of descent: its framed robots and the lines joining them."""
    frame = Rectangle(
        (0, 0), 1, 1, fill=False, edgecolor=LINE_COLOUR, linewidth=1.5, label="line of descent"
    )
    join = Line2D([], [], color=LINE_COLOUR, linewidth=1.2, label="parent to child on the line")
    return [frame, join]

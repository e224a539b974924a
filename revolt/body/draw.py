"""Top-down drawings of bodies on the grid: core yellow, bricks blue, joints red.

Each module is drawn in its grid cell; a hinge is a narrower bar along its facing, solid
for a horizontal hinge and hatched for a vertical one. Thin lines join parent and child.
A touch sensor, which takes no cell, is a small grey tab on its parent's face.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from revolt.body.develop import Body, Module
from revolt.body.modules import BRICK, CORE, HINGE, SENSOR

FACE_COLOURS = {CORE: "#f5c400", BRICK: "#1f4fd8", HINGE: "#d62020", SENSOR: "#8c8c8c"}
#: Footprint of each kind in cells (along the facing, across it).
FOOTPRINT = {CORE: (0.9, 0.9), BRICK: (0.8, 0.8), HINGE: (0.8, 0.45), SENSOR: (0.12, 0.4)}


def draw_body(body: Body, ax: Any, *, title: str | None = None) -> None:
    """Draw ``body`` from above onto the matplotlib axes ``ax``."""
    for module in body.structure:
        if module.parent is not None:
            px, py = body.modules[module.parent].cell
            x, y = module.cell
            ax.plot([px, x], [py, y], color="#444444", linewidth=0.8, zorder=1)
    for module in body.modules:
        ax.add_patch(_patch(module, body))
    xs = [m.cell[0] for m in body.structure]
    ys = [m.cell[1] for m in body.structure]
    ax.set_xlim(min(xs) - 0.7, max(xs) + 0.7)
    ax.set_ylim(min(ys) - 0.7, max(ys) + 0.7)
    ax.set_aspect("equal")
    ax.set_axis_off()
    if title is not None:
        ax.set_title(title, fontsize=8)


def _patch(module: Module, body: Body) -> Rectangle:
    along, across = FOOTPRINT[module.kind]
    # Vertical facings swap the footprint's sides on the page.
    width, height = (along, across) if module.direction[0] != 0 else (across, along)
    x, y = float(module.cell[0]), float(module.cell[1])
    if module.kind == SENSOR and module.parent is not None:
        # On the parent's face, half a cell towards the cell it faces.
        px, py = body.modules[module.parent].cell
        x, y = px + 0.5 * (x - px), py + 0.5 * (y - py)
    return Rectangle(
        (x - width / 2, y - height / 2),
        width,
        height,
        facecolor=FACE_COLOURS[module.kind],
        edgecolor="black",
        linewidth=0.6,
        hatch="////" if module.vertical else None,
        zorder=2,
    )


def save_body_png(body: Body, path: str | Path, *, size: float = 3.0, dpi: int = 100) -> None:
    """Write a drawing of ``body`` to a PNG file (``size`` inches square)."""
    figure = Figure(figsize=(size, size), dpi=dpi)
    draw_body(body, figure.add_subplot())
    figure.savefig(Path(path), format="png")

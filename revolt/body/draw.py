"""Top-down drawings of bodies on the grid: core yellow, bricks blue, joints red.

Each module is drawn in its grid cell; a hinge is a narrower bar along its facing, solid
for a horizontal hinge and hatched for a vertical one. Thin lines join parent and child.
A touch sensor, which takes no cell, is a small grey tab on its parent's face. Written
drawings carry a key to all of it (:func:`add_key`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from revolt.body.develop import Body, Module
from revolt.body.modules import BRICK, CORE, HINGE, SENSOR

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle

# matplotlib is imported where a drawing is made: the evaluation workers import the body
# package but never draw, and importing it would cost each of them a second at start-up.

FACE_COLOURS = {CORE: "#f5c400", BRICK: "#1f4fd8", HINGE: "#d62020", SENSOR: "#8c8c8c"}
#: The formats a drawing can be written in (by the file's suffix); svg and pdf are vector.
DRAWING_FORMATS = ("png", "svg", "pdf")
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
    from matplotlib.patches import Rectangle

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


def key_handles() -> list[Any]:
    """Legend entries for what a drawing shows: each kind of module and the links."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    def box(label: str, kind: str, hatch: str | None = None) -> Patch:
        return Patch(facecolor=FACE_COLOURS[kind], edgecolor="black", hatch=hatch, label=label)

    return [
        box("core", CORE),
        box("brick", BRICK),
        box("hinge, horizontal", HINGE),
        box("hinge, vertical", HINGE, "////"),
        box("touch sensor", SENSOR),
        Line2D([], [], color="#444444", linewidth=0.8, label="parent-child link"),
    ]


def add_key(figure: Figure, extra: Sequence[Any] = ()) -> None:
    """The key to the module colours, hatching and sensors (and ``extra`` entries) along
    the figure's bottom, in as many columns as its width holds."""
    handles = [*key_handles(), *extra]
    columns = max(1, min(len(handles), int(figure.get_figwidth() / 1.25)))
    figure.legend(
        handles=handles, loc="outside lower center", ncols=columns, fontsize=7, frameon=False
    )


def body_figure(
    body: Body, *, title: str | None = None, dpi: int = 100, size: float = 3.5
) -> Figure:
    """A figure of ``body`` (``size`` inches wide) with its title and the key below it."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(size, size + 0.6), dpi=dpi, layout="constrained")
    draw_body(body, figure.add_subplot())
    if title is not None:
        figure.suptitle(title, fontsize=9)
    add_key(figure)
    return figure


def save_body(
    body: Body,
    path: str | Path,
    *,
    title: str | None = None,
    fmt: str = "png",
    dpi: int = 100,
    size: float = 3.5,
) -> None:
    """Write :func:`body_figure` to ``path`` as ``fmt`` (png, svg or pdf)."""
    body_figure(body, title=title, dpi=dpi, size=size).savefig(Path(path), format=fmt, dpi=dpi)


def drawing_format(path: str | Path) -> str:
    """The format a drawing at ``path`` is written in, from its suffix (png by default)."""
    suffix = Path(path).suffix.lower().lstrip(".")
    return suffix if suffix in DRAWING_FORMATS else "png"

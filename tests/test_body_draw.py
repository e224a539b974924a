"""Top-down drawings of bodies."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from revolt.body import (
    BRICK,
    CORE,
    HINGE,
    BodySettings,
    body_figure,
    develop,
    draw_body,
    save_body,
)
from revolt.body.draw import FACE_COLOURS
from revolt.genotype import from_text

RULE = "C addf AJ1(2,2,2) addf B addl AJ2(2,2,2)"


def test_one_patch_per_module_in_the_paper_colours() -> None:
    body = develop(from_text({"C": RULE}), BodySettings(), 1).body
    ax = Figure().add_subplot()
    draw_body(body, ax, title="three modules")
    patches = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert len(patches) == len(body.modules)
    kinds = [m.kind for m in body.modules]
    assert [p.get_facecolor() for p in patches] == [to_rgba(FACE_COLOURS[k]) for k in kinds]
    assert kinds == [CORE, HINGE, BRICK, HINGE]
    # Only the vertical hinge is hatched.
    assert [bool(p.get_hatch()) for p in patches] == [False, False, False, True]
    # The hinge that faces +y is drawn taller than wide.
    assert patches[3].get_height() > patches[3].get_width()
    assert len(ax.lines) == len(body.modules) - 1  # one line per parent-child link
    assert ax.get_title() == "three modules"


def test_png_is_written(tmp_path: Path) -> None:
    body = develop(from_text({"C": RULE}), BodySettings(), 1).body
    path = tmp_path / "body.png"
    save_body(body, path, size=2.0, dpi=50)
    image = iio.imread(path)
    assert image.shape[:2] == (130, 100)  # 2 inches wide, the key below: 2.6 high
    assert image.std() > 0  # not a blank canvas


def test_a_written_drawing_has_its_title_and_a_key_and_can_be_vector(tmp_path: Path) -> None:
    body = develop(from_text({"C": RULE}), BodySettings(), 1).body
    figure = body_figure(body, title="seed 3")
    assert figure.get_suptitle() == "seed 3"
    [key] = figure.legends
    labels = [text.get_text() for text in key.get_texts()]
    assert labels == [
        "core",
        "brick",
        "hinge, horizontal",
        "hinge, vertical",
        "touch sensor",
        "parent-child link",
    ]
    assert [patch.get_hatch() for patch in key.get_patches()][2:4] == [None, "////"]
    svg = tmp_path / "body.svg"
    save_body(body, svg, fmt="svg", title="seed 3")
    text = svg.read_text(encoding="utf-8")
    assert text.lstrip().startswith("<?xml") and "<svg" in text and "<image" not in text

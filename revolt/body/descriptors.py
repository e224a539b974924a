"""Morphological descriptors of a body (after Miras et al. 2018), as plain numbers.

Counts come from the module tree; shape measures from the grid cells. ``size`` is the
absolute size n = bricks + joints + 1. Touch sensors take no cell and are left out of
every measure but their own count, ``sensors``.

- ``bricks``, ``joints``: module counts; ``horizontal_joints`` / ``vertical_joints`` split
  the joints by orientation.
- ``branching_modules``: cores or bricks with every lateral slot in use (4 for the core,
  3 for a brick). ``branching`` = branching_modules / floor((n - 2) / 3), the most a body
  of size n can have; 0 when n < 5.
- ``extremities``: modules other than the core with no child (the tips of limbs).
  ``limbs`` = extremities / the most a body of size n can have: n - 1 when n < 6, else
  2 floor((n - 6) / 3) + (n - 6) mod 3 + 4; 0 without extremities.
- ``extensiveness``: modules other than the core with exactly one child (links inside a
  limb). ``length_of_limbs`` = extensiveness / (n - 2); 0 when n < 3.
- ``width``, ``height``: the grid bounding box in cells, along x and y.
- ``coverage``: n / (width x height), the share of the bounding box that is filled.
- ``proportion``: min(width, height) / max(width, height); 1 for a square box.
- ``symmetry``: mirror the body across the x line and across the y line through the
  core; per line, the share of the modules off the line whose mirrored cell holds a
  module of the same kind (1 when every module is on the line); the larger share.
"""

from __future__ import annotations

from revolt.body.develop import SLOTS, Body, Module
from revolt.body.modules import BRICK, CORE

DESCRIPTOR_NAMES: tuple[str, ...] = (
    "size",
    "bricks",
    "joints",
    "horizontal_joints",
    "vertical_joints",
    "branching_modules",
    "branching",
    "extremities",
    "limbs",
    "extensiveness",
    "length_of_limbs",
    "width",
    "height",
    "coverage",
    "proportion",
    "symmetry",
    "sensors",
)


def descriptors(body: Body) -> dict[str, float]:
    """The descriptors of ``body``, keyed by the names in :data:`DESCRIPTOR_NAMES`."""
    structure = body.structure
    n = len(structure)
    placed = {m.index for m in structure}
    children = {
        m.index: sum(1 for c in body.children(m.index).values() if c in placed) for m in structure
    }
    limbs = [m for m in structure if m.kind != CORE]
    branching_modules = sum(
        1 for m in structure if m.kind in (CORE, BRICK) and children[m.index] == len(SLOTS[m.kind])
    )
    extremities = sum(1 for m in limbs if children[m.index] == 0)
    extensiveness = sum(1 for m in limbs if children[m.index] == 1)
    width, height = _extent(body, 0), _extent(body, 1)
    hinges = body.hinges
    values = {
        "size": n,
        "bricks": body.bricks,
        "joints": len(hinges),
        "horizontal_joints": sum(1 for h in hinges if not h.vertical),
        "vertical_joints": sum(1 for h in hinges if h.vertical),
        "branching_modules": branching_modules,
        "branching": _ratio(branching_modules, (n - 2) // 3) if n >= 5 else 0.0,
        "extremities": extremities,
        "limbs": _ratio(extremities, _limb_limit(n)),
        "extensiveness": extensiveness,
        "length_of_limbs": _ratio(extensiveness, n - 2) if n >= 3 else 0.0,
        "width": width,
        "height": height,
        "coverage": n / (width * height),
        "proportion": min(width, height) / max(width, height),
        "symmetry": max(_mirror_share(body, axis=0), _mirror_share(body, axis=1)),
        "sensors": body.sensors,
    }
    return {key: float(values[key]) for key in DESCRIPTOR_NAMES}


def _ratio(count: int, limit: int) -> float:
    return count / limit if count and limit > 0 else 0.0


def _limb_limit(n: int) -> int:
    """The most extremities a body of absolute size ``n`` can have on a grid."""
    if n < 6:
        return n - 1
    return 2 * ((n - 6) // 3) + (n - 6) % 3 + 4


def _extent(body: Body, axis: int) -> int:
    values = [m.cell[axis] for m in body.structure]
    return max(values) - min(values) + 1


def _mirror_share(body: Body, axis: int) -> float:
    """Share of off-line modules matched by a same-kind module mirrored across a line.

    ``axis`` 0 mirrors across the x line through the core (y -> -y), 1 across the y line.
    """
    kinds = {m.cell: m.kind for m in body.structure}
    off_line = [m for m in body.structure if m.cell[1 - axis] != 0]
    if not off_line:
        return 1.0
    matched = sum(1 for m in off_line if kinds.get(_mirror(m, axis)) == m.kind)
    return matched / len(off_line)


def _mirror(module: Module, axis: int) -> tuple[int, int]:
    x, y = module.cell
    return (x, -y) if axis == 0 else (-x, y)

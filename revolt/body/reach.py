"""Which rigid parts of a body can never touch each other, whatever its hinges do.

A body's rigid parts (the core's, and one per hinge: its servo and what is fixed beyond
it) are joined in a tree by hinges that turn at most ``limit`` radians either way. Two
parts joined by one hinge never collide in either engine. For every other pair this
module decides, from the boxes of revolt's RoboGen layout, whether some setting of the
hinges between them could bring them within ``clearance`` metres: if it cannot be ruled
out, the pair may touch. The answer errs one way only: a pair is called never touching
only when it has been proved so.

The proof is a branch and bound over the angles of the hinges on the path between the two
parts (the others move both parts alike). For a box of angles it takes the pair's
distance at the box's centre, bounded from below by the separating-axis gaps of every
two boxes (a gap along any unit axis is at most the true distance); turning hinge ``i`` by
``d`` moves no point of the far part by more than ``|d| r_i``, with ``r_i`` the longest
rigid path from the hinge's axis to that part's farthest corner (triangle inequality), so
the distance anywhere in the box is at least the centre's less the sum of these. A box
whose bound stays above the clearance is done; one whose centre may touch ends the search
(may touch); the others are halved along their widest term, up to a budget of boxes.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from revolt.body import robogen
from revolt.body.develop import Body
from revolt.body.modules import HINGE_LIMIT

__all__ = ["Part", "never_touching", "parts_of"]

Array = npt.NDArray[np.float64]
#: Boxes of angles examined per pair before the search gives up (and keeps the pair).
BUDGET = 256


@dataclass(frozen=True)
class Part:
    """A rigid part: the joint whose child it is (-1 for the core's part), that joint's
    parent part, its axis point and direction (robot frame, hinges at zero) and its boxes
    as centres and half extents (axis-aligned at zero)."""

    joint: int
    parent: int | None
    anchor: Array
    axis: Array
    centres: Array
    halves: Array


def parts_of(body: Body) -> list[Part]:
    """The body's rigid parts in joint order, the core's first (RoboGen layout only)."""
    links = robogen.links(body)
    part_of: dict[str, int] = {}
    joint_of: list[int] = [-1]
    boxes: list[list[tuple[tuple[float, ...], tuple[float, ...]]]] = [[]]
    parents: list[int | None] = [None]
    anchors, axes = [np.zeros(3)], [np.zeros(3)]
    for link in links:
        if link.parent is None:
            part_of[link.name] = 0
        elif link.joint is None:
            part_of[link.name] = part_of[link.parent]
        else:
            part_of[link.name] = len(joint_of)
            joint_of.append(int(link.joint.removeprefix("joint")))
            parents.append(part_of[link.parent])
            boxes.append([])
            anchors.append(np.array(link.frame, dtype=np.float64))
            axes.append(np.array(link.axis, dtype=np.float64))
        for box in link.boxes:
            centre = tuple(f + o for f, o in zip(link.frame, box.offset, strict=True))
            boxes[part_of[link.name]].append((centre, tuple(e / 2 for e in box.extents)))
    return [
        Part(
            joint_of[k],
            parents[k],
            anchors[k],
            axes[k],
            np.array([c for c, _ in boxes[k]], dtype=np.float64).reshape(-1, 3),
            np.array([h for _, h in boxes[k]], dtype=np.float64).reshape(-1, 3),
        )
        for k in range(len(joint_of))
    ]


def never_touching(
    body: Body, clearance: float, limit: float = HINGE_LIMIT, budget: int = BUDGET
) -> frozenset[tuple[int, int]]:
    """Pairs of parts, named by the joint each is the child of (-1: the core's part),
    smaller first, that no hinge angles within +-``limit`` bring within ``clearance``."""
    if body.layout != "robogen" or body.joints < 2:
        return frozenset()
    parts = parts_of(body)
    out = set()
    for a, b in itertools.combinations(range(len(parts)), 2):
        chains = _chains(parts, a, b)
        if len(chains[0]) + len(chains[1]) < 2:
            continue  # joined by one hinge: the engines never collide them anyway
        if not _may_touch(parts, a, b, chains, clearance, limit, budget):
            out.add(tuple(sorted((parts[a].joint, parts[b].joint))))
    return frozenset(out)  # type: ignore[arg-type]


def _chains(parts: list[Part], a: int, b: int) -> tuple[list[int], list[int]]:
    """The parts whose hinges lie between ``a`` and ``b``: from their common ancestor
    down to each (each part stands for the hinge it is the child of)."""
    up_a, up_b = _lineage(parts, a), _lineage(parts, b)
    common = next(p for p in up_a if p in up_b)
    return up_a[: up_a.index(common)][::-1], up_b[: up_b.index(common)][::-1]


def _lineage(parts: list[Part], k: int) -> list[int]:
    out = [k]
    while (parent := parts[out[-1]].parent) is not None:
        out.append(parent)
    return out


def _radii(parts: list[Part], chain: list[int], end: int) -> list[float]:
    """For each hinge of ``chain`` (top down to ``end``), the longest rigid path from its
    axis to a corner of part ``end``."""
    corners = _corners(parts[end])
    reach = float(np.max(np.linalg.norm(corners - parts[end].anchor, axis=1)))
    radii = [reach]
    for upper, lower in zip(chain[-2::-1], chain[:0:-1], strict=True):
        reach += float(np.linalg.norm(parts[lower].anchor - parts[upper].anchor))
        radii.append(reach)
    return radii[::-1]


def _corners(part: Part) -> Array:
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    return (part.centres[:, None, :] + signs[None, :, :] * part.halves[:, None, :]).reshape(-1, 3)


def _may_touch(
    parts: list[Part],
    a: int,
    b: int,
    chains: tuple[list[int], list[int]],
    clearance: float,
    limit: float,
    budget: int,
) -> bool:
    chain_a, chain_b = chains
    radii = np.array(
        (_radii(parts, chain_a, a) if chain_a else [])
        + (_radii(parts, chain_b, b) if chain_b else [])
    )
    stack = [(np.zeros(len(radii)), np.full(len(radii), limit))]
    for _ in range(budget):
        if not stack:
            return False
        centre, half = stack.pop()
        angles_a, angles_b = centre[: len(chain_a)], centre[len(chain_a) :]
        gap = _gap(_placed(parts, chain_a, angles_a, a), _placed(parts, chain_b, angles_b, b))
        if gap <= clearance:
            return True
        slack = half * radii
        if gap - float(slack.sum()) > clearance:
            continue
        k = int(np.argmax(slack))
        for side in (-1.0, 1.0):
            moved = centre.copy()
            moved[k] += side * half[k] / 2
            narrower = half.copy()
            narrower[k] /= 2
            stack.append((moved, narrower))
    return bool(stack)


def _placed(
    parts: list[Part], chain: list[int], angles: Array, end: int
) -> tuple[Array, Array, Array]:
    """Part ``end``'s boxes with the chain's hinges at ``angles``: centres, rotation
    (columns are the boxes' axes), half extents."""
    centres = parts[end].centres
    turn = np.eye(3)
    # Product of rotations about the hinges' zero-angle axes, the lowest applied first.
    for k, angle in zip(chain[::-1], angles[::-1], strict=True):
        r = _rotation(parts[k].axis, float(angle))
        centres = (centres - parts[k].anchor) @ r.T + parts[k].anchor
        turn = r @ turn
    return centres, turn, parts[end].halves


def _rotation(axis: Array, angle: float) -> Array:
    x, y, z = axis / np.linalg.norm(axis)
    c, s = math.cos(angle), math.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    turn: Array = np.eye(3) + s * k + (1.0 - c) * (k @ k)
    return turn


def _gap(one: tuple[Array, Array, Array], other: tuple[Array, Array, Array]) -> float:
    """A lower bound of the distance between two sets of boxes (0 if any may overlap):
    for each two boxes the largest separating-axis gap, the least over all pairs."""
    (c1, r1, h1), (c2, r2, h2) = one, other
    axes = [r1[:, i] for i in range(3)] + [r2[:, i] for i in range(3)]
    for i, j in itertools.product(range(3), repeat=2):
        cross = np.cross(r1[:, i], r2[:, j])
        norm = np.linalg.norm(cross)
        if norm > 1e-9:
            axes.append(cross / norm)
    table = np.array(axes)  # (axes, 3)
    # Half width of each box's shadow on each axis: sum of |axis . box axis| * half extent.
    shadow1 = h1 @ np.abs(r1.T @ table.T)  # (boxes1, axes)
    shadow2 = h2 @ np.abs(r2.T @ table.T)
    apart = np.abs((c2 @ table.T)[None, :, :] - (c1 @ table.T)[:, None, :])
    gaps = apart - shadow1[:, None, :] - shadow2[None, :, :]
    return max(0.0, float(np.min(np.max(gaps, axis=2))))

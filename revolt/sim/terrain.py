"""Rough ground: one height grid, loaded by PyBullet and MuJoCo as the same surface.

:func:`heights` is a pure function of the task settings (their ``terrain_seed``,
``amplitude``, ``cell`` and ``terrain_size``), so every worker, engine and replay sees
the same grid. The field lies on the flat ground plane, centred on the start, its border
at height 0 so it meets the plane without a step.

Between vertices a heightfield is two triangles per cell, and the engines split cells
along different diagonals: PyBullet from (low x, high y) to (high x, low y), MuJoCo
from (low x, low y) to (high x, high y). So MuJoCo gets the grid turned by a quarter turn
and its field turned back by the same quarter turn: its vertices land where PyBullet's
are, and its diagonals on PyBullet's (:func:`surface_height` is that surface, for
tests). ``tests/test_tasks.py`` casts rays at random points of both and finds both
within 1e-6 m of it.

The robot is dropped ``drop_height`` above the highest vertex under its footprint
(:func:`clearance`), from its URDF alone, so both engines lift it by the same amount.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from revolt.sim.collisions import footprint
from revolt.sim.tasks import TaskSettings

__all__ = ["add_to_bullet", "add_to_mujoco", "clearance", "heights", "surface_height"]

Grid = npt.NDArray[np.float64]


@functools.lru_cache(maxsize=8)
def _grid(amplitude: float, vertices: int, seed: int) -> Grid:
    rng = np.random.default_rng(seed)
    grid = rng.uniform(0.0, amplitude, size=(vertices, vertices))
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 0.0
    grid.setflags(write=False)  # shared by every evaluation of this process
    return grid


def heights(task: TaskSettings) -> Grid:
    """The rough terrain's heights (m): ``grid[iy, ix]`` is the vertex at
    ``x = (ix - c) * cell, y = (iy - c) * cell`` with ``c`` the centre index.

    Flat ground (or amplitude 0) is a 1 x 1 grid of 0.
    """
    if not task.rough:
        return np.zeros((1, 1))
    return _grid(float(task.amplitude), task.vertices, int(task.terrain_seed))


# The engines take the grid as flat sequences; building them costs more than the grid's
# look-up (0.4 ms PyBullet's, 0.7 ms MuJoCo's, at 161 x 161), so each process builds them
# once per task. Tuples: one cached copy is shared by every evaluation.
@functools.lru_cache(maxsize=8)
def _bullet_data(task: TaskSettings) -> tuple[float, ...]:
    return tuple(heights(task).ravel().tolist())  # index ix + iy * n


@functools.lru_cache(maxsize=8)
def _mujoco_data(task: TaskSettings) -> tuple[float, ...]:
    grid = heights(task)
    return tuple((np.rot90(grid) / float(grid.max())).ravel().tolist())


def _half_side(task: TaskSettings) -> float:
    return (task.vertices - 1) / 2 * task.cell


def clearance(task: TaskSettings, urdf: str) -> float:
    """How high (m) the ground rises under the robot's footprint: the highest vertex of
    the cells its collision boxes stand over (0 on flat ground)."""
    if not task.rough:
        return 0.0
    grid = heights(task)
    centre = (task.vertices - 1) // 2
    xmin, xmax, ymin, ymax = footprint(urdf)
    low = [max(0, math.floor(v / task.cell) + centre) for v in (xmin, ymin)]
    high = [min(task.vertices - 1, math.ceil(v / task.cell) + centre) for v in (xmax, ymax)]
    if low[0] > high[0] or low[1] > high[1]:
        return 0.0
    return float(grid[low[1] : high[1] + 1, low[0] : high[0] + 1].max())


def surface_height(task: TaskSettings, x: float, y: float) -> float:
    """The ground's height (m) at ``(x, y)`` as both engines triangulate it."""
    if not task.rough:
        return 0.0
    grid, cell = heights(task), task.cell
    centre = (task.vertices - 1) // 2
    u, v = x / cell + centre, y / cell + centre
    if not (0.0 <= u <= task.vertices - 1 and 0.0 <= v <= task.vertices - 1):
        return 0.0
    i, j = min(int(u), task.vertices - 2), min(int(v), task.vertices - 2)
    a, b = u - i, v - j
    h00, h10 = grid[j, i], grid[j, i + 1]
    h01, h11 = grid[j + 1, i], grid[j + 1, i + 1]
    # Split along (i, j + 1) - (i + 1, j): below it the triangle of h00, above that of h11.
    if a + b <= 1.0:
        return float(h00 + a * (h10 - h00) + b * (h01 - h00))
    return float(h11 + (1.0 - a) * (h01 - h11) + (1.0 - b) * (h10 - h11))


def add_to_bullet(client: int, task: TaskSettings, friction: float) -> int | None:
    """Add the rough terrain to a PyBullet world (on top of its plane); its body id."""
    if not task.rough:
        return None
    from revolt.sim.bullet import pb

    grid = heights(task)
    n = task.vertices
    shape = pb.createCollisionShape(
        pb.GEOM_HEIGHTFIELD,
        meshScale=[task.cell, task.cell, 1.0],
        heightfieldData=_bullet_data(task),
        numHeightfieldRows=n,
        numHeightfieldColumns=n,
        physicsClientId=client,
    )
    # PyBullet centres a heightfield's bounding box on the body: lift it back to z = 0.
    middle = (float(grid.min()) + float(grid.max())) / 2.0
    body: int = pb.createMultiBody(
        0.0, shape, basePosition=(0.0, 0.0, middle), physicsClientId=client
    )
    pb.changeDynamics(body, -1, lateralFriction=friction, physicsClientId=client)
    return body


def add_to_mujoco(spec: Any, task: TaskSettings, geom: dict[str, Any]) -> None:
    """Add the rough terrain to a MuJoCo spec as an ``hfield`` geom; ``geom`` holds the
    ground geom's contact attributes (friction, contype, conaffinity, rgba)."""
    if not task.rough:
        return
    import mujoco

    grid = heights(task)
    top = float(grid.max())
    if top <= 0.0:
        return
    half = _half_side(task)
    # MuJoCo scales its data to [0, 1] x the elevation; rows run along its y.
    spec.add_hfield(
        name="terrain",
        size=[half, half, top, task.cell],
        nrow=task.vertices,
        ncol=task.vertices,
        userdata=_mujoco_data(task),
    )
    quarter = math.pi / 4.0  # a quarter turn about z: cos and sin of its half angle
    spec.worldbody.add_geom(
        name="terrain",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="terrain",
        quat=[math.cos(quarter), 0.0, 0.0, math.sin(quarter)],
        **geom,
    )

"""Exact hypervolume of a set of points in two maximised objectives."""

from __future__ import annotations

from typing import Any

import numpy as np

from revolt.errors import UsageError
from revolt.evolution._arrays import objective_matrix


def hypervolume_2d(F: Any, ref: Any = (0.0, 0.0)) -> float:
    """Area of the region dominated by the points of ``F`` (n x 2) and bounded by ``ref``.

    Both objectives are maximised; a point adds area only where it is strictly better
    than ``ref`` in both objectives, so points at or below the reference add nothing.
    An empty set has hypervolume 0.
    """
    points = objective_matrix(F)
    if points.size == 0:
        return 0.0
    if points.shape[1] != 2:
        raise UsageError(f"hypervolume_2d needs 2 objectives (got {points.shape[1]})")
    reference = np.asarray(ref, dtype=np.float64)
    if reference.shape != (2,) or not np.all(np.isfinite(reference)):
        raise UsageError(f"the hypervolume reference must be 2 finite numbers (got {ref!r})")
    useful = points[np.all(points > reference, axis=1)]
    # Sweep from the largest first objective down: each point adds the strip between
    # its second objective and the best second objective seen so far.
    order = np.lexsort((-useful[:, 1], -useful[:, 0]))
    area = 0.0
    height = reference[1]
    for x, y in useful[order]:
        if y > height:
            area += (x - reference[0]) * (y - height)
            height = y
    return float(area)

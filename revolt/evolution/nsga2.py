"""NSGA-II's building blocks (Deb et al. 2002) on plain objective matrices.

Every function takes ``F``, an ``n x m`` array of ``n`` points and ``m`` objectives, all
to be maximised (negate a column to minimise it).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from revolt.errors import UsageError
from revolt.evolution._arrays import FloatArray, IntArray, objective_matrix


def dominates(a: Any, b: Any) -> bool:
    """Whether point ``a`` Pareto-dominates point ``b`` (maximisation)."""
    first, second = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    return bool(np.all(first >= second) and np.any(first > second))


def non_dominated_ranks(F: Any) -> IntArray:
    """The front of each point by fast non-dominated sorting: 0 is the non-dominated front.

    Equal points do not dominate each other, so duplicates share a front.
    """
    points = objective_matrix(F)
    n = len(points)
    # dominated_by[i, j]: point j dominates point i.
    at_least = np.all(points[None, :, :] >= points[:, None, :], axis=2)
    better = np.any(points[None, :, :] > points[:, None, :], axis=2)
    dominated_by = at_least & better
    remaining_dominators = dominated_by.sum(axis=1)
    ranks = np.full(n, -1, dtype=np.int64)
    front = np.flatnonzero(remaining_dominators == 0)
    rank = 0
    while front.size:
        ranks[front] = rank
        # Removing this front frees the points it dominated.
        remaining_dominators -= dominated_by[:, front].sum(axis=1)
        remaining_dominators[ranks >= 0] = -1
        front = np.flatnonzero(remaining_dominators == 0)
        rank += 1
    return ranks


def crowding_distance(F: Any, ranks: Any = None) -> FloatArray:
    """Crowding distance of each point, larger meaning more isolated.

    Without ``ranks`` the points are treated as one set; with ``ranks`` (one front index
    per point, e.g. from :func:`non_dominated_ranks`) each front is measured on its own.

    Within a set, each objective is normalised by its range, and the points at either end
    of an objective get infinity. An objective with zero range tells points apart in no
    way, so it adds nothing and marks no ends. Copies of a point count once: the first
    copy (lowest index) gets the distance of that point and the others get 0, so a heap
    of identical robots cannot claim the boundary places of a front. Sets of one or two
    distinct points are all boundary: infinity. Ties within an objective are ordered by
    the remaining objectives, so the result does not depend on the input order beyond
    which copy counts.
    """
    points = objective_matrix(F)
    if ranks is None:
        return _set_crowding(points)
    fronts = np.asarray(ranks)
    if fronts.shape != (len(points),):
        raise UsageError(f"ranks must give one front per point (got shape {fronts.shape})")
    distance = np.zeros(len(points))
    for front in np.unique(fronts):
        members = np.flatnonzero(fronts == front)
        distance[members] = _set_crowding(points[members])
    return distance


def _set_crowding(points: FloatArray) -> FloatArray:
    distance = np.zeros(len(points))
    if len(points) == 0:
        return distance
    distinct, first, _ = np.unique(points, axis=0, return_index=True, return_inverse=True)
    spread = np.zeros(len(distinct))
    if len(distinct) <= 2:
        spread[:] = np.inf
    else:
        for column in distinct.T:
            span = column.max() - column.min()
            if span == 0:
                continue
            # np.unique sorted the rows lexicographically, so a stable sort on one
            # column orders its ties by the other objectives.
            order = np.argsort(column, kind="stable")
            spread[order[[0, -1]]] = np.inf
            spread[order[1:-1]] += (column[order[2:]] - column[order[:-2]]) / span
    distance[first] = spread
    return distance


def crowded_order(F: Any) -> IntArray:
    """Indices of the points best first by the crowded-comparison operator.

    Lower front first; within a front, larger crowding distance first; remaining ties
    by index, so the order is deterministic.
    """
    points = objective_matrix(F)
    ranks = non_dominated_ranks(points)
    distance = crowding_distance(points, ranks)
    # lexsort sorts by the last key first.
    return np.lexsort((np.arange(len(points)), -distance, ranks)).astype(np.int64)


def nsga2_survivors(F: Any, n: int) -> IntArray:
    """The ``n`` points NSGA-II keeps: whole fronts in order, the split front by crowding.

    Taking the first ``n`` of :func:`crowded_order` is exactly Deb's survival: fronts
    that fit are kept whole whatever their crowding, and only the front that does not
    fit is cut, keeping its most isolated points.
    """
    if n < 0:
        raise UsageError(f"the number of survivors must be >= 0 (got {n})")
    return crowded_order(F)[:n]

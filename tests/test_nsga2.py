"""Fast non-dominated sorting, crowding distance and NSGA-II survival."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from revolt.errors import UsageError
from revolt.evolution import (
    crowded_order,
    crowding_distance,
    dominates,
    non_dominated_ranks,
    nsga2_survivors,
)

INF = np.inf


def test_ranks_on_a_hand_worked_set_with_duplicates() -> None:
    F = [[1, 5], [2, 4], [3, 3], [2, 2], [1, 1], [3, 3]]
    # (3, 3) twice: copies do not dominate each other and share the first front.
    assert non_dominated_ranks(F).tolist() == [0, 0, 0, 1, 2, 0]


def test_a_tie_in_one_objective_is_broken_by_the_other() -> None:
    # (1, 3) is as good in speed and better in charge: it dominates (1, 2).
    assert non_dominated_ranks([[1, 2], [1, 3], [0, 4]]).tolist() == [1, 0, 0]


def test_ranks_of_identical_points_and_of_a_chain() -> None:
    assert non_dominated_ranks([[2, 2]] * 4).tolist() == [0, 0, 0, 0]
    assert non_dominated_ranks([[0, 0], [3, 3], [1, 1], [2, 2]]).tolist() == [3, 0, 2, 1]


def test_ranks_with_three_objectives() -> None:
    F = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0], [-1, 0, 0]]
    assert non_dominated_ranks(F).tolist() == [0, 0, 0, 1, 2]


def test_ranks_of_no_points() -> None:
    assert non_dominated_ranks(np.zeros((0, 2))).tolist() == []


def test_crowding_of_a_four_point_front() -> None:
    # Ranges are 10 and 10; (1, 6) has neighbours 0..3 in speed and 3..10 in charge.
    distance = crowding_distance([[0, 10], [1, 6], [3, 3], [10, 0]])
    assert distance.tolist() == pytest.approx([INF, 0.3 + 0.7, 0.9 + 0.6, INF])


def test_crowding_counts_a_copy_once() -> None:
    distance = crowding_distance([[0, 10], [1, 6], [1, 6], [10, 0]])
    # Without the copy, (1, 6) sits between (0, 10) and (10, 0): 1.0 in each objective.
    assert distance.tolist() == pytest.approx([INF, 2.0, 0.0, INF])


def test_crowding_of_copies_only() -> None:
    assert crowding_distance([[4, 4], [4, 4], [4, 4]]).tolist() == [INF, 0.0, 0.0]


def test_an_objective_with_zero_range_adds_nothing() -> None:
    distance = crowding_distance([[1, 5], [2, 5], [4, 5], [7, 5]])
    assert distance.tolist() == pytest.approx([INF, 3 / 6, 5 / 6, INF])


def test_fronts_of_one_and_two_points_are_all_boundary() -> None:
    assert crowding_distance([[3, 1]]).tolist() == [INF]
    assert crowding_distance([[3, 1], [1, 3]]).tolist() == [INF, INF]
    assert crowding_distance(np.zeros((0, 2))).tolist() == []


def test_crowding_per_front() -> None:
    F = np.array([[0, 10], [1, 6], [3, 3], [10, 0], [0, 5], [2, 2], [1, 1]])
    ranks = non_dominated_ranks(F)
    assert ranks.tolist() == [0, 0, 0, 0, 1, 1, 2]
    distance = crowding_distance(F, ranks)
    assert distance[:4].tolist() == pytest.approx([INF, 1.0, 1.5, INF])
    # The second front has two points and the third one: boundaries all.
    assert distance[4:].tolist() == [INF, INF, INF]


def test_crowding_does_not_depend_on_input_order() -> None:
    F = np.array([[0, 10], [1, 6], [3, 3], [10, 0], [5, 2]])
    order = np.array([3, 0, 4, 2, 1])
    assert crowding_distance(F[order]).tolist() == crowding_distance(F)[order].tolist()


def test_crowded_order_prefers_rank_then_isolation() -> None:
    F = [[0, 10], [1, 6], [3, 3], [10, 0], [0, 5]]
    # Front 0: ends first (by index), then (3, 3) at 1.5 before (1, 6) at 1.0.
    assert crowded_order(F).tolist() == [0, 3, 2, 1, 4]


def test_survival_splits_the_last_front_by_crowding() -> None:
    F = [[0, 10], [1, 6], [3, 3], [10, 0], [0, 5], [2, 2]]
    assert sorted(nsga2_survivors(F, 3).tolist()) == [0, 2, 3]
    assert sorted(nsga2_survivors(F, 5).tolist()) == [0, 1, 2, 3, 4]


@pytest.mark.parametrize("bad", [[1, 2, 3], [[1, np.nan]], [[np.inf, 0]], np.zeros((2, 2, 2))])
def test_bad_objective_matrices_are_refused(bad: object) -> None:
    with pytest.raises(UsageError, match="F must"):
        non_dominated_ranks(bad)


def test_ranks_given_for_crowding_must_match_the_points() -> None:
    with pytest.raises(UsageError, match="ranks"):
        crowding_distance([[0, 1], [1, 0]], [0])


def _naive_ranks(F: np.ndarray) -> list[int]:
    """Peel fronts by the definition: a front is what nothing left dominates."""
    ranks = [-1] * len(F)
    left = set(range(len(F)))
    rank = 0
    while left:
        front = {i for i in left if not any(dominates(F[j], F[i]) for j in left)}
        for i in front:
            ranks[i] = rank
        left -= front
        rank += 1
    return ranks


point_sets = arrays(
    np.float64,
    st.tuples(st.integers(0, 30), st.integers(1, 3)),
    # Small integers make copies and ties common.
    elements=st.integers(0, 5).map(float),
)


@settings(max_examples=150, deadline=None)
@given(point_sets)
def test_ranks_match_the_definition(F: np.ndarray) -> None:
    assert non_dominated_ranks(F).tolist() == _naive_ranks(F)


@settings(max_examples=150, deadline=None)
@given(point_sets, st.data())
def test_survival_never_trades_a_better_front_for_a_worse(
    F: np.ndarray, data: st.DataObject
) -> None:
    n = data.draw(st.integers(0, len(F)))
    kept = nsga2_survivors(F, n)
    assert len(set(kept.tolist())) == len(kept) == n
    ranks = non_dominated_ranks(F)
    dropped = np.setdiff1d(np.arange(len(F)), kept)
    if n and dropped.size:
        assert ranks[kept].max() <= ranks[dropped].min()
    first_front = np.flatnonzero(ranks == 0)
    if first_front.size <= n:
        assert set(first_front.tolist()) <= set(kept.tolist())
    if n and dropped.size:
        # Within the split front, nothing kept is more crowded than anything dropped.
        split = ranks[kept].max()
        distance = crowding_distance(F, ranks)
        kept_split = distance[kept[ranks[kept] == split]]
        dropped_split = distance[dropped[ranks[dropped] == split]]
        if dropped_split.size:
            assert kept_split.min() >= dropped_split.max()

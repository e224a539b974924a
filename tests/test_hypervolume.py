"""Exact 2-D hypervolume on hand-worked sets."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from revolt.errors import UsageError
from revolt.evolution import hypervolume_2d


def test_one_point_spans_a_rectangle() -> None:
    assert hypervolume_2d([[2, 3]]) == 6.0


def test_two_points_overlap_once() -> None:
    # 3 + 3 - the shared unit square.
    assert hypervolume_2d([[1, 3], [3, 1]]) == 5.0


def test_dominated_and_repeated_points_add_nothing() -> None:
    assert hypervolume_2d([[1, 3], [3, 1], [1, 1], [3, 1], [0.5, 2]]) == 5.0


def test_points_not_better_than_the_reference_add_nothing() -> None:
    assert hypervolume_2d([[-1, 5], [0, 7], [4, 0]]) == 0.0
    assert hypervolume_2d([[-1, 5], [2, 2]]) == 4.0


def test_another_reference_point() -> None:
    assert hypervolume_2d([[2, 3], [3, 2]], ref=(1, 1)) == 3.0
    assert hypervolume_2d([[0.5, 0.25]], ref=(-1, -1)) == pytest.approx(1.875)


def test_a_staircase() -> None:
    # Columns of width 1 with heights 4, 3, 1 from x = 0..3.
    assert hypervolume_2d([[1, 4], [2, 3], [3, 1]]) == 4 + 3 + 1


def test_the_empty_set_has_none() -> None:
    assert hypervolume_2d(np.zeros((0, 2))) == 0.0
    assert hypervolume_2d([]) == 0.0


def test_bad_input_is_refused() -> None:
    with pytest.raises(UsageError, match="2 objectives"):
        hypervolume_2d([[1, 2, 3]])
    with pytest.raises(UsageError, match="reference"):
        hypervolume_2d([[1, 2]], ref=(0, 0, 0))
    with pytest.raises(UsageError, match="finite"):
        hypervolume_2d([[np.nan, 2]])


@settings(max_examples=100, deadline=None)
@given(arrays(np.int64, st.tuples(st.integers(0, 12), st.just(2)), elements=st.integers(-2, 6)))
def test_integer_points_match_counting_unit_cells(points: np.ndarray) -> None:
    # With integer coordinates the dominated region is a union of unit cells.
    cells = sum(any(x < px and y < py for px, py in points) for x in range(6) for y in range(6))
    assert hypervolume_2d(points.astype(float)) == cells

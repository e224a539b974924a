"""Formulations (scores) and the selection operators that use them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from revolt.errors import UsageError
from revolt.evolution import (
    EvolutionSettings,
    energy_violation,
    non_dominated_ranks,
    scores,
    tournament,
    tournament_survivors,
    truncation,
    weighted_sum,
)
from revolt.evolution.selection import distinct_winners, tournament_with_replacement


@dataclass(frozen=True)
class Run:
    speed: float
    remaining_charge: float
    energy: float
    valid: bool = True


def run(speed: float, energy: float, valid: bool = True) -> Run:
    return Run(speed, 10.0 - energy, energy, valid)


POOL = [run(2.0, 4.0), run(6.0, 9.0), run(4.0, 2.0), run(0.0, 0.0), run(6.0, 5.0)]


def test_speed_scores_order_by_speed_with_ties_equal() -> None:
    got = scores(POOL, EvolutionSettings(formulation="speed"))
    assert got.tolist() == [1, 3, 2, 0, 3]


def test_nsga2_scores_are_the_crowded_comparison() -> None:
    got = scores(POOL, EvolutionSettings(formulation="nsga2"))
    # Front 0: (6, 5), (4, 8), (0, 10); (2, 6) and (6, 1) are dominated.
    F = np.array([(m.speed, m.remaining_charge) for m in POOL])
    assert non_dominated_ranks(F).tolist() == [1, 1, 0, 0, 0]
    assert min(got[[2, 3, 4]]) > max(got[[0, 1]])
    # Both ends of a front are infinitely isolated: equal, and above the middle point.
    assert got[3] == got[4] > got[2]


def test_weighted_sum_normalises_each_objective_by_the_pools_range() -> None:
    speed_only = weighted_sum(POOL, (1.0, 0.0))
    assert speed_only.tolist() == pytest.approx([2 / 6, 1, 4 / 6, 0, 1])
    charge_only = weighted_sum(POOL, (0.0, 1.0))
    assert charge_only.tolist() == pytest.approx([5 / 9, 0, 7 / 9, 1, 4 / 9])
    both = weighted_sum(POOL, (0.5, 2.0))
    assert both.tolist() == pytest.approx(0.5 * speed_only + 2.0 * charge_only)


def test_an_objective_that_does_not_vary_adds_nothing_to_the_sum() -> None:
    same_charge = [run(1.0, 3.0), run(3.0, 3.0), run(2.0, 3.0)]
    assert weighted_sum(same_charge, (1.0, 1.0)).tolist() == pytest.approx([0, 1, 0.5])


def test_weighted_scores_follow_the_weights() -> None:
    fast = scores(POOL, EvolutionSettings(formulation="weighted", weights=(1.0, 0.0)))
    frugal = scores(POOL, EvolutionSettings(formulation="weighted", weights=(0.0, 1.0)))
    assert int(np.argmax(fast)) in (1, 4)
    assert int(np.argmax(frugal)) == 3


def test_constrained_scores_apply_debs_constraint_domination() -> None:
    settings = EvolutionSettings(formulation="constrained", energy_limit=4.0)
    assert energy_violation(POOL, 4.0).tolist() == [0, 5, 0, 0, 1]
    got = scores(POOL, settings)
    # Feasible by speed: 4 > 2 > 0; then the smaller violation: 1 before 5.
    assert got.tolist() == [3, 0, 4, 2, 1]


feasible_runs = st.builds(run, st.floats(0, 20), st.floats(0, 10), st.booleans())


@settings(max_examples=150, deadline=None)
@given(st.lists(feasible_runs, min_size=1, max_size=20), st.floats(0, 10))
def test_constrained_never_prefers_an_infeasible_robot(pool: list[Run], limit: float) -> None:
    got = scores(pool, EvolutionSettings(formulation="constrained", energy_limit=limit))
    for a, first in zip(got, pool, strict=True):
        for b, second in zip(got, pool, strict=True):
            if first.valid and second.valid and first.energy <= limit < second.energy:
                assert a > b


@pytest.mark.parametrize("formulation", ["speed", "nsga2", "weighted", "constrained"])
def test_invalid_robots_score_below_every_valid_one(formulation: str) -> None:
    pool = [
        *POOL,
        run(50.0, 0.0, valid=False),
        Run(float("nan"), 10.0, 0.0),
        Run(3.0, float("inf"), 0.0),
    ]
    got = scores(pool, EvolutionSettings(formulation=formulation))
    assert got[5:].max() < got[:5].min()
    # Invalid ones do not stretch the ranges used for the valid ones.
    alone = scores(POOL, EvolutionSettings(formulation=formulation))
    assert _order(got[:5]).tolist() == _order(alone).tolist()


def _order(values: np.ndarray) -> np.ndarray:
    """Which of each pair is better: the comparisons that selection acts on."""
    return np.asarray(np.sign(values[:, None] - values[None, :]))


def test_a_pool_with_no_valid_robot_scores_all_equal() -> None:
    pool = [run(1.0, 1.0, valid=False), run(2.0, 1.0, valid=False)]
    assert scores(pool, EvolutionSettings(formulation="nsga2")).tolist() == [0, 0]


def test_tournament_of_the_whole_pool_picks_the_best() -> None:
    rng = np.random.default_rng(1)
    assert tournament(np.array([3.0, 9.0, 1.0]), 3, rng) == 1
    assert tournament(np.array([3.0, 9.0, 1.0]), 10, rng) == 1


def test_tournament_with_k_one_is_uniform() -> None:
    rng = np.random.default_rng(2)
    wins = np.bincount([tournament(np.arange(4.0), 1, rng) for _ in range(4000)], minlength=4)
    assert wins.min() > 850


def test_larger_tournaments_favour_the_better() -> None:
    rng = np.random.default_rng(3)
    fitness = np.arange(20.0)
    small = np.mean([tournament(fitness, 2, rng) for _ in range(2000)])
    large = np.mean([tournament(fitness, 4, rng) for _ in range(2000)])
    assert 9.5 < small < large


def test_tournament_survivors_are_distinct_and_lean_to_the_best() -> None:
    rng = np.random.default_rng(4)
    fitness = np.arange(200.0)
    kept = tournament_survivors(fitness, 100, 4, rng)
    assert len(set(kept.tolist())) == 100
    # Not truncation: some of the worse half survive, but the better half dominates.
    assert 0 < np.sum(kept < 100) < np.sum(kept >= 100)


def test_tournament_survivors_with_k_equal_to_the_pool_are_truncation() -> None:
    rng = np.random.default_rng(5)
    fitness = np.array([5.0, 1.0, 7.0, 3.0])
    assert tournament_survivors(fitness, 3, 4, rng).tolist() == [2, 0, 3]


def test_truncation_keeps_the_best_and_breaks_ties_by_position() -> None:
    assert truncation(np.array([1.0, 3.0, 3.0, 0.0, 2.0]), 3).tolist() == [1, 2, 4]


def test_selecting_more_than_the_pool_is_refused() -> None:
    with pytest.raises(UsageError, match="cannot select 4 survivors from a pool of 3"):
        truncation(np.zeros(3), 4)
    with pytest.raises(UsageError, match="at least one"):
        tournament(np.zeros(0), 2, np.random.default_rng(0))


def test_a_tournament_with_replacement_may_draw_one_robot_k_times() -> None:
    rng = np.random.default_rng(3)
    fitness = np.array([0.0, 1.0, 2.0])
    wins = [tournament_with_replacement(fitness, 4, rng) for _ in range(3000)]
    # The worst robot wins only when all four draws are it: (1/3)^4 of the time.
    share = wins.count(0) / len(wins)
    assert 0.004 < share < 0.025
    assert wins.count(2) / len(wins) == pytest.approx(1 - (2 / 3) ** 4, abs=0.03)


def test_distinct_winners_are_distinct_and_favour_the_best() -> None:
    rng = np.random.default_rng(4)
    fitness = np.arange(40, dtype=float)
    chosen = distinct_winners(fitness, 20, 4, rng)
    assert len(set(chosen.tolist())) == 20
    assert np.median(fitness[chosen]) > np.median(fitness)
    # A pool of ties still ends: the last robots are taken after the patience runs out.
    flat = distinct_winners(np.zeros(6), 6, 4, rng, patience=50)
    assert sorted(flat.tolist()) == list(range(6))

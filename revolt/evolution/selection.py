"""Selection operators on scores (higher is better, see :mod:`formulations`)."""

from __future__ import annotations

import numpy as np

from revolt.errors import UsageError
from revolt.evolution._arrays import FloatArray, IntArray


def tournament(scores: FloatArray, k: int, rng: np.random.Generator) -> int:
    """Index of the winner among ``k`` distinct individuals drawn at random.

    A tie goes to the candidate drawn first, which is itself random. With fewer than
    ``k`` individuals all of them compete.
    """
    if len(scores) == 0:
        raise UsageError("a tournament needs at least one individual")
    candidates = rng.choice(len(scores), size=min(k, len(scores)), replace=False)
    return int(candidates[np.argmax(scores[candidates])])


def tournament_survivors(scores: FloatArray, n: int, k: int, rng: np.random.Generator) -> IntArray:
    """``n`` distinct indices chosen by ``n`` tournaments of size ``k``.

    Each winner leaves the pool before the next tournament (selection without
    replacement of winners), so no robot fills several places of the next population:
    the best are very likely kept, yet weaker robots still survive now and then, which
    keeps the population diverse.
    """
    _check_count(n, len(scores))
    remaining = np.arange(len(scores))
    chosen = np.empty(n, dtype=np.int64)
    for place in range(n):
        winner = tournament(scores[remaining], k, rng)
        chosen[place] = remaining[winner]
        remaining = np.delete(remaining, winner)
    return chosen


def truncation(scores: FloatArray, n: int) -> IntArray:
    """The ``n`` best indices, best first; ties keep the pool's order."""
    _check_count(n, len(scores))
    return np.argsort(-np.asarray(scores), kind="stable")[:n].astype(np.int64)


def _check_count(n: int, pool: int) -> None:
    if not 0 <= n <= pool:
        raise UsageError(f"cannot select {n} survivors from a pool of {pool}")


def tournament_with_replacement(scores: FloatArray, k: int, rng: np.random.Generator) -> int:
    """Index of the winner among ``k`` individuals drawn with replacement (the original).

    A tie goes to the candidate drawn first.
    """
    if len(scores) == 0:
        raise UsageError("a tournament needs at least one individual")
    candidates = rng.integers(len(scores), size=k)
    return int(candidates[np.argmax(scores[candidates])])


def distinct_winners(
    scores: FloatArray, n: int, k: int, rng: np.random.Generator, patience: int = 10_000
) -> IntArray:
    """``n`` distinct indices, each the winner of a tournament over the whole pool.

    As in the original, a tournament whose winner was chosen already is run again. After
    ``patience`` fruitless tournaments in a row (a pool of many ties, where the last
    unchosen robot almost never wins) the best unchosen robot is taken instead, so the
    selection always ends.
    """
    _check_count(n, len(scores))
    chosen: list[int] = []
    taken = np.zeros(len(scores), dtype=bool)
    misses = 0
    while len(chosen) < n:
        winner = tournament_with_replacement(scores, k, rng)
        if taken[winner]:
            misses += 1
            if misses < patience:
                continue
            free = np.flatnonzero(~taken)
            winner = int(free[np.argmax(scores[free])])
        misses = 0
        taken[winner] = True
        chosen.append(winner)
    return np.asarray(chosen, dtype=np.int64)

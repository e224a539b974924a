"""What the loop evolves: individuals, populations and the two things injected into it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

import numpy as np

from revolt.measures import MeasuresLike

G = TypeVar("G")
M = TypeVar("M", bound=MeasuresLike)


class Variation(Protocol[G]):
    """How genotypes are made and changed (``revolt.genotype.LSystemVariation``)."""

    def random(self, rng: np.random.Generator) -> G:
        """A new random genotype."""
        ...

    def crossover(self, a: G, b: G, rng: np.random.Generator) -> G:
        """A child of ``a`` and ``b``."""
        ...

    def mutate(self, genotype: G, rng: np.random.Generator) -> G:
        """A mutated copy of ``genotype``."""
        ...


# Evaluates a batch in input order: in-process ``list(map(f, ...))``, a pool or a cluster.
EvaluateMap = Callable[[list[G]], list[M]]
# Gives the id of the ``index``-th robot born in ``generation``; the driver makes it
# deterministic so a resumed run writes the same ids.
NewId = Callable[[int, int], str]


@dataclass(frozen=True)
class Individual(Generic[G, M]):
    """One evaluated robot: its genotype, its lineage and its measures."""

    id: str
    genotype: G
    parents: tuple[str, ...]
    born: int
    measures: M


@dataclass(frozen=True)
class Population(Generic[G, M]):
    """The state of a run after ``generation``: what a resume starts from."""

    generation: int
    individuals: tuple[Individual[G, M], ...]


def default_id(generation: int, index: int) -> str:
    """Ids such as ``g3-i17``, for runs whose ids nobody stores."""
    return f"g{generation}-i{index}"

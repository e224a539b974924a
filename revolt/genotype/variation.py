"""Random genotypes, crossover and mutation (Miras 2018), plus the evolution adapter.

The rates (0.8 each in the paper) belong to the evolution settings: these operators always
act when called, and the evolution loop decides whether to call them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from revolt.genotype.alphabet import CATEGORIES, CORE, MODULE_SYMBOLS, Symbol, random_symbol
from revolt.genotype.lsystem import Genotype
from revolt.genotype.settings import GenotypeSettings

#: Categories of one initialisation group, in order.
GROUP = ("brain", "mount", "module", "move")
MUTATIONS = ("delete", "swap", "add")


def random_genotype(rng: np.random.Generator, settings: GenotypeSettings) -> Genotype:
    """A genotype whose rules are each ``s`` groups of brain, mount, module and move symbols.

    ``s`` is drawn once per genotype from U{min_groups..max_groups}; the C rule starts with C.
    """
    groups = int(rng.integers(settings.min_groups, settings.max_groups + 1))
    rules: dict[str, tuple[Symbol, ...]] = {}
    for name in MODULE_SYMBOLS:
        body = tuple(random_symbol(category, rng) for _ in range(groups) for category in GROUP)
        rules[name] = (Symbol(CORE), *body) if name == CORE else body
    return Genotype(rules)


def crossover(a: Genotype, b: Genotype, rng: np.random.Generator) -> Genotype:
    """A child whose every rule is copied whole from a parent chosen at random."""
    picks = rng.integers(2, size=len(MODULE_SYMBOLS))
    return Genotype(
        {
            name: (a if pick == 0 else b).rules[name]
            for name, pick in zip(MODULE_SYMBOLS, picks, strict=True)
        }
    )


def mutate(genotype: Genotype, rng: np.random.Generator, settings: GenotypeSettings) -> Genotype:
    """Delete, swap or add one symbol in one rule, each chosen uniformly.

    The C that opens the core rule is never deleted or swapped. An add that would pass
    ``max_rule_length`` and a delete or swap on a rule with nothing to change leave the
    genotype as it is; a rule longer than the cap (from an older setting) is trimmed.
    """
    name = MODULE_SYMBOLS[int(rng.integers(len(MODULE_SYMBOLS)))]
    kind = MUTATIONS[int(rng.integers(len(MUTATIONS)))]
    rule = list(genotype.rules[name])
    first = 1 if name == CORE else 0  # positions before `first` are fixed
    if kind == "add" and len(rule) < settings.max_rule_length:
        position = int(rng.integers(first, len(rule) + 1))
        rule.insert(position, _random_any(rng))
    elif kind in ("delete", "swap") and len(rule) > first:
        position = int(rng.integers(first, len(rule)))
        if kind == "delete":
            del rule[position]
        else:
            rule[position] = _random_any(rng)
    return genotype.replace_rule(name, tuple(rule[: settings.max_rule_length]))


def _random_any(rng: np.random.Generator) -> Symbol:
    """A symbol from a uniformly chosen category."""
    categories = tuple(CATEGORIES)
    return random_symbol(categories[int(rng.integers(len(categories)))], rng)


@dataclass(frozen=True)
class LSystemVariation:
    """The evolution's ``Variation``: random genotypes, crossover and mutation."""

    settings: GenotypeSettings = field(default_factory=GenotypeSettings)

    def random(self, rng: np.random.Generator) -> Genotype:
        """A random genotype (see :func:`random_genotype`)."""
        return random_genotype(rng, self.settings)

    def crossover(self, a: Genotype, b: Genotype, rng: np.random.Generator) -> Genotype:
        """Uniform rule-wise crossover (see :func:`crossover`)."""
        return crossover(a, b, rng)

    def mutate(self, genotype: Genotype, rng: np.random.Generator) -> Genotype:
        """One add, delete or swap (see :func:`mutate`)."""
        return mutate(genotype, rng, self.settings)

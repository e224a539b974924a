"""Random genotypes, crossover and mutation (Miras 2018), plus the evolution adapter.

The rates (0.8 each in the paper) belong to the evolution settings: these operators always
act when called, and the evolution loop decides whether to call them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from revolt.genotype.alphabet import CATEGORIES, CORE, Symbol, random_symbol, rule_names
from revolt.genotype.lsystem import Genotype
from revolt.genotype.settings import GenotypeSettings

#: Categories of one initialisation group, in order.
GROUP = ("brain", "mount", "module", "move")
MUTATIONS = ("delete", "swap", "add")
#: The original's symbol generator (``generate_symbol``) draws one of five categories
#: uniformly: modules, mounting, moving, controller-moving, controller-changing. revolt has
#: no controller-moving command (``None``: the draw adds nothing).
ORIGINAL_CATEGORIES = ("module", "mount", "move", None, "changing")
#: The original's six controller-changing commands in its order; only the three
#: oscillator perturbations exist in revolt, the edge and loop commands add nothing.
ORIGINAL_CHANGING = (None, None, None, "brainampperturb", "brainperperturb", "brainoffperturb")


def random_genotype(rng: np.random.Generator, settings: GenotypeSettings) -> Genotype:
    """A genotype whose rules are each ``s`` groups of brain, mount, module and move symbols.

    ``s`` is drawn once per genotype from U{min_groups..max_groups}; the C rule starts with C.
    With sensors there is a sensor rule, and a module symbol is a sensor now and then.
    """
    groups = int(rng.integers(settings.min_groups, settings.max_groups + 1))
    sensors = settings.sensors
    rules: dict[str, tuple[Symbol, ...]] = {}
    for name in rule_names(sensors):
        body = tuple(
            random_symbol(category, rng, sensors) for _ in range(groups) for category in GROUP
        )
        rules[name] = (Symbol(CORE), *body) if name == CORE else body
    return Genotype(rules)


def crossover(a: Genotype, b: Genotype, rng: np.random.Generator) -> Genotype:
    """A child whose every rule is copied whole from a parent chosen at random."""
    picks = rng.integers(2, size=len(a.names))
    return Genotype(
        {
            name: (a if pick == 0 else b).rules[name]
            for name, pick in zip(a.names, picks, strict=True)
        }
    )


def mutate(genotype: Genotype, rng: np.random.Generator, settings: GenotypeSettings) -> Genotype:
    """Delete, swap or add one symbol in one rule, each chosen uniformly.

    The C that opens the core rule is never deleted or moved. An add that would pass
    ``max_rule_length`` and a delete or swap on a rule with nothing to change leave the
    genotype as it is; a rule longer than the cap (from an older setting) is trimmed.
    How each acts is ``settings.mutation`` (see :class:`GenotypeSettings`).
    """
    names = genotype.names
    name = names[int(rng.integers(len(names)))]
    kind = MUTATIONS[int(rng.integers(len(MUTATIONS)))]
    rule = list(genotype.rules[name])
    act = _ORIGINAL if settings.mutation == "revolve" else _REPLACING
    act[kind](rule, 1 if name == CORE else 0, rng, settings, genotype.sensors)
    return genotype.replace_rule(name, tuple(rule[: settings.max_rule_length]))


Rule = list[Symbol]


def _replacing_add(
    rule: Rule, first: int, rng: np.random.Generator, settings: GenotypeSettings, sensors: bool
) -> None:
    """revolt 0.1: insert anywhere after the fixed part, the end included."""
    if len(rule) < settings.max_rule_length:
        position = int(rng.integers(first, len(rule) + 1))
        symbol = _random_any(rng, settings, sensors)
        if symbol is not None:
            rule.insert(position, symbol)


def _replacing_delete(
    rule: Rule, first: int, rng: np.random.Generator, settings: GenotypeSettings, sensors: bool
) -> None:
    """revolt 0.1: remove the symbol at a position drawn past the fixed part."""
    if len(rule) > first:
        del rule[int(rng.integers(first, len(rule)))]


def _replacing_swap(
    rule: Rule, first: int, rng: np.random.Generator, settings: GenotypeSettings, sensors: bool
) -> None:
    """revolt 0.1: replace the symbol at a drawn position with a fresh random one."""
    if len(rule) > first:
        # In revolt 0.1's `rule[drawn position] = drawn symbol` the symbol was drawn first.
        symbol = _random_any(rng, settings, sensors)
        position = int(rng.integers(first, len(rule)))
        if symbol is not None:
            rule[position] = symbol


def _original_add(
    rule: Rule, first: int, rng: np.random.Generator, settings: GenotypeSettings, sensors: bool
) -> None:
    """The original: insert before an existing symbol (never after the last one).

    The core rule keeps its C first. An empty rule (which the original cannot mutate
    this way) gets the symbol as its first one.
    """
    if len(rule) >= settings.max_rule_length:
        return
    position = int(rng.integers(first, len(rule))) if len(rule) > first else len(rule)
    symbol = _random_any(rng, settings, sensors)
    if symbol is not None:
        rule.insert(position, symbol)


def _original_delete(
    rule: Rule, first: int, rng: np.random.Generator, settings: GenotypeSettings, sensors: bool
) -> None:
    """The original: draw a symbol of the rule; remove its first occurrence unless it is C."""
    if len(rule) <= 1:
        return
    drawn = rule[int(rng.integers(len(rule)))]
    if drawn.name != CORE:
        rule.remove(drawn)


def _original_swap(
    rule: Rule, first: int, rng: np.random.Generator, settings: GenotypeSettings, sensors: bool
) -> None:
    """The original: draw two symbols (with replacement) and exchange their positions.

    Positions are those of each symbol's first occurrence, and a draw of the C leaves the
    rule as it is, so the C always stays first.
    """
    if len(rule) <= 1:
        return
    drawn = [rule[int(k)] for k in rng.integers(len(rule), size=2)]
    if any(symbol.name == CORE for symbol in drawn):
        return
    i, j = (rule.index(symbol) for symbol in drawn)
    rule[i], rule[j] = rule[j], rule[i]


_Act = Callable[[Rule, int, np.random.Generator, GenotypeSettings, bool], None]
_ORIGINAL: dict[str, _Act] = {
    "delete": _original_delete,
    "swap": _original_swap,
    "add": _original_add,
}
_REPLACING: dict[str, _Act] = {
    "delete": _replacing_delete,
    "swap": _replacing_swap,
    "add": _replacing_add,
}


def _random_any(
    rng: np.random.Generator, settings: GenotypeSettings, sensors: bool
) -> Symbol | None:
    """A symbol for add (or revolt 0.1's swap) by ``settings.mutation_mix``; None adds nothing.

    ``original``: the original's five categories, each 1/5; a controller command that
    revolt cannot express (3/10 of all draws) is drawn with its own probability and
    changes nothing, so modules come 1/5 of the time and oscillator perturbations 1/10, as
    in the original. ``uniform`` (revolt 0.2): one of revolt's four categories, each 1/4.
    """
    if settings.mutation_mix == "uniform":
        categories = tuple(CATEGORIES)
        return random_symbol(categories[int(rng.integers(len(categories)))], rng, sensors)
    category = ORIGINAL_CATEGORIES[int(rng.integers(len(ORIGINAL_CATEGORIES)))]
    if category != "changing":
        return None if category is None else random_symbol(category, rng, sensors)
    command = ORIGINAL_CHANGING[int(rng.integers(len(ORIGINAL_CHANGING)))]
    return None if command is None else Symbol(command, (float(rng.normal()),))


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

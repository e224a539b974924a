"""Settings of the L-system genotype."""

from __future__ import annotations

from dataclasses import dataclass

from revolt.errors import ConfigError

#: Symbols in one initialisation group: brain change, mount, module, move.
GROUP_LENGTH = 4
#: Most symbols a developed sentence may reach in the worst case (about 15 s to develop).
MAX_SENTENCE = 2**24
MUTATION_RULES = ("revolve", "replace")
MUTATION_MIXES = ("original", "uniform")


@dataclass(frozen=True)
class GenotypeSettings:
    """How genotypes are rewritten, initialised and kept from bloating.

    ``iterations`` is the number of rewriting steps (3 in the paper). A random genotype gets
    s ~ U{min_groups..max_groups} groups per rule, drawn once per genotype.
    ``max_rule_length`` caps every rule, so mutation cannot grow genomes without bound;
    together with ``iterations`` it bounds the developed sentence (``MAX_SENTENCE``).
    The original system has no cap; it is a sensible option, kept.

    ``sensors`` gives genotypes the original's touch-sensor module ``ST`` (its own rule,
    one of the module symbols variation draws); revolt 0.1 had none. ``mutation`` is how
    delete, swap and add act: ``revolve`` as in the original (swap exchanges two symbols
    of a rule, delete removes a drawn symbol, add never appends after the last symbol) or
    ``replace`` (revolt 0.1: swap replaces a symbol with a fresh random one).
    ``mutation_mix`` is how add draws its symbol: ``original`` (the original's five
    categories of equal weight, the controller commands revolt lacks adding nothing) or
    ``uniform`` (revolt 0.2: revolt's four categories of equal weight).
    """

    iterations: int = 3
    max_rule_length: int = 64
    min_groups: int = 1
    max_groups: int = 3
    sensors: bool = True
    mutation: str = "revolve"
    mutation_mix: str = "original"

    def __post_init__(self) -> None:
        if not isinstance(self.sensors, bool):
            raise ConfigError("sensors", f"true or false (got {self.sensors!r})")
        if self.mutation not in MUTATION_RULES:
            allowed = ", ".join(repr(m) for m in MUTATION_RULES)
            raise ConfigError("mutation", f"one of {allowed} (got {self.mutation!r})")
        if self.mutation_mix not in MUTATION_MIXES:
            allowed = ", ".join(repr(m) for m in MUTATION_MIXES)
            raise ConfigError("mutation_mix", f"one of {allowed} (got {self.mutation_mix!r})")
        _check_int("iterations", self.iterations, 1, 6)
        _check_int("min_groups", self.min_groups, 1, 100)
        _check_int("max_groups", self.max_groups, self.min_groups, 100)
        # The core rule needs room for C plus the largest initial set of groups.
        _check_int(
            "max_rule_length",
            self.max_rule_length,
            1 + GROUP_LENGTH * self.max_groups,
            MAX_SENTENCE,
        )
        # Every rule symbol can be a module symbol, so a developed sentence can reach
        # max_rule_length ** iterations symbols; past this budget development takes minutes.
        if self.max_rule_length**self.iterations > MAX_SENTENCE:
            raise ConfigError(
                "iterations",
                f"with max_rule_length {self.max_rule_length} at most "
                f"{_most_iterations(self.max_rule_length)} (got {self.iterations})",
            )


def _most_iterations(rule_length: int) -> int:
    """The most rewriting iterations whose worst-case sentence fits the budget."""
    iterations = 1
    while rule_length ** (iterations + 1) <= MAX_SENTENCE:
        iterations += 1
    return iterations


def _check_int(key: str, value: object, low: int, high: int | None = None) -> None:
    """Raise ConfigError unless ``value`` is an int in ``[low, high]``."""
    allowed = f"an integer >= {low}" if high is None else f"an integer in [{low}, {high}]"
    # bool is an int subclass, but `iterations = true` in a config is a mistake.
    if not isinstance(value, int) or isinstance(value, bool):
        raise ConfigError(key, f"{allowed} (got {value!r})")
    if value < low or (high is not None and value > high):
        raise ConfigError(key, f"{allowed} (got {value})")

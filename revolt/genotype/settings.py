"""Settings of the L-system genotype."""

from __future__ import annotations

from dataclasses import dataclass

from revolt.errors import ConfigError

#: Symbols in one initialisation group: brain change, mount, module, move.
GROUP_LENGTH = 4


@dataclass(frozen=True)
class GenotypeSettings:
    """How genotypes are rewritten, initialised and kept from bloating.

    ``iterations`` is the number of rewriting steps (3 in the paper). A random genotype gets
    s ~ U{min_groups..max_groups} groups per rule, drawn once per genotype.
    ``max_rule_length`` caps every rule, so mutation cannot grow genomes without bound.
    """

    iterations: int = 3
    max_rule_length: int = 64
    min_groups: int = 1
    max_groups: int = 3

    def __post_init__(self) -> None:
        _check_int("iterations", self.iterations, 1, 6)
        _check_int("min_groups", self.min_groups, 1, 100)
        _check_int("max_groups", self.max_groups, self.min_groups, 100)
        # The core rule needs room for C plus the largest initial set of groups.
        _check_int("max_rule_length", self.max_rule_length, 1 + GROUP_LENGTH * self.max_groups)


def _check_int(key: str, value: object, low: int, high: int | None = None) -> None:
    """Raise ConfigError unless ``value`` is an int in ``[low, high]``."""
    allowed = f"an integer >= {low}" if high is None else f"an integer in [{low}, {high}]"
    # bool is an int subclass, but `iterations = true` in a config is a mistake.
    if not isinstance(value, int) or isinstance(value, bool):
        raise ConfigError(key, f"{allowed} (got {value!r})")
    if value < low or (high is not None and value > high):
        raise ConfigError(key, f"{allowed} (got {value})")

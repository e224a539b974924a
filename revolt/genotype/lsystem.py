"""The genotype G = (V, w, R) and its rewriting.

The axiom is the core symbol ``C``; there is one production rule per module symbol. In
each iteration every module symbol is replaced by its rule and commands stay in place, so
after n iterations the sentence is the rule tree expanded to depth n.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from types import MappingProxyType

from revolt.errors import UsageError
from revolt.genotype.alphabet import CORE, MODULE_SYMBOLS, SENSOR, WITH_SENSORS, Symbol


@dataclass(frozen=True)
class Genotype:
    """One production rule per module symbol; the core rule starts with ``C``.

    The rules are those of ``C``, ``B``, ``AJ1`` and ``AJ2``, plus ``ST`` in a genotype
    with sensors (only such a genotype may hold ``ST`` symbols). ``C`` appears nowhere
    else: the core is placed once, by the axiom.
    """

    rules: Mapping[str, tuple[Symbol, ...]]

    def __post_init__(self) -> None:
        names = set(self.rules)
        if names not in (set(MODULE_SYMBOLS), set(WITH_SENSORS)):
            raise UsageError(
                f"genotype: needs exactly the rules {', '.join(MODULE_SYMBOLS)} "
                f"(and {SENSOR} with sensors) (got {', '.join(sorted(self.rules))})"
            )
        order = WITH_SENSORS if SENSOR in names else MODULE_SYMBOLS
        ordered = {name: tuple(self.rules[name]) for name in order}
        core_rule = ordered[CORE]
        if not core_rule or core_rule[0].name != CORE:
            raise UsageError("genotype: the C rule must start with C")
        for name, rule in ordered.items():
            start = 1 if name == CORE else 0
            if any(symbol.name == CORE for symbol in rule[start:]):
                raise UsageError(f"genotype: C may only open the C rule (found in rule {name})")
            if SENSOR not in ordered and any(symbol.name == SENSOR for symbol in rule):
                raise UsageError(f"genotype: {SENSOR} in rule {name} needs an {SENSOR} rule")
        # A read-only mapping keeps the frozen dataclass honest about being immutable.
        object.__setattr__(self, "rules", MappingProxyType(ordered))

    def __hash__(self) -> int:
        return hash(tuple(self.rules.items()))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Genotype):
            return NotImplemented
        return dict(self.rules) == dict(other.rules)

    def __reduce__(self) -> tuple[type[Genotype], tuple[dict[str, tuple[Symbol, ...]]]]:
        # A mappingproxy cannot be pickled; rebuild from a plain dict (for process pools).
        return (Genotype, (dict(self.rules),))

    @property
    def names(self) -> tuple[str, ...]:
        """The rule names, in rule order."""
        return tuple(self.rules)

    @property
    def sensors(self) -> bool:
        """Whether the genotype has a sensor rule."""
        return SENSOR in self.rules

    def replace_rule(self, name: str, rule: tuple[Symbol, ...]) -> Genotype:
        """A copy of this genotype with the rule of ``name`` replaced."""
        return Genotype({**self.rules, name: rule})


def rewrite(genotype: Genotype, iterations: int) -> Iterator[Symbol]:
    """The sentence after ``iterations`` rewriting steps from the axiom, lazily.

    A generator rather than a list: a capped genome can still reach hundreds of
    thousands of symbols, and development reads them once, front to back.
    """
    if iterations < 0:
        raise UsageError(f"iterations must be >= 0 (got {iterations})")
    yield from _expand(genotype, Symbol(CORE), iterations)


def _expand(genotype: Genotype, symbol: Symbol, depth: int) -> Iterator[Symbol]:
    if depth == 0 or not symbol.is_module:
        yield symbol
        return
    for child in genotype.rules[symbol.name]:
        yield from _expand(genotype, child, depth - 1)

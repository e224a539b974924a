"""The L-system alphabet: module symbols, mounting, moving and brain commands.

A :class:`Symbol` is a name plus its parameters. Joint symbols carry their oscillator's
``(period, phase, amplitude)``, each drawn from U(1, 10); brain commands carry one
perturbation drawn from N(0, 1). Every other symbol has no parameters.

The touch sensor ``ST`` is a module of its own (with its own production rule) when the
genotype settings ask for sensors, as in the original system: it takes a slot but senses
nothing the open-loop brain would use. The original also had weighted edges between
oscillators and a brain cursor to place them; they never change the oscillators' output,
so revolt leaves them out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from revolt.errors import UsageError

CORE = "C"
BRICK = "B"
HORIZONTAL_JOINT = "AJ1"
VERTICAL_JOINT = "AJ2"
SENSOR = "ST"

#: Symbols that a rule rewrites (one production rule each), in rule order; a genotype
#: with sensors has a rule for :data:`SENSOR` too (see :func:`rule_names`).
MODULE_SYMBOLS: tuple[str, ...] = (CORE, BRICK, HORIZONTAL_JOINT, VERTICAL_JOINT)
WITH_SENSORS: tuple[str, ...] = (*MODULE_SYMBOLS, SENSOR)
JOINT_SYMBOLS: tuple[str, ...] = (HORIZONTAL_JOINT, VERTICAL_JOINT)
#: Module symbols that variation may insert; the core is placed only by the axiom.
ADDABLE_MODULES: tuple[str, ...] = (BRICK, HORIZONTAL_JOINT, VERTICAL_JOINT)
MOUNT_COMMANDS: tuple[str, ...] = ("addf", "addl", "addr")
MOVE_COMMANDS: tuple[str, ...] = ("movef", "movel", "mover", "moveb")
BRAIN_COMMANDS: tuple[str, ...] = ("brainperperturb", "brainampperturb", "brainoffperturb")

#: Symbol categories that initialisation and the add/swap mutations draw from.
CATEGORIES: dict[str, tuple[str, ...]] = {
    "module": ADDABLE_MODULES,
    "mount": MOUNT_COMMANDS,
    "move": MOVE_COMMANDS,
    "brain": BRAIN_COMMANDS,
}

OSCILLATOR_RANGE = (1.0, 10.0)

PARAM_COUNT: dict[str, int] = {
    **{name: 0 for name in (CORE, BRICK, SENSOR, *MOUNT_COMMANDS, *MOVE_COMMANDS)},
    **{name: 3 for name in JOINT_SYMBOLS},
    **{name: 1 for name in BRAIN_COMMANDS},
}


@dataclass(frozen=True)
class Symbol:
    """One letter of a rule: a name from the alphabet and its parameters."""

    name: str
    params: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        expected = PARAM_COUNT.get(self.name)
        if expected is None:
            raise UsageError(f"genotype: unknown symbol {self.name!r}")
        if len(self.params) != expected:
            raise UsageError(
                f"genotype: symbol {self.name} takes {expected} parameters, got {len(self.params)}"
            )
        if not all(math.isfinite(p) for p in self.params):
            raise UsageError(f"genotype: symbol {self.name} has a non-finite parameter")

    @property
    def is_module(self) -> bool:
        """True for symbols that a production rule rewrites."""
        return self.name in WITH_SENSORS


def rule_names(sensors: bool) -> tuple[str, ...]:
    """The rules of a genotype, in rule order: with a sensor rule or without."""
    return WITH_SENSORS if sensors else MODULE_SYMBOLS


def random_symbol(category: str, rng: np.random.Generator, sensors: bool = False) -> Symbol:
    """A uniformly chosen symbol of ``category`` with freshly drawn parameters.

    With ``sensors`` the module category holds the touch sensor too.
    """
    names = CATEGORIES[category]
    if sensors and category == "module":
        names = (*names, SENSOR)
    name = names[int(rng.integers(len(names)))]
    if name in JOINT_SYMBOLS:
        low, high = OSCILLATOR_RANGE
        return Symbol(name, tuple(float(v) for v in rng.uniform(low, high, size=3)))
    if name in BRAIN_COMMANDS:
        return Symbol(name, (float(rng.normal()),))
    return Symbol(name)

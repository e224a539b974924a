"""The L-system genotype: alphabet, rules and rewriting, variation, JSON form."""

from revolt.genotype.alphabet import (
    BRAIN_COMMANDS,
    BRICK,
    CORE,
    HORIZONTAL_JOINT,
    JOINT_SYMBOLS,
    MODULE_SYMBOLS,
    MOUNT_COMMANDS,
    MOVE_COMMANDS,
    OSCILLATOR_RANGE,
    VERTICAL_JOINT,
    Symbol,
    random_symbol,
)
from revolt.genotype.lsystem import Genotype, rewrite
from revolt.genotype.serial import from_json, from_text, parse_rule, to_json
from revolt.genotype.settings import GenotypeSettings
from revolt.genotype.variation import LSystemVariation, crossover, mutate, random_genotype

__all__ = [
    "BRAIN_COMMANDS",
    "BRICK",
    "CORE",
    "HORIZONTAL_JOINT",
    "JOINT_SYMBOLS",
    "MODULE_SYMBOLS",
    "MOUNT_COMMANDS",
    "MOVE_COMMANDS",
    "OSCILLATOR_RANGE",
    "VERTICAL_JOINT",
    "Genotype",
    "GenotypeSettings",
    "LSystemVariation",
    "Symbol",
    "crossover",
    "from_json",
    "from_text",
    "mutate",
    "parse_rule",
    "random_genotype",
    "random_symbol",
    "rewrite",
    "to_json",
]

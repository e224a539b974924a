"""The stable JSON form of a genotype, as stored in the database.

``{"format": 1, "rules": {"AJ1": [["addf"], ["AJ1", 2.5, 3.0, 7.25], ...], ...}}``: each
symbol is a list of its name and parameters. Keys are sorted and separators fixed, so one
genotype has one text; floats are written with ``repr``, which reads back bit for bit.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

from revolt.errors import UsageError
from revolt.genotype.alphabet import CORE, SENSOR, Symbol, rule_names
from revolt.genotype.lsystem import Genotype

FORMAT = 1


def to_json(genotype: Genotype) -> str:
    """The genotype as compact JSON text (identical for equal genotypes)."""
    rules = {
        name: [[symbol.name, *symbol.params] for symbol in rule]
        for name, rule in genotype.rules.items()
    }
    return json.dumps(
        {"format": FORMAT, "rules": rules}, sort_keys=True, separators=(",", ":"), allow_nan=False
    )


def from_json(text: str) -> Genotype:
    """Read a genotype written by :func:`to_json`; raises UsageError naming the problem."""
    try:
        data = json.loads(text)
    except (ValueError, TypeError) as exc:  # JSONDecodeError and bad bytes are ValueErrors
        raise UsageError(f"genotype: not valid JSON ({exc})") from None
    # `true == 1` in Python, so the format's type is checked too.
    version = data.get("format") if isinstance(data, dict) else None
    if type(version) is not int or version != FORMAT:
        raise UsageError(f"genotype: expected an object with format {FORMAT}")
    rules = data.get("rules")
    if not isinstance(rules, dict):
        raise UsageError("genotype: 'rules' must be an object")
    return Genotype({str(name): _read_rule(name, rule) for name, rule in rules.items()})


def _read_rule(name: str, rule: Any) -> tuple[Symbol, ...]:
    if not isinstance(rule, list):
        raise UsageError(f"genotype: rule {name} must be a list")
    return tuple(_read_symbol(name, item) for item in rule)


def _read_symbol(rule_name: str, item: Any) -> Symbol:
    if not isinstance(item, list) or not item or not isinstance(item[0], str):
        raise UsageError(f"genotype: rule {rule_name} holds a malformed symbol {item!r}")
    params = item[1:]
    # bool is an int subclass; a `true` parameter is corrupt data, not 1.0.
    if not all(isinstance(p, int | float) and not isinstance(p, bool) for p in params):
        raise UsageError(f"genotype: symbol {item[0]} has a non-numeric parameter")
    try:
        values = tuple(float(p) for p in params)
    except OverflowError:  # an integer literal too long for a float
        raise UsageError(f"genotype: symbol {item[0]} has a parameter out of range") from None
    if not all(math.isfinite(v) for v in values):
        raise UsageError(f"genotype: symbol {item[0]} has a non-finite parameter")
    return Symbol(item[0], values)


def parse_rule(text: str) -> tuple[Symbol, ...]:
    """A rule from text such as ``"addf AJ1(2, 3, 4) movef brainperperturb(0.5)"``."""
    symbols = []
    for token in re.findall(r"[A-Za-z0-9]+(?:\([^)]*\))?", text):
        name, _, rest = token.partition("(")
        inside = rest.removesuffix(")")
        try:
            # "AJ1()" has no parameters; an empty item as in "AJ1(1,,2)" is a typo.
            params = tuple(float(v) for v in inside.split(",")) if inside.strip() else ()
        except ValueError:
            raise UsageError(f"genotype: bad parameters in {token!r}") from None
        symbols.append(Symbol(name, params))
    leftover = re.sub(r"[A-Za-z0-9]+(?:\([^)]*\))?|\s", "", text)
    if leftover:
        raise UsageError(f"genotype: cannot read {leftover!r} in rule {text!r}")
    return tuple(symbols)


def from_text(rules: Mapping[str, str], sensors: bool = False) -> Genotype:
    """A genotype from rule texts (see :func:`parse_rule`).

    A missing C rule is just ``C``; other missing rules are empty. With ``sensors`` (or
    an ``ST`` rule given) the genotype has a sensor rule.
    """
    names = rule_names(sensors or SENSOR in rules)
    texts = {name: (CORE if name == CORE else "") for name in names} | dict(rules)
    return Genotype({name: parse_rule(text) for name, text in texts.items()})

"""Reading stored JSON cells: one decoder, and a one-line error that says where.

Several columns hold JSON (a robot's parents, descriptors and genotype, an evaluation's
final pose and extra record, a generation's statistics, an experiment's config and
platform). A cell edited by hand or damaged on disk must not end a command in a
traceback: every read goes through :func:`decode`, which checks that the text is JSON of
the expected shape and otherwise raises :class:`CorruptCell` (a
:class:`~revolt.errors.StoreError`, exit 2) naming the table, the row and the column.
"""

from __future__ import annotations

import json
from typing import Any

from revolt.errors import StoreError, UsageError
from revolt.genotype import Genotype, from_json

__all__ = ["NUMBER", "CorruptCell", "decode", "decode_genotype"]

#: ``items`` for a cell of numbers.
NUMBER = (int, float)

# What JSON values are called in messages.
_NAMES: dict[type, str] = {
    dict: "an object",
    list: "a list",
    str: "a string",
    int: "a number",
    float: "a number",
    bool: "true or false",
    type(None): "null",
}


class CorruptCell(StoreError):
    """A stored cell that does not read back: ``table``, ``row`` and ``column`` say where."""

    def __init__(self, table: str, row: object, column: str, problem: str) -> None:
        super().__init__(
            f"damaged cell in table {table}, row {row}, column {column}: {problem}; "
            "the database is left as it is"
        )
        self.table = table
        self.row = row
        self.column = column


def decode(
    text: object, table: str, row: object, column: str, shape: type = dict, items: Any = None
) -> Any:
    """The JSON value stored in a cell, of type ``shape`` (``dict`` or ``list``).

    ``items`` (a type or a tuple of types) is what every element of a list, or every value
    of an object, must be.
    """
    try:
        value: Any = json.loads(text)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:  # JSONDecodeError, bytes that are no text, NULL
        reason = exc.msg if isinstance(exc, json.JSONDecodeError) else "no text"
        raise CorruptCell(table, row, column, f"not valid JSON ({reason})") from None
    if not isinstance(value, shape):
        found = _NAMES.get(type(value), type(value).__name__)
        raise CorruptCell(table, row, column, f"expected {_NAMES[shape]}, found {found}")
    if items is not None:
        elements: Any = value.values() if isinstance(value, dict) else value
        for element in elements:
            if not _of(element, items):
                raise CorruptCell(table, row, column, f"not {_name(items)}: {element!r}")
    return value


def decode_genotype(text: str, robot_id: str) -> Genotype:
    """A robot's stored genotype (table robot, column genotype), or :class:`CorruptCell`."""
    try:
        return from_json(text)
    except UsageError as exc:
        problem = str(exc).removeprefix("genotype: ")
        raise CorruptCell("robot", robot_id, "genotype", problem) from None


def _of(element: object, items: Any) -> bool:
    if isinstance(element, bool) and bool not in _tuple(items):
        return False  # `true` is no number, though Python counts it as one
    return isinstance(element, items)


def _tuple(items: Any) -> tuple[type, ...]:
    return items if isinstance(items, tuple) else (items,)


def _name(items: Any) -> str:
    return " or ".join(dict.fromkeys(_NAMES.get(kind, kind.__name__) for kind in _tuple(items)))

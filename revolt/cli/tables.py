"""Tables laid out for the width they get.

A Rich table squeezed into a narrow terminal wraps every cell into fragments
(``exp... for... 132...``). Instead, each column says how much it matters: the table first
shortens headers, then leaves out the least important columns until the rest fits, and
says in its caption how many it left out. ``wide`` keeps every column at full width, even
past the terminal's edge.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from rich.console import Console
from rich.table import Table
from rich.text import Text

__all__ = ["Column", "fit_columns", "fitted_table", "print_table", "table_width"]

# Each column costs its cell padding (one space either side) and one border line; the
# table one more border line at its right edge.
_COLUMN_EXTRA = 3


@dataclass(frozen=True)
class Column:
    """A column: its header, a shorter header for narrow widths, and its rank.

    ``rank`` 0 columns are always shown; higher ranks are left out first.
    """

    header: str
    short: str = ""
    rank: int = 0
    justify: str = "left"


Cell = str | Text


def _width(cell: Cell) -> int:
    return cell.cell_len if isinstance(cell, Text) else len(cell)


def table_width(widths: Sequence[int]) -> int:
    """The characters a bordered table with columns of these content widths takes."""
    return sum(w + _COLUMN_EXTRA for w in widths) + 1


def fit_columns(
    columns: Sequence[Column], rows: Sequence[Sequence[Cell]], width: int | None
) -> tuple[list[int], list[str]]:
    """Which columns to show at ``width`` (None: all) and the header of each shown one."""
    content = [max((_width(row[i]) for row in rows), default=0) for i in range(len(columns))]
    shown = list(range(len(columns)))
    full = [c.header for c in columns]
    if width is None:
        return shown, full
    short = [c.short or c.header for c in columns]
    for headers in (full, short):
        if table_width([max(content[i], len(headers[i])) for i in shown]) <= width:
            return shown, [headers[i] for i in shown]
    # Leave out the highest ranks first, the rightmost of a rank first.
    for i in sorted(shown, key=lambda i: (columns[i].rank, i), reverse=True):
        if columns[i].rank == 0:
            break
        shown.remove(i)
        if table_width([max(content[j], len(short[j])) for j in shown]) <= width:
            break
    return shown, [short[i] for i in shown]


def fitted_table(
    title: str,
    columns: Sequence[Column],
    rows: Sequence[Sequence[Cell]],
    width: int | None,
) -> Table:
    """A Rich table of the columns that fit ``width`` (all of them when None)."""
    shown, headers = fit_columns(columns, rows, width)
    hidden = len(columns) - len(shown)
    caption = f"{hidden} more column(s) with --wide" if hidden else None
    table = Table(title=title, caption=caption, expand=False)
    for i, header in zip(shown, headers, strict=True):
        right = columns[i].justify == "right"
        # Fold what must be cut rather than end it in an ellipsis: every character stays.
        table.add_column(header, justify="right" if right else "left", overflow="fold")
    for row in rows:
        table.add_row(*(row[i] for i in shown))
    return table


def print_table(
    console: Console,
    title: str,
    columns: Sequence[Column],
    rows: Sequence[Sequence[Cell]],
    wide: bool = False,
) -> None:
    """Print the columns that fit the console; with ``wide`` every column at full width,
    past the console's edge if need be (the terminal then wraps the lines)."""
    if not wide:
        console.print(fitted_table(title, columns, rows, console.width))
        return
    content = [max(len(c.header), *(_width(row[i]) for row in rows)) for i, c in enumerate(columns)]
    narrow = console.width
    # Rich lays out at most at the console's width: widen it for this one table.
    console.width = max(narrow, table_width(content))
    try:
        console.print(fitted_table(title, columns, rows, None), crop=False)
    finally:
        console.width = narrow

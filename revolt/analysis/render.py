"""Tables as text: a Rich table for the terminal, or CSV, JSON and Markdown."""

from __future__ import annotations

import io
import json
import math
from typing import Any

import pandas as pd
from rich.console import Console
from rich.table import Table as RichTable

from revolt.analysis.stats import WelchResult
from revolt.analysis.tables import Table
from revolt.errors import UsageError

TABLE_FORMATS = ("rich", "csv", "json", "md")


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return "NaN" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def _welch_line(welch: WelchResult) -> str:
    if math.isnan(welch.p):
        return f"Welch's t-test: p = NaN ({welch.note})"
    return f"Welch's t-test: t = {welch.t:.4g}, p = {welch.p:.3g}"


def _rows(frame: pd.DataFrame) -> list[list[str]]:
    return [[_cell(v) for v in row] for row in frame.itertuples(index=False)]


def to_rich(table: Table, console: Console) -> None:
    """Print ``table`` as a Rich table, with the test and notes beneath it."""
    out = RichTable(title=table.title)
    for column in table.frame.columns:
        out.add_column(str(column), justify="left" if column == "experiment" else "right")
    for row in _rows(table.frame):
        out.add_row(*row)
    console.print(out)
    if table.welch is not None:
        console.print(_welch_line(table.welch))
    for note in table.notes:
        console.print(f"note: {note}")


def to_markdown(table: Table) -> str:
    """``table`` as a GitHub-flavoured Markdown table with its title, test and notes."""
    header = [str(c) for c in table.frame.columns]
    lines = [f"**{table.title}**", "", "| " + " | ".join(header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(row) + " |" for row in _rows(table.frame)]
    if table.welch is not None:
        lines += ["", _welch_line(table.welch)]
    lines += ["", *(f"Note: {note}" for note in table.notes)] if table.notes else []
    return "\n".join(lines) + "\n"


def _plain(value: Any) -> Any:
    # JSON has no NaN: missing numbers become null.
    if isinstance(value, float) and math.isnan(value):
        return None
    if hasattr(value, "item"):  # numpy scalars
        return _plain(value.item())
    return value


def to_json(table: Table) -> str:
    """``table`` as a JSON document: rows, the Welch test (or null) and notes."""
    rows = [
        {str(k): _plain(v) for k, v in record.items()}
        for record in table.frame.to_dict(orient="records")
    ]
    welch = None
    if table.welch is not None:
        welch = {
            "t": _plain(table.welch.t),
            "p": _plain(table.welch.p),
            "note": table.welch.note,
        }
    document = {
        "table": table.name,
        "title": table.title,
        "rows": rows,
        "welch": welch,
        "notes": list(table.notes),
    }
    return json.dumps(document, indent=2) + "\n"


def to_csv(table: Table) -> str:
    """``table`` as CSV, the Welch t and p repeated on every row."""
    return str(table.flat().to_csv(index=False))


def render_text(table: Table, fmt: str) -> str:
    """``table`` in ``fmt`` (csv, json or md; rich renders to plain text)."""
    if fmt == "csv":
        return to_csv(table)
    if fmt == "json":
        return to_json(table)
    if fmt == "md":
        return to_markdown(table)
    if fmt == "rich":
        console = Console(record=True, width=200, file=io.StringIO())
        to_rich(table, console)
        return console.export_text()
    raise UsageError(f"unknown table format {fmt} (choose from {', '.join(TABLE_FORMATS)})")

"""Tables as text: a Rich table for the terminal, or CSV, JSON and Markdown."""

from __future__ import annotations

import io
import json
import math
from html import escape
from typing import Any, Literal

import pandas as pd
from rich.console import Console
from rich.table import Table as RichTable

from revolt.analysis.stats import WelchResult
from revolt.analysis.tables import Table
from revolt.errors import UsageError

TABLE_FORMATS = ("rich", "csv", "json", "md")
_SHORT = {"remaining_charge": "charge"}  # keeps the tables within a terminal's width


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return "NaN" if math.isnan(value) else f"{value:.4g}"
    return str(value)


def _welch_line(welch: WelchResult) -> str:
    if math.isnan(welch.p):
        return f"Welch's t-test: p = NaN ({welch.note})"
    line = f"Welch's t-test: t = {welch.t:.4g}, p = {welch.p:.3g}"
    return f"{line} ({welch.note})" if welch.note else line


def _rows(frame: pd.DataFrame) -> list[list[str]]:
    return [[_cell(v) for v in row] for row in frame.itertuples(index=False)]


def _compact(frame: pd.DataFrame) -> tuple[pd.DataFrame, set[str]]:
    """For reading: each ``X_median``/``X_q1``/``X_q3`` triple as one ``X`` column.

    Returns the frame and the names of the merged columns (cells "median [q1, q3]").
    """
    out = pd.DataFrame(index=frame.index)
    merged = set()
    for column in frame.columns:
        name = str(column)
        if name.endswith(("_q1", "_q3")):
            continue
        if name.endswith("_median") and {f"{name[:-7]}_q1", f"{name[:-7]}_q3"} <= set(frame):
            base = name[:-7]
            label = _SHORT.get(base, base)
            merged.add(label)
            out[label] = [
                f"{_cell(m)} [{_cell(a)}, {_cell(b)}]"
                for m, a, b in zip(
                    frame[name], frame[f"{base}_q1"], frame[f"{base}_q3"], strict=True
                )
            ]
        else:
            out[name] = frame[column]
    return out, merged


def _legend(merged: set[str]) -> list[str]:
    return [f"Cells of {', '.join(sorted(merged))}: median [q1, q3]"] if merged else []


def to_rich(table: Table, console: Console) -> None:
    """Print ``table`` as a Rich table, with the test and notes beneath it."""
    frame, merged = _compact(table.frame)
    out = RichTable(title=table.title, caption=" ".join(_legend(merged)) or None)
    for column in frame.columns:
        name = str(column)
        numeric = pd.api.types.is_numeric_dtype(frame[column])
        left = name == "experiment" or not (numeric or name in merged)
        justify: Literal["left", "right"] = "left" if left else "right"
        # Names and numbers stay whole; "median [q1, q3]" cells and other texts (the
        # lineage's) may wrap, or a wide table would squeeze other columns to nothing.
        whole = name == "experiment" or numeric
        out.add_column(_SHORT.get(name, name), justify=justify, overflow="fold", no_wrap=whole)
    for row in _rows(frame):
        out.add_row(*row)
    console.print(out)
    if table.welch is not None:
        console.print(_welch_line(table.welch))
    for note in table.notes:
        console.print(f"note: {note}")


def to_markdown(table: Table) -> str:
    """``table`` as a GitHub-flavoured Markdown table with its title, test and notes."""
    frame, merged = _compact(table.frame)
    header = [str(c) for c in frame.columns]
    lines = [f"**{table.title}**", "", "| " + " | ".join(header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(row) + " |" for row in _rows(frame)]
    lines += ["", *_legend(merged)] if merged else []
    if table.welch is not None:
        lines += ["", _welch_line(table.welch)]
    lines += ["", *(f"Note: {note}" for note in table.notes)] if table.notes else []
    return "\n".join(lines) + "\n"


def to_html(table: Table) -> str:
    """``table`` as an HTML fragment: a captioned ``<table>``, then its test and notes."""
    frame, merged = _compact(table.frame)
    head = "".join(f"<th>{escape(str(c))}</th>" for c in frame.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{escape(cell)}</td>" for cell in row) + "</tr>"
        for row in _rows(frame)
    )
    lines = [
        f"<table><caption>{escape(table.title)}</caption>",
        f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>",
    ]
    after = [*_legend(merged)]
    if table.welch is not None:
        after.append(_welch_line(table.welch))
    after += [f"Note: {note}" for note in table.notes]
    lines += [f'<p class="note">{escape(line)}</p>' for line in after]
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

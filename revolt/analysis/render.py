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

from revolt.analysis.repetitions import RepetitionComparison
from revolt.analysis.stats import CONFIDENCE, RESAMPLES, RankTest, WelchResult, verdict
from revolt.analysis.tables import Table, comparison_fields
from revolt.errors import UsageError

TABLE_FORMATS = ("rich", "csv", "json", "md")
_SHORT = {"remaining_charge": "charge"}  # keeps the tables within a terminal's width


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        # Nothing to summarise (no robot in the group, an SD of one robot): the table's
        # notes say why, so the cell shows a dash rather than NaN.
        return "-" if math.isnan(value) else f"{value:.4g}"
    return str(value)


WELCH_LABEL = "The paper's robot-level Welch's t-test (every robot counted as a sample)"


def _welch_line(welch: WelchResult) -> str:
    if math.isnan(welch.p):
        return f"{WELCH_LABEL}: not computed ({welch.note})"
    line = f"{WELCH_LABEL}: t = {welch.t:.4g}, p = {welch.p:.3g}"
    return f"{line} ({welch.note})" if welch.note else line


def comparison_line(comparison: RepetitionComparison) -> str:
    """The repetition-level test in one line: test, p, A12 and the bootstrap CI."""
    head = f"Repetition-level test on the {comparison.of}, {comparison.pairing}"
    test = comparison.test
    if test is None:
        return f"{head}: not computed ({comparison.missing})"
    a, b = comparison.pair
    symbol = "W" if test.paired else "U"
    pairs = "a single pair" if test.n[0] == 1 else f"{test.n[0]} pairs"
    count = pairs if test.paired else f"{test.n[0]} and {test.n[1]} repetitions"
    line = (
        f"{head}: {test.test} {symbol} = {test.statistic:.4g}, p = {test.p:.3g} "
        f"({test.method}; the least p {count} can give is {test.smallest_p:.3g}); "
        f"{effect_text(test, a, b)}; {a} - {b} = {test.difference:.4g}"
    )
    # The table's one repetition-level test is a family of one: Holm leaves its p as it is.
    said = f"verdict: {verdict(test, test.p)}"
    if test.ci is None:
        return f"{line} ({'; '.join(test.notes)}); {said}"
    low, high = test.ci
    return (
        f"{line}, {CONFIDENCE:.0%} bootstrap CI [{low:.4g}, {high:.4g}] over repetitions "
        f"({RESAMPLES} resamples, seed {test.seed}); {said}"
    )


def effect_text(test: RankTest, a: str, b: str) -> str:
    """The effect size in words, read ``a`` against ``b`` as every table reads it."""
    if test.moved is None:
        return f"A12 = {test.effect:.3g} (the chance a repetition of {a} is the higher)"
    up, down, same = test.moved
    return (
        f"rank-biserial r = {test.effect:.3g} ({a} higher in {up} pairs, lower in {down}, "
        f"equal in {same})"
    )


def _test_lines(table: Table) -> list[str]:
    """Beneath a table: its column legend, the repetition-level test, the paper's test."""
    lines = list(table.legend)
    if table.comparison is not None:
        lines.append(comparison_line(table.comparison))
    if table.welch is not None:
        lines.append(_welch_line(table.welch))
    return lines


def _note(note: str, label: str) -> str:
    # A warning (clones dominate) carries its own label.
    return note if note.startswith("warning:") else f"{label}: {note}"


def _rows(frame: pd.DataFrame) -> list[list[str]]:
    return [[_cell(v) for v in row] for row in frame.itertuples(index=False)]


def _compact(frame: pd.DataFrame) -> tuple[pd.DataFrame, set[str]]:
    """For reading: each ``X_median``/``X_q1``/``X_q3`` triple as one ``X`` column, and a
    ``difference`` with its ``ci_low``/``ci_high`` as one ``difference [95% CI]`` column.

    Returns the frame and the names of the merged quartile columns (cells "median [q1, q3]").
    """
    out = pd.DataFrame(index=frame.index)
    merged = set()
    interval = {"difference", "ci_low", "ci_high"} <= set(frame.columns)
    for column in frame.columns:
        name = str(column)
        if name.endswith(("_q1", "_q3")) or (interval and name in ("ci_low", "ci_high")):
            continue
        if interval and name == "difference":
            out[f"difference [{CONFIDENCE:.0%} CI]"] = [
                f"{_cell(d)} [{_cell(a)}, {_cell(b)}]" if not math.isnan(a) else _cell(d)
                for d, a, b in zip(frame[name], frame["ci_low"], frame["ci_high"], strict=True)
            ]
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
    """Print ``table`` as a Rich table (and its per-repetition rows), the tests and notes."""
    _print_rich(console, table.frame, table.title)
    if table.repetitions is not None:
        _print_rich(console, table.repetitions, REPETITIONS_TITLE)
    for line in _test_lines(table):
        console.print(line)
    for note in table.notes:
        console.print(_note(note, "note"))


REPETITIONS_TITLE = "Per repetition (the unit of replication)"


def _print_rich(console: Console, table_frame: pd.DataFrame, title: str) -> None:
    """A Rich table, or where it cannot fit the console one line per row, "column: value"."""
    frame, merged = _compact(table_frame)
    rows = _rows(frame)
    headers = [_SHORT.get(str(c), str(c)) for c in frame.columns]
    # Each column gets its header and its widest number or word (Rich would otherwise fold
    # headers and crop numbers: 2.287 shown as 2.2), a space either side and a rule.
    widths = [
        max([len(header)] + [len(word) for row in rows for word in row[i].split()])
        for i, header in enumerate(headers)
    ]
    if 1 + sum(3 + w for w in widths) <= console.width:
        console.print(_rich_table(frame, merged, rows, title, widths))
        return
    console.print(title)
    for row in rows:
        cells = zip(headers, row, strict=True)
        console.print("- " + "; ".join(f"{header}: {value}" for header, value in cells))
    for line in _legend(merged):
        console.print(line)


def _rich_table(
    frame: pd.DataFrame, merged: set[str], rows: list[list[str]], title: str, widths: list[int]
) -> RichTable:
    out = RichTable(title=title, caption=" ".join(_legend(merged)) or None)
    for column, width in zip(frame.columns, widths, strict=True):
        name = str(column)
        numeric = pd.api.types.is_numeric_dtype(frame[column])
        left = name == "experiment" or not (numeric or name in merged)
        justify: Literal["left", "right"] = "left" if left else "right"
        # "median [q1, q3]" cells and other texts (the lineage's) may wrap between words.
        out.add_column(_SHORT.get(name, name), justify=justify, overflow="fold", min_width=width)
    for row in rows:
        out.add_row(*row)
    return out


def to_markdown(table: Table) -> str:
    """``table`` as a GitHub-flavoured Markdown table with its title, tests and notes."""
    lines = _md_rows(table.frame, f"**{table.title}**")
    if table.repetitions is not None:
        lines += ["", *_md_rows(table.repetitions, f"{REPETITIONS_TITLE}:")]
    lines += [line for text in _test_lines(table) for line in ("", text)]
    lines += ["", *(_note(note, "Note") for note in table.notes)] if table.notes else []
    return "\n".join(lines) + "\n"


def _md_rows(table_frame: pd.DataFrame, title: str) -> list[str]:
    frame, merged = _compact(table_frame)
    header = [str(c) for c in frame.columns]
    lines = [title, "", "| " + " | ".join(header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(row) + " |" for row in _rows(frame)]
    return lines + (["", *_legend(merged)] if merged else [])


def to_html(table: Table) -> str:
    """``table`` as an HTML fragment: captioned ``<table>`` elements, then its tests and notes."""
    lines, after = _html_rows(table.frame, table.title)
    if table.repetitions is not None:
        more, legend = _html_rows(table.repetitions, REPETITIONS_TITLE)
        lines, after = lines + more, after + legend
    after += _test_lines(table)
    after += [_note(note, "Note") for note in table.notes]
    lines += [f'<p class="note">{escape(line)}</p>' for line in after]
    return "\n".join(lines) + "\n"


def _html_rows(table_frame: pd.DataFrame, title: str) -> tuple[list[str], list[str]]:
    frame, merged = _compact(table_frame)
    head = "".join(f"<th>{escape(str(c))}</th>" for c in frame.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{escape(cell)}</td>" for cell in row) + "</tr>"
        for row in _rows(frame)
    )
    lines = [
        f"<table><caption>{escape(title)}</caption>",
        f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>",
    ]
    return lines, _legend(merged)


def _plain(value: Any) -> Any:
    # JSON has no NaN: missing numbers become null.
    if isinstance(value, float) and math.isnan(value):
        return None
    if hasattr(value, "item"):  # numpy scalars
        return _plain(value.item())
    return value


def to_json(table: Table) -> str:
    """``table`` as a JSON document: rows, per-repetition rows, both tests (or null), notes."""
    welch = None
    if table.welch is not None:
        welch = {
            "t": _plain(table.welch.t),
            "p": _plain(table.welch.p),
            "note": table.welch.note,
            "label": WELCH_LABEL,
        }
    comparison = None
    if table.comparison is not None:
        comparison = {k: _plain(v) for k, v in comparison_fields(table.comparison).items()}
    document = {
        "table": table.name,
        "title": table.title,
        "rows": _records(table.frame),
        "repetitions": None if table.repetitions is None else _records(table.repetitions),
        "repetition_test": comparison,
        "welch": welch,
        "legend": list(table.legend),
        "notes": list(table.notes),
    }
    return json.dumps(document, indent=2) + "\n"


def _records(frame: pd.DataFrame) -> list[dict[str, Any]]:
    return [{str(k): _plain(v) for k, v in r.items()} for r in frame.to_dict(orient="records")]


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

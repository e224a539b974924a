"""The one-page report: every figure and table written to a directory, with the config."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from revolt.analysis.data import AnalysisData
from revolt.analysis.figures import FIGURES, FigureOptions, figure_files, make_figure, save_figure
from revolt.analysis.render import to_csv, to_markdown
from revolt.analysis.tables import TABLES, Table, TableOptions, make_table
from revolt.errors import UsageError
from revolt.outputs import Outputs

REPORT_NAME = "report.md"
EMBEDDABLE = ("png", "svg")  # formats a Markdown viewer shows inline


@dataclass
class ReportResult:
    """What the report wrote and what it left out (name -> reason)."""

    path: Path
    written: list[Path] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)


def write_report(
    data: AnalysisData,
    out: Path,
    *,
    fmt: str = "png",
    figure_options: FigureOptions | None = None,
    table_options: TableOptions | None = None,
    source: str = "",
    outputs: Outputs | None = None,
) -> ReportResult:
    """Write every figure and table into ``out`` and a Markdown report that shows them.

    A figure or table that cannot be made from this data (e.g. a comparison when the
    database holds one experiment) is skipped and the report says why. Every file goes
    through ``outputs`` (:class:`revolt.outputs.Outputs`), and all of them are checked
    before the first is written, so a refused target leaves the folder as it was.
    """
    outputs = outputs or Outputs()
    for path, kind in report_files(out, fmt):
        outputs.check(path, kind)
    outputs.make_folder(out)
    result = ReportResult(out / REPORT_NAME)
    sections = [_header(data, source)]
    figures = _figures(data, out, fmt, figure_options or FigureOptions(), result, outputs)
    sections.append(figures)
    sections.append(_tables(data, out, table_options or TableOptions(), result, outputs))
    if result.skipped:
        lines = ["## Skipped", ""] + [f"- **{k}**: {v}" for k, v in result.skipped.items()]
        sections.append("\n".join(lines) + "\n")
    sections.append(_configs(data))
    outputs.write_text(result.path, "\n".join(sections), "md")
    return result


def report_files(out: Path, fmt: str) -> list[tuple[Path, str]]:
    """Every file :func:`write_report` may write into ``out``, with its kind."""
    files = [(out / REPORT_NAME, "md")]
    for name in FIGURES:
        image, table = figure_files(out / name, fmt)
        files += [(image, fmt), (table, "csv")]
    for name in TABLES:
        files += [(out / f"{name}.csv", "csv"), (out / f"{name}.md", "md")]
    return files


def _header(data: AnalysisData, source: str) -> str:
    pop = data.population
    lines = ["# revolt analysis", ""]
    if source:
        lines += [f"Database: `{source}`", ""]
    lines += ["| experiment | formulation | seed | repetitions | generations | final robots |"]
    lines += ["|---|---|---|---|---|---|"]
    for name in data.experiments:
        rows = pop[pop["experiment"] == name]
        config = data.configs.get(name)
        seed = "?" if config is None else config.seed
        final = int((rows["generation"] == rows["generation"].max()).sum())
        lines.append(
            f"| {name} | {rows['formulation'].iloc[0]} | {seed} | {rows['repetition'].nunique()} "
            f"| {rows['generation'].nunique()} | {final} |"
        )
    return "\n".join(lines) + "\n"


def _figures(
    data: AnalysisData,
    out: Path,
    fmt: str,
    options: FigureOptions,
    result: ReportResult,
    outputs: Outputs,
) -> str:
    lines = ["## Figures", ""]
    for name in FIGURES:
        try:
            figure = make_figure(name, data, options)
        except UsageError as exc:
            result.skipped[f"figure {name}"] = str(exc)
            continue
        image, table = save_figure(figure, out / name, fmt, outputs)
        result.written += [image, table]
        lines += [f"### {name}", "", _caption(name), ""]
        if fmt in EMBEDDABLE:
            lines += [f"![{name}]({image.name})", ""]
        lines += [f"Image: [{image.name}]({image.name}); data: [{table.name}]({table.name})", ""]
        lines += [f"Note: {note}" for note in figure.notes]
    return "\n".join(lines) + "\n"


def _caption(name: str) -> str:
    # The first line of each figure function's docstring says what it shows.
    doc = FIGURES[name].__doc__ or ""
    return doc.strip().splitlines()[0] if doc.strip() else name


def _tables(
    data: AnalysisData, out: Path, options: TableOptions, result: ReportResult, outputs: Outputs
) -> str:
    lines = ["## Tables", ""]
    for name in TABLES:
        try:
            table = make_table(name, data, options)
        except UsageError as exc:
            result.skipped[f"table {name}"] = str(exc)
            continue
        csv_path, md_path = out / f"{name}.csv", out / f"{name}.md"
        outputs.write_text(csv_path, to_csv(table), "csv")
        outputs.write_text(md_path, to_markdown(table), "md")
        result.written += [csv_path, md_path]
        lines += [
            f"### {name}",
            "",
            to_markdown(_short(table)),
            f"Data: [{csv_path.name}]({csv_path.name})",
            "",
        ]
    return "\n".join(lines) + "\n"


def _short(table: Table) -> Table:
    # The summary has a row per generation; the page shows the last one of each experiment.
    if table.name != "summary":
        return table
    frame = table.frame
    last = frame.groupby("experiment")["generation"].transform("max")
    title = f"{table.title}, final generation (all generations in the CSV)"
    return Table(table.name, title, frame[frame["generation"] == last], table.welch, table.notes)


def _configs(data: AnalysisData) -> str:
    lines = ["## Configuration", ""]
    for name in data.experiments:
        config = data.configs.get(name)
        if config is None:
            lines += [f"- {name}: no stored config", ""]
            continue
        text = json.dumps(config.science_dict(), indent=2, sort_keys=True)
        lines += [f"### {name}", "", "```json", text, "```", ""]
    return "\n".join(lines) + "\n"

"""`revolt analyze`: the paper's figures and tables, and a report, from the database."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import click
from rich.console import Console

from revolt.analysis import (
    DEFAULT_MORPHOSPACE,
    FIGURE_FORMATS,
    FIGURES,
    GENERATION_FIGURES,
    GENERATION_TABLES,
    REPORT_FORMATS,
    TABLE_FORMATS,
    TABLES,
    AnalysisData,
    FigureOptions,
    TableOptions,
    VideoSettings,
    load_analysis,
    make_figure,
    make_table,
    record_lookup,
    render_text,
    save_figure,
    to_rich,
    write_report,
)
from revolt.analysis.tables import DEFAULT_JOINTS
from revolt.analysis.threshold import parse_threshold, resolve_threshold
from revolt.analysis.videos import RecordLookup
from revolt.cli.options import (
    db_option,
    dpi_option,
    force_option,
    json_option,
    open_db,
    outputs_for,
    print_json,
)
from revolt.cli.parsing import flags_for
from revolt.errors import UsageError
from revolt.outputs import Outputs

DEFAULT_REPORT_DIR = "figures"
#: What a command wrote: ``files`` (and more, for --json) and the ``lines`` it prints.
Written = dict[str, Any]
_SUFFIX_FORMATS = {".csv": "csv", ".json": "json", ".md": "md", ".txt": "rich"}
# The kind of file each table format is (what it may replace without --force).
_TABLE_KINDS = {"csv": "csv", "json": "json", "md": "md", "rich": "txt"}


@click.command()
@db_option
@click.option("--figure", "figure", metavar="NAME", help=f"One of: {', '.join(FIGURES)}.")
@click.option("--table", "table", metavar="NAME", help=f"One of: {', '.join(TABLES)}.")
@click.option("--all", "everything", is_flag=True, help="Every figure and table, and a report.")
@click.option("--out", "out", type=click.Path(path_type=Path), help="File or directory to write.")
@click.option(
    "--format",
    "fmt",
    metavar="FORMAT",
    help=(
        f"Figures: {', '.join(FIGURE_FORMATS)} (png); tables: {', '.join(TABLE_FORMATS)} "
        "(rich); --all: a figure format, or html for one self-contained page."
    ),
)
@click.option(
    "--experiment", "experiments", multiple=True, metavar="NAME", help="Only these (repeatable)."
)
@click.option(
    "--threshold",
    default="7",
    show_default=True,
    help="Speed line: cm/s (7), a quantile of the pooled final speeds (q0.9), or the "
    "paper's 7 cm/s scaled by the battery median against the paper's 3.95 (paper, paper:1.5). "
    "In the task's unit: for target experiments the distance left, cm (20).",
)
@click.option(
    "--seed",
    "stats_seed",
    type=int,
    default=0,
    show_default=True,
    help="Random stream of the bootstrap CIs and permutation tests (printed with them).",
)
@click.option(
    "--joints", type=int, default=None, help="table joints: robots with exactly N joints [9]."
)
@click.option(
    "--min-joints", type=int, default=None, help="table joints: robots with N or more joints."
)
@click.option("--generation", type=int, default=None, help="Instead of the final generation.")
@click.option(
    "--finished",
    is_flag=True,
    help="Only repetitions whose run finished (not one still running or stopped part-way).",
)
@click.option(
    "--battery-experiment",
    "battery",
    metavar="NAME",
    help="Default: the NSGA-II one, else SMS-EMOA or NSGA-III.",
)
@click.option("--max-bodies", type=int, default=40, show_default=True, help="Per experiment.")
@click.option("--copies", is_flag=True, help="bodies: draw every copy of a robot on the front.")
@click.option(
    "--robot", metavar="ID", help="lineage: this robot (default: each experiment's best)."
)
@click.option(
    "--morphospace",
    "morphospace",
    metavar="X,Y",
    default=",".join(DEFAULT_MORPHOSPACE),
    show_default=True,
    help="morphospace: two body descriptors.",
)
@click.option("--no-videos", "no_videos", is_flag=True, help="--all: replay no robots into videos.")
@click.option(
    "--video-seconds",
    type=float,
    default=4.0,
    show_default=True,
    help="--all: simulated seconds per video.",
)
@dpi_option
@force_option
@json_option
def analyze(
    db: str,
    db_timeout: int,
    figure: str | None,
    table: str | None,
    everything: bool,
    out: Path | None,
    fmt: str | None,
    experiments: Sequence[str],
    threshold: str,
    stats_seed: int,
    joints: int | None,
    min_joints: int | None,
    generation: int | None,
    finished: bool,
    battery: str | None,
    max_bodies: int,
    copies: bool,
    robot: str | None,
    morphospace: str,
    no_videos: bool,
    video_seconds: float,
    dpi: int,
    force: bool,
    as_json: bool,
) -> None:
    """Make the paper's figures and tables from a results database.

    Each figure is written as an image with the data it plots beside it (CSV, same name);
    tables print as a Rich table or as CSV, JSON or Markdown. --all writes everything, short
    videos of each experiment's fastest and most economical moving robot, and a one-page
    report.md into the --out directory (report.html with --format html: one page with every
    image and video embedded, which opens offline). Nothing is written over the database,
    and an existing file of another kind is replaced only with --force.

    --json prints a table as JSON (the same as --format json), and for figures and --all
    the files written, as one JSON document.

    Example: revolt analyze --db results.db --figure speed --out figures/

    Example: revolt analyze --db results.db --all --format html --out report/
    """
    if [figure is not None, table is not None, everything].count(True) != 1:
        raise UsageError("choose exactly one of --figure NAME, --table NAME or --all")
    if joints is not None and min_joints is not None:
        raise UsageError("give --joints N (exactly N) or --min-joints N (N or more), not both")
    joints = DEFAULT_JOINTS if joints is None else joints
    fmt = _json_format(as_json, fmt, table)
    parse_threshold(threshold)  # a malformed value fails before the database is opened
    _check_ranges(min(joints, min_joints or joints), generation, max_bodies)
    _check_generation(figure, table, generation)
    axes = _axes(morphospace)
    with flags_for({"seconds": "--video-seconds"}):
        video_settings = VideoSettings(seconds=video_seconds)
    outputs = outputs_for(db, force)
    with flags_for({"experiment": "--experiment"}), open_db(db, db_timeout) as store:
        data = load_analysis(store, tuple(experiments), finished)
        speed_line = resolve_threshold(threshold, data, generation, battery)
        start, unit = speed_line.start, speed_line.unit
        figure_options = FigureOptions(
            speed_line.value, generation, battery, max_bodies, copies, robot, axes, dpi
        )
        figure_options = replace(figure_options, threshold_start=start, threshold_unit=unit)
        table_options = TableOptions(
            speed_line.value, joints, generation, robot, min_joints, speed_line.basis, stats_seed
        )
        table_options = replace(table_options, threshold_start=start, threshold_unit=unit)
        written: Written | None
        if figure is not None:
            written = _figure(data, figure, out, fmt, figure_options, outputs)
        elif table is not None:
            written = _table(data, table, out, fmt, table_options, outputs)
        else:
            records = None if no_videos else record_lookup(store)
            videos = (records, video_settings)
            options = (figure_options, table_options)
            written = _report(data, out, fmt, options, store.label, outputs, videos)
    if as_json and written is not None:
        print_json({key: value for key, value in written.items() if key != "lines"})
    elif written is not None:
        for line in written["lines"]:
            click.echo(line)


def _json_format(as_json: bool, fmt: str | None, table: str | None) -> str | None:
    """``--json`` is ``--format json`` for a table; elsewhere it changes what is printed."""
    if not as_json or table is None:
        return fmt
    if fmt not in (None, "json"):
        raise UsageError(f"--json prints the table as JSON; drop --format {fmt}")
    return "json"


def _axes(text: str) -> tuple[str, str]:
    names = [part.strip() for part in text.split(",")]
    if len(names) != 2 or not all(names):
        raise UsageError(
            f"--morphospace takes two descriptors, e.g. extensiveness,coverage (got {text!r})"
        )
    return names[0], names[1]


def _check_ranges(joints: int, generation: int | None, max_bodies: int) -> None:
    # (--video-seconds is checked by VideoSettings, also before anything is read.)
    if joints < 0:
        raise UsageError(f"--joints must be 0 or more (got {joints})")
    if generation is not None and generation < 0:
        raise UsageError(f"--generation must be 0 or more (got {generation})")
    if max_bodies < 1:
        raise UsageError(f"--max-bodies must be 1 or more (got {max_bodies})")


def _check_generation(figure: str | None, table: str | None, generation: int | None) -> None:
    """Refuse --generation where it would change nothing, rather than ignore it."""
    if generation is None:
        return
    if figure is not None and figure in FIGURES and figure not in GENERATION_FIGURES:
        uses = ", ".join(GENERATION_FIGURES)
        raise UsageError(
            f"--generation: figure {figure} plots every generation; it applies to {uses}"
        )
    if table is not None and table in TABLES and table not in GENERATION_TABLES:
        uses = ", ".join(GENERATION_TABLES)
        raise UsageError(f"--generation: table {table} has every generation; it applies to {uses}")


def _figure_format(fmt: str | None, out: Path | None) -> str:
    suffix = out.suffix.lower().lstrip(".") if out is not None else ""
    chosen = fmt or (suffix if suffix in FIGURE_FORMATS else "png")
    if chosen not in FIGURE_FORMATS:
        raise UsageError(f"figures take --format {', '.join(FIGURE_FORMATS)} (got {chosen})")
    if suffix in FIGURE_FORMATS and suffix != chosen:
        raise UsageError(f"--out {out} does not match --format {chosen}")
    return chosen


def _figure(
    data: AnalysisData,
    name: str,
    out: Path | None,
    fmt: str | None,
    options: FigureOptions,
    outputs: Outputs,
) -> Written:
    chosen = _figure_format(fmt, out)
    folder = None
    if out is None:
        target = Path(name)
    elif out.suffix.lower().lstrip(".") in FIGURE_FORMATS:
        target = out
    else:  # named as a folder: made if needed, once the figure is drawn
        folder = out
        outputs.check_folder(folder)
        target = folder / name
    result = make_figure(name, data, options)
    if folder is not None:
        outputs.make_folder(folder)
    image, table = save_figure(result, target, chosen, outputs, options.dpi)
    lines = [f"note: {note}" for note in result.notes] + [f"wrote {image} and {table}"]
    return {"files": [str(image), str(table)], "notes": list(result.notes), "lines": lines}


def _table(
    data: AnalysisData,
    name: str,
    out: Path | None,
    fmt: str | None,
    options: TableOptions,
    outputs: Outputs,
) -> Written | None:
    inferred = _SUFFIX_FORMATS.get(out.suffix.lower()) if out is not None else None
    chosen = fmt or inferred or "rich"
    if chosen not in TABLE_FORMATS:
        raise UsageError(f"tables take --format {', '.join(TABLE_FORMATS)} (got {chosen})")
    if out is not None:
        outputs.check(out, _TABLE_KINDS[chosen])
    result = make_table(name, data, options)
    if out is not None:
        outputs.write_text(out, render_text(result, chosen), _TABLE_KINDS[chosen])
        return {"files": [str(out)], "lines": [f"wrote {out}"]}
    if chosen == "rich":
        to_rich(result, Console())
    else:
        click.echo(render_text(result, chosen), nl=False)
    return None


def _report(
    data: AnalysisData,
    out: Path | None,
    fmt: str | None,
    options: tuple[FigureOptions, TableOptions],
    source: str,
    outputs: Outputs,
    videos: tuple[RecordLookup | None, VideoSettings],
) -> Written:
    figure_options, table_options = options
    chosen = fmt or "png"
    if chosen not in REPORT_FORMATS:
        raise UsageError(
            f"--all writes figures as {', '.join(FIGURE_FORMATS)} or a page as html (got {chosen})"
        )
    directory = out or Path(DEFAULT_REPORT_DIR)
    records, video_settings = videos
    result = write_report(
        data,
        directory,
        fmt=chosen,
        figure_options=figure_options,
        table_options=table_options,
        source=source,
        outputs=outputs,
        records=records,
        video_settings=video_settings,
    )
    lines = [f"skipped {what}: {reason}" for what, reason in result.skipped.items()]
    if result.video_time is not None:
        lines.append(
            f"videos: {len(result.videos)} robots rendered in {result.video_time:.1f} s "
            "(--no-videos skips them)"
        )
    lines.append(f"wrote {len(result.written)} files and {result.path}")
    files = [str(path) for path in result.written]
    return {"files": files, "report": str(result.path), "skipped": result.skipped, "lines": lines}

"""The report as one HTML page that needs nothing but itself.

Every figure (PNG) and every video (MP4) is embedded in the page as a ``data:`` URI and
the style sheet is inline; there is no script and nothing is fetched, so ``report.html``
opens offline in any browser, also when it is copied or mailed on its own. The links to
each figure's CSV, the tables' CSVs and the GIF versions of the videos point to the files
beside the page, in the same folder; the page shows everything without them.
"""

from __future__ import annotations

import base64
from html import escape
from pathlib import Path

from revolt.analysis.data import AnalysisData
from revolt.analysis.entries import (
    FigureEntry,
    ReportResult,
    TableEntry,
    config_text,
    overview,
    video_line,
)
from revolt.analysis.render import to_html
from revolt.analysis.videos import Video

MIME = {".png": "image/png", ".svg": "image/svg+xml", ".gif": "image/gif", ".mp4": "video/mp4"}

STYLE = """
body { font-family: system-ui, sans-serif; margin: 0; color: #222; background: #fff; }
main { max-width: 1200px; margin: 0 auto; padding: 1rem 1.5rem 3rem; }
nav { font-size: 0.9rem; line-height: 1.6; }
nav a { margin-right: 0.8rem; }
img.figure { max-width: 100%; height: auto; border: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.5rem 0; font-size: 0.85rem; }
caption { text-align: left; font-weight: bold; padding: 0.3rem 0; }
th, td { border: 1px solid #ccc; padding: 0.2rem 0.5rem; text-align: right; }
th:first-child, td:first-child { text-align: left; }
.videos { display: flex; flex-wrap: wrap; gap: 1rem; }
figure.video { margin: 0; max-width: 320px; }
figcaption, .note { font-size: 0.85rem; color: #444; }
pre { background: #f6f6f6; padding: 0.5rem; overflow-x: auto; font-size: 0.8rem; }
"""


def data_uri(path: Path) -> str:
    """The file as a ``data:`` URI (base64), its type taken from the suffix."""
    kind = MIME[path.suffix.lower()]
    return f"data:{kind};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


def render_html(data: AnalysisData, result: ReportResult, source: str = "") -> str:
    """The whole page for a written report (see the module docstring)."""
    parts = [_head(), "<body><main>", "<h1>revolt analysis</h1>"]
    if source:
        parts.append(f"<p>Database: <code>{escape(source)}</code></p>")
    parts += [_nav(result), _overview(data), _videos(result), _figures(result)]
    parts += [_tables(result), _skipped(result), _configs(data), "</main></body></html>"]
    return "\n".join(part for part in parts if part) + "\n"


def _head() -> str:
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>revolt analysis</title><style>{STYLE}</style></head>"
    )


def _nav(result: ReportResult) -> str:
    links = [("overview", "Overview")]
    links += [("videos", "Robots in motion")] if result.videos else []
    links += [(f"figure-{e.name}", e.name) for e in result.figures]
    links += [(f"table-{e.name}", f"table {e.name}") for e in result.tables]
    links += [("skipped", "Skipped")] if result.skipped else []
    links.append(("configuration", "Configuration"))
    anchors = "".join(f'<a href="#{escape(a)}">{escape(t)}</a>' for a, t in links)
    return f"<nav>{anchors}</nav>"


def _overview(data: AnalysisData) -> str:
    rows = overview(data)
    names = list(rows[0]) if rows else []
    head = "".join(f"<th>{escape(n)}</th>" for n in names)
    body = "".join(
        "<tr>" + "".join(f"<td>{escape(str(v))}</td>" for v in row.values()) + "</tr>"
        for row in rows
    )
    table = f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    return f'<section id="overview"><h2>Overview</h2>{table}</section>'


def _videos(result: ReportResult) -> str:
    if not result.videos:
        return ""
    cards = "".join(_video(video, result.path.parent) for video in result.videos)
    return (
        f'<section id="videos"><h2>Robots in motion</h2><div class="videos">{cards}</div></section>'
    )


def _video(video: Video, folder: Path) -> str:
    width, height = video.size
    gif = escape(video.gif.relative_to(folder).as_posix())
    mp4 = escape(video.mp4.relative_to(folder).as_posix())
    return (
        f'<figure class="video"><video src="{data_uri(video.mp4)}" width="{width}" '
        f'height="{height}" autoplay muted loop playsinline controls></video>'
        f"<figcaption><strong>{escape(video.title)}</strong><br>{escape(video_line(video))}"
        f'<br><a href="{gif}">GIF</a> · <a href="{mp4}">MP4</a></figcaption></figure>'
    )


def _figures(result: ReportResult) -> str:
    return "<h2>Figures</h2>" + "".join(_figure(entry) for entry in result.figures)


def _figure(entry: FigureEntry) -> str:
    notes = "".join(f'<p class="note">Note: {escape(n)}</p>' for n in entry.notes)
    csv = escape(entry.table.name)
    return (
        f'<section id="figure-{escape(entry.name)}"><h3>{escape(entry.name)}</h3>'
        f"<p>{escape(entry.caption)}</p>"
        f'<img class="figure" src="{data_uri(entry.image)}" alt="{escape(entry.caption)}">'
        f'{notes}<p class="note">Data: <a href="{csv}">{csv}</a></p></section>'
    )


def _tables(result: ReportResult) -> str:
    return "<h2>Tables</h2>" + "".join(_table(entry) for entry in result.tables)


def _table(entry: TableEntry) -> str:
    csv = escape(entry.csv.name)
    return (
        f'<section id="table-{escape(entry.name)}"><h3>{escape(entry.name)}</h3>'
        f'{to_html(entry.table)}<p class="note">Data: <a href="{csv}">{csv}</a></p></section>'
    )


def _skipped(result: ReportResult) -> str:
    if not result.skipped:
        return ""
    items = "".join(
        f"<li><strong>{escape(k)}</strong>: {escape(v)}</li>" for k, v in result.skipped.items()
    )
    return f'<section id="skipped"><h2>Skipped</h2><ul>{items}</ul></section>'


def _configs(data: AnalysisData) -> str:
    parts = ['<section id="configuration"><h2>Configuration</h2>']
    for name in data.experiments:
        text = config_text(data, name)
        body = f"<pre>{escape(text)}</pre>" if text is not None else "<p>no stored config</p>"
        parts.append(f"<details><summary>{escape(name)}</summary>{body}</details>")
    return "".join(parts) + "</section>"

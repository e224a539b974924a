"""Analysis: database -> pandas frames -> the paper's figures, tables and a report.

Figures and tables are pure functions of :class:`AnalysisData` (plain DataFrames), so they
run the same on a database and on synthetic rows; only :mod:`revolt.analysis.queries`
reads the store.
"""

from revolt.analysis.data import (
    AnalysisData,
    battery_experiment,
    best_final_robot,
    final_generation,
    require_experiments,
    require_pair,
    select_experiments,
)
from revolt.analysis.entries import ReportResult
from revolt.analysis.figures import (
    FIGURE_FORMATS,
    FIGURES,
    GENERATION_FIGURES,
    FigureOptions,
    FigureResult,
    hypervolume_frame,
    make_figure,
    pareto_points,
    save_figure,
)
from revolt.analysis.lineage import Lineage, ancestry, describe_birth, lineage, lineages
from revolt.analysis.morphology import (
    DEFAULT_MORPHOSPACE,
    morphology_summary,
    morphospace_points,
)
from revolt.analysis.queries import load_analysis, record_lookup
from revolt.analysis.render import (
    TABLE_FORMATS,
    render_text,
    to_csv,
    to_html,
    to_json,
    to_markdown,
    to_rich,
)
from revolt.analysis.report import REPORT_FORMATS, write_report
from revolt.analysis.stats import WelchResult, quartile_summary, welch_test
from revolt.analysis.tables import GENERATION_TABLES, TABLES, Table, TableOptions, make_table
from revolt.analysis.videos import (
    RenderedVideos,
    Video,
    VideoSettings,
    render_videos,
    video_subjects,
)

__all__ = [
    "DEFAULT_MORPHOSPACE",
    "FIGURES",
    "FIGURE_FORMATS",
    "GENERATION_FIGURES",
    "GENERATION_TABLES",
    "REPORT_FORMATS",
    "TABLES",
    "TABLE_FORMATS",
    "AnalysisData",
    "FigureOptions",
    "FigureResult",
    "Lineage",
    "RenderedVideos",
    "ReportResult",
    "Table",
    "TableOptions",
    "Video",
    "VideoSettings",
    "WelchResult",
    "ancestry",
    "battery_experiment",
    "best_final_robot",
    "describe_birth",
    "final_generation",
    "hypervolume_frame",
    "lineage",
    "lineages",
    "load_analysis",
    "make_figure",
    "make_table",
    "morphology_summary",
    "morphospace_points",
    "pareto_points",
    "quartile_summary",
    "record_lookup",
    "render_text",
    "render_videos",
    "require_experiments",
    "require_pair",
    "save_figure",
    "select_experiments",
    "to_csv",
    "to_html",
    "to_json",
    "to_markdown",
    "to_rich",
    "video_subjects",
    "welch_test",
    "write_report",
]

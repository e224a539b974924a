"""Analysis: database -> pandas frames -> the paper's figures, tables and a report.

Figures and tables are pure functions of :class:`AnalysisData` (plain DataFrames), so they
run the same on a database and on synthetic rows; only :mod:`revolt.analysis.queries`
reads the store.
"""

from revolt.analysis.data import (
    AnalysisData,
    battery_experiment,
    final_generation,
    require_experiments,
    require_pair,
    select_experiments,
)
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
from revolt.analysis.queries import load_analysis
from revolt.analysis.render import TABLE_FORMATS, render_text, to_csv, to_json, to_markdown, to_rich
from revolt.analysis.report import ReportResult, write_report
from revolt.analysis.stats import WelchResult, quartile_summary, welch_test
from revolt.analysis.tables import GENERATION_TABLES, TABLES, Table, TableOptions, make_table

__all__ = [
    "FIGURES",
    "FIGURE_FORMATS",
    "GENERATION_FIGURES",
    "GENERATION_TABLES",
    "TABLES",
    "TABLE_FORMATS",
    "AnalysisData",
    "FigureOptions",
    "FigureResult",
    "ReportResult",
    "Table",
    "TableOptions",
    "WelchResult",
    "battery_experiment",
    "final_generation",
    "hypervolume_frame",
    "load_analysis",
    "make_figure",
    "make_table",
    "pareto_points",
    "quartile_summary",
    "render_text",
    "require_experiments",
    "require_pair",
    "save_figure",
    "select_experiments",
    "to_csv",
    "to_json",
    "to_markdown",
    "to_rich",
    "welch_test",
    "write_report",
]

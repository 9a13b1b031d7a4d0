"""
Analysis and report: from TensorBoard logs to grouped, ranked, confidence-bounded figures and tables.

``sb3-lex report RUNS... -o OUT`` (or ``python -m sb3_lex.analysis``) is :func:`write_report` as a command.
"""

from sb3_lex.analysis.aggregate import (
    CurveStats,
    Group,
    ScoreStats,
    aggregate_scores,
    bootstrap_interval,
    curve_statistics,
    final_score,
    group_runs,
    interquartile_mean,
    probability_of_improvement,
    select_runs,
)
from sb3_lex.analysis.load import Curve, LoadProblem, LoadResult, Run, find_runs, load_run, load_runs, read_event_file
from sb3_lex.analysis.report import Report, ReportOptions, analyse, write_report
from sb3_lex.analysis.tags import RunTags, UnsafeFileError, load_params_file, parse_label, tags_from_record

__all__ = [
    "Curve",
    "CurveStats",
    "Group",
    "LoadProblem",
    "LoadResult",
    "Report",
    "ReportOptions",
    "Run",
    "RunTags",
    "ScoreStats",
    "UnsafeFileError",
    "aggregate_scores",
    "analyse",
    "bootstrap_interval",
    "curve_statistics",
    "final_score",
    "find_runs",
    "group_runs",
    "interquartile_mean",
    "load_params_file",
    "load_run",
    "load_runs",
    "parse_label",
    "probability_of_improvement",
    "read_event_file",
    "select_runs",
    "tags_from_record",
    "write_report",
]

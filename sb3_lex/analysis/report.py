"""
The report: select, group and aggregate runs (:func:`analyse`, a :class:`Report`), then write figures, tables and one
self-contained HTML page (:func:`write_report`).

``write_report(["logs/"], "report/")`` writes::

    report/report.html              every figure inline (base64 PNG), every table, the problems; no network needed
    report/figures/<metric>.png|svg one figure per metric: mean curves with 95% bands, or test scores with IQM + CI
    report/figures/sheet.png|svg    all metric panels on one sheet
    report/paths/<group>.png        xy paths of the test episodes of each group's runs
    report/tables/runs.csv|md       runs ranked by the rank metric
    report/tables/groups.csv|md     per group and metric: n, mean, median, IQM, each with its interval
    report/tables/improvement.csv|md probability that each lexicographic group beats each scalar group, per objective
    report/tables/problems.csv|md   what was empty, truncated, corrupt, missing, trimmed or left out
    report/videos/                  copies of the runs' videos too large to go inline (linked from the page)
    report/summary.json             the settings, the groups, the videos and the problems, machine-readable

The tables a person reads (the page, the ``.md`` files) write a missing value as an em dash, name each run by its own
part within its group (its folder without the group's label, or its seed) and leave out a column that only repeats
another; the ``.csv`` files keep every column and the runs' whole names, with empty cells for missing values
(:mod:`sb3_lex.analysis.tables`, :mod:`sb3_lex.analysis.cells`). The videos are those of :mod:`sb3_lex.analysis.videos`;
the figures, the page's data and ``summary.json`` are written by :mod:`sb3_lex.analysis.write`.
"""

from __future__ import annotations

import fnmatch
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sb3_lex.analysis.aggregate import (
    X_AXES,
    CurveStats,
    Group,
    ScoreStats,
    aggregate_scores,
    curve_statistics,
    final_score,
    group_runs,
    is_test_metric,
    lower_is_better,
    metric_curve,
    objective_components,
    probability_of_improvement,
    run_length,
    select_runs,
)
from sb3_lex.analysis.events import LoadProblem
from sb3_lex.analysis.html import render_html
from sb3_lex.analysis.load import LoadResult, Run, load_runs
from sb3_lex.analysis.tables import RUNS_TABLE_REPEATS, readable_runs_table, write_tables
from sb3_lex.analysis.videos import FoundVideo, collect_videos, video_items
from sb3_lex.analysis.write import html_page, write_figures, write_summary

__all__ = [
    "DEFAULT_METRICS",
    "RANK_METRICS",
    "RUNS_TABLE_REPEATS",
    "FoundVideo",
    "NoRunsError",
    "Report",
    "ReportOptions",
    "analyse",
    "collect_videos",
    "readable_runs_table",
    "write_report",
]

#: Metrics reported when none are chosen (shell patterns over TensorBoard tags and ``test_phase/<column>``); runs
#: that have none of them (the original study's runs, say) get all their scalars
DEFAULT_METRICS = ("episode/*", "eval/*", "test/*", "test_phase/*", "train/loss_obj*", "train/update_share_obj*")
#: The rank metric when none is chosen: the first of these that some run has
RANK_METRICS = ("test_phase/return", "test/mean_reward", "eval/mean_reward", "episode/reward")
#: Where a component's final performance is read from, best first
COMPONENT_SOURCES = ("test_phase/{c}", "test/mean_{c}", "eval/mean_{c}", "episode/{c}")
RANK_STATS = ("final", "max")
_EXCLUDED_TEST_COLUMNS = {"test_phase/episode"}
#: Columns of the groups table (per metric and group: the aggregates, their intervals, the runs) and the improvement one
GROUPS_COLUMNS = [
    "metric", "rank", "group", "kind", "n", "iqm", "iqm_low", "iqm_high", "mean", "mean_low", "mean_high", "median",
    "median_low", "median_high", "runs",
]  # fmt: skip
IMPROVEMENT_COLUMNS = [
    "lexicographic", "scalar", "objective", "metric", "n_lexicographic", "n_scalar", "probability", "low", "high"
]  # fmt: skip


@dataclass
class ReportOptions:
    """
    What the report selects, groups and computes.

    :param where: conditions on run fields (``algo=lex_dqn``, ``batch_size>=64``), see :func:`select_runs`
    :param tags: tags every selected run has (``LEX``, ``20S``)
    :param group_by: grouping keys (default: the label, one group per configuration, seeds together)
    :param metrics: shell patterns of the metrics to report (default: :data:`DEFAULT_METRICS`)
    :param x_axis: ``"timesteps"`` or ``"episodes"``
    :param points: grid points of the resampled curves
    :param final_fraction: share of the steps averaged for a training metric's final score
    :param rank_by: the metric that ranks runs and groups (default: the first of :data:`RANK_METRICS` present)
    :param rank_stat: ``"final"`` (the final score) or ``"max"`` (the best value, as the original study ranked)
    :param reps: bootstrap resamples
    :param confidence: coverage of the intervals
    :param seed: seed of the resampling
    :param max_paths: test episodes drawn per run in the xy-path figures
    :param formats: figure formats
    :param videos: show the videos found in the runs and the input folders
    :param inline_video_mb: a video up to this size (MB) goes inline in the page; a larger one is copied to the
        output's ``videos/`` and linked (0: link every video)
    """

    where: Sequence[str] = ()
    tags: Sequence[str] = ()
    group_by: Sequence[str] = ("label",)
    metrics: Sequence[str] = ()
    x_axis: str = "timesteps"
    points: int = 200
    final_fraction: float = 0.1
    rank_by: str | None = None
    rank_stat: str = "final"
    reps: int = 2000
    confidence: float = 0.95
    seed: int = 0
    max_paths: int = 20
    formats: Sequence[str] = ("png", "svg")
    videos: bool = True
    inline_video_mb: float = 10.0

    def check(self) -> None:
        """:raises ValueError: naming the first bad option and what is allowed"""
        if self.x_axis not in X_AXES:
            raise ValueError(f"x_axis must be one of {X_AXES}, got {self.x_axis!r}")
        if self.rank_stat not in RANK_STATS:
            raise ValueError(f"rank_stat must be one of {RANK_STATS}, got {self.rank_stat!r}")
        if self.points < 2:
            raise ValueError(f"points must be >= 2, got {self.points}")
        if not 0 < self.final_fraction <= 1:
            raise ValueError(f"final_fraction must be in (0, 1], got {self.final_fraction}")
        if self.reps < 1:
            raise ValueError(f"reps must be >= 1, got {self.reps}")
        if not 0 < self.confidence < 1:
            raise ValueError(f"confidence must be in (0, 1), got {self.confidence}")
        if self.max_paths < 0:
            raise ValueError(f"max_paths must be >= 0, got {self.max_paths}")
        if not self.inline_video_mb >= 0:
            raise ValueError(f"inline_video_mb must be >= 0, got {self.inline_video_mb}")
        unknown = [fmt for fmt in self.formats if fmt not in ("png", "svg", "pdf")]
        if unknown or not self.formats:
            raise ValueError(f"formats must be among png, svg, pdf (at least one), got {list(self.formats)}")


@dataclass
class Report:
    """
    Everything the report shows, before it is written.

    :param runs: the selected runs
    :param groups: their groups
    :param problems: every problem (loading, grouping, trimming)
    :param rank_metric: the metric that ranks runs and groups
    :param curve_metrics: training / evaluation metrics, drawn as curves
    :param score_metrics: test metrics, drawn as per-run scores
    :param curves: metric -> (group, curve statistics) pairs
    :param scores: metric -> (group, score statistics) pairs, best group first
    :param runs_table: runs ranked by the rank metric
    :param groups_table: per group and metric, the aggregates
    :param improvement_table: probability of improvement of lexicographic over scalar groups, per objective
    :param options: the options used
    :param group_end: each group's common length (the step its curves and final scores stop at)
    :param timings: wall and CPU seconds (worker processes included) spent loading, analysing, drawing, writing (set by
        :func:`write_report`)
    """

    runs: list[Run]
    groups: list[Group]
    problems: list[LoadProblem]
    rank_metric: str | None
    curve_metrics: list[str]
    score_metrics: list[str]
    curves: dict[str, list[tuple[Group, CurveStats]]]
    scores: dict[str, list[tuple[Group, ScoreStats]]]
    runs_table: pd.DataFrame
    groups_table: pd.DataFrame
    improvement_table: pd.DataFrame
    options: ReportOptions
    group_end: dict[str, int] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)


def _available_metrics(runs: Sequence[Run]) -> list[str]:
    names: set[str] = set()
    for run in runs:
        names.update(run.scalars)
        frame = run.test_episodes
        if frame is not None:
            names.update(f"test_phase/{c}" for c in frame.columns if pd.api.types.is_numeric_dtype(frame[c]))
            if "cutoff" in frame:
                names.update(f"test_phase/cutoff_{kind}" for kind in frame["cutoff"].dropna().astype(str).unique())
    return sorted(names - _EXCLUDED_TEST_COLUMNS)


def _choose_metrics(runs: Sequence[Run], patterns: Sequence[str]) -> list[str]:
    available = _available_metrics(runs)
    chosen = [m for m in available if any(fnmatch.fnmatchcase(m, p) for p in (patterns or DEFAULT_METRICS))]
    if patterns and not chosen:
        raise ValueError(f"no metric matches {list(patterns)}; metrics: {available}")
    return chosen or available


def _direction(metric: str) -> float:
    return -1.0 if lower_is_better(metric) else 1.0


def _run_max(run: Run, metric: str, end_step: int | None) -> float | None:
    curve = metric_curve(run, metric)
    if curve is None:
        return None
    values = curve.values if end_step is None or is_test_metric(metric) else curve.values[curve.steps <= end_step]
    values = values[np.isfinite(values)]
    if len(values) == 0:
        return None
    return float(values.min() if lower_is_better(metric) else values.max())


def _component_metric(component: str, *groups: Group) -> str | None:
    for pattern in COMPONENT_SOURCES:
        metric = pattern.format(c=component)
        if all(any(metric_curve(run, metric) is not None for run in group.runs) for group in groups):
            return metric
    return None


def _envs(group: Group) -> frozenset[str | None]:
    return frozenset(run.tags.env for run in group.runs)


def _improvement_rows(groups: Sequence[Group], end: dict[str, int], options: ReportOptions) -> list[dict[str, Any]]:
    rows = []
    lexicographic = [g for g in groups if g.kind == "lexicographic"]
    scalar = [g for g in groups if g.kind == "scalar"]
    for lex in lexicographic:
        for base in scalar:
            if _envs(lex) != _envs(base):
                continue
            for component in objective_components(lex.objectives):
                metric = _component_metric(component, lex, base)
                if metric is None:
                    continue
                x = [s for r in lex.runs if (s := final_score(r, metric, end[lex.name], options.final_fraction)) is not None]
                y = [s for r in base.runs if (s := final_score(r, metric, end[base.name], options.final_fraction)) is not None]
                if not x or not y:
                    continue
                if lower_is_better(metric):
                    x, y = [-v for v in x], [-v for v in y]
                p, low, high = probability_of_improvement(x, y, options.reps, options.confidence, options.seed)
                rows.append(
                    {
                        "lexicographic": lex.name,
                        "scalar": base.name,
                        "objective": component,
                        "metric": metric,
                        "n_lexicographic": len(x),
                        "n_scalar": len(y),
                        "probability": p,
                        "low": low,
                        "high": high,
                    }
                )
    return rows


def _group_ends(groups: Sequence[Group], problems: list[LoadProblem]) -> dict[str, int]:
    """Each group's common length (its shortest run's last step); runs of unequal length are reported as trimmed."""
    end: dict[str, int] = {}
    for group in groups:
        lengths = {run.name: run_length(run) for run in group.runs}
        positive = [v for v in lengths.values() if v > 0]
        end[group.name] = min(positive) if positive else 0
        if positive and max(positive) > 1.01 * min(positive):
            longer = ", ".join(f"{k} ({v})" for k, v in lengths.items() if v > end[group.name])
            message = (
                f"runs end at steps {min(positive)}..{max(positive)}; curves and final scores use steps up to"
                f" {end[group.name]} (trimmed: {longer})"
            )
            problems.append(LoadProblem(group.name, "unequal length", message, "trimmed"))
    return end


def _metrics_and_rank(grouped: Sequence[Run], options: ReportOptions) -> tuple[list[str], str | None]:
    """The metrics to report (the rank metric first when it is not among them) and the rank metric."""
    metrics = _choose_metrics(grouped, options.metrics) if grouped else []
    rank_metric = options.rank_by
    available = _available_metrics(grouped)
    if rank_metric is not None and grouped and rank_metric not in available:
        raise ValueError(f"rank metric {rank_metric!r} is in no selected run; metrics: {available}")
    if rank_metric is None:
        rank_metric = next((m for m in RANK_METRICS if m in available), metrics[0] if metrics else None)
    if rank_metric is not None and rank_metric not in metrics:
        metrics = [rank_metric, *metrics]
    return metrics, rank_metric


def _curves(
    groups: Sequence[Group], metrics: Sequence[str], options: ReportOptions
) -> dict[str, list[tuple[Group, CurveStats]]]:
    """Metric -> (group, mean curve with its band) pairs, for the groups that have the metric."""
    curves = {}
    for metric in metrics:
        pairs = []
        for group in groups:
            stats = curve_statistics(
                group.runs, metric, options.x_axis, options.points, min(options.reps, 1000), options.confidence, options.seed
            )
            if stats is not None:
                pairs.append((group, stats))
        if pairs:
            curves[metric] = pairs
    return curves


def _group_scores(group: Group, metric: str, end_step: int, options: ReportOptions) -> ScoreStats | None:
    values, names, strata = [], [], []
    for run in group.runs:
        score = final_score(run, metric, end_step or None, options.final_fraction)
        if score is not None:
            values.append(score)
            names.append(run.name)
            strata.append(str(run.tags.env))
    if not values:
        return None
    return aggregate_scores(values, names, strata, options.reps, options.confidence, options.seed)


def _scores(
    groups: Sequence[Group], metrics: Sequence[str], end: dict[str, int], options: ReportOptions
) -> dict[str, list[tuple[Group, ScoreStats]]]:
    """Metric -> (group, final-score statistics) pairs, best group first by IQM."""
    scores = {}
    for metric in metrics:
        pairs = [(g, s) for g in groups if (s := _group_scores(g, metric, end[g.name], options)) is not None]
        pairs.sort(key=lambda pair: -_direction(metric) * pair[1].iqm)
        if pairs:
            scores[metric] = pairs
    return scores


def _groups_table(scores: dict[str, list[tuple[Group, ScoreStats]]]) -> pd.DataFrame:
    rows = [
        {
            "metric": metric,
            "rank": rank,
            "group": group.name,
            "kind": group.kind,
            "n": stats.n,
            "iqm": stats.iqm,
            "iqm_low": stats.iqm_ci[0],
            "iqm_high": stats.iqm_ci[1],
            "mean": stats.mean,
            "mean_low": stats.mean_ci[0],
            "mean_high": stats.mean_ci[1],
            "median": stats.median,
            "median_low": stats.median_ci[0],
            "median_high": stats.median_ci[1],
            "runs": " ".join(stats.runs),
        }
        for metric, pairs in scores.items()
        for rank, (group, stats) in enumerate(pairs, start=1)
    ]
    return pd.DataFrame(rows, columns=GROUPS_COLUMNS)


def analyse(runs: Sequence[Run], problems: Sequence[LoadProblem] = (), options: ReportOptions | None = None) -> Report:
    """
    Select, group and aggregate loaded runs.

    :param runs: the runs (from :func:`load_runs`)
    :param problems: problems already met while loading
    :param options: what to select, group and compute (default :class:`ReportOptions`)
    :return: the report's content
    :raises ValueError: for bad options, an unknown key, or a rank metric / metric pattern that matches nothing
    """
    options = options or ReportOptions()
    options.check()
    all_problems = list(problems)
    selected = select_runs(runs, options.where, options.tags)
    groups, grouping_problems = group_runs(selected, options.group_by) if selected else ([], [])
    all_problems.extend(grouping_problems)
    grouped = [run for group in groups for run in group.runs]
    metrics, rank_metric = _metrics_and_rank(grouped, options)
    end = _group_ends(groups, all_problems)
    curves = _curves(groups, [m for m in metrics if not is_test_metric(m)], options)
    scores = _scores(groups, metrics, end, options)
    improvement = pd.DataFrame(_improvement_rows(groups, end, options), columns=IMPROVEMENT_COLUMNS)
    return Report(
        grouped,
        groups,
        all_problems,
        rank_metric,
        list(curves),
        [m for m in metrics if is_test_metric(m) and m in scores],
        curves,
        scores,
        _runs_table(groups, rank_metric, end, options),
        _groups_table(scores),
        improvement,
        options,
        end,
    )


def _runs_table(groups: Sequence[Group], rank_metric: str | None, end: dict[str, int], options: ReportOptions) -> pd.DataFrame:
    rows = []
    for group in groups:
        for run in group.runs:
            row: dict[str, Any] = {
                "run": run.name,
                "group": group.name,
                "env": run.tags.env,
                "algo": run.tags.algo,
                "seed": run.tags.seed,
                "objectives": run.tags.objectives,
                "model": run.tags.fields()["model"],
                "size": run.tags.fields()["size"],
                "last_step": run_length(run),
                "episodes": len(run.scalars["episode/reward"].values) if "episode/reward" in run.scalars else None,
                "tags_from": run.tags.source,
                "problems": "; ".join(sorted({p.kind for p in run.problems})),
            }
            if rank_metric is not None:
                row["final"] = final_score(run, rank_metric, end[group.name] or None, options.final_fraction)
                row["max"] = _run_max(run, rank_metric, end[group.name] or None)
            rows.append(row)
    table = pd.DataFrame(rows)
    if rank_metric is not None and len(table):
        key = table[options.rank_stat] * _direction(rank_metric)
        table = (
            table.assign(_key=key).sort_values("_key", ascending=False, na_position="last", kind="stable").drop(columns="_key")
        )
        table.insert(0, "rank", range(1, len(table) + 1))
    return table.reset_index(drop=True)


class NoRunsError(ValueError):
    """The report's input holds no run with something to analyse (an empty or missing folder)."""


def _cpu_seconds() -> float:
    """This process and its finished worker processes (each phase's pool has exited when its lap is taken)."""
    try:
        import resource
    except ImportError:  # not on Windows: this process only
        return time.process_time()
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


class _Stopwatch:
    """Wall and CPU seconds of each phase, as ``<phase>_s`` and ``<phase>_cpu_s``."""

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self._wall, self._cpu = time.perf_counter(), _cpu_seconds()

    def lap(self, phase: str) -> None:
        wall, cpu = time.perf_counter(), _cpu_seconds()
        self.timings[f"{phase}_s"] = round(wall - self._wall, 3)
        self.timings[f"{phase}_cpu_s"] = round(cpu - self._cpu, 3)
        self._wall, self._cpu = wall, cpu


def _load(sources: list[str] | LoadResult, jobs: int | None, progress: bool) -> LoadResult:
    loaded = sources if isinstance(sources, LoadResult) else load_runs(sources, jobs=jobs, progress=progress)
    if not loaded.runs:
        where = "the given runs" if isinstance(sources, LoadResult) else ", ".join(sources) or "(no folder given)"
        why = "; ".join(f"{problem.path}: {problem.kind} ({problem.message})" for problem in loaded.problems[:5])
        raise NoRunsError(f"no runs found under {where}" + (f": {why}" if why else ""))
    return loaded


def write_report(
    sources: Iterable[str | os.PathLike[str]] | LoadResult,
    out: str | os.PathLike[str],
    options: ReportOptions | None = None,
    jobs: int | None = None,
    progress: bool = True,
) -> Report:
    """
    Load runs, analyse them and write every output of the report.

    :param sources: folders holding runs (see :func:`load_runs`), or an already loaded :class:`LoadResult`
    :param out: the output folder (created)
    :param options: what to select, group and compute
    :param jobs: loader and plotting processes (default: the CPU count)
    :param progress: show a progress bar while loading
    :return: the report's content (``report.problems`` lists everything skipped or trimmed; ``report.timings`` the
        seconds of each phase)
    :raises ValueError: for bad options or keys (nothing is written then)
    :raises NoRunsError: when no run is found under ``sources`` (nothing is written then)
    """
    folders = [] if isinstance(sources, LoadResult) else [str(source) for source in sources]
    stopwatch = _Stopwatch()
    loaded = _load(sources if isinstance(sources, LoadResult) else folders, jobs, progress)
    stopwatch.lap("load")
    report = analyse(loaded.runs, loaded.problems, options)
    stopwatch.lap("analyse")
    out_path = Path(out)
    out_path.mkdir(parents=True, exist_ok=True)
    figures, sheet, paths = write_figures(report, out_path, jobs)
    stopwatch.lap("figures")
    tables = write_tables(report, out_path / "tables")
    videos = collect_videos(report, folders, out_path) if report.options.videos else []
    items = video_items(videos, out_path, report.options.inline_video_mb)
    (out_path / "report.html").write_text(render_html(html_page(report, figures, sheet, paths, items)), encoding="utf-8")
    stopwatch.lap("tables_html")
    report.timings = stopwatch.timings
    write_summary(report, out_path, figures, tables, videos, items)
    return report

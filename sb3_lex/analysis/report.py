"""
The report: select, group, aggregate, then write figures, tables and one self-contained HTML page.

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

The tables a person reads (the page, the ``.md`` files) write a missing value as an em dash and leave out a column
that only repeats another (the runs table's ``group`` when each run is its own group); the ``.csv`` files keep
every column, with empty cells for missing values (:mod:`sb3_lex.analysis.cells`).

The videos are the GIF / MP4 / WebM files below each run's folder and below the report's input folders (``sb3-lex
gif`` writes a GIF of agents side by side, ``sb3-lex record-video`` an MP4); files below the output folder are not
taken.
"""

from __future__ import annotations

import datetime
import fnmatch
import json
import math
import os
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sb3_lex.analysis.aggregate import (
    STATS_BACKEND,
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
from sb3_lex.analysis.cells import MISSING, cell_text, drop_repeated_columns
from sb3_lex.analysis.html import GroupCard, Page, ProblemRow, RunRow, VideoItem, render_html
from sb3_lex.analysis.load import LoadProblem, LoadResult, Run, find_videos, load_runs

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
#: Columns of the runs table left out of the tables a person reads when they only repeat another column
RUNS_TABLE_REPEATS = ("group",)
_EXCLUDED_TEST_COLUMNS = {"test_phase/episode"}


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
    metrics = _choose_metrics(grouped, options.metrics) if grouped else []
    rank_metric = options.rank_by
    available = _available_metrics(grouped)
    if rank_metric is not None and grouped and rank_metric not in available:
        raise ValueError(f"rank metric {rank_metric!r} is in no selected run; metrics: {available}")
    if rank_metric is None:
        rank_metric = next((m for m in RANK_METRICS if m in available), metrics[0] if metrics else None)
    if rank_metric is not None and rank_metric not in metrics:
        metrics = [rank_metric, *metrics]
    end = _group_ends(groups, all_problems)
    curve_metrics = [m for m in metrics if not is_test_metric(m)]
    score_metrics = [m for m in metrics if is_test_metric(m)]
    curves: dict[str, list[tuple[Group, CurveStats]]] = {}
    for metric in curve_metrics:
        pairs = []
        for group in groups:
            stats = curve_statistics(
                group.runs, metric, options.x_axis, options.points, min(options.reps, 1000), options.confidence, options.seed
            )
            if stats is not None:
                pairs.append((group, stats))
        if pairs:
            curves[metric] = pairs
    scores: dict[str, list[tuple[Group, ScoreStats]]] = {}
    rows = []
    for metric in metrics:
        pairs = []
        for group in groups:
            values, names, strata = [], [], []
            for run in group.runs:
                score = final_score(run, metric, end[group.name] or None, options.final_fraction)
                if score is not None:
                    values.append(score)
                    names.append(run.name)
                    strata.append(str(run.tags.env))
            if not values:
                continue
            stats = aggregate_scores(values, names, strata, options.reps, options.confidence, options.seed)
            pairs.append((group, stats))
        pairs.sort(key=lambda pair: -_direction(metric) * pair[1].iqm)
        if pairs:
            scores[metric] = pairs
        for rank, (group, stats) in enumerate(pairs, start=1):
            rows.append(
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
            )
    groups_table = pd.DataFrame(
        rows,
        columns=[
            "metric",
            "rank",
            "group",
            "kind",
            "n",
            "iqm",
            "iqm_low",
            "iqm_high",
            "mean",
            "mean_low",
            "mean_high",
            "median",
            "median_low",
            "median_high",
            "runs",
        ],
    )
    runs_table = _runs_table(groups, rank_metric, end, options)
    improvement = pd.DataFrame(
        _improvement_rows(groups, end, options),
        columns=[
            "lexicographic",
            "scalar",
            "objective",
            "metric",
            "n_lexicographic",
            "n_scalar",
            "probability",
            "low",
            "high",
        ],
    )
    return Report(
        grouped,
        groups,
        all_problems,
        rank_metric,
        list(curves),
        [m for m in score_metrics if m in scores],
        curves,
        scores,
        runs_table,
        groups_table,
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


# --- writing --------------------------------------------------------------------------------------------------------


def _format(value: Any) -> str:
    return cell_text(value).replace("|", "\\|").replace("\n", " ")


def markdown_table(frame: pd.DataFrame) -> str:
    """A pandas frame as a GitHub Markdown table (pipes in cells escaped, a missing value as an em dash)."""
    if frame.empty:
        return "(none)\n"
    header = "| " + " | ".join(str(c) for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    body = ["| " + " | ".join(_format(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([header, rule, *body]) + "\n"


def interval_text(value: float, low: float, high: float, n: int) -> str:
    """``1.23 [1.01, 1.45]``, ``1.23 (1 run)`` where there is no interval, an em dash where there is no value."""
    if value is None or math.isnan(value):
        return MISSING
    if n == 1 or low is None or high is None or math.isnan(low) or math.isnan(high):
        return f"{value:.4g} (1 run)" if n == 1 else f"{value:.4g}"
    return f"{value:.4g} [{low:.4g}, {high:.4g}]"


def readable_runs_table(table: pd.DataFrame) -> pd.DataFrame:
    """
    The runs table as the page and ``runs.md`` show it.

    :param table: the report's runs table
    :return: the table without a :data:`RUNS_TABLE_REPEATS` column that only repeats another (``group`` when each run
        is its own group)
    """
    return drop_repeated_columns(table, [column for column in RUNS_TABLE_REPEATS if column in table.columns])


def ranked_rows(pairs: list) -> list[dict[str, object]]:
    """:return: one row per (group, score) pair, in rank order, with the three aggregates and their intervals"""
    return [
        {
            "rank": i,
            "group": g.name,
            "kind": g.kind,
            "n": s.n,
            "IQM [95% CI]": interval_text(s.iqm, *s.iqm_ci, s.n),
            "mean [95% CI]": interval_text(s.mean, *s.mean_ci, s.n),
            "median [95% CI]": interval_text(s.median, *s.median_ci, s.n),
        }
        for i, (g, s) in enumerate(pairs, start=1)
    ]


def _improvement_text(improvement: pd.DataFrame) -> pd.DataFrame:
    """:return: the improvement table with each probability and its interval as one text column"""
    if not len(improvement):
        return improvement
    return improvement.assign(
        **{
            "P(lex > scalar) [95% CI]": [
                interval_text(r.probability, r.low, r.high, 1 if math.isnan(r.low) else 2) for r in improvement.itertuples()
            ]
        }
    ).drop(columns=["probability", "low", "high"])


def html_page(
    report: Report,
    figures: dict[str, Path],
    sheet: Path | None,
    paths: dict[str, Path],
    videos: Sequence[VideoItem] = (),
) -> Page:
    """
    The plain data of the report's HTML page (see :func:`sb3_lex.analysis.html.render_html`).

    :param report: the analysed report
    :param figures: metric -> its figure file (PNG preferred)
    :param sheet: the composite sheet, or None
    :param paths: group name -> its xy-path figure
    :param videos: the videos the page shows (see :func:`collect_videos`)
    :return: the page
    """
    options = report.options
    meta = (
        f"{len(report.runs)} runs in {len(report.groups)} groups (grouped by {', '.join(options.group_by)});"
        f" ranked by {report.rank_metric} ({options.rank_stat}); x axis: {options.x_axis};"
        f" final score of a training metric: mean of its last {options.final_fraction:.0%} of steps;"
        f" intervals: {options.confidence:.0%} stratified percentile bootstrap, {options.reps} resamples;"
        f" point estimates: {STATS_BACKEND}. Written {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC."
    )
    if options.where or options.tags:
        meta += f" Selection: where {list(options.where)}, tags {list(options.tags)}."
    ranked = report.scores.get(report.rank_metric, [])
    rank_scores = {
        g.name: f"IQM {interval_text(s.iqm, *s.iqm_ci, s.n)}, mean {interval_text(s.mean, *s.mean_ci, s.n)}" for g, s in ranked
    }
    cards = [
        GroupCard(
            name=group.name,
            kind=group.kind,
            tags=group.label_tags(),
            reward=group.objectives or "(mixed or unknown reward tags)",
            runs=[
                RunRow(run.name, run.tags.seed, run.tags.source, tuple(problem.kind for problem in run.problems))
                for run in group.runs
            ],
            end_step=report.group_end.get(group.name),
            rank_scores=rank_scores.get(group.name),
            paths_figure=paths.get(group.name),
        )
        for group in report.groups
    ]
    return Page(
        meta=meta,
        problems=[ProblemRow(p.severity, p.kind, p.path, p.message) for p in report.problems],
        groups=cards,
        rank_metric=report.rank_metric,
        rank_stat=options.rank_stat,
        ranking=pd.DataFrame(ranked_rows(ranked)),
        runs_table=readable_runs_table(report.runs_table),
        improvement=_improvement_text(report.improvement_table),
        figures=figures,
        sheet=sheet,
        videos=list(videos),
    )


def _groups_markdown(report: Report) -> str:
    parts = []
    for metric, pairs in report.scores.items():
        direction = "lower is better" if lower_is_better(metric) else "higher is better"
        parts.append(f"## {metric} ({direction})\n\n" + markdown_table(pd.DataFrame(ranked_rows(pairs))))
    return "\n".join(parts) if parts else "(no groups)\n"


def _write_tables(report: Report, folder: Path) -> dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    problems = pd.DataFrame([asdict(p) for p in report.problems], columns=["path", "kind", "message", "severity"])
    improvement = report.improvement_table
    written = {}
    for name, frame in (
        ("runs", report.runs_table),
        ("groups", report.groups_table),
        ("improvement", improvement),
        ("problems", problems),
    ):
        frame.to_csv(folder / f"{name}.csv", index=False)
        written[f"{name}.csv"] = folder / f"{name}.csv"
    title = f"Runs ranked by {report.rank_metric} ({report.options.rank_stat})\n\n"
    (folder / "runs.md").write_text("# " + title + markdown_table(readable_runs_table(report.runs_table)), encoding="utf-8")
    (folder / "groups.md").write_text("# Groups, final performance\n\n" + _groups_markdown(report), encoding="utf-8")
    pretty = _improvement_text(improvement)
    (folder / "improvement.md").write_text("# Probability of improvement\n\n" + markdown_table(pretty), encoding="utf-8")
    (folder / "problems.md").write_text("# Problems\n\n" + markdown_table(problems), encoding="utf-8")
    for name in ("runs.md", "groups.md", "improvement.md", "problems.md"):
        written[name] = folder / name
    return written


def _figure_jobs(report: Report, out: Path) -> tuple[list[Any], dict[int, tuple[str, str]]]:
    from sb3_lex.analysis.plot import FigureJob, group_colors, slug

    options = report.options
    colors = group_colors([g.name for g in report.groups])
    x_label = "env timesteps" if options.x_axis == "timesteps" else "n-th value (episode)"
    # legends list the groups best first, by the rank metric (as the original study's tool listed its runs)
    ranked = [g.name for g, _ in report.scores.get(report.rank_metric, [])]
    order = {name: i for i, name in enumerate(ranked + [g.name for g in report.groups if g.name not in ranked])}
    panels = [
        (m, "curve", sorted(((g.name, s) for g, s in report.curves[m]), key=lambda p: order[p[0]]))
        for m in report.curve_metrics
    ]
    panels += [(m, "score", [(g.name, s) for g, s in report.scores[m]]) for m in report.score_metrics]
    jobs, meaning = [], {}
    used: set[str] = set()
    for metric, kind, series in panels:
        name = slug(metric)
        while name in used:
            name += "_"
        used.add(name)
        meaning[len(jobs)] = ("metric", metric)
        jobs.append(FigureJob(kind, out / "figures" / name, list(options.formats), metric, series, colors, x_label))
    if panels:
        meaning[len(jobs)] = ("sheet", "")
        jobs.append(FigureJob("sheet", out / "figures" / "sheet", list(options.formats), "sheet", panels, colors, x_label))
    used_paths: set[str] = set()
    for group in report.groups:
        archives = [(run.name, run.trajectories_path) for run in group.runs if run.trajectories_path is not None]
        if archives and options.max_paths > 0:
            name = slug(group.name)
            while name in used_paths:
                name += "_"
            used_paths.add(name)
            meaning[len(jobs)] = ("paths", group.name)
            jobs.append(FigureJob("paths", out / "paths" / name, ["png"], group.name, archives, max_paths=options.max_paths))
    return jobs, meaning


def _write_figures(report: Report, out: Path, jobs: int | None) -> tuple[dict[str, Path], Path | None, dict[str, Path]]:
    """Draw every figure, in worker processes when there are several CPUs (matplotlib is most of the report's time)."""
    from sb3_lex.analysis.plot import render_figure

    figure_jobs, meaning = _figure_jobs(report, out)
    workers = min(jobs or os.cpu_count() or 1, len(figure_jobs))
    if workers > 1:
        # the sheet is the longest job: start it first
        order = sorted(range(len(figure_jobs)), key=lambda i: figure_jobs[i].kind != "sheet")
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {i: pool.submit(render_figure, figure_jobs[i]) for i in order}
            results = {i: future.result() for i, future in futures.items()}
    else:
        results = {i: render_figure(job) for i, job in enumerate(figure_jobs)}
    figures: dict[str, Path] = {}
    sheet = None
    paths: dict[str, Path] = {}
    for index, (files, notes) in sorted(results.items()):
        kind, name = meaning[index]
        for note in notes:
            report.problems.append(LoadProblem(note.split(":", 1)[0], "bad trajectories", note, "skipped"))
        if not files:
            continue
        if kind == "metric":
            figures[name] = files[0]
        elif kind == "sheet":
            sheet = files[0]
        else:
            paths[name] = files[0]
    return figures, sheet, paths


@dataclass(frozen=True)
class FoundVideo:
    """
    A video the report shows.

    :param path: the file
    :param run: the run whose folder holds it (None: a video of the report's input, outside every run)
    :param caption: what the page writes under it
    """

    path: Path
    run: str | None
    caption: str


def _is_below(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def collect_videos(
    report: Report, sources: Sequence[str | os.PathLike[str]] = (), out: Path | None = None
) -> list[FoundVideo]:
    """
    The videos of the report: those in each run's folder (in the order of the groups), then those of the input folders
    outside every run, never one below the output folder (an earlier report's copies).

    :param report: the analysed report (its runs' ``videos``)
    :param sources: the report's input folders (none: only the runs' videos)
    :param out: the report's output folder
    :return: the videos, each once
    """
    out_folder = out.resolve() if out is not None else None
    found: list[FoundVideo] = []
    seen: set[Path] = set()
    group_of = {run.name: group.name for group in report.groups for run in group.runs}
    for run in report.runs:
        for video in run.videos:
            path = video.resolve()
            if path in seen or (out_folder is not None and _is_below(path, out_folder)):
                continue
            seen.add(path)
            where = path.relative_to(run.path.resolve()) if _is_below(path, run.path.resolve()) else path
            group = group_of.get(run.name)
            in_group = f" (group {group})" if group is not None and group != run.name else ""
            found.append(FoundVideo(path, run.name, f"run {run.name}{in_group}: {where}"))
    run_folders = [run.path.resolve() for run in report.runs]
    for source in sources:
        top = Path(source).resolve()
        for path in find_videos([top]):
            if path in seen or (out_folder is not None and _is_below(path, out_folder)):
                continue
            if any(_is_below(path, folder) for folder in run_folders):
                continue
            seen.add(path)
            where = path.relative_to(top) if _is_below(path, top) and path != top else path.name
            found.append(FoundVideo(path, None, str(where)))
    return found


def _video_items(videos: Sequence[FoundVideo], out: Path, inline_mb: float) -> list[VideoItem]:
    """Inline up to ``inline_mb`` MB; larger ones copied to ``out/videos/`` and linked."""
    import shutil

    from sb3_lex.analysis.plot import slug

    items = []
    used: set[str] = set()
    for video in videos:
        if video.path.stat().st_size <= inline_mb * 1e6 and inline_mb > 0:
            items.append(VideoItem(video.path, video.caption))
            continue
        name = slug(f"{video.run}__{video.path.stem}" if video.run else video.path.stem)
        while name in used:
            name += "_"
        used.add(name)
        target = out / "videos" / f"{name}{video.path.suffix.lower()}"
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(video.path, target)
        items.append(VideoItem(None, video.caption, href=target.relative_to(out).as_posix()))
    return items


class NoRunsError(ValueError):
    """The report's input holds no run with something to analyse (an empty or missing folder)."""


def write_report(
    sources: Iterable[str | os.PathLike[str]] | LoadResult,
    out: str | os.PathLike[str],
    options: ReportOptions | None = None,
    reader: str = "fast",
    jobs: int | None = None,
    progress: bool = True,
) -> Report:
    """
    Load runs, analyse them and write every output of the report.

    :param sources: folders holding runs (see :func:`load_runs`), or an already loaded :class:`LoadResult`
    :param out: the output folder (created)
    :param options: what to select, group and compute
    :param reader: event-file reader, ``"fast"`` or ``"tbparse"``
    :param jobs: loader and plotting processes (default: the CPU count)
    :param progress: show a progress bar while loading
    :return: the report's content (``report.problems`` lists everything skipped or trimmed)
    :raises ValueError: for bad options or keys (nothing is written then)
    :raises NoRunsError: when no run is found under ``sources`` (nothing is written then)
    """
    def cpu_seconds() -> float:
        # this process and its finished worker processes (each phase's pool has exited when its lap is taken)
        try:
            import resource
        except ImportError:  # not on Windows: this process only
            return time.process_time()
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        return time.process_time() + children.ru_utime + children.ru_stime

    clock, cpu_clock = time.perf_counter(), cpu_seconds()
    timings: dict[str, float] = {}

    def lap(phase: str) -> None:
        nonlocal clock, cpu_clock
        now, cpu_now = time.perf_counter(), cpu_seconds()
        timings[f"{phase}_s"] = round(now - clock, 3)
        timings[f"{phase}_cpu_s"] = round(cpu_now - cpu_clock, 3)
        clock, cpu_clock = now, cpu_now

    if not isinstance(sources, LoadResult):
        sources = [str(source) for source in sources]
    loaded = sources if isinstance(sources, LoadResult) else load_runs(sources, reader=reader, jobs=jobs, progress=progress)
    if not loaded.runs:
        where = "the given runs" if isinstance(sources, LoadResult) else ", ".join(sources) or "(no folder given)"
        why = "; ".join(f"{problem.path}: {problem.kind} ({problem.message})" for problem in loaded.problems[:5])
        raise NoRunsError(f"no runs found under {where}" + (f": {why}" if why else ""))
    lap("load")
    report = analyse(loaded.runs, loaded.problems, options)
    lap("analyse")
    out_path = Path(out)
    out_path.mkdir(parents=True, exist_ok=True)
    figures, sheet, paths = _write_figures(report, out_path, jobs)
    lap("figures")
    tables = _write_tables(report, out_path / "tables")
    videos = []
    if report.options.videos:
        videos = collect_videos(report, [] if isinstance(sources, LoadResult) else sources, out_path)
    items = _video_items(videos, out_path, report.options.inline_video_mb)
    page = html_page(report, figures, sheet, paths, items)
    (out_path / "report.html").write_text(render_html(page), encoding="utf-8")
    lap("tables_html")
    report.timings = timings
    summary = {
        "stats_backend": STATS_BACKEND,
        "timings": timings,
        "rank_metric": report.rank_metric,
        "options": asdict(report.options),
        "groups": [
            {"name": g.name, "kind": g.kind, "runs": [r.name for r in g.runs], "end_step": report.group_end.get(g.name)}
            for g in report.groups
        ],
        "problems": [asdict(p) for p in report.problems],
        "figures": {m: str(p.relative_to(out_path)) for m, p in figures.items()},
        "videos": [
            {"path": str(v.path), "run": v.run, "inline": item.path is not None, "copy": item.href}
            for v, item in zip(videos, items, strict=True)
        ],
        "tables": {n: str(p.relative_to(out_path)) for n, p in tables.items()},
    }
    (out_path / "summary.json").write_text(json.dumps(summary, indent=2, default=str), encoding="utf-8")
    return report

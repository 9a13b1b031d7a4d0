"""
Writing an analysed report: its figures (drawn in worker processes), the data of its HTML page and ``summary.json``.
:func:`sb3_lex.analysis.report.write_report` calls these, with the tables of :mod:`sb3_lex.analysis.tables` and the
videos of :mod:`sb3_lex.analysis.videos`.
"""

from __future__ import annotations

import datetime
import json
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from sb3_lex.analysis.events import LoadProblem
from sb3_lex.analysis.html import GroupCard, Page, ProblemRow, RunRow, VideoItem
from sb3_lex.analysis.plot import FigureJob, group_colors, render_figure, slug
from sb3_lex.analysis.tables import improvement_text, interval_text, own_run_names, ranked_rows, readable_runs_table
from sb3_lex.analysis.videos import FoundVideo

if TYPE_CHECKING:
    from sb3_lex.analysis.report import Report

__all__ = ["html_page", "write_figures", "write_summary"]

#: what each figure job draws: ("metric", metric), ("sheet", ""), or ("paths", group)
_Meaning = tuple[str, str]


def _unique(name: str, used: set[str]) -> str:
    while name in used:
        name += "_"
    used.add(name)
    return name


def _panels(report: Report) -> list[tuple[str, str, list[tuple[str, Any]]]]:
    """(metric, "curve" or "score", (group, statistics) pairs) of every metric panel."""
    # legends list the groups best first, by the rank metric (as the original study's tool listed its runs)
    ranked = [g.name for g, _ in report.scores.get(report.rank_metric, [])]
    order = {name: i for i, name in enumerate(ranked + [g.name for g in report.groups if g.name not in ranked])}
    panels = [
        (m, "curve", sorted(((g.name, s) for g, s in report.curves[m]), key=lambda p: order[p[0]]))
        for m in report.curve_metrics
    ]
    return panels + [(m, "score", [(g.name, s) for g, s in report.scores[m]]) for m in report.score_metrics]


def _figure_jobs(report: Report, out: Path) -> tuple[list[FigureJob], list[_Meaning]]:
    options = report.options
    colors = group_colors([g.name for g in report.groups])
    x_label = "env timesteps" if options.x_axis == "timesteps" else "n-th value (episode)"
    panels = _panels(report)
    jobs, meaning = [], []
    used: set[str] = set()
    for metric, kind, series in panels:
        stem = out / "figures" / _unique(slug(metric), used)
        jobs.append(FigureJob(kind, stem, list(options.formats), metric, series, colors, x_label))
        meaning.append(("metric", metric))
    if panels:
        jobs.append(FigureJob("sheet", out / "figures" / "sheet", list(options.formats), "sheet", panels, colors, x_label))
        meaning.append(("sheet", ""))
    used_paths: set[str] = set()
    for group in report.groups:
        archives = [(run.name, run.trajectories_path) for run in group.runs if run.trajectories_path is not None]
        if archives and options.max_paths > 0:
            stem = out / "paths" / _unique(slug(group.name), used_paths)
            jobs.append(FigureJob("paths", stem, ["png"], group.name, archives, max_paths=options.max_paths))
            meaning.append(("paths", group.name))
    return jobs, meaning


def _render_all(jobs: list[FigureJob], workers: int) -> list[tuple[list[Path], list[str]]]:
    if workers <= 1:
        return [render_figure(job) for job in jobs]
    # the sheet is the longest job: start it first
    order = sorted(range(len(jobs)), key=lambda i: jobs[i].kind != "sheet")
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {i: pool.submit(render_figure, jobs[i]) for i in order}
        return [futures[i].result() for i in range(len(jobs))]


def write_figures(report: Report, out: Path, jobs: int | None) -> tuple[dict[str, Path], Path | None, dict[str, Path]]:
    """
    Draw every figure, in worker processes when there are several CPUs (matplotlib is most of the report's time).

    :param report: the analysed report (unreadable trajectories are added to its problems)
    :param out: the output folder (``figures/``, ``paths/`` below it)
    :param jobs: worker processes (default: the CPU count)
    :return: metric -> its figure (the first format), the sheet (None without metrics), group -> its xy-path figure
    """
    figure_jobs, meaning = _figure_jobs(report, out)
    results = _render_all(figure_jobs, min(jobs or os.cpu_count() or 1, len(figure_jobs)))
    figures: dict[str, Path] = {}
    sheet = None
    paths: dict[str, Path] = {}
    for (kind, name), (files, notes) in zip(meaning, results, strict=True):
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


def _meta(report: Report) -> str:
    options = report.options
    meta = (
        f"{len(report.runs)} runs in {len(report.groups)} groups (grouped by {', '.join(options.group_by)});"
        f" ranked by {report.rank_metric} ({options.rank_stat}); x axis: {options.x_axis};"
        f" final score of a training metric: mean of its last {options.final_fraction:.0%} of steps;"
        f" intervals: {options.confidence:.0%} stratified percentile bootstrap, {options.reps} resamples."
        f" Written {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC."
    )
    if options.where or options.tags:
        meta += f" Selection: where {list(options.where)}, tags {list(options.tags)}."
    return meta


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
    :param videos: the videos the page shows (see :func:`sb3_lex.analysis.videos.video_items`)
    :return: the page
    """
    ranked = report.scores.get(report.rank_metric, [])
    rank_scores = {
        g.name: f"IQM {interval_text(s.iqm, *s.iqm_ci, s.n)}, mean {interval_text(s.mean, *s.mean_ci, s.n)}" for g, s in ranked
    }
    cards = []
    for group in report.groups:
        # each run by its own part, as in the runs table: the card is headed by the group's name already
        names = own_run_names([(run.name, group.name, run.tags.seed) for run in group.runs])
        runs = [
            RunRow(name, run.tags.seed, run.tags.source, tuple(problem.kind for problem in run.problems))
            for name, run in zip(names, group.runs, strict=True)
        ]
        card = GroupCard(
            name=group.name,
            kind=group.kind,
            tags=group.label_tags(),
            reward=group.objectives or "(mixed or unknown reward tags)",
            runs=runs,
            end_step=report.group_end.get(group.name),
            rank_scores=rank_scores.get(group.name),
            paths_figure=paths.get(group.name),
        )
        cards.append(card)
    return Page(
        meta=_meta(report),
        problems=[ProblemRow(p.severity, p.kind, p.path, p.message) for p in report.problems],
        groups=cards,
        rank_metric=report.rank_metric,
        rank_stat=report.options.rank_stat,
        ranking=pd.DataFrame(ranked_rows(ranked)),
        runs_table=readable_runs_table(report.runs_table),
        improvement=improvement_text(report.improvement_table),
        figures=figures,
        sheet=sheet,
        videos=list(videos),
    )


def write_summary(
    report: Report,
    out: Path,
    figures: dict[str, Path],
    tables: dict[str, Path],
    videos: Sequence[FoundVideo],
    items: Sequence[VideoItem],
) -> Path:
    """
    Write ``summary.json``: the settings, the timings, the groups, the problems, the figures, the videos, the tables.

    :param report: the analysed report
    :param out: the output folder
    :param figures: metric -> its figure
    :param tables: table file name -> its path
    :param videos: the videos found
    :param items: the page's item of each video (inline, or the copy it links)
    :return: the file written
    """
    summary = {
        "timings": report.timings,
        "rank_metric": report.rank_metric,
        "options": asdict(report.options),
        "groups": [
            {"name": g.name, "kind": g.kind, "runs": [r.name for r in g.runs], "end_step": report.group_end.get(g.name)}
            for g in report.groups
        ],
        "problems": [asdict(p) for p in report.problems],
        "figures": {m: str(p.relative_to(out)) for m, p in figures.items()},
        "videos": [
            {"path": str(v.path), "run": v.run, "inline": item.path is not None, "copy": item.href}
            for v, item in zip(videos, items, strict=True)
        ],
        "tables": {n: str(p.relative_to(out)) for n, p in tables.items()},
    }
    path = out / "summary.json"
    path.write_text(json.dumps(summary, indent=2, default=str), encoding="utf-8")
    return path

"""Figures: mean curves with confidence bands, final scores with intervals, xy paths of test episodes."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only; never a window (a report runs headless)

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from sb3_lex.analysis.aggregate import CurveStats, ScoreStats, lower_is_better

__all__ = [
    "FIGURE_FORMATS",
    "FigureJob",
    "draw_curves",
    "draw_paths",
    "draw_scores",
    "group_colors",
    "read_paths",
    "render_figure",
    "save_figure",
    "slug",
]

FIGURE_FORMATS = ("png", "svg")


def slug(text: str, limit: int = 80) -> str:
    """A filesystem-safe name: ``episode/loss_obj1`` -> ``episode-loss_obj1``."""
    cleaned = re.sub(r"[^A-Za-z0-9_.,+-]+", "-", text).strip("-.")
    return (cleaned or "unnamed")[:limit]


def group_colors(names: Sequence[str]) -> dict[str, tuple[float, float, float, float]]:
    """One colour per group name, the same in every figure (tab10, then tab20, then evenly spaced hues)."""
    count = len(names)
    if count <= 10:
        palette = [plt.get_cmap("tab10")(i) for i in range(count)]
    elif count <= 20:
        palette = [plt.get_cmap("tab20")(i) for i in range(count)]
    else:
        palette = [plt.get_cmap("hsv")(i / count) for i in range(count)]
    return {name: palette[i] for i, name in enumerate(names)}


def _legend_name(name: str, n: int) -> str:
    return f"{name} (1 run, no interval)" if n == 1 else f"{name} (n={n})"


def draw_curves(
    ax: Axes,
    metric: str,
    stats: Sequence[tuple[str, CurveStats]],
    colors: dict[str, tuple[float, ...]],
    x_label: str,
    legend: bool = True,
) -> None:
    """
    Draw each group's mean curve and its confidence band (none for a single run).

    :param ax: the axes
    :param metric: the metric (the title)
    :param stats: (group name, its curve statistics) pairs
    :param colors: group name -> colour
    :param x_label: the x axis label
    :param legend: draw a legend
    """
    for name, curve in stats:
        color = colors[name]
        ax.plot(curve.x, curve.mean, color=color, linewidth=1.4, label=_legend_name(name, curve.n))
        if curve.n > 1:
            ax.fill_between(curve.x, curve.low, curve.high, color=color, alpha=0.2, linewidth=0)
    ax.set_title(metric + ("  (lower is better)" if lower_is_better(metric) else ""), fontsize=9)
    ax.set_xlabel(x_label, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    if legend and stats:
        if len(stats) > 6:  # many groups: beside the axes, not over the curves
            ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        else:
            ax.legend(fontsize=6, loc="best")


def draw_scores(
    ax: Axes, metric: str, stats: Sequence[tuple[str, ScoreStats]], colors: dict[str, tuple[float, ...]], legend: bool = True
) -> None:
    """
    Draw one row per group: each run's score as a dot, the IQM as a bar end, and its interval (none for one run).

    :param ax: the axes
    :param metric: the metric (the title)
    :param stats: (group name, its score statistics) pairs, top to bottom
    :param colors: group name -> colour
    :param legend: write the group names on the y axis
    """
    rows = list(stats)
    for row, (name, score) in enumerate(rows):
        color = colors[name]
        y = len(rows) - 1 - row
        ax.scatter(score.scores, np.full(score.n, y), color=color, s=12, alpha=0.7, zorder=3)
        ax.plot([score.iqm], [y], marker="|", markersize=14, color="black", zorder=4)
        if score.n > 1:
            ax.errorbar(
                score.iqm,
                y,
                xerr=[[score.iqm - score.iqm_ci[0]], [score.iqm_ci[1] - score.iqm]],
                color=color,
                capsize=3,
                linewidth=2,
                zorder=2,
            )
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([_legend_name(g, s.n) for g, s in reversed(rows)] if legend else [], fontsize=6)
    ax.set_title(f"{metric}: runs, IQM and 95% CI" + ("  (lower is better)" if lower_is_better(metric) else ""), fontsize=9)
    ax.tick_params(axis="x", labelsize=7)
    ax.grid(alpha=0.3, axis="x")


def draw_paths(ax: Axes, title: str, runs: Sequence[tuple[str, Sequence[np.ndarray]]]) -> None:
    """
    Draw xy paths of test episodes, one colour per run, a dot where each episode ended.

    :param ax: the axes
    :param title: the title (the group)
    :param runs: (run name, its episodes' (T, 2) xy arrays) pairs
    """
    cmap = plt.get_cmap("tab10")
    for index, (name, paths) in enumerate(runs):
        color = cmap(index % 10)
        segments = [p for p in paths if p.ndim == 2 and p.shape[0] >= 1 and p.shape[1] == 2]
        if not segments:
            continue
        ax.add_collection(LineCollection(segments, colors=[color], linewidths=0.7, alpha=0.6, label=name))
        ends = np.array([p[-1] for p in segments])
        ax.scatter(ends[:, 0], ends[:, 1], color=color, s=6, zorder=3)
    ax.scatter([0], [0], marker="x", color="black", s=30, zorder=4, label="spawn")
    ax.autoscale()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x", fontsize=8)
    ax.set_ylabel("y", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, loc="best")


def save_figure(fig: Figure, stem: Path, formats: Sequence[str] = FIGURE_FORMATS, dpi: int = 110) -> list[Path]:
    """
    Save a figure in each format and close it.

    :param fig: the figure
    :param stem: the path without suffix
    :param formats: file formats (``png``, ``svg``, ``pdf``)
    :param dpi: resolution of raster formats
    :return: the files written
    """
    stem.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
        written.append(path)
    plt.close(fig)
    return written


@dataclass
class FigureJob:
    """
    One figure to draw, with only what drawing needs (so it can go to a worker process).

    :param kind: ``"curve"``, ``"score"``, ``"sheet"`` or ``"paths"``
    :param stem: output path without suffix
    :param formats: file formats
    :param title: the metric, or the group for paths
    :param series: (group name, CurveStats or ScoreStats) pairs; for the sheet, (metric, kind, series) triples;
        for paths, (run name, trajectories.npz path) pairs
    :param colors: group name -> colour
    :param x_label: x axis label of curves
    :param max_paths: episodes per run for paths
    """

    kind: str
    stem: Path
    formats: Sequence[str]
    title: str
    series: list[Any]
    colors: dict[str, Any] = field(default_factory=dict)
    x_label: str = ""
    max_paths: int = 20


def read_paths(path: Path, limit: int) -> list[np.ndarray]:
    """
    The first ``limit`` episodes' xy paths of a test phase's ``trajectories.npz`` (keys ``episode_<i>``).

    :param path: the archive (read with ``allow_pickle=False``)
    :param limit: the number of episodes
    :return: (T, 2) arrays in episode order
    :raises ValueError, OSError: when the archive cannot be read
    """

    def number(key: str) -> int:
        tail = key.split("_", 1)[1]
        return int(tail) if tail.isdigit() else 0

    with np.load(path, allow_pickle=False) as archive:
        keys = sorted((k for k in archive.files if k.startswith("episode_")), key=number)
        return [np.asarray(archive[k], dtype=np.float64) for k in keys[:limit]]


def _draw_sheet(job: FigureJob) -> Figure:
    panels = job.series
    columns = min(4, len(panels))
    rows = math.ceil(len(panels) / columns)
    names = list(job.colors)
    legend_rows = math.ceil(len(names) / 3)
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.2 * rows + 0.25 * legend_rows), squeeze=False)
    for ax, (metric, kind, series) in zip(axes.flat, panels, strict=False):
        if kind == "curve":
            draw_curves(ax, metric, series, job.colors, job.x_label, legend=False)
        else:
            draw_scores(ax, metric, series, job.colors, legend=False)
    for ax in list(axes.flat)[len(panels) :]:
        ax.set_visible(False)
    handles = [Line2D([], [], color=job.colors[name], linewidth=3) for name in names]
    fig.legend(handles, names, loc="lower center", ncol=min(3, len(names)) or 1, fontsize=7)
    fig.tight_layout(rect=(0, min(0.4, 0.25 * legend_rows / fig.get_figheight() + 0.01), 1, 1))
    return fig


def render_figure(job: FigureJob) -> tuple[list[Path], list[str]]:
    """
    Draw and save one figure.

    :param job: what to draw
    :return: the files written, and messages about inputs that could not be drawn (bad trajectory archives)
    """
    notes: list[str] = []
    if job.kind == "sheet":
        return save_figure(_draw_sheet(job), job.stem, job.formats, dpi=90), notes
    if job.kind == "paths":
        drawn = []
        for run_name, archive in job.series:
            try:
                paths = read_paths(archive, job.max_paths)
            except (OSError, ValueError, KeyError) as error:
                notes.append(f"{archive}: {error}; paths not drawn")
                continue
            if paths:
                drawn.append((run_name, paths))
        if not drawn:
            return [], notes
        fig, ax = plt.subplots(figsize=(6, 5))
        draw_paths(ax, f"{job.title}: test episodes (first {job.max_paths} per run)", drawn)
        return save_figure(fig, job.stem, job.formats), notes
    if job.kind == "curve":
        fig, ax = plt.subplots(figsize=(7.5, 4.0))
        draw_curves(ax, job.title, job.series, job.colors, job.x_label)
    elif job.kind == "score":
        fig, ax = plt.subplots(figsize=(7.5, max(2.0, 0.35 * len(job.series) + 1.0)))
        draw_scores(ax, job.title, job.series, job.colors)
    else:
        raise ValueError(f"unknown figure kind {job.kind!r}; expected curve, score, sheet or paths")
    return save_figure(fig, job.stem, job.formats), notes

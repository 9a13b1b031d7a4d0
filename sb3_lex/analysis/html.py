"""
One self-contained HTML page: figures inline (base64), tables, groups under their reward tags, the videos of the runs
(GIF and MP4, inline up to a size), the problems.

The renderer takes plain data, a :class:`Page` that :func:`sb3_lex.analysis.write.html_page` fills (text, numbers,
pandas frames, figure files), so that it knows nothing of the report's analysis.
"""

from __future__ import annotations

import base64
import html
import re
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from sb3_lex.analysis.aggregate import lower_is_better
from sb3_lex.analysis.cells import cell_text, readable_table
from sb3_lex.analysis.plot import slug

__all__ = ["GroupCard", "Page", "ProblemRow", "RunRow", "VideoItem", "render_html"]


@dataclass(frozen=True)
class ProblemRow:
    """One problem of the input: ``severity`` (``skipped``, ``trimmed``, ``note``), ``kind``, ``path``, ``message``."""

    severity: str
    kind: str
    path: str
    message: str


@dataclass(frozen=True)
class RunRow:
    """
    One run of a group card.

    :param name: the run's name
    :param seed: its seed (None: unknown)
    :param source: where its tags came from
    :param problems: the kinds of its problems
    """

    name: str
    seed: int | None
    source: str
    problems: tuple[str, ...] = ()


@dataclass
class GroupCard:
    """
    One group, as its card shows it.

    :param name: the group's name
    :param kind: ``lexicographic``, ``scalar`` or ``mixed``
    :param tags: the tags its runs share (name -> value)
    :param reward: the heading it is listed under (its objectives spec)
    :param runs: its runs
    :param end_step: the step its curves and final scores stop at
    :param rank_scores: its scores by the rank metric, as text (None: not ranked)
    :param paths_figure: the figure of its test episodes' xy paths, None when there is none
    """

    name: str
    kind: str
    tags: dict[str, Any]
    reward: str
    runs: list[RunRow]
    end_step: int | None = None
    rank_scores: str | None = None
    paths_figure: Path | None = None


@dataclass(frozen=True)
class VideoItem:
    """
    One video of the runs (a GIF or an MP4), as the page shows it.

    :param path: the file whose bytes go inline, base64 (None: the page shows it from ``href``)
    :param caption: what it shows (the run, the file)
    :param href: where the page finds it, relative to the page (used when ``path`` is None)
    """

    path: Path | None
    caption: str
    href: str | None = None


@dataclass
class Page:
    """
    Everything the page shows.

    :param meta: the line under the title (counts, settings, date)
    :param problems: the problems of the input
    :param groups: the group cards, in report order
    :param rank_metric: the metric that ranks runs and groups
    :param rank_stat: how a run's score is read (``final``, ``max``)
    :param ranking: the groups ranked by ``rank_metric``
    :param runs_table: the runs ranked by ``rank_metric``
    :param improvement: the probability of improvement of lexicographic over scalar groups, as text (empty: none)
    :param figures: metric -> its figure file
    :param sheet: the composite sheet, None when there is none
    :param videos: the videos found in the runs and the report's input
    """

    meta: str
    problems: list[ProblemRow] = field(default_factory=list)
    groups: list[GroupCard] = field(default_factory=list)
    rank_metric: str | None = None
    rank_stat: str = "final"
    ranking: pd.DataFrame = field(default_factory=pd.DataFrame)
    runs_table: pd.DataFrame = field(default_factory=pd.DataFrame)
    improvement: pd.DataFrame = field(default_factory=pd.DataFrame)
    figures: dict[str, Path] = field(default_factory=dict)
    sheet: Path | None = None
    videos: list[VideoItem] = field(default_factory=list)


_MIME = {".png": "image/png", ".svg": "image/svg+xml", ".pdf": "application/pdf", ".gif": "image/gif"}
_VIDEO_MIME = {".mp4": "video/mp4", ".webm": "video/webm"}
_STYLE = """
body{font-family:system-ui,Segoe UI,Roboto,sans-serif;margin:1.5em auto;max-width:1300px;color:#222;padding:0 1em}
h1{margin-bottom:.2em} h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:2em} h3{margin-bottom:.3em}
nav a{margin-right:1em} .meta{color:#555;font-size:.9em}
table{border-collapse:collapse;font-size:.82em;margin:.5em 0} td,th{border:1px solid #ccc;padding:2px 6px;text-align:left}
th{background:#f3f3f3} tr:nth-child(even){background:#fafafa}
.card{border:1px solid #ccc;border-radius:6px;padding:.6em 1em;margin:.8em 0;background:#fcfcfc}
.tag{display:inline-block;background:#e8eef7;border-radius:4px;padding:0 .4em;margin:0 .2em .2em 0;font-size:.85em}
.lex{background:#e3f4e1} .warn{color:#a40000} .skipped{background:#fde8e8} .trimmed{background:#fff4d6}
figure{margin:1em 0} figcaption{font-size:.85em;color:#555} img,video{max-width:100%}
"""


def _e(text: object) -> str:
    return html.escape(str(text), quote=True)


def _image(path: Path, alt: str) -> str:
    mime = _MIME.get(path.suffix, "application/octet-stream")
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{_e(alt)}" src="data:{mime};base64,{data}">'


def _table(frame: pd.DataFrame) -> str:
    # every cell as text, a missing value as an em dash (sb3_lex.analysis.cells): no None or nan on the page
    if frame.empty:
        return "<p>(none)</p>"
    return readable_table(frame).to_html(index=False, border=0, escape=True)


def _problems(problems: list[ProblemRow]) -> str:
    if not problems:
        return "<p>No problems: every file read completely, every run grouped.</p>"
    rows = "".join(
        f'<tr class="{_e(p.severity)}"><td>{_e(p.severity)}</td><td>{_e(p.kind)}</td>'
        f"<td>{_e(p.path)}</td><td>{_e(p.message)}</td></tr>"
        for p in sorted(problems, key=lambda p: ({"skipped": 0, "trimmed": 1}.get(p.severity, 2), p.kind, p.path))
    )
    counts = defaultdict(int)
    for problem in problems:
        counts[problem.severity] += 1
    summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    return (
        f'<p class="warn">{_e(summary)}</p><table><tr><th>severity</th><th>kind</th><th>path</th><th>what happened</th></tr>'
        f"{rows}</table>"
    )


def _group_card(page: Page, group: GroupCard) -> str:
    badges = "".join(f'<span class="tag">{_e(k)}: {_e(cell_text(v))}</span>' for k, v in group.tags.items())
    kind_class = "tag lex" if group.kind == "lexicographic" else "tag"
    stats_line = f"<p>{_e(page.rank_metric)}: {_e(group.rank_scores)}</p>" if group.rank_scores is not None else ""
    rows = "".join(
        f"<tr><td>{_e(r.name)}</td><td>{_e(cell_text(r.seed))}</td><td>{_e(cell_text(r.source))}</td>"
        f'<td class="{"warn" if r.problems else ""}">{_e(cell_text("; ".join(r.problems)))}</td></tr>'
        for r in group.runs
    )
    path_html = (
        f"<figure>{_image(group.paths_figure, 'xy paths of ' + group.name)}</figure>" if group.paths_figure is not None else ""
    )
    return (
        f'<div class="card" id="group-{_e(slug(group.name))}"><h3>{_e(group.name)}</h3>'
        f'<span class="{kind_class}">{_e(group.kind)}</span>{badges}<span class="tag">runs: {len(group.runs)}</span>'
        f'<span class="tag">common end step: {_e(cell_text(group.end_step))}</span>{stats_line}'
        f"<table><tr><th>run</th><th>seed</th><th>tags from</th><th>problems</th></tr>{rows}</table>{path_html}</div>"
    )


def _groups(page: Page) -> str:
    if not page.groups:
        return "<p>No groups (no run was selected or grouped).</p>"
    sections: dict[str, list[GroupCard]] = defaultdict(list)
    for group in page.groups:
        sections[group.reward].append(group)
    parts = []
    for reward, groups in sorted(sections.items()):
        parts.append(f"<h3>Reward {_e(reward)}</h3>" + "".join(_group_card(page, g) for g in groups))
    return "".join(parts)


def _improvement(table: pd.DataFrame) -> str:
    if table.empty:
        return (
            "<p>No comparison: it needs a lexicographic group and a scalar group on the same env, with a metric for the"
            " lexicographic group's objectives in both.</p>"
        )
    return _table(table)


def _video(item: VideoItem) -> str:
    """A GIF as an image, an MP4 / WebM as a video: inline (base64) when the item has a file, else by its link."""
    suffix = (item.path.suffix if item.path is not None else Path(item.href or "").suffix).lower()
    mime = _VIDEO_MIME.get(suffix, _MIME.get(suffix, "application/octet-stream"))
    if item.path is not None:
        source = f"data:{mime};base64,{base64.b64encode(item.path.read_bytes()).decode('ascii')}"
        link = ""
    else:
        source = item.href or ""
        link = f' (<a href="{_e(source)}">{_e(source)}</a>)'
    caption = f"<figcaption>{_e(item.caption)}{link}</figcaption>"
    if suffix == ".gif":
        return f'<figure><img alt="{_e(item.caption)}" src="{_e(source)}">{caption}</figure>'
    return (
        f'<figure><video controls muted loop playsinline preload="metadata" title="{_e(item.caption)}">'
        f'<source type="{mime}" src="{_e(source)}"></video>{caption}</figure>'
    )


def _videos(videos: list[VideoItem]) -> str:
    if not videos:
        return (
            "<p>No videos: none of the runs holds a GIF or an MP4. <code>sb3-lex gif RUN_A RUN_B -o RUN_A/ant.gif</code>"
            " or <code>sb3-lex record-video</code> makes one.</p>"
        )
    return "".join(_video(item) for item in videos)


def _figures(figures: dict[str, Path]) -> str:
    families: dict[str, list[str]] = defaultdict(list)
    for metric in figures:
        families[metric.split("/", 1)[0] if "/" in metric else "other"].append(metric)
    parts = []
    for family, metrics in families.items():
        parts.append(f"<h3>{_e(family)}/</h3>")
        for metric in metrics:
            note = "lower is better" if lower_is_better(metric) else "higher is better"
            if re.search(r"obj\d+", metric):
                note += "; obj<k> is each group's own k-th objective, which differs between groups of different objectives"
            parts.append(f"<figure>{_image(figures[metric], metric)}<figcaption>{_e(metric)} ({note})</figcaption></figure>")
    return "".join(parts) or "<p>No figures.</p>"


def render_html(page: Page) -> str:
    """
    The report as one HTML page with every image inline, so it opens anywhere without a network.

    :param page: what the page shows
    :return: the HTML text
    """
    sheet_html = f"<figure>{_image(page.sheet, 'all metrics')}</figure>" if page.sheet is not None else "<p>No figures.</p>"
    rank_metric = page.rank_metric if page.rank_metric is not None else "(no metric to rank by)"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>sb3_lex report</title><style>{_STYLE}</style></head><body>
<h1>sb3_lex report</h1><p class="meta">{_e(page.meta)}</p>
<nav><a href="#problems">Problems ({len(page.problems)})</a><a href="#groups">Groups</a><a href="#ranking">Ranking</a>
<a href="#videos">Videos ({len(page.videos)})</a><a href="#improvement">Probability of improvement</a>
<a href="#figures">Figures</a><a href="#sheet">Sheet</a></nav>
<h2 id="problems">Problems</h2>{_problems(page.problems)}
<h2 id="groups">Groups, by reward tags</h2>{_groups(page)}
<h2 id="ranking">Ranking</h2><h3>Groups by {_e(rank_metric)}</h3>{_table(page.ranking)}
<h3>Runs by {_e(rank_metric)} ({_e(page.rank_stat)})</h3>{_table(page.runs_table)}
<h2 id="videos">Videos</h2>{_videos(page.videos)}
<h2 id="improvement">Probability of improvement, lexicographic over scalar, per objective</h2>{_improvement(page.improvement)}
<h2 id="figures">Figures</h2>{_figures(page.figures)}
<h2 id="sheet">Sheet</h2>{sheet_html}
</body></html>
"""

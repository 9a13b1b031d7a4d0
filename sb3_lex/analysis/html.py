"""One self-contained HTML page: figures inline (base64), tables, groups under their reward tags, the problems."""

from __future__ import annotations

import base64
import datetime
import html
import re
from collections import defaultdict
from pathlib import Path

import pandas as pd

from sb3_lex.analysis.aggregate import STATS_BACKEND, lower_is_better
from sb3_lex.analysis.plot import slug
from sb3_lex.analysis.report import Report, interval_text, ranked_rows

__all__ = ["render_html"]

_MIME = {".png": "image/png", ".svg": "image/svg+xml", ".pdf": "application/pdf"}
_STYLE = """
body{font-family:system-ui,Segoe UI,Roboto,sans-serif;margin:1.5em auto;max-width:1300px;color:#222;padding:0 1em}
h1{margin-bottom:.2em} h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:2em} h3{margin-bottom:.3em}
nav a{margin-right:1em} .meta{color:#555;font-size:.9em}
table{border-collapse:collapse;font-size:.82em;margin:.5em 0} td,th{border:1px solid #ccc;padding:2px 6px;text-align:left}
th{background:#f3f3f3} tr:nth-child(even){background:#fafafa}
.card{border:1px solid #ccc;border-radius:6px;padding:.6em 1em;margin:.8em 0;background:#fcfcfc}
.tag{display:inline-block;background:#e8eef7;border-radius:4px;padding:0 .4em;margin:0 .2em .2em 0;font-size:.85em}
.lex{background:#e3f4e1} .warn{color:#a40000} .skipped{background:#fde8e8} .trimmed{background:#fff4d6}
figure{margin:1em 0} figcaption{font-size:.85em;color:#555} img{max-width:100%}
"""


def _e(text: object) -> str:
    return html.escape(str(text), quote=True)


def _image(path: Path, alt: str) -> str:
    mime = _MIME.get(path.suffix, "application/octet-stream")
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{_e(alt)}" src="data:{mime};base64,{data}">'


def _table(frame: pd.DataFrame) -> str:
    if frame.empty:
        return "<p>(none)</p>"
    return frame.to_html(index=False, na_rep="", float_format=lambda v: f"{v:.4g}", border=0, escape=True)


def _problems(report: Report) -> str:
    if not report.problems:
        return "<p>No problems: every file read completely, every run grouped.</p>"
    rows = "".join(
        f'<tr class="{_e(p.severity)}"><td>{_e(p.severity)}</td><td>{_e(p.kind)}</td>'
        f"<td>{_e(p.path)}</td><td>{_e(p.message)}</td></tr>"
        for p in sorted(report.problems, key=lambda p: ({"skipped": 0, "trimmed": 1}.get(p.severity, 2), p.kind, p.path))
    )
    counts = defaultdict(int)
    for problem in report.problems:
        counts[problem.severity] += 1
    summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    return (
        f'<p class="warn">{_e(summary)}</p><table><tr><th>severity</th><th>kind</th><th>path</th><th>what happened</th></tr>'
        f"{rows}</table>"
    )


def _group_card(report: Report, group, paths: dict[str, Path]) -> str:
    badges = "".join(f'<span class="tag">{_e(k)}: {_e(v)}</span>' for k, v in group.label_tags().items())
    kind_class = "tag lex" if group.kind == "lexicographic" else "tag"
    stats_line = ""
    pairs = dict((g.name, s) for g, s in report.scores.get(report.rank_metric, []))
    if group.name in pairs:
        s = pairs[group.name]
        stats_line = (
            f"<p>{_e(report.rank_metric)}: IQM {_e(interval_text(s.iqm, *s.iqm_ci, s.n))}, "
            f"mean {_e(interval_text(s.mean, *s.mean_ci, s.n))}</p>"
        )
    rows = "".join(
        f"<tr><td>{_e(r.name)}</td><td>{_e(r.tags.seed)}</td><td>{_e(r.tags.source)}</td>"
        f'<td class="{"warn" if r.problems else ""}">{_e("; ".join(p.kind for p in r.problems))}</td></tr>'
        for r in group.runs
    )
    path_html = f"<figure>{_image(paths[group.name], 'xy paths of ' + group.name)}</figure>" if group.name in paths else ""
    end = report.group_end.get(group.name)
    return (
        f'<div class="card" id="group-{_e(slug(group.name))}"><h3>{_e(group.name)}</h3>'
        f'<span class="{kind_class}">{_e(group.kind)}</span>{badges}<span class="tag">runs: {len(group.runs)}</span>'
        f'<span class="tag">common end step: {_e(end)}</span>{stats_line}'
        f"<table><tr><th>run</th><th>seed</th><th>tags from</th><th>problems</th></tr>{rows}</table>{path_html}</div>"
    )


def _groups(report: Report, paths: dict[str, Path]) -> str:
    if not report.groups:
        return "<p>No groups (no run was selected or grouped).</p>"
    sections: dict[str, list] = defaultdict(list)
    for group in report.groups:
        sections[group.objectives or "(mixed or unknown reward tags)"].append(group)
    parts = []
    for reward, groups in sorted(sections.items()):
        parts.append(f"<h3>Reward {_e(reward)}</h3>" + "".join(_group_card(report, g, paths) for g in groups))
    return "".join(parts)


def _rank_table(report: Report) -> str:
    return _table(pd.DataFrame(ranked_rows(report.scores.get(report.rank_metric, []))))


def _improvement(report: Report) -> str:
    table = report.improvement_table
    if table.empty:
        return (
            "<p>No comparison: it needs a lexicographic group and a scalar group on the same env, with a metric for the"
            " lexicographic group's objectives in both.</p>"
        )
    pretty = table.assign(
        **{
            "P(lex > scalar) [95% CI]": [
                interval_text(r.probability, r.low, r.high, 2 if r.low == r.low else 1) for r in table.itertuples()
            ]
        }
    ).drop(columns=["probability", "low", "high"])
    return _table(pretty)


def _figures(report: Report, figures: dict[str, Path]) -> str:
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


def render_html(report: Report, figures: dict[str, Path], sheet: Path | None, paths: dict[str, Path]) -> str:
    """
    The report as one HTML page with every image inline, so it opens anywhere without a network.

    :param report: the analysed report
    :param figures: metric -> its figure file (PNG preferred)
    :param sheet: the composite sheet, or None
    :param paths: group name -> its xy-path figure
    :return: the HTML text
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
    sheet_html = f"<figure>{_image(sheet, 'all metrics')}</figure>" if sheet is not None else "<p>No figures.</p>"
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>sb3_lex report</title><style>{_STYLE}</style></head><body>
<h1>sb3_lex report</h1><p class="meta">{_e(meta)}</p>
<nav><a href="#problems">Problems ({len(report.problems)})</a><a href="#groups">Groups</a><a href="#ranking">Ranking</a>
<a href="#improvement">Probability of improvement</a><a href="#figures">Figures</a><a href="#sheet">Sheet</a></nav>
<h2 id="problems">Problems</h2>{_problems(report)}
<h2 id="groups">Groups, by reward tags</h2>{_groups(report, paths)}
<h2 id="ranking">Ranking</h2><h3>Groups by {_e(report.rank_metric)}</h3>{_rank_table(report)}
<h3>Runs by {_e(report.rank_metric)} ({_e(options.rank_stat)})</h3>{_table(report.runs_table)}
<h2 id="improvement">Probability of improvement, lexicographic over scalar, per objective</h2>{_improvement(report)}
<h2 id="figures">Figures</h2>{_figures(report, figures)}
<h2 id="sheet">Sheet</h2>{sheet_html}
</body></html>
"""

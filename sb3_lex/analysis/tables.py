"""
The report's tables as files and as a person reads them: ``tables/*.csv`` (every column, for programs), ``tables/*.md``
and the page's tables (a missing value as an em dash, a column that only repeats another left out, each run named by
its own part: :func:`run_part`).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path, PurePath
from typing import TYPE_CHECKING, Any

import pandas as pd

from sb3_lex.analysis.aggregate import lower_is_better
from sb3_lex.analysis.cells import MISSING, cell_text, drop_repeated_columns, is_missing
from sb3_lex.common.naming import folder_name

if TYPE_CHECKING:
    from sb3_lex.analysis.report import Report

__all__ = [
    "RUNS_TABLE_REPEATS",
    "improvement_text",
    "interval_text",
    "markdown_table",
    "own_run_names",
    "ranked_rows",
    "readable_runs_table",
    "run_part",
    "write_tables",
]

#: Columns of the runs table left out of the tables a person reads when they only repeat another column
RUNS_TABLE_REPEATS = ("group",)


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


def _is_label_of(part: str, group: str) -> bool:
    try:
        return part in (group, folder_name(group))
    except ValueError:  # a group name without a character a folder name keeps has no folder form
        return part == group


def run_part(run: str, group: str, seed: Any = None) -> str:
    """
    What tells a run from the others of its group, without its group's label.

    :param run: the run's name (its folder relative to the input: ``study/Ant [LEX] ... [512,128]/2024-01-01_12-00-00``)
    :param group: its group's name
    :param seed: its seed, or None
    :return: the folders below the last one named by the group's label (as it is, or made a folder name by
        :func:`sb3_lex.common.naming.folder_name`): the study's timestamp folder; ``seed <n>`` where the run's own
        folder is the label (the study's session layout); the whole name where no folder is the label, or where the
        run's folder is the label and it has no seed
    """
    parts = PurePath(run).parts
    labels = [index for index, part in enumerate(parts) if _is_label_of(part, group)]
    if not labels:
        return run
    if labels[-1] + 1 < len(parts):
        return "/".join(parts[labels[-1] + 1 :])
    return run if is_missing(seed) else f"seed {cell_text(seed)}"


def own_run_names(runs: Sequence[tuple[str, str, Any]]) -> list[str]:
    """
    :param runs: (name, group, seed) of each run
    :return: each run's :func:`run_part`, or its whole name where two runs of one group would have the same part
    """
    parts = [run_part(*run) for run in runs]
    counts = Counter((group, part) for (_, group, _), part in zip(runs, parts, strict=True))
    return [part if counts[(group, part)] == 1 else name for (name, group, _), part in zip(runs, parts, strict=True)]


def readable_runs_table(table: pd.DataFrame) -> pd.DataFrame:
    """
    The runs table as the page and ``runs.md`` show it.

    :param table: the report's runs table (``run``: the run's whole name, as ``runs.csv`` keeps it)
    :return: the table with each run named by its own part within its group (:func:`own_run_names`), without a
        :data:`RUNS_TABLE_REPEATS` column that only repeats another (``group``, where a run is named by its label and
        has no seed)
    """
    if len(table) and {"run", "group"} <= set(table.columns):
        seeds = table["seed"] if "seed" in table.columns else [None] * len(table)
        table = table.assign(run=own_run_names(list(zip(table["run"], table["group"], seeds, strict=True))))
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


def improvement_text(improvement: pd.DataFrame) -> pd.DataFrame:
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


def _groups_markdown(report: Report) -> str:
    parts = []
    for metric, pairs in report.scores.items():
        direction = "lower is better" if lower_is_better(metric) else "higher is better"
        parts.append(f"## {metric} ({direction})\n\n" + markdown_table(pd.DataFrame(ranked_rows(pairs))))
    return "\n".join(parts) if parts else "(no groups)\n"


def write_tables(report: Report, folder: Path) -> dict[str, Path]:
    """
    Write ``runs``, ``groups``, ``improvement`` and ``problems``, each as ``.csv`` and ``.md``.

    :param report: the analysed report
    :param folder: where (created)
    :return: file name -> path
    """
    folder.mkdir(parents=True, exist_ok=True)
    problems = pd.DataFrame([asdict(p) for p in report.problems], columns=["path", "kind", "message", "severity"])
    frames = {"runs": report.runs_table, "groups": report.groups_table, "improvement": report.improvement_table}
    written = {}
    for name, frame in {**frames, "problems": problems}.items():
        frame.to_csv(folder / f"{name}.csv", index=False)
        written[f"{name}.csv"] = folder / f"{name}.csv"
    title = f"Runs ranked by {report.rank_metric} ({report.options.rank_stat})"
    pages = {
        "runs.md": f"# {title}\n\n" + markdown_table(readable_runs_table(report.runs_table)),
        "groups.md": "# Groups, final performance\n\n" + _groups_markdown(report),
        "improvement.md": "# Probability of improvement\n\n" + markdown_table(improvement_text(report.improvement_table)),
        "problems.md": "# Problems\n\n" + markdown_table(problems),
    }
    for name, text in pages.items():
        (folder / name).write_text(text, encoding="utf-8")
        written[name] = folder / name
    return written

"""
The study's headline from its runs' test phases: per group and objective the IQM over runs (each run's mean over
its 20 greedy episodes) with a 95% stratified-bootstrap interval, and the probability that each lexicographic
group improves on the scalar one, with its interval (sb3_lex.analysis's statistics, the report's).

    python benchmarks/study_headline.py runs/study            # prints the table
    python benchmarks/study_headline.py runs/study --write    # and records it: benchmarks/study_results.json,
                                                              # benchmarks/study_headline.csv (the docs' table)
                                                              # and the table between its markers in the
                                                              # README and at the top of benchmarks/RESULTS.md
    # make main's runs against the study's intervals (docs/guide/main_job.rst's table)
    python benchmarks/study_headline.py runs/main --against benchmarks/study_results.json \
        > benchmarks/main_job_against_study.csv

tests/test_study_headline.py fails when the README's or RESULTS.md's table is not the one the recorded results give.
"""

import argparse
import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from sb3_lex.analysis.aggregate import bootstrap_interval, interquartile_mean, probability_of_improvement

HERE = Path(__file__).parent
RESULTS = HERE / "study_results.json"
CSV = HERE / "study_headline.csv"
README = HERE.parent / "README.md"
#: the files that show the table between the markers
SHOWN_IN = (README, HERE / "RESULTS.md")
MARKERS = ("<!-- study headline: benchmarks/study_headline.py writes this table -->", "<!-- end of the study headline -->")
#: run folder prefix -> group
GROUPS = {
    "scalar_5FWD_HLT_CST": "BinnedDQN `5FWD+HLT+CST`",
    "lex_5FWD-HLT-CST": "LexDQN `[5FWD,HLT,CST]`",
    "lex_HLT-5FWD-CST": "LexDQN `[HLT,5FWD,CST]`",
}
#: objective -> (the test phase's summary key, higher is better)
OBJECTIVES = {"FWD": ("mean_FWD", True), "HLT": ("mean_HLT", True), "CST": ("mean_CST", True),
              "length": ("mean_ep_length", True), "ended early": (None, False)}  # fmt: skip


def run_scores(study: Path, groups: dict[str, str] = GROUPS) -> dict[str, dict[str, Any]]:
    """
    :param groups: run folder prefix -> group (a run of another prefix is left out)
    :return: per finished run (a test phase written): its group, seed, return and each objective's score (those
        its test phase measured: a run on the env's own reward has no FWD, HLT or CST)
    """
    runs = {}
    for summary_path in sorted(study.glob("*__s*/test_phase/summary.json")):
        name = summary_path.parent.parent.name
        prefix, seed = name.rsplit("__s", 1)
        if prefix not in groups:
            continue
        summary = json.loads(summary_path.read_text())
        scores = {objective: summary[key] for objective, (key, _) in OBJECTIVES.items() if key in summary}
        scores["ended early"] = summary["n_episodes"] - summary["cutoffs"]["time_limit"]
        scores["return"] = summary["mean_reward"]
        runs[name] = {"group": groups[prefix], "seed": int(seed), "episodes": summary["n_episodes"], **scores}
    return runs


def headline(runs: dict[str, dict[str, Any]], groups: dict[str, str] = GROUPS) -> dict[str, Any]:
    """
    :param groups: as for :func:`run_scores`; the first is the scalar one
    :return: per group and objective the IQM with its interval, and each lexicographic group's P(improvement)
    """
    scalar = next(iter(groups.values()))
    by_group = {group: [run for run in runs.values() if run["group"] == group] for group in groups.values()}
    stats, improvement = {}, {}
    for group, members in by_group.items():
        if not members or any(objective not in members[0] for objective in OBJECTIVES):
            continue
        stats[group] = {"n": len(members), "seeds": sorted(run["seed"] for run in members)}
        for objective in OBJECTIVES:
            scores = np.array([run[objective] for run in members], dtype=np.float64)
            low, high = bootstrap_interval(scores, "iqm", confidence=0.95, seed=0)
            stats[group][objective] = [interquartile_mean(scores), low, high]
    for group in stats:
        members = by_group[group]
        if group == scalar or scalar not in stats:
            continue
        improvement[group] = {}
        for objective, (_, higher) in OBJECTIVES.items():
            x = np.array([run[objective] for run in members], dtype=np.float64)
            y = np.array([run[objective] for run in by_group[scalar]], dtype=np.float64)
            improvement[group][objective] = list(probability_of_improvement(x if higher else -x, y if higher else -y, seed=0))
    return {"runs": runs, "groups": stats, "improvement": improvement}


def bars(results: dict[str, Any]) -> dict[str, Any]:
    """
    :return: the issue's bars on the groups' plain means over runs (health first: length >= 950 and FWD >= 300;
        FWD first: FWD >= the scalar agent's, length >= 850, a control cost at least 30% lower), each with the
        means it compares and whether it is met
    """
    means = {
        group: {objective: float(np.mean([run[objective] for run in results["runs"].values() if run["group"] == group]))
                for objective in OBJECTIVES}
        for group in results["groups"]
    }  # fmt: skip
    scalar, fwd_first, health_first = (means.get(group) for group in GROUPS.values())
    checks = {}
    if health_first:
        checks["health first: length >= 950"] = (health_first["length"], 950.0)
        checks["health first: FWD >= 300"] = (health_first["FWD"], 300.0)
    if fwd_first and scalar:
        checks["FWD first: FWD >= the scalar agent's"] = (fwd_first["FWD"], scalar["FWD"])
        checks["FWD first: length >= 850"] = (fwd_first["length"], 850.0)
        checks["FWD first: CST at least 30% lower (>= 0.7 x the scalar agent's)"] = (fwd_first["CST"], 0.7 * scalar["CST"])
    return {"means": means, "bars": {name: [value, bar, bool(value >= bar)] for name, (value, bar) in checks.items()}}


def answer_quotes(results: dict[str, Any]) -> list[str]:
    """
    :return: the numbers that the answer's paragraph (after the table, in the README, RESULTS.md and the study's
        docs page) quotes, as it writes them: each lexicographic group's P(more FWD) and P(lower cost), every
        group's CST IQM, and the means of the bars
    """
    scalar, fwd_first, health_first = GROUPS.values()
    means, odds = results["means"], results["improvement"]
    return [
        *(_cell(*odds[group][objective], digits=2) for group in (fwd_first, health_first) for objective in ("FWD", "CST")),
        *(f"{results['groups'][group]['CST'][0]:.0f}" for group in GROUPS.values()),
        f"{means[health_first]['length']:.0f} steps", f"FWD {means[health_first]['FWD']:.0f}",
        f"FWD ({means[fwd_first]['FWD']:.0f})", f"({means[scalar]['FWD']:.0f})", f"length ({means[fwd_first]['length']:.0f})",
    ]  # fmt: skip


def answer_paragraph(text: str) -> str:
    """:return: the paragraph right after the table's end marker in ``text``"""
    after = text[text.index(MARKERS[1]) + len(MARKERS[1]) :].strip()
    return " ".join(after.split("\n\n", 1)[0].split())


def _cell(value: float, low: float, high: float, digits: int = 0) -> str:
    interval = "" if np.isnan(low) else f" [{low:.{digits}f}, {high:.{digits}f}]"
    return f"{value:.{digits}f}{interval}"


def table_rows(results: dict[str, Any]) -> list[list[str]]:
    """:return: the headline table, a header row then one row per group (IQM [95% interval] per objective)"""
    rows = [["group", "runs", *OBJECTIVES, *(f"P(better than scalar), {o}" for o in ("FWD", "CST", "length"))]]
    for group, stats in results["groups"].items():
        improvement = results["improvement"].get(group)
        odds = [_cell(*improvement[o], digits=2) if improvement else "" for o in ("FWD", "CST", "length")]
        digits = {"ended early": 1}
        rows.append([group, str(stats["n"]), *(_cell(*stats[o], digits=digits.get(o, 0)) for o in OBJECTIVES), *odds])
    return rows


def markdown_table(results: dict[str, Any]) -> str:
    rows = table_rows(results)
    lines = ["| " + " | ".join(row) + " |" for row in rows]
    lines.insert(1, "|" + "---|" * len(rows[0]))
    return "\n".join(lines)


def csv_text(rows: list[list[str]]) -> str:
    """:return: ``rows`` as CSV, without markdown's backticks"""
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows([[cell.replace("`", "") for cell in row] for row in rows])
    return buffer.getvalue()


def csv_table(results: dict[str, Any]) -> str:
    return csv_text(table_rows(results))


#: the README's GIF: the study's seed 20, the models its test phase tested
GIF_SEED = 20
GIF_STUDY = HERE / "study"


def gif_caption(study: Path = GIF_STUDY, seed: int = GIF_SEED) -> str:
    """:return: the README's caption of the GIF: that seed's test-phase numbers, group by group"""
    runs = {run["group"]: run for run in run_scores(study).values() if run["seed"] == seed}
    parts = [
        f"{group} FWD {run['FWD']:.0f}, {run['length']:.0f} steps, CST {run['CST']:.0f}, "
        f"{run['ended early']:.0f} of {run['episodes']} ended early"
        for group, run in sorted(runs.items(), key=lambda item: list(GROUPS.values()).index(item[0]))
    ]
    return f"Test phase of seed {seed}'s best models (20 greedy episodes each): " + "; ".join(parts) + "."


def shown_table(text: str) -> str:
    """:return: what ``text`` (the README, RESULTS.md) shows between the markers (which it must have)"""
    return text[text.index(MARKERS[0]) + len(MARKERS[0]) : text.index(MARKERS[1])].strip()


def with_table(text: str, table: str) -> str:
    """:return: ``text`` with ``table`` between the markers (which it must have)"""
    start, end = text.index(MARKERS[0]) + len(MARKERS[0]), text.index(MARKERS[1])
    return f"{text[:start]}\n{table}\n{text[end:]}"


def against_study(runs: dict[str, dict[str, Any]], study: dict[str, Any], groups: dict[str, str] = GROUPS) -> list[list[str]]:
    """
    :param runs: another run set's scores (``make main``'s: the same grid on other seeds), from :func:`run_scores`
    :param study: the study's recorded results (:func:`headline`)
    :param groups: as for :func:`run_scores`
    :return: a header row, then per group and objective: the runs' values, their mean, the study's IQM and
        interval, and where the mean falls (``inside``, ``above`` or ``below`` the interval)
    """
    rows = [["group", "objective", "runs", "mean", "study IQM [95% interval]", "mean against the interval"]]
    for group in groups.values():
        members = sorted((run for run in runs.values() if run["group"] == group), key=lambda run: run["seed"])
        if not members or group not in study["groups"]:
            continue
        for objective in OBJECTIVES:
            values = [run[objective] for run in members]
            mean, (iqm, low, high) = float(np.mean(values)), study["groups"][group][objective]
            where = "inside" if low <= mean <= high else "above" if mean > high else "below"
            digits = 1 if objective == "ended early" else 0
            shown = ", ".join(f"{value:.{digits}f}" for value in values)
            rows.append([group, objective, shown, f"{mean:.{digits}f}", _cell(iqm, low, high, digits), where])
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study", type=Path, help="the study's output folder (sb3-lex benchmark study ... -o FOLDER)")
    parser.add_argument("--write", action="store_true", help="record the results and write the README's and the docs' tables")
    parser.add_argument(
        "--against", type=Path, metavar="STUDY_RESULTS", help="instead: compare these runs with the study's recorded results"
    )
    args = parser.parse_args()
    if args.against is not None:
        rows = against_study(run_scores(args.study), json.loads(args.against.read_text()))
        print(csv_text(rows), end="")
        return
    results = headline(run_scores(args.study))
    if not results["runs"]:
        raise SystemExit(f"{args.study}: no run with a test phase yet")
    table = markdown_table(results)
    print(table)
    results.update(bars(results))
    for name, (value, bar, met) in results["bars"].items():
        print(f"{name}: mean {value:.1f} against {bar:.1f}: {'met' if met else 'missed'}")
    if args.write:
        RESULTS.write_text(json.dumps(results, indent=1) + "\n")
        CSV.write_text(csv_table(results))
        for path in SHOWN_IN:
            path.write_text(with_table(path.read_text(), table))
        print(f"wrote {RESULTS}, {CSV} and the table in " + ", ".join(str(path) for path in SHOWN_IN))


if __name__ == "__main__":
    main()

"""
The actor-critic study's headline (sb3_lex/benchmark/grids/actor_critic.yml): SB3's SAC on 5FWD+HLT+CST against
LexSAC on [5FWD,HLT,CST] and on [HLT,5FWD,CST], with SAC on Ant's own reward as the setup's check. The statistics
are the study's (benchmarks/study_headline.py): per group and objective the IQM over runs of each run's mean over its
20 greedy test-phase episodes, a 95% stratified-bootstrap interval, each LexSAC group's P(improvement) on SAC; the
bars are the LexSAC issue's, on plain means.

    python benchmarks/actor_critic_headline.py runs/actor_critic           # the table and the bars
    python benchmarks/actor_critic_headline.py runs/actor_critic --write   # and records them:
        # every finished run's small files (run record, best-model record, evaluations, test phase) in
        # benchmarks/actor_critic/, their paths written as runs/actor_critic/..., then
        # benchmarks/actor_critic_results.json and benchmarks/actor_critic_headline.csv (the docs' table)

The runs are those recorded in benchmarks/actor_critic/ and the folder's finished ones (the folder's where both have a
run), so that a study whose runs finish on different machines adds up.
"""

import argparse
import importlib.util
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).parent
_spec = importlib.util.spec_from_file_location("study_headline", HERE / "study_headline.py")
study_headline = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(study_headline)

RESULTS = HERE / "actor_critic_results.json"
CSV = HERE / "actor_critic_headline.csv"
RECORD = HERE / "actor_critic"
#: how the recorded files name the study's folder
RECORDED_AS = "runs/actor_critic"
#: run folder prefix -> group; the first is the scalar one, then LexSAC's two orders on the tracked best, on health's
#: known optimum, on that optimum fed by greedy evaluations and (health first) with Tianshou's settings, and the last
#: two (Ant's own reward) only check the setup
GROUPS = {
    "scalar_5FWD_HLT_CST": "SAC `5FWD+HLT+CST`",
    "lex_5FWD-HLT-CST": "LexSAC `[5FWD,HLT,CST]`",
    "lex_HLT-5FWD-CST": "LexSAC `[HLT,5FWD,CST]`",
    "lex_health_optimum_5FWD-HLT-CST": "LexSAC `[5FWD,HLT,CST]`, health's optimum",
    "lex_health_optimum_HLT-5FWD-CST": "LexSAC `[HLT,5FWD,CST]`, health's optimum",
    "lex_health_greedy_5FWD-HLT-CST": "LexSAC `[5FWD,HLT,CST]`, health's optimum on greedy episodes",
    "lex_health_greedy_HLT-5FWD-CST": "LexSAC `[HLT,5FWD,CST]`, health's optimum on greedy episodes",
    "lex_tianshou_HLT-5FWD-CST": "LexSAC `[HLT,5FWD,CST]`, Tianshou's settings",
    "check_ENV": "SAC, Ant's reward",
    "check_tianshou_ENV": "SAC, Ant's reward, Tianshou's settings",
}
#: the files of a run folder worth keeping (kilobytes; the models and replay buffers stay in the run folder)
SMALL_FILES = ("run.json", "best_model.json", "evaluations.npz", "test_phase/summary.json", "test_phase/episodes.csv")


def bars(results: dict[str, Any]) -> dict[str, Any]:
    """
    :return: the issue's bars on plain means over runs: SAC on Ant's reward >= 2500; FWD first: FWD >= SAC's on
        5FWD+HLT+CST, length >= 900, a control cost at least 20% lower; health first: length >= 980, FWD >= half
        SAC's (for LexSAC on the tracked best, on health's known optimum, on that optimum fed by greedy
        evaluations and with Tianshou's settings); each with the means it compares and
        whether it is met
    """
    means: dict[str, dict[str, float]] = {}
    for group in GROUPS.values():
        members = [run for run in results["runs"].values() if run["group"] == group]
        if members:
            keys = [key for key in (*study_headline.OBJECTIVES, "return") if key in members[0]]
            means[group] = {key: float(np.mean([run[key] for run in members])) for key in keys}
    prefixes = ("scalar_5FWD_HLT_CST", "check_ENV", "check_tianshou_ENV")
    scalar, check, check_tianshou = (means.get(GROUPS[prefix]) for prefix in prefixes)
    checks = {}
    if check:
        checks["SAC on Ant's reward: return >= 2500"] = (check["return"], 2500.0)
    if check_tianshou:  # not one of the bars: whether a missed check is RL Zoo's recipe
        checks["SAC on Ant's reward, Tianshou's settings: return >= 2500"] = (check_tianshou["return"], 2500.0)
    rules = (("lex", ""), ("lex_health_optimum", ", health's optimum"),
             ("lex_health_greedy", ", health's optimum on greedy episodes"),
             ("lex_tianshou", ", Tianshou's settings"))  # fmt: skip
    for rule, label in rules:
        fwd_first, health_first = (means.get(GROUPS.get(f"{rule}_{order}")) for order in ("5FWD-HLT-CST", "HLT-5FWD-CST"))
        if fwd_first and scalar:
            checks[f"FWD first{label}: FWD >= SAC's"] = (fwd_first["FWD"], scalar["FWD"])
            checks[f"FWD first{label}: CST at least 20% lower (>= 0.8 x SAC's)"] = (fwd_first["CST"], 0.8 * scalar["CST"])
        if fwd_first:
            checks[f"FWD first{label}: length >= 900"] = (fwd_first["length"], 900.0)
        if health_first:
            checks[f"health first{label}: length >= 980"] = (health_first["length"], 980.0)
        if health_first and scalar:
            checks[f"health first{label}: FWD >= half SAC's"] = (health_first["FWD"], 0.5 * scalar["FWD"])
    return {"means": means, "bars": {name: [value, bar, bool(value >= bar)] for name, (value, bar) in checks.items()}}


def record_runs(study: Path, record: Path = RECORD) -> list[str]:
    """
    Copy each finished run's small files from ``study`` into ``record``, the study's folder named
    :data:`RECORDED_AS` in them.

    :return: the runs copied
    """
    copied = []
    for summary in sorted(study.glob("*__s*/test_phase/summary.json")):
        run = summary.parent.parent
        if run.name.rsplit("__s", 1)[0] not in GROUPS:
            continue
        for name in SMALL_FILES:
            source, target = run / name, record / run.name / name
            if not source.is_file():
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            if source.suffix in (".json", ".csv"):
                target.write_text(source.read_text().replace(str(study.resolve()), RECORDED_AS))
            else:
                shutil.copyfile(source, target)
        copied.append(run.name)
    return copied


def study_runs(study: Path, record: Path = RECORD) -> dict[str, dict[str, Any]]:
    """
    :return: :func:`study_headline.run_scores` of the runs recorded in ``record`` and the finished runs of ``study``,
        the latter's where both have a run
    """
    return {**study_headline.run_scores(record, GROUPS), **study_headline.run_scores(study, GROUPS)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("study", type=Path, help="the study's output folder (sb3-lex benchmark actor_critic ... -o FOLDER)")
    parser.add_argument("--write", action="store_true", help="record the results, the docs' table and the run files")
    args = parser.parse_args()
    if not args.study.is_dir():
        raise SystemExit(f"{args.study}: no such folder")
    copied = record_runs(args.study) if args.write and args.study.resolve() != RECORD.resolve() else []
    runs = study_runs(args.study)
    if not runs:
        raise SystemExit(f"{args.study}: no run with a test phase yet, and none recorded in {RECORD}")
    results = study_headline.headline(runs, GROUPS)
    print(study_headline.markdown_table(results))
    results.update(bars(results))
    for name, (value, bar, met) in results["bars"].items():
        print(f"{name}: mean {value:.1f} against {bar:.1f}: {'met' if met else 'missed'}")
    if args.write:
        RESULTS.write_text(json.dumps(results, indent=1) + "\n")
        CSV.write_text(study_headline.csv_table(results))
        print(f"wrote {len(copied)} runs' files in {RECORD}, then {RESULTS} and {CSV} from its {len(runs)} runs")


if __name__ == "__main__":
    main()

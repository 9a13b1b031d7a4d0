"""Tests of sb3_lex.analysis on synthetic runs written with SB3's logger, in the rl_zoo3 and the original layouts."""

import dataclasses
import html
import json
import math
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
import pytest
import scipy.stats

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.collections import PolyCollection

from sb3_lex.analysis import (
    Curve,
    ReportOptions,
    Run,
    UnsafeFileError,
    aggregate_scores,
    analyse,
    bootstrap_interval,
    curve_statistics,
    group_runs,
    interquartile_mean,
    load_params_file,
    load_runs,
    parse_label,
    probability_of_improvement,
    read_event_file,
    select_runs,
    tags_from_record,
    write_report,
)
from sb3_lex.analysis.cli import main as report_main
from sb3_lex.analysis.plot import draw_curves, group_colors
from sb3_lex.analysis.synthetic import write_synthetic_run

LEX_LABEL = "Ant-v4 [LEX] [20S] [SL-01] | [HLT,5FWD,CST] [512,128]"
BIN_LABEL = "Ant-v4 [BIN] [20S] | [5FWD] [HLT] [CST] [512,128]"
STUDY_BIN = "Ant [EP] [EPS] [20S] [NOB] | [ORG] [HLT] [256,64]"
STUDY_LEX = "Ant [LEX] [20S] [LT-5] [SL-01] | [HLT,5FWD,CST] [512,128]"
EPISODES = 40
FAST_METRICS = ["episode/reward", "episode/FWD", "test_phase/return"]


@pytest.fixture(scope="module")
def runs_folder(tmp_path_factory) -> Path:
    """Three LexDQN seeds (better), three BinnedDQN seeds (one shorter), two runs in the study's layout, one without params."""
    root = tmp_path_factory.mktemp("runs")
    lex = dict(algo="lex_dqn", objectives="[HLT,5FWD,CST]", model_tags=("LEX", "20S", "SL-01"), size="512,128")
    for seed in range(3):
        write_synthetic_run(root / "logs" / "lex_dqn", LEX_LABEL, seed=seed, n_episodes=EPISODES, level=2.0, **lex)
        write_synthetic_run(
            root / "logs" / "binned_dqn",
            BIN_LABEL,
            seed=seed,
            n_episodes=EPISODES - 10 * (seed == 2),
            objectives="[5FWD] [HLT] [CST]",
            size="512,128",
            level=1.0,
        )
    write_synthetic_run(root / "study", STUDY_BIN, layout="study", env="Ant", objectives="[ORG] [HLT]", n_episodes=EPISODES)
    no_params = write_synthetic_run(
        root / "study", STUDY_LEX, layout="study", env="Ant", algo="lex_dqn", objectives="[HLT,5FWD,CST]", n_episodes=EPISODES
    )
    (no_params / ".params").unlink()
    return root


@pytest.fixture(scope="module")
def loaded(runs_folder):
    return load_runs([runs_folder], jobs=2, progress=False)


def _event_file(run_root: Path) -> Path:
    return next(p for p in run_root.rglob("*tfevents*"))


# --- tags -----------------------------------------------------------------------------------------------------------


def test_parse_study_folder_names():
    weighted = parse_label(STUDY_BIN)
    assert weighted.env == "Ant"
    assert weighted.model == ("EP", "EPS", "20S", "NOB")
    assert weighted.reward == "[ORG] [HLT]"
    assert weighted.objectives == "[ORG] [HLT]"
    assert weighted.size == "256,64"
    assert weighted.hyperparams == {"n_bins": 20, "bias": False, "hidden_size": 256, "batch_size": 64}
    assert weighted.algo == "binned_dqn" and not weighted.is_lexicographic

    lex = parse_label(STUDY_LEX)
    assert lex.env == "Ant"
    assert lex.model == ("LEX", "20S", "LT-5", "SL-01")
    assert lex.reward == "[HLT,5FWD,CST]"
    assert lex.size == "512,128"
    assert lex.hyperparams == {"n_bins": 20, "loss_threshold": 0.5, "slack": 0.01, "hidden_size": 512, "batch_size": 128}
    assert lex.algo == "lex_dqn" and lex.is_lexicographic
    assert {"LEX", "LT-5", "HLT,5FWD,CST", "512,128"} <= lex.tag_set


def test_parse_label_without_bar_and_int_tag():
    tags = parse_label("Ant-v4 [LEX] [20S] [INT] [HLT,5FWD,CST] [512,128]")
    assert tags.env == "Ant-v4"
    assert tags.model == ("LEX", "20S", "INT")
    assert tags.reward == "[HLT,5FWD,CST]"
    assert tags.size == "512,128"
    assert tags.hyperparams["selection"] == "intersection"
    # a folder name made filesystem-safe by sb3_lex.common.naming.folder_name reads back as its label
    safe = parse_label("Ant-v4_LEX_20S_LT-5_SL-01__HLT,5FWD,CST_512,128")
    assert safe.label == "Ant-v4 [LEX] [20S] [LT-5] [SL-01] | [HLT,5FWD,CST] [512,128]" and safe.size == "512,128"
    assert parse_label("Ant-v4_BIN_20S__5FWD_HLT_CST_512,128").reward == "[5FWD] [HLT] [CST]"


def test_tags_from_record_and_bad_record():
    record = {
        "label": LEX_LABEL,
        "algo": "lex_dqn",
        "env": "Ant-v4",
        "seed": 3,
        "objectives": "[HLT,5FWD,CST]",
        "tags": {"model": ["LEX", "20S"], "reward": "[HLT,5FWD,CST]", "size": "[512,128]"},
        "hyperparams": {"learning_rate": 1e-4, "policy_kwargs": {"net_arch": [512, 128]}},
    }
    tags = tags_from_record(record, "folder")
    assert (tags.seed, tags.model, tags.size, tags.source) == (3, ("LEX", "20S"), "512,128", "run.json")
    fields = tags.fields()
    assert fields["learning_rate"] == 1e-4
    assert fields["policy_kwargs.net_arch"] == [512, 128]
    assert fields["model"] == "[LEX] [20S]"
    # tags missing from the record come from its label
    assert tags_from_record({"label": STUDY_BIN}, "x").model == ("EP", "EPS", "20S", "NOB")
    with pytest.raises(ValueError, match="seed"):
        tags_from_record({"label": "x", "seed": "zero"}, "x")
    with pytest.raises(ValueError, match="JSON object"):
        tags_from_record([1, 2], "x")


def test_params_files_are_parsed_never_executed(tmp_path):
    dataclass_text = tmp_path / ".params"
    dataclass_text.write_text("Params(lr=0.01, layers=[512, 128], name='a,b', inner=Net(bias=False), device=cpu)")
    assert load_params_file(dataclass_text) == {
        "lr": 0.01,
        "layers": [512, 128],
        "name": "a,b",
        "inner": {"bias": False},
        "device": "cpu",
    }
    zoo_config = tmp_path / "config.yml"
    zoo_config.write_text(
        "!!python/object/apply:collections.OrderedDict\n"
        "- - - batch_size\n    - 64\n  - - policy_kwargs\n    - dict(net_arch=[64])\n"
    )
    assert load_params_file(zoo_config) == {"batch_size": 64, "policy_kwargs": "dict(net_arch=[64])"}
    marker = tmp_path / "executed"
    evil = tmp_path / "evil.yml"
    evil.write_text(f'!!python/object/apply:os.system ["touch {marker}"]\n')
    with pytest.raises(UnsafeFileError, match="unsafe YAML"):
        load_params_file(evil)
    assert not marker.exists()
    call = tmp_path / "call.params"
    call.write_text(f"Params(x=__import__('os').system('touch {marker}'))")
    assert isinstance(load_params_file(call)["x"], str)  # kept as text, not evaluated
    assert not marker.exists()


# --- loading --------------------------------------------------------------------------------------------------------


def test_loads_both_layouts(loaded, runs_folder):
    by_label = {}
    for run in loaded.runs:
        by_label.setdefault(run.tags.label, []).append(run)
    assert {len(v) for v in by_label.values()} == {3, 1} and len(loaded.runs) == 8
    lex = by_label[LEX_LABEL][0]
    assert lex.tags.source == "run.json" and lex.tags.algo == "lex_dqn"
    assert len(lex.scalar("episode/reward")) == EPISODES
    assert np.array_equal(lex.scalar("episode/reward").index, 50 * np.arange(1, EPISODES + 1))
    assert {"episode/obj3", "episode/loss_obj1", "eval/mean_FWD", "rollout/ep_HLT_mean"} <= set(lex.scalars)
    assert lex.test_episodes is not None and len(lex.test_episodes) == 5 and lex.trajectories_path is not None
    study = by_label[STUDY_BIN][0]
    assert study.tags.source == "params + folder name"  # events in a sub-folder, tags from the session folder name
    assert study.tags.hyperparams["lr"] == 0.01 and study.tags.seed == 0
    assert study.path.name.startswith("2024-01-01")
    without_params = by_label[STUDY_LEX][0]
    assert without_params.tags.is_lexicographic
    assert any(p.kind == "no params" and str(without_params.path) == p.path for p in loaded.problems)
    assert len(lex.scalars_frame()) == sum(len(c.values) for c in lex.scalars.values())


def test_fast_reader_matches_tbparse(runs_folder):
    """The package's one reader against tbparse's SummaryReader (the reference, ~10x slower): the same scalars."""
    from tbparse import SummaryReader

    event_file = _event_file(runs_folder / "logs" / "lex_dqn" / "Ant-v4_1")
    fast = read_event_file(event_file)
    reference = SummaryReader(str(event_file), pivot=False, event_types={"scalars"}).scalars
    assert fast.problem is None and sorted(fast.scalars) == sorted(reference["tag"].unique())
    for tag, group in reference.groupby("tag", sort=False):
        expected = group.sort_values("step", kind="stable")
        np.testing.assert_array_equal(fast.scalars[tag].steps, expected["step"].to_numpy())
        np.testing.assert_allclose(fast.scalars[tag].values, expected["value"].to_numpy(), rtol=1e-6)


def test_damaged_event_files_are_reported_and_the_rest_analysed(runs_folder, tmp_path):
    root = tmp_path / "damaged"
    shutil.copytree(runs_folder / "logs", root)
    truncated = _event_file(root / "lex_dqn" / "Ant-v4_1")
    truncated.write_bytes(truncated.read_bytes()[:-7])
    corrupt = _event_file(root / "lex_dqn" / "Ant-v4_2")
    data = bytearray(corrupt.read_bytes())
    data[len(data) // 2] ^= 0xFF
    corrupt.write_bytes(bytes(data))
    empty = _event_file(root / "binned_dqn" / "Ant-v4_1")
    empty.write_bytes(b"")
    garbage = _event_file(root / "binned_dqn" / "Ant-v4_2")
    garbage.write_bytes(b"\x07not an event file at all" * 3)
    shutil.rmtree(garbage.parents[2] / "test_phase")  # nothing left to analyse in that run

    result = load_runs([root], jobs=1, progress=False)
    by_file = {p.path: p for p in result.problems}
    assert by_file[str(truncated)].kind == "truncated event file" and by_file[str(truncated)].severity == "trimmed"
    assert by_file[str(corrupt)].kind == "corrupt event file" and by_file[str(corrupt)].severity == "trimmed"
    assert by_file[str(empty)].kind == "empty event file" and by_file[str(empty)].severity == "skipped"
    assert by_file[str(garbage)].kind == "corrupt event file" and by_file[str(garbage)].severity == "skipped"
    names = {run.name for run in result.runs}
    # the run with an empty event file keeps its test phase; the one with garbage and nothing else is left out
    assert names == {"lex_dqn/Ant-v4_1", "lex_dqn/Ant-v4_2", "lex_dqn/Ant-v4_3", "binned_dqn/Ant-v4_1", "binned_dqn/Ant-v4_3"}
    assert next(r for r in result.runs if r.name == "binned_dqn/Ant-v4_1").scalars == {}
    assert [p.path for p in result.problems if p.kind == "no scalars"] == [str(garbage.parents[2])]
    trimmed = next(r for r in result.runs if r.name == "lex_dqn/Ant-v4_1")
    assert EPISODES - 1 <= len(trimmed.scalar("episode/length")) < EPISODES + 1  # the cut record's episode lost at most
    damaged = next(r for r in result.runs if r.name == "lex_dqn/Ant-v4_2")
    assert 0 < len(damaged.scalar("episode/reward")) < EPISODES  # kept what came before the damage
    # the report still runs, and shows every problem
    options = ReportOptions(metrics=["episode/reward"], formats=["png"], reps=200, max_paths=0)
    report = write_report(result, tmp_path / "out", options, jobs=1)
    page = (tmp_path / "out" / "report.html").read_text()
    for problem in report.problems:
        assert html.escape(problem.path) in page
    assert "truncated event file" in page and "corrupt event file" in page and "empty event file" in page


def test_unsafe_zoo_config_is_reported_not_loaded(runs_folder, tmp_path):
    run = tmp_path / "Ant-v4_1"
    shutil.copytree(runs_folder / "logs" / "lex_dqn" / "Ant-v4_1", run)
    (run / "run.json").unlink()
    marker = tmp_path / "executed"
    (run / "Ant-v4").mkdir()
    (run / "Ant-v4" / "config.yml").write_text(f'!!python/object/apply:os.system ["touch {marker}"]\n')
    result = load_runs([run], jobs=1, progress=False)
    assert [p.kind for p in result.problems] == ["unsafe params"] and not marker.exists()
    assert len(result.runs) == 1 and result.runs[0].tags.source == "folder name"
    # rl_zoo3's own config.yml is read with the one extra tag it needs
    (run / "Ant-v4" / "config.yml").write_text("!!python/object/apply:collections.OrderedDict\n- - - batch_size\n    - 32\n")
    loaded_run = load_runs([run], jobs=1, progress=False).runs[0]
    assert loaded_run.tags.hyperparams["batch_size"] == 32 and loaded_run.tags.source == "params + folder name"


# --- selection, grouping, ranking -----------------------------------------------------------------------------------


def test_select_and_group(loaded):
    runs = loaded.runs
    assert {r.tags.label for r in select_runs(runs, ["algo=lex_dqn"])} == {LEX_LABEL, STUDY_LEX}
    assert {r.tags.label for r in select_runs(runs, tags=["LEX", "LT-5"])} == {STUDY_LEX}
    assert {r.tags.label for r in select_runs(runs, ["batch_size>=128", "env=Ant-v4"])} == {LEX_LABEL, BIN_LABEL}
    assert {r.tags.label for r in select_runs(runs, ["label=Ant [[]EP*"])} == {STUDY_BIN}
    assert len(select_runs(runs, ["seed!=0"])) == 4
    with pytest.raises(ValueError, match="no run has the key 'nonsense'"):
        select_runs(runs, ["nonsense=1"])
    with pytest.raises(ValueError, match="cannot parse"):
        select_runs(runs, ["algo"])

    groups, problems = group_runs(runs)
    assert sorted((g.name, len(g.runs), g.kind) for g in groups) == sorted(
        [
            (LEX_LABEL, 3, "lexicographic"),
            (BIN_LABEL, 3, "scalar"),
            (STUDY_BIN, 1, "scalar"),
            (STUDY_LEX, 1, "lexicographic"),
        ]
    )
    assert problems == []
    by_env, _ = group_runs(runs, ["env", "algo"])
    assert sorted(len(g.runs) for g in by_env) == [1, 1, 3, 3]
    # a run without the key is left out and reported, never merged into a group of unknowns
    by_lr, problems = group_runs(runs, ["lr"])
    assert [len(g.runs) for g in by_lr] == [1] and len(problems) == 7 and {p.kind for p in problems} == {"not grouped"}
    with pytest.raises(ValueError, match="to group by"):
        group_runs(runs, ["nonsense"])


def test_ranking_order(loaded):
    report = analyse(loaded.runs, options=ReportOptions(metrics=FAST_METRICS, reps=200))
    assert report.rank_metric == "test_phase/return"
    finals = report.runs_table["final"].to_numpy()
    assert np.all(np.diff(finals) <= 0) and list(report.runs_table["rank"]) == list(range(1, 9))
    assert set(report.runs_table["group"].iloc[:3]) == {LEX_LABEL}  # level 2 beats level 1
    group_order = [g.name for g, _ in report.scores["test_phase/return"]]
    assert group_order[0] == LEX_LABEL
    by_max = analyse(loaded.runs, options=ReportOptions(metrics=FAST_METRICS, rank_stat="max", reps=200)).runs_table
    assert np.all(np.diff(by_max["max"].to_numpy()) <= 0)
    # a loss ranks lowest first
    losses = analyse(loaded.runs, options=ReportOptions(metrics=["episode/loss_obj1"], rank_by="episode/loss_obj1", reps=200))
    values = losses.runs_table["final"].dropna().to_numpy()
    assert len(values) == 4 and np.all(np.diff(values) >= 0)
    with pytest.raises(ValueError, match="rank metric 'test/none'"):
        analyse(loaded.runs, options=ReportOptions(rank_by="test/none"))


# --- statistics -----------------------------------------------------------------------------------------------------


def test_iqm_and_intervals_against_hand_computed_cases():
    assert interquartile_mean([1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert interquartile_mean([0, 0, 0, 4]) == 0.0
    # IQM of a resample of [0, 0, 0, 4] is 0 with k <= 1 fours (P = 0.738), 2 with k = 2 (0.211), 4 with k >= 3 (0.051):
    # the 2.5% quantile is 0 and the 97.5% quantile is 4
    assert bootstrap_interval([0, 0, 0, 4], "iqm", reps=4000) == (0.0, 4.0)
    # mean of a resample of [0, 0, 3] is the number of 3s drawn: P(3) = 1/27 = 0.037 > 2.5%, so the interval is [0, 3]
    assert bootstrap_interval([0, 0, 3], "mean", reps=4000) == (0.0, 3.0)
    # a narrow hand-checkable case: the interval of the mean of many scores is about mean -+ 1.96 sd / sqrt(n)
    scores = np.random.default_rng(1).normal(10.0, 2.0, size=400)
    low, high = bootstrap_interval(scores, "mean", reps=4000)
    half = 1.96 * scores.std() / math.sqrt(len(scores))
    assert low == pytest.approx(scores.mean() - half, abs=0.05) and high == pytest.approx(scores.mean() + half, abs=0.05)
    # strata are resampled separately: with two constant strata, the mean cannot move
    assert bootstrap_interval([1, 1, 5, 5], "mean", strata=["a", "a", "b", "b"]) == (3.0, 3.0)
    single = aggregate_scores([7.0], ["only"])
    assert single.n == 1 and single.iqm == 7.0 and all(math.isnan(v) for v in (*single.iqm_ci, *single.mean_ci))
    with pytest.raises(ValueError, match="unknown statistic"):
        bootstrap_interval([1, 2], "mode")


def test_probability_of_improvement():
    assert probability_of_improvement([5, 6, 7], [1, 2, 3]) == (1.0, 1.0, 1.0)
    assert probability_of_improvement([1, 2, 3], [1, 2, 3])[0] == 0.5
    assert probability_of_improvement([4.0], [1.0, 2.0])[0] == 1.0
    assert all(math.isnan(v) for v in probability_of_improvement([4.0], [1.0, 2.0])[1:])  # one run: no interval
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=80), rng.normal(size=80)
    p, low, high = probability_of_improvement(x, y, reps=1000)
    assert p == pytest.approx(0.5, abs=0.1) and low < 0.5 < high
    u = scipy.stats.mannwhitneyu(x, y, alternative="greater").statistic
    assert p == pytest.approx(u / (len(x) * len(y)))


def test_curves_trimmed_to_common_length_and_single_run_without_band(loaded):
    groups, _ = group_runs(loaded.runs)
    binned = next(g for g in groups if g.name == BIN_LABEL)
    stats = curve_statistics(binned.runs, "episode/reward", points=20)
    assert stats.n == 3 and stats.x[-1] == 50 * (EPISODES - 10)  # the shortest run ends there
    assert set(stats.trimmed) == {"logs/binned_dqn/Ant-v4_1", "logs/binned_dqn/Ant-v4_2"}
    assert (
        np.all(stats.low <= stats.mean + 1e-12) and np.all(stats.mean <= stats.high + 1e-12) and np.any(stats.high > stats.low)
    )
    single = curve_statistics([next(g for g in groups if g.name == STUDY_BIN).runs[0]], "episode/reward", points=20)
    assert single.n == 1 and np.all(np.isnan(single.low))
    # runs that do not overlap (a continued run logged to another folder) are never extrapolated into each other
    early = Run(Path("a"), "early", parse_label("x"), {"m": Curve(np.arange(0, 1000, 10), np.ones(100))})
    late = Run(Path("b"), "late", parse_label("x"), {"m": Curve(np.arange(2000, 3000, 10), np.full(100, 3.0))})
    disjoint = curve_statistics([early, late], "m", points=31)
    assert disjoint.x[0] == 0 and disjoint.x[-1] == 2990
    assert np.all(disjoint.mean[disjoint.x < 950] == 1.0) and np.all(disjoint.mean[disjoint.x > 2050] == 3.0)
    assert np.all(np.isnan(disjoint.low))  # never two runs at one x: no band
    report = analyse(loaded.runs, options=ReportOptions(metrics=FAST_METRICS, reps=200))
    unequal = [p for p in report.problems if p.kind == "unequal length"]
    assert len(unequal) == 1 and unequal[0].path == BIN_LABEL and unequal[0].severity == "trimmed"


def test_figure_has_one_line_per_group_and_bands_only_for_several_runs(loaded):
    report = analyse(loaded.runs, options=ReportOptions(metrics=["episode/reward"], reps=200))
    series = [(g.name, s) for g, s in report.curves["episode/reward"]]
    fig, ax = plt.subplots()
    draw_curves(ax, "episode/reward", series, group_colors([name for name, _ in series]), "steps")
    labels = [line.get_label() for line in ax.lines]
    assert sorted(labels) == sorted(
        [f"{LEX_LABEL} (n=3)", f"{BIN_LABEL} (n=3)", f"{STUDY_BIN} (1 run, no interval)", f"{STUDY_LEX} (1 run, no interval)"]
    )
    assert sum(isinstance(c, PolyCollection) for c in ax.collections) == 2
    lex_line = next(line for line in ax.lines if line.get_label().startswith(LEX_LABEL))
    assert lex_line.get_ydata()[-1] > 10  # the LexDQN return rises to about 14: level 2 times the weights 1 + 5 + 1
    plt.close(fig)


# --- the whole report -----------------------------------------------------------------------------------------------


def test_report_command_writes_everything(runs_folder, tmp_path, capsys):
    out = tmp_path / "report"
    argv = [str(runs_folder), "-o", str(out), "--metrics", *FAST_METRICS, "--reps", "300", "--no-progress", "--jobs", "2"]
    assert report_main(argv) == 0
    assert "8 runs in 4 groups" in capsys.readouterr().out
    for metric in ("episode-reward", "episode-FWD", "test_phase-return", "sheet"):
        assert (out / "figures" / f"{metric}.png").stat().st_size > 1000
        assert (out / "figures" / f"{metric}.svg").read_text().lstrip().startswith("<?xml")
    assert len(list((out / "paths").glob("*.png"))) == 4
    for table in ("runs", "groups", "improvement", "problems"):
        assert (out / "tables" / f"{table}.csv").is_file() and (out / "tables" / f"{table}.md").read_text().startswith("# ")
    page = (out / "report.html").read_text()
    for group in (LEX_LABEL, BIN_LABEL, STUDY_BIN, STUDY_LEX):
        assert html.escape(group) in page
    assert "http://" not in page.replace("http://www.w3.org", "") and "https://" not in page  # nothing fetched
    assert page.count("data:image/png;base64,") == 3 + 1 + 4  # metric figures, sheet, paths
    summary = json.loads((out / "summary.json").read_text())
    assert {g["name"] for g in summary["groups"]} == {LEX_LABEL, BIN_LABEL, STUDY_BIN, STUDY_LEX}
    improvement = pd.read_csv(out / "tables" / "improvement.csv")
    # the LexDQN group beats the scalar one of the same env on each of its objectives, HLT, FWD, CST, every time
    rows = improvement[improvement["lexicographic"] == LEX_LABEL]
    assert list(rows["scalar"]) == [BIN_LABEL] * 3 and list(rows["objective"]) == ["HLT", "FWD", "CST"]
    assert (rows[["probability", "low", "high"]] == 1.0).all().all()
    # the study's runs compare among themselves (env "Ant"), on the one objective both have
    study = improvement[improvement["lexicographic"] == STUDY_LEX]
    assert list(study["objective"]) == ["HLT"] and study["low"].isna().all()  # one run each: no interval
    assert "(1 run)" in (out / "tables" / "groups.md").read_text()


def test_report_command_rejects_bad_options(runs_folder, tmp_path, capsys):
    assert report_main([str(runs_folder), "-o", str(tmp_path / "x"), "--where", "colour=red", "--no-progress"]) == 2
    assert "no run has the key 'colour'" in capsys.readouterr().err
    assert report_main([str(runs_folder), "-o", str(tmp_path / "x"), "--final-fraction", "0", "--no-progress"]) == 2
    assert not (tmp_path / "x").exists()


def test_point_estimates_match_rliable():
    """rliable's metrics (runs x tasks matrices, one task here) as the cross-check of the IQM, the mean and the
    probability of improvement."""
    metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(3)
    cases = [([3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0], [2.0, 7.0, 1.0, 8.0]), ([1.0, 1.0, 2.0], [1.0, 2.0, 2.0, 3.0])]
    cases.append((list(rng.normal(size=13)), list(rng.normal(0.3, size=7))))
    for scores, other in cases:
        x, y = np.asarray(scores).reshape(-1, 1), np.asarray(other).reshape(-1, 1)
        stats = aggregate_scores(scores, reps=100)
        assert stats.iqm == pytest.approx(metrics.aggregate_iqm(x)) == interquartile_mean(scores)
        assert stats.mean == pytest.approx(metrics.aggregate_mean(x))
        point = probability_of_improvement(scores, other, reps=100)[0]
        assert point == pytest.approx(metrics.probability_of_improvement(x, y))
    assert interquartile_mean(cases[0][0]) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0]))  # the middle four of eight


def test_the_html_page_renders_plain_data():
    from sb3_lex.analysis.html import GroupCard, Page, ProblemRow, RunRow, render_html

    card = GroupCard("lex <1>", "lexicographic", {"algo": "lex_dqn"}, "[HLT,FWD]", [RunRow("r1", 0, "run.json", ("gap",))],
                     end_step=100, rank_scores="IQM 1 [0, 2], mean 1")  # fmt: skip
    page = Page("2 runs", [ProblemRow("skipped", "no params", "a/b", "left out")], [card], rank_metric="test_phase/FWD")
    text = render_html(page)
    assert "lex &lt;1&gt;" in text and "<h3>Reward [HLT,FWD]</h3>" in text and "1 skipped" in text
    assert "<p>test_phase/FWD: IQM 1 [0, 2], mean 1</p>" in text and "common end step: 100" in text
    assert "No comparison" in text and '<td class="warn">gap</td>' in text and "<p>No figures.</p>" in text


# --- the tables a person reads: no repeated column, no None / nan --------------------------------------------------


class _Tables(HTMLParser):
    """The tables of an HTML page: (header cells, body cells) each, and the text of the heading before each."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[dict] = []
        self.heading = ""
        self._cell: list[str] | None = None
        self._in_heading = False

    def handle_starttag(self, tag, attrs):
        if tag in ("h2", "h3"):
            self._in_heading, self.heading = True, ""
        elif tag == "table":
            self.tables.append({"heading": self.heading, "headers": [], "cells": []})
        elif tag in ("td", "th") and self.tables:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("h2", "h3"):
            self._in_heading = False
        elif tag in ("td", "th") and self._cell is not None:
            self.tables[-1]["headers" if tag == "th" else "cells"].append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        if self._in_heading:
            self.heading += data
        if self._cell is not None:
            self._cell.append(data)


def html_tables(page: str) -> list[dict]:
    parser = _Tables()
    parser.feed(page)
    return parser.tables


def markdown_tables(text: str) -> list[tuple[list[str], list[list[str]]]]:
    """(header, rows) of each Markdown table (pipes escaped as \\| stay in their cell)."""
    tables, lines = [], [line for line in text.splitlines()]
    for i, line in enumerate(lines):
        if line.startswith("|---") and i > 0:
            split = lambda row: [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", row)[1:-1]]  # noqa: E731
            body = []
            for row in lines[i + 1 :]:
                if not row.startswith("|"):
                    break
                body.append(split(row))
            tables.append((split(lines[i - 1]), body))
    return tables


MISSING_TEXTS = {"None", "nan", "NaN", "<NA>", "NaT", ""}


def assert_no_missing_text(cells: list[str], where: str) -> None:
    bad = [cell for cell in cells if cell in MISSING_TEXTS or re.search(r"\b(None|nan|NaN)\b", cell)]
    assert not bad, f"{where}: cells {bad[:5]}"


@pytest.fixture(scope="module")
def session_report(tmp_path_factory):
    """The original study's session layout (events and .params in <label>/): each run named by its label, and runs
    that log no episode/* keys (no episode count)."""
    root = tmp_path_factory.mktemp("sessions")
    for label, algo, objectives, level in (
        (STUDY_BIN, "binned_dqn", "[ORG] [HLT]", 1.0),
        (STUDY_LEX, "lex_dqn", "[HLT,5FWD,CST]", 2.0),
    ):
        write_synthetic_run(root / "study", label, layout="session", env="Ant", algo=algo, objectives=objectives,
                            n_episodes=EPISODES, level=level, per_episode=False)  # fmt: skip
    out = root / "report"
    report = write_report([root / "study"], out, ReportOptions(reps=200, formats=["png"], max_paths=2), jobs=1, progress=False)
    return report, out


def test_session_layout_runs_are_named_like_their_group(session_report):
    report, out = session_report
    table = report.runs_table
    # the data keep every column (runs.csv too): each run is its own group, and no run has an episode count
    assert list(table["run"]) == list(table["group"]) and set(table["run"]) == {STUDY_BIN, STUDY_LEX}
    assert table["episodes"].isna().all()
    assert {"run", "group", "episodes"} <= set(pd.read_csv(out / "tables" / "runs.csv").columns)


def assert_runs_named_by_their_own_part(header: list[str], rows: list[list[str]], where: str) -> None:
    """The run column of a runs table a person reads names each run within its group: never its group's label again."""
    assert "run" in header and "group" in header and len(header) == len(set(header)), f"{where}: {header}"
    for row in rows:
        run, group = row[header.index("run")], row[header.index("group")]
        assert run and group not in run and run != group, f"{where}: run {run!r} of group {group!r}"
    named = [(row[header.index("group")], row[header.index("run")]) for row in rows]
    assert len(set(named)) == len(named), f"{where}: two runs of a group named alike: {named}"


def html_runs_table(page: str) -> tuple[list[str], list[list[str]]]:
    [runs] = [table for table in html_tables(page) if table["heading"].startswith("Runs by")]
    width = len(runs["headers"])
    return runs["headers"], [runs["cells"][i : i + width] for i in range(0, len(runs["cells"]), width)]


def test_runs_markdown_names_session_runs_by_their_seed_and_has_no_missing_text(session_report):
    _, out = session_report
    [(header, rows)] = markdown_tables((out / "tables" / "runs.md").read_text(encoding="utf-8"))
    assert len(rows) == 2 and all(len(row) == len(header) for row in rows)
    # a session run's folder is its label: its seed names it, its label is in the group column, once
    assert_runs_named_by_their_own_part(header, rows, "runs.md")
    assert [row[header.index("run")] for row in rows] == ["seed 0", "seed 0"]
    assert {row[header.index("group")] for row in rows} == {STUDY_BIN, STUDY_LEX}
    assert [row[header.index("episodes")] for row in rows] == ["\u2014", "\u2014"]  # an em dash, not None
    for name in ("runs", "groups", "improvement", "problems"):
        for _, rows in markdown_tables((out / "tables" / f"{name}.md").read_text(encoding="utf-8")):
            assert_no_missing_text([cell for row in rows for cell in row], f"{name}.md")


def test_report_page_names_session_runs_by_their_seed_and_has_no_missing_text(session_report):
    _, out = session_report
    page = (out / "report.html").read_text(encoding="utf-8")
    headers, rows = html_runs_table(page)
    assert_runs_named_by_their_own_part(headers, rows, "the page's runs table")
    assert [row[headers.index("episodes")] for row in rows] == ["\u2014", "\u2014"]
    for table in html_tables(page):
        assert_no_missing_text(table["cells"], f"table under {table['heading']!r}")


def test_runs_table_names_each_run_by_its_own_part(runs_folder, tmp_path):
    out = tmp_path / "report"
    report = write_report([runs_folder], out, ReportOptions(metrics=FAST_METRICS, reps=100, formats=["png"], max_paths=0),
                          jobs=1, progress=False)  # fmt: skip
    [(header, rows)] = markdown_tables((out / "tables" / "runs.md").read_text(encoding="utf-8"))
    assert header[:3] == ["rank", "run", "group"]
    assert_no_missing_text([cell for row in rows for cell in row], "runs.md")
    assert_runs_named_by_their_own_part(header, rows, "runs.md")
    by_group: dict[str, set[str]] = {}
    for row in rows:
        by_group.setdefault(row[header.index("group")], set()).add(row[header.index("run")])
    # the package's layout: the run's folder (not named by the label); the study's: its timestamp folder
    assert by_group[LEX_LABEL] == {"logs/lex_dqn/Ant-v4_1", "logs/lex_dqn/Ant-v4_2", "logs/lex_dqn/Ant-v4_3"}
    assert by_group[STUDY_LEX] == by_group[STUDY_BIN] == {"2024-01-01_12-00-00"}
    # the study run without params has no seed: an em dash
    assert next(row[header.index("seed")] for row in rows if row[header.index("group")] == STUDY_LEX) == "\u2014"
    # runs.csv keeps each run's whole name
    assert set(pd.read_csv(out / "tables" / "runs.csv")["run"]) == {run.name for run in report.runs}
    page = (out / "report.html").read_text(encoding="utf-8")
    assert_runs_named_by_their_own_part(*html_runs_table(page), "the page's runs table")
    assert "<td>2024-01-01_12-00-00</td>" in page and f"<td>study/{html.escape(STUDY_LEX)}/" not in page  # cards too
    for table in html_tables(page):
        assert_no_missing_text(table["cells"], f"table under {table['heading']!r}")


def test_readable_runs_table_names_runs_within_their_group():
    from sb3_lex.analysis.tables import readable_runs_table, run_part
    from sb3_lex.common.naming import folder_name

    assert run_part(f"study/{STUDY_LEX}/2024-01-01_12-00-00/tb", STUDY_LEX, 0) == "2024-01-01_12-00-00/tb"
    assert run_part(f"sessions/{STUDY_LEX}", STUDY_LEX, 2) == "seed 2" and run_part(STUDY_LEX, STUDY_LEX, 0) == "seed 0"
    assert run_part(f"main/{folder_name(LEX_LABEL)}", LEX_LABEL, 3) == "seed 3"  # the label made a folder name
    assert run_part("logs/Ant-v4_1", LEX_LABEL, 0) == "logs/Ant-v4_1"  # a folder not named by the label
    runs = [f"a/{LEX_LABEL}/x", f"b/{LEX_LABEL}/x", f"b/{LEX_LABEL}/y", STUDY_BIN]
    frame = pd.DataFrame({"run": runs, "group": [LEX_LABEL] * 3 + [STUDY_BIN], "seed": [0, 1, 2, None]})
    # two runs of a group with the same part keep their whole names; a run named by its label, without a seed, is
    # named by its label, and the group column, then only a repeat of the run column, goes
    assert list(readable_runs_table(frame)["run"]) == [f"a/{LEX_LABEL}/x", f"b/{LEX_LABEL}/x", "y", STUDY_BIN]
    assert list(readable_runs_table(frame.iloc[3:])) == ["run", "seed"]
    assert list(readable_runs_table(frame.iloc[1:3])["run"]) == ["x", "y"]


def test_cell_text_and_repeated_columns():
    from sb3_lex.analysis.cells import MISSING, cell_text, drop_repeated_columns
    from sb3_lex.analysis.tables import interval_text

    for missing in (None, float("nan"), np.nan, np.float32("nan"), pd.NA, pd.NaT, "None", "nan", "NaN", "", "  "):
        assert cell_text(missing) == MISSING == "\u2014", missing
    assert [cell_text(v) for v in (3.0, 1234567.0, 0.123456, np.int64(5), 2.5e-7, True, "[HLT]")] == [
        "3", "1234567", "0.1235", "5", "2.5e-07", "True", "[HLT]"
    ]  # fmt: skip
    assert interval_text(float("nan"), float("nan"), float("nan"), 3) == MISSING
    assert interval_text(2.0, float("nan"), 3.0, 2) == "2"
    frame = pd.DataFrame({"run": ["a", "b"], "group": ["a", "b"], "seed": [1, 2], "rank": [1, 2]})
    assert list(drop_repeated_columns(frame, ["group"]).columns) == ["run", "seed", "rank"]
    assert list(drop_repeated_columns(frame.assign(group=["a", "c"]), ["group"]).columns) == ["run", "group", "seed", "rank"]
    assert list(drop_repeated_columns(frame, []).columns) == ["run", "group", "seed", "rank"]  # equal numbers stay
    with pytest.raises(KeyError, match="no column 'colour'"):
        drop_repeated_columns(frame, ["colour"])


# --- videos in the report -------------------------------------------------------------------------------------------


def _write_gif(path: Path, frames: int = 3, size: tuple[int, int] = (32, 24)) -> Path:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.new("RGB", size, (40 * i, 120, 200)) for i in range(frames)]
    images[0].save(path, save_all=True, append_images=images[1:], duration=100, loop=0)
    return path


def _write_mp4(path: Path) -> Path:
    import imageio.v2 as imageio

    frames = [np.full((32, 32, 3), 30 * i, dtype=np.uint8) for i in range(6)]
    imageio.mimwrite(str(path), frames, fps=5, codec="libx264", macro_block_size=1)
    return path


def test_report_shows_the_videos_of_the_runs_and_the_input(tmp_path):
    runs = tmp_path / "runs"
    lex = write_synthetic_run(runs, LEX_LABEL, algo="lex_dqn", objectives="[HLT,5FWD,CST]", n_episodes=20, test_episodes=0)
    gif = _write_gif(lex / "videos" / "walk.gif")
    mp4 = _write_mp4(runs / "side_by_side.mp4")  # in the input, outside every run
    options = ReportOptions(metrics=["episode/reward"], reps=50, formats=["png"], max_paths=0)
    out = runs / "report"  # inside the input, as sb3-lex benchmark writes it
    write_report([runs], out, options, jobs=1, progress=False)
    page = (out / "report.html").read_text(encoding="utf-8")
    assert page.count("data:image/gif;base64,") == 1 and page.count('src="data:video/mp4;base64,') == 1
    assert f"run {lex.name}" in page and "walk.gif" in page and "side_by_side.mp4" in page and "Videos (2)" in page
    summary = json.loads((out / "summary.json").read_text())
    assert [(Path(v["path"]).name, v["run"], v["inline"]) for v in summary["videos"]] == [
        ("walk.gif", lex.name, True), ("side_by_side.mp4", None, True)
    ]  # fmt: skip

    # larger than the inline limit: copied next to the page and linked; a video below the output is never taken
    _write_gif(out / "old" / "copy.gif")
    write_report([runs], out, dataclasses.replace(options, inline_video_mb=0), jobs=1, progress=False)
    page = (out / "report.html").read_text(encoding="utf-8")
    summary = json.loads((out / "summary.json").read_text())
    assert [v["inline"] for v in summary["videos"]] == [False, False] and "copy.gif" not in page
    for video in summary["videos"]:
        assert (out / video["copy"]).read_bytes() == Path(video["path"]).read_bytes()
        assert f'href="{video["copy"]}"' in page
    assert gif.is_file() and mp4.is_file()
    # --no-videos leaves them out
    argv = [str(runs), "-o", str(tmp_path / "plain"), "--metrics", "episode/reward", "--reps", "50", "--formats", "png",
            "--max-paths", "0", "--no-videos", "--no-progress", "--jobs", "1"]  # fmt: skip
    assert report_main(argv) == 0
    plain = (tmp_path / "plain" / "report.html").read_text(encoding="utf-8")
    assert "Videos (0)" in plain and "data:image/gif" not in plain and "sb3-lex gif" in plain

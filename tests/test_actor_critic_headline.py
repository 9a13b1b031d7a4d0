"""The actor-critic study's headline (benchmarks/actor_critic_headline.py): its bars, and the recorded runs."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
spec = importlib.util.spec_from_file_location("actor_critic_headline", ROOT / "benchmarks" / "actor_critic_headline.py")
actor_critic_headline = importlib.util.module_from_spec(spec)
spec.loader.exec_module(actor_critic_headline)


def _run(
    folder: Path, name: str, length: float, fwd: float | None = None, cst: float | None = None, reward: float = 2600.0
) -> None:
    summary = {"n_episodes": 20, "mean_ep_length": length, "cutoffs": {"terminated": 0, "time_limit": 20}}
    if fwd is None:  # Ant's own reward: no components
        summary["mean_reward"] = reward
    else:
        summary.update(mean_reward=5 * fwd + length + cst, mean_FWD=fwd, mean_HLT=length, mean_CST=cst)
    (folder / name / "test_phase").mkdir(parents=True)
    (folder / name / "test_phase" / "summary.json").write_text(json.dumps(summary))
    (folder / name / "run.json").write_text(json.dumps({"grid": str(folder.resolve() / "grid.yml")}))
    (folder / name / "replay_buffer.pkl").write_bytes(b"large")


def test_the_bars_of_a_small_study(tmp_path: Path) -> None:
    for seed in range(3):
        _run(tmp_path, f"scalar_5FWD_HLT_CST__s{seed}", 1000, fwd=1000 + 100 * seed, cst=-1000)
        _run(tmp_path, f"lex_5FWD-HLT-CST__s{seed}", 950, fwd=1150, cst=-700)
        _run(tmp_path, f"lex_HLT-5FWD-CST__s{seed}", 990 - seed, fwd=500, cst=-300)
    _run(tmp_path, "lex_health_optimum_HLT-5FWD-CST__s0", 1000, fwd=600, cst=-500)
    _run(tmp_path, "lex_tianshou_HLT-5FWD-CST__s0", 985, fwd=400, cst=-400)
    _run(tmp_path, "check_ENV__s0", 1000)
    _run(tmp_path, "check_tianshou_ENV__s0", 1000, reward=2400)
    results = actor_critic_headline.study_headline.headline(
        actor_critic_headline.study_headline.run_scores(tmp_path, actor_critic_headline.GROUPS), actor_critic_headline.GROUPS
    )
    # Ant's own reward has no FWD: no row in the table, the check in the bars
    groups = list(actor_critic_headline.GROUPS.values())
    assert list(results["groups"]) == [
        *groups[:3],
        "LexSAC `[HLT,5FWD,CST]`, health's optimum",
        "LexSAC `[HLT,5FWD,CST]`, Tianshou's settings",
    ]
    assert results["improvement"]["LexSAC `[5FWD,HLT,CST]`"]["CST"][0] == 1.0
    met = {name: value[2] for name, value in actor_critic_headline.bars(results)["bars"].items()}
    assert met == {
        "SAC on Ant's reward: return >= 2500": True,
        "SAC on Ant's reward, Tianshou's settings: return >= 2500": False,  # 2400
        "FWD first: FWD >= SAC's": True,  # 1150 against 1100
        "FWD first: CST at least 20% lower (>= 0.8 x SAC's)": True,  # -700 against -800
        "FWD first: length >= 900": True,
        "health first: length >= 980": True,  # 989
        "health first: FWD >= half SAC's": False,  # 500 against 550
        "health first, health's optimum: length >= 980": True,  # the one run's 1000 (FWD first has none)
        "health first, health's optimum: FWD >= half SAC's": True,  # 600 against 550
        "health first, Tianshou's settings: length >= 980": True,  # 985
        "health first, Tianshou's settings: FWD >= half SAC's": False,  # 400 against 550
    }
    copied = actor_critic_headline.record_runs(tmp_path, tmp_path / "record")
    assert len(copied) == 13 and not list((tmp_path / "record").rglob("*.pkl"))
    check = json.loads((tmp_path / "record" / "check_ENV__s0" / "run.json").read_text())
    assert check == {"grid": "runs/actor_critic/grid.yml"}  # the machine's folder not written


@pytest.mark.skipif(not actor_critic_headline.RESULTS.is_file(), reason="the study has no recorded results yet")
def test_the_recorded_results_are_the_recorded_runs() -> None:
    """benchmarks/actor_critic_results.json and its CSV (the docs' table) follow from the run files kept beside them."""
    recorded = json.loads(actor_critic_headline.RESULTS.read_text())
    runs = actor_critic_headline.study_headline.run_scores(actor_critic_headline.RECORD, actor_critic_headline.GROUPS)
    results = actor_critic_headline.study_headline.headline(runs, actor_critic_headline.GROUPS)
    assert json.loads(json.dumps(results))["groups"] == recorded["groups"]
    assert actor_critic_headline.CSV.read_text() == actor_critic_headline.study_headline.csv_table(results)


def test_the_headline_adds_the_recorded_runs_to_the_folders(tmp_path: Path) -> None:
    """Runs finished on earlier machines (recorded) count beside the folder's; the folder's own run wins."""
    record, study = tmp_path / "record", tmp_path / "study"
    _run(record, "scalar_5FWD_HLT_CST__s0", 600, fwd=1000, cst=-1000)
    _run(record, "lex_5FWD-HLT-CST__s0", 600, fwd=1000, cst=-1000)
    _run(study, "lex_5FWD-HLT-CST__s0", 700, fwd=1100, cst=-900)
    _run(study, "lex_HLT-5FWD-CST__s0", 800, fwd=900, cst=-800)
    runs = actor_critic_headline.study_runs(study, record)
    assert {name: run["length"] for name, run in runs.items()} == {
        "scalar_5FWD_HLT_CST__s0": 600,
        "lex_5FWD-HLT-CST__s0": 700,
        "lex_HLT-5FWD-CST__s0": 800,
    }

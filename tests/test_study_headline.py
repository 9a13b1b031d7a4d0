"""The study's headline (benchmarks/study_headline.py): its statistics, and the README's table against the record."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
spec = importlib.util.spec_from_file_location("study_headline", ROOT / "benchmarks" / "study_headline.py")
study_headline = importlib.util.module_from_spec(spec)
spec.loader.exec_module(study_headline)


def _run(folder: Path, name: str, fwd: float, cst: float, length: float, time_limit: int) -> None:
    summary = {"n_episodes": 20, "mean_reward": 5 * fwd + length + cst, "mean_FWD": fwd, "mean_HLT": length,
               "mean_CST": cst, "mean_ep_length": length,
               "cutoffs": {"terminated": 20 - time_limit, "time_limit": time_limit}}  # fmt: skip
    (folder / name / "test_phase").mkdir(parents=True)
    (folder / name / "test_phase" / "summary.json").write_text(json.dumps(summary))


def test_the_headline_of_a_small_study(tmp_path: Path) -> None:
    for seed, (fwd, cst) in enumerate([(100, -400), (200, -500), (150, -450)], start=20):
        _run(tmp_path, f"scalar_5FWD_HLT_CST__s{seed}", fwd, cst, 800, 10)
        _run(tmp_path, f"lex_5FWD-HLT-CST__s{seed}", fwd + 300, cst / 2, 1000, 20)
    _run(tmp_path, "lex_HLT-5FWD-CST__s20", 50, -100, 1000, 20)
    (tmp_path / "report").mkdir()  # not a run
    results = study_headline.headline(study_headline.run_scores(tmp_path))
    scalar, fwd_first = results["groups"]["BinnedDQN `5FWD+HLT+CST`"], results["groups"]["LexDQN `[5FWD,HLT,CST]`"]
    assert scalar["n"] == 3 and scalar["seeds"] == [20, 21, 22]
    assert scalar["FWD"][0] == pytest.approx(150) and scalar["FWD"][1] <= 150 <= scalar["FWD"][2]
    assert fwd_first["ended early"][0] == 0 and scalar["ended early"][0] == 10
    # every FWD-first run walks further, costs less and lasts longer: P(improvement) 1
    odds = results["improvement"]["LexDQN `[5FWD,HLT,CST]`"]
    assert odds["FWD"][0] == odds["CST"][0] == odds["length"][0] == odds["ended early"][0] == 1.0
    # one run: its value, no interval
    health_first = results["groups"]["LexDQN `[HLT,5FWD,CST]`"]
    assert health_first["n"] == 1 and health_first["FWD"][0] == 50 and "[" not in study_headline._cell(*health_first["FWD"])
    table = study_headline.markdown_table(results)
    assert table.splitlines()[2].startswith("| BinnedDQN `5FWD+HLT+CST` | 3 | 150 [") and "| 1.00" in table


@pytest.mark.parametrize("path", study_headline.SHOWN_IN, ids=lambda path: path.name)
def test_the_readme_and_results_md_show_the_recorded_results(path: Path) -> None:
    shown = study_headline.shown_table(path.read_text())
    if not study_headline.RESULTS.is_file():
        assert shown == "Not in yet: the study's runs are under way."
        return
    results = json.loads(study_headline.RESULTS.read_text())
    assert shown == study_headline.markdown_table(results)
    assert study_headline.CSV.read_text() == study_headline.csv_table(results)


def test_the_docs_page_shows_the_recorded_csv() -> None:
    page = (ROOT / "docs" / "guide" / "study.rst").read_text()
    assert ":file: ../../benchmarks/study_headline.csv" in page


@pytest.mark.parametrize("path", [*study_headline.SHOWN_IN, ROOT / "docs" / "guide" / "study.rst"], ids=lambda path: path.name)
def test_the_answer_quotes_the_recorded_results(path: Path) -> None:
    """The answer's paragraph after the table quotes the recorded IQMs, probabilities and means as they are."""
    results = json.loads(study_headline.RESULTS.read_text())
    paragraph = study_headline.answer_paragraph(path.read_text())
    missing = [quote for quote in study_headline.answer_quotes(results) if quote not in paragraph]
    assert not missing, f"{path.name}'s answer does not quote {missing}: {paragraph[:200]}..."


def test_the_gifs_caption_gives_its_seeds_test_phase_numbers() -> None:
    readme = (ROOT / "README.md").read_text()
    assert "docs/_static/ant_walking.gif" in readme and (ROOT / "docs" / "_static" / "ant_walking.gif").is_file()
    caption = study_headline.gif_caption()
    assert caption.startswith("Test phase of seed 20's best models") and caption.count("ended early") == 3
    assert caption in readme


def test_make_mains_runs_against_the_studys_intervals(tmp_path: Path) -> None:
    for seed, fwd in enumerate([100, 200, 150], start=20):
        _run(tmp_path / "study", f"scalar_5FWD_HLT_CST__s{seed}", fwd, -400, 800, 10)
    study = study_headline.headline(study_headline.run_scores(tmp_path / "study"))
    _run(tmp_path / "main", "scalar_5FWD_HLT_CST__s0", 500, -400, 800, 10)
    _run(tmp_path / "main", "scalar_5FWD_HLT_CST__s1", 300, -400, 800, 10)
    header, *rows = study_headline.against_study(study_headline.run_scores(tmp_path / "main"), study)
    assert header[-1] == "mean against the interval" and len(rows) == len(study_headline.OBJECTIVES)
    fwd = next(row for row in rows if row[1] == "FWD")
    assert fwd[2:4] == ["500, 300", "400"] and fwd[-1] == "above"  # the study's FWD: 100-200
    assert next(row for row in rows if row[1] == "CST")[-1] == "inside"  # every run at -400: the interval [-400, -400]


def test_the_main_jobs_docs_table_is_its_recorded_runs_against_the_study() -> None:
    """docs/guide/main_job.rst shows benchmarks/main_job_against_study.csv: make main's recorded runs, the study's record."""
    rows = study_headline.against_study(
        study_headline.run_scores(ROOT / "benchmarks" / "main_job"), json.loads(study_headline.RESULTS.read_text())
    )
    assert len(rows) == 1 + 3 * len(study_headline.OBJECTIVES)
    assert (ROOT / "benchmarks" / "main_job_against_study.csv").read_text() == study_headline.csv_text(rows)
    assert ":file: ../../benchmarks/main_job_against_study.csv" in (ROOT / "docs" / "guide" / "main_job.rst").read_text()

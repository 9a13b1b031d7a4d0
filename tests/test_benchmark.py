"""
The benchmark runner: grid expansion and names, bad input, and (in subprocesses, on the tiny LexChoice-v0 env) a
process pool with a crashing run, a benchmark killed with SIGKILL and resumed, and the Ray executor.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from sb3_lex.benchmark import BenchmarkError, RunFolder, expand, parse_seeds, resume_checkpoint, safe_name
from sb3_lex.benchmark.cli import GRID_ALIASES
from sb3_lex.benchmark.cli import main as benchmark_main

TINY_GRID = """
env: LexChoice-v0
budgets:
  timesteps:
    test_episodes: 3
    hyperparams: {n_timesteps: 400}
base:
  binned_dqn: &recipe
    policy: MlpPolicy
    learning_rate: !!float 1e-3
    learning_starts: 100
    batch_size: 32
    buffer_size: 2000
    target_update_interval: 100
    policy_kwargs: {net_arch: [16]}
  lex_dqn: *recipe
groups:
  scalar:
    algo: binned_dqn
  lex:
    algo: lex_dqn
    axes:
      size:
        "[16]": {}
"""
# A point whose model cannot be built: its run crashes
BROKEN_GROUP = """
  broken:
    algo: lex_dqn
    hyperparams: {policy_kwargs: {net_arch: [-5]}}
"""
# The report, kept small: one metric, PNG only
REPORT_ARGS = "--metrics episode/reward test_phase/return --formats png --reps 50 --jobs 1 --no-progress"
SAFE = re.compile(r"[A-Za-z0-9._+=-]+")


@pytest.fixture
def tiny_grid(tmp_path: Path) -> Path:
    path = tmp_path / "grid.yml"
    path.write_text(TINY_GRID)
    return path


def _benchmark(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "sb3_lex", "benchmark", *args, "--progress-every", "5"]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout, env=env)


def _state(output: Path, name: str) -> dict:
    return json.loads((output / name / "benchmark" / "state.json").read_text())


def _num_timesteps(model_zip: Path) -> int:
    with zipfile.ZipFile(model_zip) as archive:
        return int(json.loads(archive.read("data"))["num_timesteps"])


# --- grid expansion, names, bad input (no training) -------------------------------------------------------------------
def test_original_grid_expands_into_stable_safe_names() -> None:
    runs = expand(GRID_ALIASES["original"], parse_seeds("0-1"), budget="timesteps")
    assert len(runs) == 2 * 42  # 12 baselines, 20 lexicographic with the study's rules, 10 with the default rules
    names = [run.name for run in runs]
    assert len(set(names)) == len(names)
    assert all(SAFE.fullmatch(name) for name in names)
    assert "lex_original_HLT-5FWD-CST_LT-5_512-128__s1" in names
    assert "baseline_5FWD_HLT_CST_NOB_256-64__s0" in names
    again = expand(GRID_ALIASES["original"], [0, 1], budget="timesteps")
    assert [run.name for run in again] == names
    assert [run.identity() for run in again] == [run.identity() for run in runs]
    run = runs[-1]
    argv = run.train_argv()
    assert argv[:2] == ["train", "--algo"] and ["--grid-point", run.point.name] == argv[5:7]
    assert argv[argv.index("--seed") + 1] == "1" and argv[argv.index("-n") + 1] == "300000"
    assert run.train_argv("ck.zip") == ["train", "--resume", "ck.zip"]  # the plan is the run.json of its folder


def test_budget_overrides_and_seeds() -> None:
    # the study's budget: 1000 episodes; --episodes replaces it, --timesteps drops it
    by_episodes = expand(GRID_ALIASES["original"], [0], points="^baseline", episodes=7)[0]
    assert by_episodes.max_episodes == 7
    assert "'max_episodes': 7" in by_episodes.train_argv()[by_episodes.train_argv().index("-params") + 1]
    by_steps = expand(GRID_ALIASES["original"], [0], points="^baseline", timesteps=5000)[0]
    assert by_steps.max_episodes is None and by_steps.n_timesteps == 5000
    assert "StopTrainingOnMaxEpisodes" not in json.dumps(by_steps.identity())
    assert by_episodes.identity() != by_steps.identity()
    assert parse_seeds("0-2,7,1") == [0, 1, 2, 7]
    for bad in ("", "a", "3-1", "-1", "0-"):
        with pytest.raises(BenchmarkError, match="seed"):
            parse_seeds(bad)
    with pytest.raises(BenchmarkError, match="not both"):
        expand(GRID_ALIASES["original"], [0], timesteps=10, episodes=10)
    assert safe_name("a [X,Y] | [1,2]") == "a_X-Y_1-2" and safe_name("..x")[0] == "_"


def test_budget_sets_the_test_phase_inactivity_cut(tmp_path: Path, tiny_grid: Path) -> None:
    # the original study's cut-off (2) unless the budget says otherwise; not part of what the run trains
    assert {run.test_patience for run in expand(tiny_grid, [0])} == {2}
    assert {run.test_patience for run in expand(GRID_ALIASES["main"], [0])} == {None}
    grid = tmp_path / "patience.yml"
    grid.write_text(TINY_GRID.replace("test_episodes: 3", "test_episodes: 3\n    test_patience: 5"))
    run = expand(grid, [0])[0]
    assert run.test_patience == 5 and run.identity() == expand(tiny_grid, [0])[0].identity()
    for bad in ("0", "two", "true", "1.5"):
        grid.write_text(TINY_GRID.replace("test_episodes: 3", f"test_episodes: 3\n    test_patience: {bad}"))
        with pytest.raises(BenchmarkError, match=r"budgets.timesteps.test_patience must be an integer >= 1 or null"):
            expand(grid, [0])


def test_bad_grid_is_an_error_before_anything_runs(tmp_path: Path, tiny_grid: Path, capsys) -> None:
    output = tmp_path / "runs"
    unknown = tmp_path / "unknown.yml"
    unknown.write_text(TINY_GRID + "\nseeds: [0]\n")
    assert benchmark_main([str(unknown), "-o", str(output)]) == 2
    assert "unknown key(s) ['seeds']" in capsys.readouterr().err
    assert benchmark_main([str(tiny_grid), "--points", "nothing", "-o", str(output)]) == 2
    assert "gives no run" in capsys.readouterr().err
    empty = tmp_path / "empty.yml"
    empty.write_text(TINY_GRID.split("groups:")[0] + "groups: {}\n")
    assert benchmark_main([str(empty), "-o", str(output)]) == 2
    assert "groups" in capsys.readouterr().err
    assert not output.exists()  # nothing was started
    # --dry-run lists the runs and their commands, and writes nothing
    assert benchmark_main([str(tiny_grid), "--seeds", "0-1", "-o", str(output), "--dry-run"]) == 0
    listing = capsys.readouterr().out
    assert listing.count("sb3-lex train --algo") == 4 and "lex_16__s1  [pending]" in listing
    assert benchmark_main([str(tiny_grid), "--points", "^lex_16$", "-o", str(output), "--dry-run"]) == 0  # a folder name
    assert capsys.readouterr().out.count("sb3-lex train --algo lex_dqn") == 1
    assert not output.exists()


def test_output_holding_other_runs_is_refused(tmp_path: Path, tiny_grid: Path, capsys) -> None:
    output = tmp_path / "runs"
    (run,) = expand(tiny_grid, [0], points="scalar")
    RunFolder(output / run.name).write_identity({**run.identity(), "n_timesteps": 999})
    assert benchmark_main([str(tiny_grid), "--points", "scalar", "-o", str(output)]) == 2
    assert "differs in n_timesteps" in capsys.readouterr().err
    (output / "lex_16__s0").mkdir()
    (output / "lex_16__s0" / "notes.txt").write_text("someone else's work")
    assert benchmark_main([str(tiny_grid), "--points", "lex", "-o", str(output)]) == 2
    assert "not the folder of a benchmark run" in capsys.readouterr().err


def test_resume_checkpoint_is_the_newest_complete_one(tmp_path: Path) -> None:
    import pickle

    from sb3_lex.benchmark.execute import choose_checkpoint

    assert resume_checkpoint(tmp_path) is None
    for steps in (100, 200, 300, 400):
        with zipfile.ZipFile(tmp_path / f"rl_model_{steps}_steps.zip", "w") as archive:
            archive.writestr("data", "{}")
        for kind in ("replay_buffer", "resume_state"):
            (tmp_path / f"rl_model_{kind}_{steps}_steps.pkl").write_bytes(pickle.dumps({"steps": steps}))
    (tmp_path / "rl_model_replay_buffer_100_steps.pkl").unlink()  # pruned: an older checkpoint keeps its zip only
    (tmp_path / "rl_model_300_steps.zip").write_bytes(b"PK\x03\x04 cut short")  # damaged after it was written
    cut = tmp_path / "rl_model_resume_state_400_steps.pkl"
    cut.write_bytes(cut.read_bytes()[:-3])
    choice = choose_checkpoint(tmp_path)
    assert choice.checkpoint == (tmp_path / "rl_model_200_steps.zip", 200) == resume_checkpoint(tmp_path)
    (newest, why_newest), (third, why_third) = choice.rejected
    assert newest.name == "rl_model_400_steps.zip" and "resume state rl_model_resume_state_400_steps.pkl is cut" in why_newest
    assert third.name == "rl_model_300_steps.zip" and "rl_model_300_steps.zip is not a readable zip archive" in why_third
    for path in tmp_path.glob("rl_model_*_steps.zip"):
        if path.name != "rl_model_100_steps.zip":
            path.unlink()
    assert resume_checkpoint(tmp_path) is None  # no replay buffer: not the run that was never killed
    assert "replay buffer rl_model_replay_buffer_100_steps.pkl was not kept" in choose_checkpoint(tmp_path).rejected[0][1]


# --- real runs (subprocesses, LexChoice-v0, a few hundred steps) ------------------------------------------------------
def test_pool_of_two_workers_reports_a_crash_and_retries_only_it(tmp_path: Path, tiny_grid: Path) -> None:
    # (with the budget's test-phase cut-off switched off, which must reach the test phase)
    tiny_grid.write_text(TINY_GRID.replace("test_episodes: 3", "test_episodes: 3\n    test_patience: null") + BROKEN_GROUP)
    output = tmp_path / "runs"
    first = _benchmark(str(tiny_grid), "--workers", "2", "-o", str(output), "--report-args", REPORT_ARGS)
    assert first.returncode == 1, first.stdout + first.stderr  # a run failed
    statuses = [_state(output, name)["status"] for name in ("scalar__s0", "lex_16__s0", "broken__s0")]
    assert statuses == ["done", "done", "failed"]
    assert "negative dimension -5" in _state(output, "broken__s0")["error"]  # the end of its log
    summary = json.loads((output / "summary.json").read_text())
    assert summary["failed"] == ["broken__s0"] and summary["report"]["status"] == "written"
    assert "## Failed runs" in (output / "summary.md").read_text()
    assert (output / "report" / "report.html").is_file()
    for name in ("scalar__s0", "lex_16__s0"):
        assert _num_timesteps(output / name / "LexChoice-v0.zip") == 400
        assert len((output / name / "test_phase" / "episodes.csv").read_text().splitlines()) == 1 + 3
        assert json.loads((output / name / "test_phase" / "summary.json").read_text())["patience"] is None
    assert re.search(r"\d/3 done, \d running, \d left, \d failed", first.stdout)
    # A second invocation retries the failed run only
    logs = {name: (output / name / "benchmark" / "log.txt").read_text() for name in ("scalar__s0", "lex_16__s0")}
    second = _benchmark(str(tiny_grid), "--workers", "2", "-o", str(output), "--no-report")
    assert second.returncode == 1
    assert "2 done already (skipped), 1 to run" in second.stdout
    assert _state(output, "broken__s0")["attempts"] == 2 and _state(output, "scalar__s0")["attempts"] == 1
    assert {name: (output / name / "benchmark" / "log.txt").read_text() for name in logs} == logs


KILLED_ARGS = ("--points", "lex", "--timesteps", "900", "--checkpoint-every", "200")
# The tiny grid with the per-episode curves (episode/..., their running means): a resumed run must continue them too
KILLED_GRID = TINY_GRID.replace(
    "    policy_kwargs: {net_arch: [16]}\n",
    "    policy_kwargs: {net_arch: [16]}\n    callback:\n      - sb3_lex.common.callbacks.RewardComponentsCallback\n",
)


@pytest.fixture(scope="module")
def uninterrupted_lex_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The run lex_16__s0 of the tiny grid, trained without interruption: what a killed and resumed run must equal."""
    folder = tmp_path_factory.mktemp("uninterrupted")
    (folder / "grid.yml").write_text(KILLED_GRID)
    result = _benchmark(str(folder / "grid.yml"), *KILLED_ARGS, "-o", str(folder / "runs"), "--no-report")
    assert result.returncode == 0, result.stdout + result.stderr
    return folder / "runs" / "lex_16__s0"


def _kill_after_checkpoint(args: list[str], run_folder: Path, steps: int) -> tuple[Path, int]:
    """Start a benchmark, SIGKILL it (the runner and its training process) just after the checkpoint at ``steps``."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "sb3_lex", "benchmark", *args, "--no-report", "--progress-every", "5"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    deadline = time.monotonic() + 300
    while not (run_folder / f"rl_model_{steps}_steps.zip").exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)  # the killed attempt logs a little past its checkpoint
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    checkpoint = resume_checkpoint(run_folder)
    assert checkpoint is not None and steps <= checkpoint[1] < 900, "killed before the checkpoint or after the end"
    return checkpoint


def _assert_same_run(expected: Path, folder: Path) -> None:
    """Every curve (but the wall-clock ones), every Monitor episode and every test episode are the same."""
    import numpy as np

    from sb3_lex.analysis.load import load_run

    runs = [load_run(path) for path in (expected, folder)]
    tags = [sorted(tag for tag in run.scalars if not tag.startswith("time/")) for run in runs]
    assert tags[0] == tags[1] and "episode/reward" in tags[0]
    for tag in tags[0]:
        np.testing.assert_array_equal(runs[1].scalars[tag].steps, runs[0].scalars[tag].steps, err_msg=tag)
        np.testing.assert_array_equal(runs[1].scalars[tag].values, runs[0].scalars[tag].values, err_msg=tag)
    assert len(runs[1].scalars["episode/reward"].steps) == 900 // 5  # LexChoice-v0's episodes last 5 steps
    monitors = [(path / "0.monitor.csv").read_text().splitlines()[1:] for path in (expected, folder)]
    assert [line.split(",")[:2] for line in monitors[1]] == [line.split(",")[:2] for line in monitors[0]]  # r, l
    assert len(monitors[1]) == 1 + 900 // 5
    assert (folder / "test_phase" / "episodes.csv").read_text() == (expected / "test_phase" / "episodes.csv").read_text()


def test_killed_benchmark_resumes_from_checkpoints_and_skips_finished_runs(
    tmp_path: Path, tiny_grid: Path, uninterrupted_lex_run: Path
) -> None:
    output = tmp_path / "runs"
    tiny_grid.write_text(KILLED_GRID)
    args = [str(tiny_grid), *KILLED_ARGS, "-o", str(output)]
    run_folder = output / "lex_16__s0"
    checkpoint = _kill_after_checkpoint(args, run_folder, 200)
    assert _state(output, "lex_16__s0")["status"] == "running"

    resumed = _benchmark(*args, "--no-report")
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    state = _state(output, "lex_16__s0")
    assert state["status"] == "done" and state["attempts"] == 2 and state["problems"] == []
    assert state["history"][-1]["what"] == f"resume from step {checkpoint[1]}"
    record = json.loads((run_folder / "run.json").read_text())
    assert record["continued_at"] == checkpoint[1]
    assert _num_timesteps(run_folder / "LexChoice-v0.zip") == 900
    # one TensorBoard run folder: the curve continues in place
    assert len({path.parent for path in run_folder.rglob("events.out.tfevents*") if "test_phase" not in path.parts}) == 1
    # what the killed attempt logged after its checkpoint is gone: the run is the one that was never killed
    _assert_same_run(uninterrupted_lex_run, run_folder)

    again = _benchmark(*args, "--no-report")
    assert again.returncode == 0 and "1 done already (skipped), 0 to run" in again.stdout
    assert _state(output, "lex_16__s0")["attempts"] == 2


def test_a_damaged_newest_checkpoint_is_named_and_the_one_before_it_resumed(
    tmp_path: Path, tiny_grid: Path, uninterrupted_lex_run: Path
) -> None:
    output = tmp_path / "runs"
    tiny_grid.write_text(KILLED_GRID)
    args = [str(tiny_grid), *KILLED_ARGS, "-o", str(output)]
    run_folder = output / "lex_16__s0"
    newest, steps = _kill_after_checkpoint(args, run_folder, 400)
    newest.write_bytes(newest.read_bytes()[:100])  # truncated: a half-copied file, a full disk

    resumed = _benchmark(*args, "--report-args", REPORT_ARGS)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    fallback = f"rl_model_{steps - 200}_steps.zip"
    message = f"{newest.name} is not a readable zip archive"
    assert f"lex_16__s0: {message}" in resumed.stdout and f"resumed from {fallback} (step {steps - 200})" in resumed.stdout
    state = _state(output, "lex_16__s0")
    assert state["history"][-1]["what"] == f"resume from step {steps - 200}"
    (problem,) = state["problems"]
    assert problem["file"] == str(newest) and message in problem["why"] and fallback in problem["action"]
    assert message in (run_folder / "benchmark" / "log.txt").read_text()
    assert "## Problems" in (output / "summary.md").read_text() and message in (output / "summary.md").read_text()
    assert json.loads((output / "summary.json").read_text())["runs"][0]["problems"] == [problem]
    problems = (output / "report" / "tables" / "problems.csv").read_text()
    assert "damaged checkpoint" in problems and message in problems
    # resumed from the checkpoint before it, with that checkpoint's own replay buffer and resume state
    _assert_same_run(uninterrupted_lex_run, run_folder)


def test_a_folder_made_with_another_grid_is_refused_before_anything_is_written(
    tmp_path: Path, tiny_grid: Path, capsys
) -> None:
    import shutil

    from sb3_lex.benchmark.runner import check_identities

    output = tmp_path / "runs"
    for run in expand(tiny_grid, [0]):  # the folder of a finished benchmark of the tiny grid (nothing trained here)
        RunFolder(output / run.name).write_identity(run.identity())
    shutil.copyfile(tiny_grid, output / "grid.yml")
    (output / "summary.md").write_text("# Benchmark summary\n")
    (output / "report").mkdir()
    (output / "report" / "report.html").write_text("<html></html>")
    files = {path: path.read_bytes() for path in output.rglob("*") if path.is_file()}
    renamed = tmp_path / "renamed.yml"
    renamed.write_text(TINY_GRID.replace("  scalar:", "  scalar2:"))
    for points in ([], ["--points", "scalar2"]):  # the renamed point alone too: the folder is still another grid's
        assert benchmark_main([str(renamed), *points, "-o", str(output)]) == 2
        error = capsys.readouterr().err
        assert "was made with another grid" in error and "its point 'scalar' is not in" in error
    assert {path: path.read_bytes() for path in output.rglob("*") if path.is_file()} == files
    # without the grid's copy, the run folders' identities refuse it
    (output / "grid.yml").unlink()
    assert benchmark_main([str(renamed), "-o", str(output)]) == 2
    assert "scalar__s0 (its point 'scalar' is not in the grid)" in capsys.readouterr().err
    shutil.copyfile(tiny_grid, output / "grid.yml")

    def expand_grid(grid: Path, seeds: list[int]) -> list:
        return expand(grid, seeds)

    changed = tmp_path / "changed.yml"
    changed.write_text(TINY_GRID.replace("learning_rate: !!float 1e-3", "learning_rate: !!float 2e-3"))
    with pytest.raises(BenchmarkError, match=r"defines 'scalar' \(differs in hyperparams\)"):
        check_identities(expand(changed, [0], points="lex"), output, expand_grid)
    extended = tmp_path / "extended.yml"  # a grid may add points to the folder's
    extended.write_text(TINY_GRID + "  more:\n    algo: binned_dqn\n    hyperparams: {gamma: 0.9}\n")
    check_identities(expand(extended, [0, 1]), output, expand_grid)
    (output / "other__s0" / "benchmark").mkdir(parents=True)  # a run of another benchmark, whatever the grid says
    RunFolder(output / "other__s0").write_identity({"point": "other", "seed": 0})
    with pytest.raises(BenchmarkError, match=r"other__s0 \(its point 'other' is not in the grid\)"):
        check_identities(expand(extended, [0]), output, expand_grid)


def test_the_grids_copy_is_replaced_whole(tmp_path: Path, tiny_grid: Path, monkeypatch) -> None:
    """A benchmark started beside another on the same folder reads the grid's old copy or its new one, never half."""
    import shutil

    from sb3_lex.benchmark import runner

    output = tmp_path / "runs"
    output.mkdir()
    (output / "grid.yml").write_text(TINY_GRID)
    copyfile, seen = shutil.copyfile, []

    def copy_and_read(source: Path, destination: Path) -> None:
        copyfile(source, destination)
        seen.append((output / "grid.yml").read_text())  # what a benchmark beside this one reads meanwhile

    monkeypatch.setattr(runner.shutil, "copyfile", copy_and_read)
    edited = tmp_path / "edited.yml"
    edited.write_text(TINY_GRID + "# edited\n")
    runs = runner._copy_grid(expand(edited, [0]), output)
    assert seen == [TINY_GRID]
    assert (output / "grid.yml").read_text() == TINY_GRID + "# edited\n"
    assert {run.point.grid for run in runs} == {(output / "grid.yml").resolve()}
    assert [path.name for path in output.iterdir()] == ["grid.yml"]  # no temporary file left


# A local Ray starts a dozen processes: on a loaded 2-core machine (a training beside the suite's two workers) its
# start alone took minutes, and the whole test passed 600 s
@pytest.mark.timeout(1500)
def test_ray_executor_runs_the_grid_and_writes_the_report(tmp_path: Path, tiny_grid: Path) -> None:
    pytest.importorskip("ray")
    output = tmp_path / "runs"
    result = _benchmark(
        str(tiny_grid), "--executor", "ray", "--workers", "2", "-o", str(output), "--report-args", REPORT_ARGS, timeout=1400
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "on the ray executor" in result.stdout
    for name in ("scalar__s0", "lex_16__s0"):
        assert _state(output, name)["status"] == "done"
        assert _num_timesteps(output / name / "LexChoice-v0.zip") == 400
    assert (output / "report" / "report.html").is_file()


def test_the_study_grid_holds_each_groups_configuration_and_main_is_it() -> None:
    """The study's configurations (its header's protocol): R15, the zoo recipe without the coarse bins, for all three."""
    from sb3_lex.zoo import load_hyperparams

    assert GRID_ALIASES["main"] == GRID_ALIASES["study"]
    runs = {run.point.name: run.point.hyperparams for run in expand(GRID_ALIASES["study"], [20], budget="main")}
    assert sorted(runs) == ["lex [5FWD,HLT,CST]", "lex [HLT,5FWD,CST]", "scalar [5FWD] [HLT] [CST]"]
    zoo = load_hyperparams("binned_dqn", "Ant-v4")
    shared = set(zoo) - {"env_wrapper", "bin_schedule", "n_timesteps", "callback", "train_freq"}
    for hyperparams in runs.values():
        assert {key: hyperparams[key] for key in shared} == {key: zoo[key] for key in shared}
        assert "bin_schedule" not in hyperparams and hyperparams["n_timesteps"] == 300_000
        assert hyperparams["env_wrapper"][1] == {"sb3_lex.MultiDiscreteToBox": {"n_bins": 7}}
    names = ("scalar [5FWD] [HLT] [CST]", "lex [5FWD,HLT,CST]", "lex [HLT,5FWD,CST]")
    scalar, fwd_first, health_first = (runs[name] for name in names)
    assert scalar["env_wrapper"][0] == {"sb3_lex.MultiObjectiveReward": {"objectives": "5FWD+HLT+CST", "scalar_reward": "sum"}}
    # LAG5-f-c.1-W30k
    assert (fwd_first["objective_loss_weight"], fwd_first["lagrangian_kwargs"]) == (
        0.1,
        {"base_weights": [0.2, 1, 1], "tolerance": 0.05, "noise_tolerance": 2.0, "forgetting": 0.01, "relax": 0.1,
         "warmup_steps": 30000},
    )  # fmt: skip
    # LAG5-h-RR.33-RH70k: a gradient step every 3 env steps and the output layer reset every 70k steps
    assert (health_first["objective_loss_weight"], health_first["train_freq"]) == (1.0, 3)
    assert health_first["lagrangian_kwargs"]["base_weights"] == [1, 0.2, 1]
    reset = {"sb3_lex.common.schedules.PeriodicResetCallback": {"interval": 70000, "layers": 1}}
    assert health_first["callback"] == ["sb3_lex.common.callbacks.RewardComponentsCallback", reset]
    assert scalar["train_freq"] == fwd_first["train_freq"] == 4 and "PeriodicResetCallback" not in str(scalar["callback"])


def test_the_actor_critic_grid_is_sac_against_lex_sac_on_rl_zoos_entry() -> None:
    """Issue 39's study: 9 runs of SAC / LexSAC on three seeds and one SAC run on Ant's own reward, from RL Zoo's entry."""
    from sb3_lex.zoo import load_hyperparams

    grid = GRID_ALIASES["actor_critic"]
    runs = expand(grid, [0, 1, 2], budget="main", points="^(scalar|lex) ")
    assert len(runs) == 9 and {run.seed for run in runs} == {0, 1, 2}
    points = {run.point.name: run.point for run in runs}
    assert sorted(points) == ["lex [5FWD,HLT,CST]", "lex [HLT,5FWD,CST]", "scalar [5FWD] [HLT] [CST]"]
    check = expand(grid, [0], budget="main", points="^check")
    assert [(run.point.algo, run.point.hyperparams.get("env_wrapper")) for run in check] == [("sac", None)] * 2
    rl_zoo, tianshou = (run.point.hyperparams for run in check)
    assert {key: value for key, value in tianshou.items() if key not in ("learning_rate", "ent_coef")} == rl_zoo
    assert (tianshou["learning_rate"], tianshou["ent_coef"]) == (1e-3, 0.2) and "ent_coef" not in rl_zoo
    names = ("scalar [5FWD] [HLT] [CST]", "lex [5FWD,HLT,CST]", "lex [HLT,5FWD,CST]")
    scalar, fwd_first, health_first = (points[name].hyperparams for name in names)
    assert points["scalar [5FWD] [HLT] [CST]"].algo == "sac" and points["lex [5FWD,HLT,CST]"].algo == "lex_sac"
    assert scalar["env_wrapper"] == [{"sb3_lex.MultiObjectiveReward": {"objectives": "5FWD+HLT+CST", "scalar_reward": "sum"}}]
    assert all(run.point.hyperparams["n_timesteps"] == 300_000 and run.test_episodes == 20 for run in [*runs, *check])
    # LexSAC FWD first is the zoo's LexSAC entry for Ant-v4 (RL Zoo's SAC entry and LexDQN's rule), 300k steps
    zoo = load_hyperparams("lex_sac", "Ant-v4")
    assert {key: value for key, value in fwd_first.items() if key != "n_timesteps"} == {
        key: value for key, value in zoo.items() if key != "n_timesteps"
    }
    assert health_first["lagrangian_kwargs"] == {**zoo["lagrangian_kwargs"], "base_weights": [1, 0.2, 1]}
    assert health_first["env_wrapper"] == [{"sb3_lex.MultiObjectiveReward": {"objectives": "[HLT,5FWD,CST]"}}]
    # the same two orders with health's known optimum (a full episode) in place of its tracked best
    known = {run.point.name: run.point.hyperparams for run in expand(grid, [0], budget="main", points="^lex_health_optimum")}
    for order, same, optimum in (("[5FWD,HLT,CST]", fwd_first, [None, 1000]), ("[HLT,5FWD,CST]", health_first, [1000, None])):
        rule = {**same["lagrangian_kwargs"], "optimum": optimum}
        assert known[f"lex_health_optimum {order}"] == {**same, "lagrangian_kwargs": rule}


def test_a_change_of_the_zoo_recipe_leaves_the_study_alone(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The study's configurations are written out in its grid: a later recipe change does not change its runs."""
    import shutil

    import yaml

    from sb3_lex.zoo import hyperparams_files

    before = {run.name: run.identity() for run in expand(GRID_ALIASES["study"], [20], budget="main")}
    recipes = tmp_path / "hyperparams"
    shutil.copytree(hyperparams_files.HYPERPARAMS_DIR, recipes)
    content = yaml.safe_load((recipes / "binned_dqn.yml").read_text())
    content["Ant-v4"].update(gamma=0.99)
    (recipes / "binned_dqn.yml").write_text(yaml.safe_dump(content))
    monkeypatch.setattr(hyperparams_files, "HYPERPARAMS_DIR", recipes)
    assert {run.name: run.identity() for run in expand(GRID_ALIASES["study"], [20], budget="main")} == before




def test_a_failed_report_says_how_to_write_it_again(tmp_path: Path) -> None:
    from sb3_lex.benchmark import write_report, write_summary

    run = tmp_path / "scalar__s0"
    run.mkdir()
    result = write_report([run], tmp_path, ["--no-such-option"])
    assert result["status"] == "failed" and "exited with 2" in result["error"]
    assert result["retry"] == f"sb3-lex report {run} -o {tmp_path / 'report'} --no-such-option"
    write_summary([], tmp_path, {"report": result})
    assert f"write their report with: `{result['retry']}`" in (tmp_path / "summary.md").read_text()

"""RL Zoo integration: the commands (in-process), the YAML files, the original grid, -i, -optimize, bad input."""

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import sysconfig
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import optuna
import pytest
import yaml
from stable_baselines3.common.env_util import make_vec_env
from tbparse import SummaryReader

from sb3_lex import BinnedDQN, LexDQN
from sb3_lex.common.envs import LexChoiceEnv
from sb3_lex.common.errors import CommandError
from sb3_lex.common.naming import run_label
from sb3_lex.common.vec_normalize import FastVecNormalize
from sb3_lex.zoo import HYPERPARAMS_DIR, HyperparameterError, load_hyperparams
from sb3_lex.zoo.commands import _ReplayLoader, enjoy_main, record_video_main, train_main
from sb3_lex.zoo.experiment import LexExperimentManager, continue_schedules
from sb3_lex.zoo.grid import load_grid, merge
from sb3_lex.zoo.registration import register
from sb3_lex.zoo.samplers import sample_binned_dqn_params, sample_lex_dqn_params

REPO = Path(__file__).resolve().parents[1]
FAST = ["--eval-episodes", "2", "--num-threads", "1", "--verbose", "0"]


def scalars(run: Path) -> dict[str, "np.ndarray"]:
    frame = SummaryReader(str(run)).scalars
    return {tag: frame[frame.tag == tag].sort_values("step")[["step", "value"]].to_numpy() for tag in frame.tag.unique()}


def only_run(folder: Path) -> Path:
    runs = sorted(p for p in folder.iterdir() if p.is_dir())
    assert len(runs) == 1, runs
    return runs[0]


@pytest.fixture(scope="module")
def lex_runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """
    A LexDQN run on LexChoice-v0 planned for 1000 steps and stopped after 500 (100 episodes), with a checkpoint and
    its replay buffer there, then the same run continued from that checkpoint for 500 more steps (``-i ... -n 500``).
    """
    logs = tmp_path_factory.mktemp("logs")
    common = ["--algo", "lex_dqn", "--env", "LexChoice-v0", "-f", str(logs), "--seed", "3", "-n", "1000", *FAST]
    # exploration over the whole run, so that epsilon is still moving at the checkpoint
    params = ["exploration_fraction:1.0", "learning_starts:200"]
    stop = "{'stable_baselines3.common.callbacks.StopTrainingOnMaxEpisodes': {'max_episodes': 100}}"
    callbacks = f"callback:['sb3_lex.common.callbacks.RewardComponentsCallback', {stop}]"
    train_main([*common, "--save-freq", "500", "--eval-freq", "500", "--save-replay-buffer", "-params", *params, callbacks])
    checkpoint = logs / "lex_dqn" / "LexChoice-v0_1" / "rl_model_500_steps.zip"
    more = [*common[: common.index("-n")], "-n", "500", *common[common.index("-n") + 2 :]]
    train_main([*more, "--eval-freq", "-1", "--save-replay-buffer", "-i", str(checkpoint), "-params", *params])
    return logs / "lex_dqn"


def test_lex_run_layout_record_and_keys(lex_runs: Path) -> None:
    run = lex_runs / "LexChoice-v0_1"
    for name in ("LexChoice-v0.zip", "best_model.zip", "evaluations.npz", "LexChoice-v0/config.yml", "run.json"):
        assert (run / name).is_file(), name
    record = json.loads((run / "run.json").read_text())
    assert record["label"] == run_label("lex_dqn", "LexChoice-v0", record["hyperparams"], "[R0,R1]")
    assert record["label"].startswith("LexChoice-v0 [LEX]") and "| [R0,R1] [" in record["label"]
    assert record["algo"] == "lex_dqn" and record["seed"] == 3 and record["hyperparams"]["exploration_fraction"] == 1.0
    keys = scalars(run)
    # RewardComponentsCallback (from the YAML's callback:) and LexEvalCallback (--eval-freq)
    for key in ("episode/obj1", "episode/obj2", "rollout/ep_obj1_mean", "episode/loss_obj1", "eval/mean_obj1"):
        assert key in keys, sorted(keys)
    assert len(keys["episode/obj1"]) == 100  # one value per 5-step episode


def test_enjoy_replays_without_a_replay_buffer(lex_runs: Path, capsys: pytest.CaptureFixture[str]) -> None:
    enjoy_main(["--algo", "lex_dqn", "--env", "LexChoice-v0", "-f", str(lex_runs.parent), "--exp-id", "2", "--no-render",
                "-n", "50"])  # fmt: skip
    replayed = [float(r) for r in re.findall(r"Episode Reward: ([-\d.]+)", capsys.readouterr().out)]
    assert len(replayed) == 10
    model = _ReplayLoader(LexDQN).load(str(lex_runs / "LexChoice-v0_2" / "LexChoice-v0.zip"))
    assert model.replay_buffer.buffer_size == 1 and model.buffer_size == 1
    # the replayed agent is the trained one: its greedy returns on the env enjoy built (seed 0) are enjoy's
    env = make_vec_env(LexChoiceEnv, n_envs=1, seed=0)
    returns, episode_return, obs = [], 0.0, env.reset()
    while len(returns) < 10:
        obs, reward, done, _ = env.step(model.predict(obs, deterministic=True)[0])
        episode_return += float(reward[0])
        if done[0]:
            returns, episode_return = [*returns, round(episode_return, 2)], 0.0
    np.testing.assert_allclose(replayed, returns, atol=0.006)
    assert len(set(replayed)) > 1  # contexts vary: not a constant that any agent would match


def test_continue_keeps_the_count_epsilon_and_buffer(lex_runs: Path) -> None:
    first, continued = lex_runs / "LexChoice-v0_1", lex_runs / "LexChoice-v0_2"
    model = LexDQN.load(continued / "LexChoice-v0.zip")
    # 100 episodes before the checkpoint and 100 after (a restart would count 100). The checkpoint is written at the
    # step that ends episode 100, before SB3 stores that step's transition, so it may count 99
    assert model.num_timesteps == 1000 and model._finished_episodes in (199, 200)
    record = json.loads((continued / "run.json").read_text())
    assert record["continued_at"] == 500 and record["continued_from"].endswith("rl_model_500_steps.zip")
    first_keys, continued_keys = scalars(first), scalars(continued)
    # the TensorBoard curves go on from the checkpoint: one value per episode from step 505 to 1000
    episodes = continued_keys["episode/length"][:, 0]
    assert first_keys["episode/length"][-1, 0] == 500 and episodes[0] == 505 and episodes[-1] == 1000
    before, after = first_keys["rollout/exploration_rate"], continued_keys["rollout/exploration_rate"]
    assert 500 < after[0, 0] < 550
    # epsilon follows the original schedule, not a restarted one (which would be back near 1.0 after 500 steps)
    expected = 1.0 - 0.95 * after[:, 0] / 1000
    np.testing.assert_allclose(after[:, 1], expected, atol=0.02)
    assert after[0, 1] < before[before[:, 0] <= 500][-1, 1] + 0.02
    # the checkpoint's replay buffer came along: its ~500 transitions + 500 new ones (a fresh buffer would hold 500)
    model.load_replay_buffer(continued / "replay_buffer.pkl")
    assert model.replay_buffer.pos in (999, 1000)


def test_i_trains_n_more_steps_from_the_models_count(lex_runs: Path, tmp_path: Path) -> None:
    final = lex_runs / "LexChoice-v0_2" / "LexChoice-v0.zip"  # 1000 steps
    train_main(["--algo", "lex_dqn", "--env", "LexChoice-v0", "-f", str(tmp_path), "-n", "200", "-i", str(final), *FAST,
                "--eval-freq", "-1"])  # fmt: skip
    run = only_run(tmp_path / "lex_dqn")
    assert LexDQN.load(run / "LexChoice-v0.zip").num_timesteps == 1200  # not 200, and not a refusal
    record = json.loads((run / "run.json").read_text())
    assert record["n_timesteps"] == 1200 and record["continued_at"] == 1000
    # the plan --resume would finish: the command without -i, with the run's total budget
    assert "-i" not in record["command"] and record["command"][-2:] == ["-n", "1200"]


SLOW_DOWN = textwrap.dedent(
    """
    import time
    from stable_baselines3.common.callbacks import BaseCallback

    class SlowDown(BaseCallback):
        def __init__(self, after: int):
            super().__init__()
            self.after = after

        def _on_step(self) -> bool:
            if self.num_timesteps > self.after:
                time.sleep(0.01)
            return True
    """
)


def _killed_run(folder: Path, n_timesteps: int, kill_after: int, monkeypatch: pytest.MonkeyPatch) -> Path:
    """
    ``sb3-lex train`` in a subprocess with a checkpoint every 100 steps, slowed down after ``kill_after`` steps and
    SIGKILLed a few tens of steps after its checkpoint there.
    """
    (folder / "slow_down.py").write_text(SLOW_DOWN)
    monkeypatch.syspath_prepend(str(folder))  # the resumed run, in this process, uses the recorded callback too
    slow_down = {"slow_down.SlowDown": {"after": kill_after}}
    callbacks = f"callback:['sb3_lex.common.callbacks.RewardComponentsCallback', {slow_down!r}]"
    command = [sys.executable, "-m", "sb3_lex", "train", "--algo", "lex_dqn", "--env", "LexChoice-v0", "-f", str(folder),
               "--seed", "1", "-n", str(n_timesteps), "--save-freq", "100", "--save-replay-buffer", "--eval-freq", "-1",
               *FAST, "-params", "learning_starts:50", callbacks]  # fmt: skip
    environment = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": os.pathsep.join([str(folder), *sys.path])}
    process = subprocess.Popen(command, env=environment, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while not list((folder / "lex_dqn").glob(f"*/rl_model_{kill_after}_steps.zip")):
            assert process.poll() is None and time.monotonic() < deadline, "no checkpoint to kill the run after"
            time.sleep(0.05)
        time.sleep(0.3)
        process.send_signal(signal.SIGKILL)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == -signal.SIGKILL
    return only_run(folder / "lex_dqn")


def test_resume_finishes_the_planned_budget_after_a_sigkill(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run = _killed_run(tmp_path, 600, 200, monkeypatch)
    assert not (run / "LexChoice-v0.zip").exists()  # killed: no final model
    train_main(["--resume", str(run)])
    model = LexDQN.load(run / "LexChoice-v0.zip")
    assert model.num_timesteps == 600  # the plan of run.json, not 600 more
    assert only_run(tmp_path / "lex_dqn") == run  # in place, no second folder
    episodes = scalars(run)["episode/length"][:, 0]
    # one curve, each episode once: 5-step episodes end at 5, 10, ..., 600 (the killed attempt's extra ones dropped)
    np.testing.assert_array_equal(episodes, np.arange(5, 601, 5))
    monitor = (run / "0.monitor.csv").read_text().splitlines()
    assert len(monitor) == 2 + 120  # header lines, then every episode once
    with pytest.raises(CommandError, match=r"trained 600 steps, the run's whole plan of 600: nothing is left"):
        train_main(["--resume", str(run)])


def test_resume_errors_name_the_problem(tmp_path: Path) -> None:
    with pytest.raises(CommandError, match=r"--resume .*missing: no such run folder or checkpoint"):
        train_main(["--resume", str(tmp_path / "missing")])
    with pytest.raises(CommandError, match=r"give it alone.*use -i MODEL.zip -n N"):
        train_main(["--resume", str(tmp_path), "-n", "100"])
    with pytest.raises(CommandError, match=r"no checkpoint to resume from \(no rl_model_<steps>_steps.zip in it"):
        train_main(["--resume", str(tmp_path)])


def test_continued_schedule_extends_in_absolute_steps() -> None:
    model = LexDQN("MlpPolicy", LexChoiceEnv(), exploration_fraction=0.5, learning_starts=0)
    model._total_timesteps = 1000  # as saved by a finished 1000-step run
    base = model.exploration_schedule
    continue_schedules(model, total_timesteps=3000)
    # SB3 evaluates it at the progress of the 3000-step learn call; the value is the original plan's at that step
    for step in (0, 250, 500, 2000):
        assert model.exploration_schedule(1 - step / 3000) == pytest.approx(base(max(0.0, 1 - step / 1000)))
    assert model.planned_timesteps == 1000


def test_binned_train_enjoy_record_video(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    common = ["--algo", "binned_dqn", "--env", "Pendulum-v1", "-f", str(tmp_path)]
    train_main([*common, "-n", "400", "--eval-freq", "-1", "--seed", "0", *FAST])
    run = only_run(tmp_path / "binned_dqn")
    model = BinnedDQN.load(run / "Pendulum-v1.zip")
    assert model.num_timesteps == 400 and model.action_space.nvec.tolist() == [5]  # MultiDiscreteToBox(n_bins=5)
    label = json.loads((run / "run.json").read_text())["label"]
    assert label.startswith("Pendulum-v1 [BIN] [5S]") and label.endswith("| [ENV] [64,64]")  # n_bins from the wrapper
    enjoy_main([*common, "--no-render", "-n", "200"])
    assert "Episode Reward" in capsys.readouterr().out
    record_video_main([*common, "-n", "30", "-o", str(tmp_path / "videos")])
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
    assert videos[0].read_bytes()[4:8] == b"ftyp"  # an MP4 container


def test_optimize_two_trials_in_a_journal(tmp_path: Path) -> None:
    storage = tmp_path / "study.log"
    train_main(["--algo", "binned_dqn", "--env", "Pendulum-v1", "-f", str(tmp_path / "logs"), "-n", "300", "-optimize",
                "--n-trials", "2", "--n-evaluations", "1", "--eval-episodes", "1", "--sampler", "random", "--pruner",
                "none", "--storage", str(storage), "--study-name", "pendulum", "--no-optim-plots", "--seed", "1",
                "--num-threads", "1", "--verbose", "0"])  # fmt: skip
    backend = optuna.storages.journal.JournalFileBackend(str(storage))
    study = optuna.load_study(study_name="pendulum", storage=optuna.storages.JournalStorage(backend))
    trials = [trial for trial in study.trials if trial.state == optuna.trial.TrialState.COMPLETE]
    assert len(trials) == 2
    for trial in trials:
        assert trial.params["n_bins"] in (3, 5, 7, 11, 21) and -2000 < trial.value < 0  # Pendulum returns
    # the trials leave no run folder behind, only rl_zoo3's report
    assert [p.suffix for p in sorted((tmp_path / "logs" / "binned_dqn").iterdir())] == [".csv", ".pkl"]


def test_samplers_give_constructor_arguments() -> None:
    params = dict(learning_rate=1e-3, gamma=0.99, batch_size=64, train_freq=4, target_update_interval=500,
                  exploration_fraction=0.2, exploration_final_eps=0.05, net_arch="funnel", activation_fn="tanh",
                  lex_update="threshold", loss_threshold=0.3, selection="intersection", slack=0.02,
                  td_error_slack=0.5)  # fmt: skip
    hyperparams = sample_lex_dqn_params(optuna.trial.FixedTrial(params), 0, 1, {})
    model = LexDQN("MlpPolicy", "LexChoice-v0", **hyperparams)
    assert (model.lex_update, model.loss_threshold, model.selection, model.slack) == ("threshold", 0.3, "intersection", 0.02)
    assert model.td_error_slack == 0.5
    assert model.gradient_steps == 4 and hyperparams["policy_kwargs"]["net_arch"] == [512, 128]
    binned = {key: params[key] for key in list(params)[:9]}
    assert "n_bins" not in sample_binned_dqn_params(optuna.trial.FixedTrial({**binned, "n_bins": 7}), 0, 1, {})


def make_manager(algo: str, env_id: str, log_folder: Path, **kwargs: object) -> LexExperimentManager:
    args = argparse.Namespace(algo=algo, env=env_id)
    config = str(HYPERPARAMS_DIR / f"{algo}.yml") if algo in ("binned_dqn", "lex_dqn") else None  # None: rl_zoo3's
    return LexExperimentManager(args, algo, env_id, str(log_folder), eval_freq=-1, config=config, verbose=0, **kwargs)


def test_every_yaml_entry_builds(tmp_path: Path) -> None:
    register()
    for algo in ("binned_dqn", "lex_dqn"):
        for env_id in yaml.safe_load((HYPERPARAMS_DIR / f"{algo}.yml").read_text()):
            manager = make_manager(algo, env_id, tmp_path, hyperparams={"buffer_size": 100})
            model, _ = manager.setup_experiment()
            assert model.get_env().observation_space.shape != (105,)  # 27 dims on Ant-v5 as in the study
            if algo == "lex_dqn":
                assert model.n_objectives == model.get_env().get_attr("reward_space")[0].shape[0]
            if manager.normalize:  # the YAML's `normalize` builds sb3_lex's VecNormalize, observations only
                env = model.get_env()
                assert isinstance(env, FastVecNormalize) and env.norm_obs and not env.norm_reward, (env_id, env)
            model.get_env().close()


def test_sb3_algorithms_run_through_the_same_manager(tmp_path: Path) -> None:
    register()
    manager = make_manager("dqn", "CartPole-v1", tmp_path, hyperparams={"buffer_size": 100})
    model, _ = manager.setup_experiment()  # rl_zoo3's dqn.yml (policy_kwargs written as a string)
    record = json.loads(Path(manager.save_path, "run.json").read_text())
    assert record["label"].startswith("CartPole-v1 [DQN] | [ENV] [256,64]") and record["hyperparams"]["buffer_size"] == 100
    model.get_env().close()


def test_the_original_grid(tmp_path: Path) -> None:
    register()
    points = load_grid()
    groups = [point.group for point in points]
    assert (groups.count("baseline"), groups.count("lex_original"), groups.count("lex_default")) == (12, 20, 10)
    labels = set()
    for point in points:
        manager = make_manager(point.algo, point.env, tmp_path, hyperparams={"buffer_size": 100},
                               grid_point=(point.name, point.hyperparams))  # fmt: skip
        model, _ = manager.setup_experiment()
        assert model.q_net.action_dims == 8 and model.q_net.n_bins == 20 and model.get_env().observation_space.shape == (27,)
        labels.add(json.loads(Path(manager.save_path, "run.json").read_text())["label"])
        if point.group == "lex_original":  # the study's rules
            assert (model.lex_update, model.selection, model.loss_threshold) == (
                "threshold",
                "intersection",
                float(point.tags["loss_threshold"][3:]) / 10,
            )
        elif point.group == "lex_default":
            assert (model.lex_update, model.selection) == ("joint", "sequential")
        model.get_env().close()
    assert len(labels) == 42

    def has(tags: str, rewards: str) -> bool:
        return any(set(tags.split()) <= set(label.split("|")[0].split()) and label.endswith(rewards) for label in labels)

    assert has("[LEX] [EP] [EPS] [20S] [LT-5] [SL-01] [INT]", "| [HLT,5FWD,CST] [512,128]")
    assert has("[BIN] [EP] [EPS] [20S] [NOB]", "| [ORG] [HLT] [256,64]")
    episodes = points[0].hyperparams["callback"][-1]
    assert episodes == {"stable_baselines3.common.callbacks.StopTrainingOnMaxEpisodes": {"max_episodes": 1000}}
    assert points[0].test_episodes == 200
    assert load_grid(budget="timesteps")[0].hyperparams["n_timesteps"] == 300_000


def test_grid_merge_rules() -> None:
    base = {"env_wrapper": [{"a.W": {"x": 1}}, {"a.B": {"n": 20}}], "policy_kwargs": {"net_arch": [8]}, "lr": 1}
    merged = merge(base, {"env_wrapper": [{"a.W": {"y": 2}}, "a.C"], "policy_kwargs": {"bias": False}, "lr": 2})
    assert merged == {"env_wrapper": [{"a.W": {"x": 1, "y": 2}}, {"a.B": {"n": 20}}, "a.C"],
                      "policy_kwargs": {"net_arch": [8], "bias": False}, "lr": 2}  # fmt: skip
    assert base["env_wrapper"][0] == {"a.W": {"x": 1}}  # unchanged


def test_a_grid_base_can_name_a_zoo_entry(tmp_path: Path) -> None:
    grid = tmp_path / "grid.yml"
    body = "env: Pendulum-v1\nbudgets: {short: {hyperparams: {n_timesteps: 100}}}\ngroups: {g: {algo: binned_dqn}}\n"
    grid.write_text("base: {binned_dqn: 'zoo:Pendulum-v1'}\n" + body)
    (point,) = load_grid(grid, "short")
    assert point.hyperparams == {**load_hyperparams("binned_dqn", "Pendulum-v1"), "n_timesteps": 100}
    for base, message in [
        ("'zoo:Ant-v9'", r"base.binned_dqn: 'zoo:Ant-v9': .*binned_dqn.yml has no entry 'Ant-v9'; its entries are \["),
        ("'Pendulum-v1'", r"base.binned_dqn must be a mapping of hyperparameters or 'zoo:<env id>'"),
        ("'zoo:'", r"base.binned_dqn must be a mapping"),
    ]:
        grid.write_text(f"base: {{binned_dqn: {base}}}\n" + body)
        with pytest.raises(HyperparameterError, match=message):
            load_grid(grid, "short")
    grid.write_text("base: {sac: 'zoo:Pendulum-v1'}\n" + body.replace("algo: binned_dqn", "algo: sac"))
    with pytest.raises(HyperparameterError, match=r"base.sac: The package has no hyperparameter file for algo 'sac'"):
        load_grid(grid, "short")


def test_grid_point_through_train(tmp_path: Path) -> None:
    with pytest.raises(HyperparameterError, match="has no point 'nope'"):
        train_main(["--grid-point", "nope", "-f", str(tmp_path)])
    point = load_grid()[0]
    with pytest.raises(HyperparameterError, match="is --algo binned_dqn, but the command gives lex_dqn"):
        train_main(["--grid-point", point.name, "--algo", "lex_dqn", "-f", str(tmp_path)])


def bad_yaml(tmp_path: Path, **changes: object) -> Path:
    entry = load_hyperparams("binned_dqn", "Pendulum-v1")
    entry.update(changes)
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump({"Pendulum-v1": entry}))
    return path


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"env_wrapper": ["sb3_lex.NoSuchWrapper"]}, r"env_wrapper 'sb3_lex.NoSuchWrapper' cannot be imported"),
        ({"env_wrapper": [{"sb3_lex.MultiDiscreteToBox": {"bins": 5}}]}, r"env_wrapper sb3_lex.MultiDiscreteToBox.*'bins'"),
        ({"learning_rat": 0.1}, r"unknown hyperparameter 'learning_rat' for binned_dqn"),
        ({"callback": ["sb3_lex.common.callbacks.NoSuchCallback"]}, r"callback 'sb3_lex.common.callbacks.NoSuch"),
        # a value the constructor rejects: found when the model is built, after the run folder was made
        ({"exploration_schedule": "cosine"}, r"exploration_schedule must be one of"),
        ({"env_wrapper": [{"sb3_lex.MultiDiscreteToBox": {"n_bins": 1}}]}, r"n_bins must be an int >= 2"),
    ],
)
def test_bad_yaml_is_a_clear_error_and_leaves_nothing(tmp_path: Path, changes: dict, message: str) -> None:
    path = bad_yaml(tmp_path, **changes)
    logs = tmp_path / "logs"
    with pytest.raises(HyperparameterError, match=message) as error:
        train_main(["--algo", "binned_dqn", "--env", "Pendulum-v1", "-conf", str(path), "-f", str(logs), *FAST])
    assert str(path) in str(error.value)
    assert not logs.exists() or not any(logs.rglob("*"))


def test_bad_params_value(tmp_path: Path) -> None:
    with pytest.raises(HyperparameterError, match=r"-params learning_rate: the value '1e-3x' is not a Python"):
        train_main(["--algo", "binned_dqn", "--env", "Pendulum-v1", "-f", str(tmp_path), "-params", "learning_rate:1e-3x"])
    with pytest.raises(HyperparameterError, match=r"-params of sb3-lex train.*unknown hyperparameter 'nbins'"):
        train_main(["--algo", "binned_dqn", "--env", "Pendulum-v1", "-f", str(tmp_path), "-params", "nbins:3", *FAST])
    assert not any(tmp_path.rglob("*.zip"))


def test_yaml_files_ship_in_a_non_editable_install(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A wheel built from a copy of the sources, unpacked in a folder of its own, finds the YAML files."""
    from setuptools import build_meta

    source = tmp_path / "source"
    source.mkdir()
    for name in ("setup.cfg", "pyproject.toml", "README.md"):
        shutil.copy(REPO / name, source / name)
    shutil.copytree(REPO / "sb3_lex", source / "sb3_lex", ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.chdir(source)
    wheel = tmp_path / build_meta.build_wheel(str(tmp_path))
    target = tmp_path / "installed"
    with zipfile.ZipFile(wheel) as archive:
        assert "sb3_lex/zoo/hyperparams/grid_original.yml" in archive.namelist()
        archive.extractall(target)  # what installing a pure-Python wheel does
    check = (
        "import sb3_lex.zoo as zoo; from sb3_lex.zoo.grid import load_grid; "
        "print(zoo.__file__); print(zoo.load_hyperparams('lex_dqn', 'Ant-v4')['env_wrapper']); print(len(load_grid()))"
    )
    # -S: no site processing, so the editable install of the working tree is not on the path; its dependencies are
    path = os.pathsep.join([str(target), sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]])
    result = subprocess.run([sys.executable, "-S", "-c", check], env={**os.environ, "PYTHONPATH": path},
                            capture_output=True, text=True, check=True, cwd=tmp_path)  # fmt: skip
    location, wrappers, n_points = result.stdout.splitlines()
    assert location.startswith(str(target)) and "MultiObjectiveReward" in wrappers and n_points == "42"

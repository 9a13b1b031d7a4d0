import csv
import json

import numpy as np
import pytest
from tbparse import SummaryReader

from sb3_lex import BinnedDQN, LexDQN, demo
from sb3_lex.common.naming import run_label


@pytest.fixture
def small_hyperparams(monkeypatch):
    monkeypatch.setattr(demo, "ANT_HYPERPARAMS", {**demo.ANT_HYPERPARAMS, "learning_starts": 100, "buffer_size": 1000})


EPISODE_KEYS = {"episode/reward", "episode/length"}
LEX_KEYS = {"episode/FWD", "episode/HLT", "episode/CST", "rollout/ep_FWD_mean", "episode/obj1", "episode/obj3",
            "rollout/ep_obj1_mean", "episode/loss_obj1", "episode/update_share_obj3",
            "eval/mean_obj1", "eval/mean_FWD", "eval/inactive_terminations"}  # fmt: skip


@pytest.mark.parametrize("algo, objectives", [("binned_dqn", None), ("lex_dqn", "[5FWD,HLT,CST]")])
def test_main_job_saves_model_evaluations_and_tensorboard_logs(tmp_path, small_hyperparams, one_thread, algo, objectives):
    run_folder = demo.train(algo, "Ant-v4", objectives, 1200, tmp_path, seed=0, eval_freq=600, n_eval_episodes=1,
                            test_episodes=2)  # fmt: skip
    assert run_folder == tmp_path / algo / "Ant-v4_1"
    model = demo.ALGOS[algo].load(run_folder / "Ant-v4.zip")
    assert model.num_timesteps == 1200
    record = json.loads((run_folder / "run.json").read_text())
    assert record["label"] == run_label(algo, "Ant-v4", demo.ANT_HYPERPARAMS, objectives) and record["seed"] == 0
    best = json.loads((run_folder / "best_model.json").read_text())
    assert best["metric"] == ("obj1" if algo == "lex_dqn" else "reward") and (run_folder / "best_model.zip").is_file()
    checkpoints = sorted(p.name for p in (run_folder / "checkpoints").iterdir())
    zips = [f"model_{step}_steps.zip" for step in (300, 600, 900, 1200)]
    assert checkpoints == sorted([*zips, "model_replay_buffer_1200_steps.pkl"])
    assert np.load(run_folder / "evaluations.npz")["timesteps"].tolist() == [600, 1200]
    with open(run_folder / "test_phase" / "episodes.csv") as file:
        assert len(list(csv.DictReader(file))) == 2
    scalars = SummaryReader(str(run_folder)).scalars
    tags = set(scalars["tag"])
    assert {"eval/mean_reward", "train/loss", "rollout/exploration_rate", "test/mean_reward"} <= tags
    if algo == "lex_dqn":
        assert isinstance(model, LexDQN) and tags >= EPISODE_KEYS | LEX_KEYS
        # continue the run: its counters, evaluations and curves go on
        demo.resume_run(run_folder, 1500, eval_freq=300, n_eval_episodes=1, test_episodes=0)
        assert LexDQN.load(run_folder / "Ant-v4.zip").num_timesteps == 1500
        assert np.load(run_folder / "evaluations.npz")["timesteps"].tolist() == [600, 1200, 1500]
        assert sorted(p.name for p in run_folder.glob("LexDQN_*")) == ["LexDQN_1"]
    else:
        assert tags >= EPISODE_KEYS and not {"episode/FWD", "episode/obj1", "episode/loss_obj1"} & tags  # the env's reward
    # a second run gets the next folder
    assert demo.next_run_folder(tmp_path / algo, "Ant-v4").name == "Ant-v4_2"


def test_interrupted_run_keeps_the_model(tmp_path, small_hyperparams, monkeypatch):
    def interrupt(self, gradient_steps, batch_size):
        raise KeyboardInterrupt

    monkeypatch.setattr(BinnedDQN, "train", interrupt)
    with pytest.raises(KeyboardInterrupt):
        demo.train("binned_dqn", "Ant-v4", None, 1000, tmp_path, seed=0, eval_freq=500, n_eval_episodes=1, test_episodes=1)
    model = BinnedDQN.load(tmp_path / "binned_dqn" / "Ant-v4_1" / "Ant-v4.zip")
    assert model.num_timesteps > 100


def test_command_line_errors(tmp_path, capsys):
    for argv, message in [
        (["--algo", "lex_dqn"], "--objectives"),
        (["--timesteps", "0"], "--timesteps must be >= 1, got 0"),
        (["--test-episodes", "-1"], "--test-episodes must be >= 0, got -1"),
        (["--resume", str(tmp_path)], "no run.json there"),
    ]:
        with pytest.raises(SystemExit):
            demo.main(argv)
        assert message in capsys.readouterr().err

import sys

import numpy as np
import pytest
from tbparse import SummaryReader

from sb3_lex import BinnedDQN, LexDQN, demo


@pytest.fixture
def small_hyperparams(monkeypatch):
    monkeypatch.setattr(demo, "ANT_HYPERPARAMS", {**demo.ANT_HYPERPARAMS, "learning_starts": 100, "buffer_size": 1000})


@pytest.mark.parametrize("algo, objectives", [("binned_dqn", None), ("lex_dqn", "[5FWD,HLT,CST]")])
def test_main_job_saves_model_evaluations_and_tensorboard_logs(tmp_path, small_hyperparams, algo, objectives):
    run_folder = demo.train(algo, "Ant-v4", objectives, 1200, tmp_path, seed=0, eval_freq=600, n_eval_episodes=1)
    assert run_folder == tmp_path / algo / "Ant-v4_1"
    model = demo.ALGOS[algo].load(run_folder / "Ant-v4.zip")
    assert model.num_timesteps == 1200
    assert (run_folder / "best_model.zip").is_file() and len(list((run_folder / "checkpoints").glob("*.zip"))) == 4
    assert np.load(run_folder / "evaluations.npz")["timesteps"].tolist() == [600, 1200]
    scalars = SummaryReader(str(run_folder)).scalars
    assert {"eval/mean_reward", "train/loss", "rollout/exploration_rate"} <= set(scalars["tag"])
    if algo == "lex_dqn":
        assert isinstance(model, LexDQN) and {"train/loss_obj1", "train/loss_obj3"} <= set(scalars["tag"])
    # a second run gets the next folder
    assert demo.next_run_folder(tmp_path / algo, "Ant-v4").name == "Ant-v4_2"


def test_interrupted_run_keeps_the_model(tmp_path, small_hyperparams, monkeypatch):
    def interrupt(self, gradient_steps, batch_size):
        raise KeyboardInterrupt

    monkeypatch.setattr(BinnedDQN, "train", interrupt)
    with pytest.raises(KeyboardInterrupt):
        demo.train("binned_dqn", "Ant-v4", None, 1000, tmp_path, seed=0, eval_freq=500, n_eval_episodes=1)
    model = BinnedDQN.load(tmp_path / "binned_dqn" / "Ant-v4_1" / "Ant-v4.zip")
    assert model.num_timesteps > 100


def test_command_line_errors(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["demo", "--algo", "lex_dqn"])
    with pytest.raises(SystemExit):
        demo.main()
    assert "--objectives" in capsys.readouterr().err
    monkeypatch.setattr(sys, "argv", ["demo", "--timesteps", "0"])
    with pytest.raises(SystemExit):
        demo.main()
    assert "--timesteps must be >= 1, got 0" in capsys.readouterr().err

"""The scripts of ``examples/`` run as they are, on a small budget."""

import runpy
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_train_and_test_trains_on_the_zoo_path_then_plays_the_test_phase(tmp_path, monkeypatch, capsys, one_thread):
    argv = ["train_and_test.py", "--algo", "binned_dqn", "--env", "Pendulum-v1", "--timesteps", "800",
            "--log-folder", str(tmp_path), "--test-episodes", "2"]  # fmt: skip
    monkeypatch.setattr(sys, "argv", argv)
    runpy.run_path(str(EXAMPLES / "train_and_test.py"), run_name="__main__")
    run_folder = tmp_path / "binned_dqn" / "Pendulum-v1_1"
    assert (run_folder / "run.json").is_file() and (run_folder / "best_model.zip").is_file()
    assert (run_folder / "rl_model_800_steps.zip").is_file()  # the last of the four checkpoints
    with open(run_folder / "test_phase" / "episodes.csv") as file:
        assert len(file.readlines()) == 3
    assert f"{run_folder}: test return" in capsys.readouterr().out


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.py")), ids=lambda path: path.name)
def test_an_example_is_short(path):
    assert len(path.read_text().splitlines()) <= 40

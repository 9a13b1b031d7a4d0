import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
from tbparse import SummaryReader

from sb3_lex import LexDQN, MultiObjectiveReward
from sb3_lex.common.checkpoints import (
    ResumableCheckpointCallback,
    latest_checkpoint,
    load_checkpoint,
    resume,
    resume_learning,
)
from sb3_lex.common.envs import LexChoiceEnv
from sb3_lex.evaluation import LexEvalCallback, make_test_env

TOTAL = 800
SETTINGS = dict(seed=0, learning_starts=100, train_freq=4, buffer_size=5000, exploration_fraction=1.0,
                policy_kwargs=dict(net_arch=[32]))  # fmt: skip
# Trains with a checkpoint every 100 steps; slowed down after 300 steps so that the test can kill it mid-run
TRAINING = textwrap.dedent(
    f"""
    import sys, time
    import torch as th
    from stable_baselines3.common.callbacks import BaseCallback
    from sb3_lex import LexDQN
    from sb3_lex.common.checkpoints import ResumableCheckpointCallback
    from sb3_lex.common.envs import LexChoiceEnv

    th.set_num_threads(1)

    class SlowDown(BaseCallback):
        def _on_step(self):
            if self.num_timesteps > 300:
                time.sleep(0.01)
            return True

    folder = sys.argv[1]
    model = LexDQN("MlpPolicy", LexChoiceEnv(), tensorboard_log=folder, **{SETTINGS!r})
    checkpoints = ResumableCheckpointCallback(save_freq=100, save_path=folder + "/checkpoints")
    model.learn({TOTAL}, callback=[checkpoints, SlowDown()], log_interval=4)
    """
)


class Probe(BaseCallback):
    """The counters at the first step after (re)starting."""

    def _on_training_start(self) -> None:
        self.first = None

    def _on_step(self) -> bool:
        if self.first is None:
            self.first = (self.num_timesteps, self.model._episode_num, self.model.exploration_rate)
        return True


def test_a_run_killed_with_sigkill_resumes_its_counters_schedule_and_curves(tmp_path, one_thread):
    folder = str(tmp_path)
    environment = {**os.environ, "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen([sys.executable, "-c", TRAINING, folder], env=environment)
    try:
        deadline = time.monotonic() + 180
        while not os.path.exists(f"{folder}/checkpoints/model_300_steps.zip"):
            assert process.poll() is None, "the training process ended before its checkpoint at 300 steps"
            assert time.monotonic() < deadline, "no checkpoint at 300 steps within 180 s"
            time.sleep(0.05)
        process.send_signal(signal.SIGKILL)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == -signal.SIGKILL

    checkpoint = latest_checkpoint(folder)
    step = checkpoint.num_timesteps
    assert 300 <= step < TOTAL and step % 100 == 0 and checkpoint.replay_buffer_path is not None
    model = load_checkpoint(checkpoint, LexDQN, DummyVecEnv([LexChoiceEnv]))
    schedule = LinearSchedule(1.0, 0.05, 1.0)
    assert model.num_timesteps == step and model.replay_buffer.size() == step
    assert model._episode_num == model._finished_episodes == step // 5
    assert model.exploration_rate == pytest.approx(schedule(1 - step / TOTAL))

    probe = Probe()
    resume_learning(model, TOTAL, callback=probe, log_interval=4)
    # the first step after resuming continues the count, the episodes and epsilon (SB3 updates it after callbacks)
    assert probe.first == (step + 1, step // 5, pytest.approx(schedule(1 - step / TOTAL)))
    assert model.num_timesteps == TOTAL and model._episode_num == model._finished_episodes == TOTAL // 5
    assert model.exploration_rate == pytest.approx(0.05)

    # one TensorBoard run, its curve unbroken: epsilon at every logged step is the schedule of the whole run
    assert sorted(os.listdir(folder)) == ["LexDQN_1", "checkpoints"]
    frame = SummaryReader(folder, extra_columns={"dir_name"}).scalars
    epsilon = frame[frame["tag"] == "rollout/exploration_rate"]
    assert set(epsilon["dir_name"]) == {"LexDQN_1"} and epsilon["step"].max() == TOTAL
    expected = [schedule(1 - s / TOTAL) for s in epsilon["step"]]
    np.testing.assert_allclose(epsilon["value"], expected, rtol=1e-5)
    steps = epsilon["step"].to_numpy()
    assert np.all(np.diff(steps[steps <= step]) > 0) and (steps > step).sum() >= 10  # both parts of the run


def test_episodic_epsilon_vecnormalize_and_evaluations_continue(tmp_path, one_thread):
    def training_env() -> VecNormalize:
        return VecNormalize(DummyVecEnv([lambda: MultiObjectiveReward(LexChoiceEnv(), "[R0,R1]")]), norm_reward=False)

    def evaluation() -> LexEvalCallback:
        eval_env = VecNormalize(DummyVecEnv([lambda: make_test_env(LexChoiceEnv(), "[R0,R1]")]), training=False,
                                norm_reward=False)  # fmt: skip
        return LexEvalCallback(eval_env, n_eval_episodes=2, eval_freq=150, log_path=str(tmp_path),
                               best_model_save_path=str(tmp_path), verbose=0)  # fmt: skip

    episodic = dict(exploration_schedule="episodic", exploration_initial_eps=0.9, exploration_final_eps=0.0,
                    exploration_decay=0.99, exploration_warmup_episodes=10)  # fmt: skip
    model = LexDQN("MlpPolicy", training_env(), **{**SETTINGS, **episodic})
    checkpoints = str(tmp_path / "checkpoints")
    model.learn(400, callback=[ResumableCheckpointCallback(200, checkpoints), evaluation()])
    # as if killed between 200 and 400 steps: the checkpoint at 400 was never written
    for path in (tmp_path / "checkpoints").glob("*_400_steps.*"):
        path.unlink()
    checkpoint = latest_checkpoint(tmp_path)
    assert checkpoint.num_timesteps == 200 and checkpoint.vecnormalize_path is not None
    with open(checkpoint.vecnormalize_path, "rb") as file:
        saved_statistics = pickle.load(file).obs_rms

    model = resume(checkpoint, LexDQN, training_env(), 600, callback=evaluation())
    assert model._finished_episodes == 120
    assert model.exploration_rate == pytest.approx(0.9 * 0.99 ** (120 - 10))
    statistics = model.get_vec_normalize_env().obs_rms
    assert statistics.count > saved_statistics.count + 350  # continued from the saved statistics, not from zero
    # evaluations: the one made before the checkpoint is kept, the one after it (lost with the kill) is dropped, and
    # the resumed run evaluates at the steps of the uninterrupted run (every 150 steps)
    assert np.load(tmp_path / "evaluations.npz")["timesteps"].tolist() == [150, 300, 450, 600]

    with pytest.raises(ValueError, match="total_timesteps=600 but the model has already made 600 steps"):
        resume_learning(model, 600)
    with pytest.raises(FileNotFoundError, match="No checkpoint"):
        load_checkpoint(tmp_path / "nowhere", LexDQN, training_env())


# Trains with a checkpoint every 100 steps and SIGKILLs itself while writing the one at KILL_AT: after its replay
# buffer and resume state, before its zip (the model is saved last)
KILLED_WHILE_WRITING = textwrap.dedent(
    f"""
    import os, signal, sys
    import torch as th
    from stable_baselines3.common.monitor import Monitor
    from sb3_lex import LexDQN
    from sb3_lex.common.callbacks import RewardComponentsCallback
    from sb3_lex.common.checkpoints import ResumableCheckpointCallback
    from sb3_lex.common.envs import LexChoiceEnv

    th.set_num_threads(1)
    folder, kill_at = sys.argv[1], int(sys.argv[2])

    class KilledWhileWriting(ResumableCheckpointCallback):
        def save_checkpoint(self):
            if self.num_timesteps == kill_at:
                self.model.save = lambda path: os.kill(os.getpid(), signal.SIGKILL)
            return super().save_checkpoint()

    model = LexDQN("MlpPolicy", Monitor(LexChoiceEnv()), tensorboard_log=folder, **{SETTINGS!r})
    checkpoints = KilledWhileWriting(save_freq=100, save_path=folder + "/checkpoints")
    model.learn({TOTAL}, callback=[RewardComponentsCallback(), checkpoints], log_interval=4)
    """
)


def test_a_run_killed_while_writing_a_checkpoint_resumes_as_the_run_never_killed(tmp_path, one_thread):
    from stable_baselines3.common.monitor import Monitor

    from sb3_lex.analysis.load import read_event_file
    from sb3_lex.common.callbacks import RewardComponentsCallback

    # the run that was never killed
    expected = LexDQN("MlpPolicy", Monitor(LexChoiceEnv()), tensorboard_log=str(tmp_path / "expected"), **SETTINGS)
    checkpoints = ResumableCheckpointCallback(save_freq=100, save_path=str(tmp_path / "expected" / "checkpoints"))
    expected.learn(TOTAL, callback=[RewardComponentsCallback(), checkpoints], log_interval=4)

    folder = tmp_path / "killed"
    environment = {**os.environ, "OMP_NUM_THREADS": "1"}
    completed = subprocess.run([sys.executable, "-c", KILLED_WHILE_WRITING, str(folder), "400"], env=environment,
                               timeout=300)  # fmt: skip
    assert completed.returncode == -signal.SIGKILL
    written = sorted(path.name for path in (folder / "checkpoints").iterdir())
    assert "model_replay_buffer_400_steps.pkl" in written and "model_400_steps.zip" not in written  # half-written
    checkpoint = latest_checkpoint(folder)
    assert checkpoint.num_timesteps == 300  # the newest complete one, with its own replay buffer and resume state
    assert checkpoint.replay_buffer_path is not None and checkpoint.resume_state_path is not None
    (events,) = (folder / "LexDQN_1").glob("events.out.tfevents*")
    assert read_event_file(events).scalars["episode/reward"].steps.max() == 400  # flushed with the checkpoint

    model = load_checkpoint(checkpoint, LexDQN, DummyVecEnv([lambda: Monitor(LexChoiceEnv())]))
    resume_learning(model, TOTAL, callback=[RewardComponentsCallback()], log_interval=4)
    assert read_event_file(events).scalars["episode/reward"].steps.max() == 300  # cut at the checkpoint
    _assert_same_curves(tmp_path / "expected", folder)


def _assert_same_curves(expected, folder):
    """Every curve but the wall-clock ones: the same steps and values, the episode counts and running means included."""
    from sb3_lex.analysis.load import load_run

    runs = [load_run(path) for path in (expected, folder)]
    assert [problem.kind for problem in runs[1].problems] == ["no params"]  # no damaged file, nothing purged
    tags = sorted(tag for tag in runs[0].scalars if not tag.startswith("time/"))
    assert tags == sorted(tag for tag in runs[1].scalars if not tag.startswith("time/")) and "episode/loss_obj1" in tags
    for tag in tags:
        np.testing.assert_array_equal(runs[1].scalars[tag].steps, runs[0].scalars[tag].steps, err_msg=tag)
        np.testing.assert_array_equal(runs[1].scalars[tag].values, runs[0].scalars[tag].values, err_msg=tag)
    assert len(runs[1].scalars["episode/reward"].steps) == TOTAL // 5


def test_a_run_stopped_by_a_signal_checkpoints_at_a_rollout_start_and_resumes_exactly(tmp_path, one_thread):
    from stable_baselines3.common.monitor import Monitor

    from sb3_lex.common.callbacks import RewardComponentsCallback

    class StopAt(BaseCallback):  # what the benchmark's worker does on SIGINT / SIGTERM
        def __init__(self, checkpoints: ResumableCheckpointCallback, step: int) -> None:
            super().__init__()
            self.checkpoints, self.step = checkpoints, step

        def _on_step(self) -> bool:
            if self.num_timesteps == self.step:
                self.checkpoints.request_stop()
            return True

    def run(folder, stop_at=None):
        model = LexDQN("MlpPolicy", Monitor(LexChoiceEnv()), tensorboard_log=str(folder), **SETTINGS)
        checkpoints = ResumableCheckpointCallback(save_freq=100, save_path=str(folder / "checkpoints"))
        extra = [] if stop_at is None else [StopAt(checkpoints, stop_at)]
        model.learn(TOTAL, callback=[RewardComponentsCallback(), checkpoints, *extra], log_interval=4)
        return model

    run(tmp_path / "expected")
    stopped = run(tmp_path / "stopped", stop_at=237)
    checkpoint = latest_checkpoint(tmp_path / "stopped")
    # the checkpoint of the next rollout's start (train_freq=4), and the step taken after it is not kept
    assert checkpoint.num_timesteps == 240 and stopped.num_timesteps == 241
    model = load_checkpoint(checkpoint, LexDQN, DummyVecEnv([lambda: Monitor(LexChoiceEnv())]))
    resume_learning(model, TOTAL, callback=[RewardComponentsCallback()], log_interval=4)
    _assert_same_curves(tmp_path / "expected", tmp_path / "stopped")


def test_one_naming_rule_and_one_finder_for_every_prefix(tmp_path):
    import zipfile

    from sb3_lex.common.checkpoints import (
        Checkpoint,
        checkpoint_file,
        checkpoint_problem,
        choose_checkpoint,
        parse_checkpoint_file,
    )

    assert checkpoint_file("rl_model", 300) == "rl_model_300_steps.zip"
    assert checkpoint_file("run_5", 300, "replay_buffer_") == "run_5_replay_buffer_300_steps.pkl"
    assert parse_checkpoint_file("run_5_300_steps.zip") == ("run_5", 300)  # a prefix may end in digits
    assert parse_checkpoint_file("run_5_replay_buffer_300_steps.pkl", "run_5", "replay_buffer_") == ("run_5", 300)
    for name in ("best_model.zip", "run_5_300_steps.zip.tmp", "run_5_replay_buffer_300_steps.pkl"):
        assert parse_checkpoint_file(name) is None, name
    assert parse_checkpoint_file("model_300_steps.zip", "rl_model") is None
    for prefix in ("model", "rl_model"):  # the callback's default and rl_zoo3's, in one folder
        for steps in (100, 200):
            with zipfile.ZipFile(tmp_path / checkpoint_file(prefix, steps), "w") as archive:
                archive.writestr("data", "{}")
            for kind in ("replay_buffer_", "resume_state_"):
                (tmp_path / checkpoint_file(prefix, steps, kind)).write_bytes(pickle.dumps(steps))
    (tmp_path / checkpoint_file("model", 300)).write_bytes(b"PK\x03\x04 cut short")  # the newest, damaged
    newest = latest_checkpoint(tmp_path)  # unchecked: the newest zip, with its companions (it has none)
    assert newest == Checkpoint(tmp_path / "model_300_steps.zip", 300)
    assert latest_checkpoint(tmp_path, "rl_model") == Checkpoint(
        tmp_path / "rl_model_200_steps.zip", 200, tmp_path / "rl_model_replay_buffer_200_steps.pkl", None,
        tmp_path / "rl_model_resume_state_200_steps.pkl",
    )  # fmt: skip
    assert Checkpoint.from_zip(tmp_path / "rl_model_200_steps.zip") == latest_checkpoint(tmp_path, "rl_model")
    choice = choose_checkpoint(tmp_path, name_prefix="model")
    assert choice.checkpoint == (tmp_path / "model_200_steps.zip", 200)
    assert [path.name for path, _ in choice.rejected] == ["model_300_steps.zip"]
    assert choose_checkpoint(tmp_path).checkpoint == (tmp_path / "rl_model_200_steps.zip", 200)
    # a checkpoint's companions are those of its own prefix
    (tmp_path / "model_replay_buffer_100_steps.pkl").unlink()
    assert "model_replay_buffer_100_steps.pkl was not kept" in checkpoint_problem(tmp_path / "model_100_steps.zip", 100)
    assert checkpoint_problem(tmp_path / "rl_model_100_steps.zip", 100) is None
    moved = tmp_path / "run" / "checkpoints" / "rl_model_100_steps.zip"  # a run folder's checkpoints/ folder
    moved.parent.mkdir(parents=True)
    (tmp_path / "rl_model_100_steps.zip").rename(moved)
    assert latest_checkpoint(tmp_path / "run", "rl_model").model_path == moved


def test_a_model_without_tensorboard_resumes_with_the_logger_learn_would_make(tmp_path):
    env = lambda: DummyVecEnv([LexChoiceEnv])  # noqa: E731
    model = LexDQN("MlpPolicy", env(), learning_starts=50, batch_size=16, buffer_size=500, seed=0)  # no tensorboard_log
    model.learn(200, callback=ResumableCheckpointCallback(save_freq=100, save_path=str(tmp_path)))
    loaded = load_checkpoint(str(tmp_path), LexDQN, env())
    assert loaded.num_timesteps == 200 and loaded.tensorboard_log is None
    assert resume_learning(loaded, 300).num_timesteps == 300

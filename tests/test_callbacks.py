import json
import os

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv
from tbparse import SummaryReader

from sb3_lex import BinnedDQN, LexDQN, MultiObjectiveReward
from sb3_lex.common.callbacks import RewardComponentsCallback, RunRecordCallback
from sb3_lex.common.checkpoints import ResumableCheckpointCallback, latest_checkpoint
from sb3_lex.common.envs import LEX_CHOICE_HYPERPARAMS, LexChoiceEnv
from sb3_lex.common.naming import make_run_record
from sb3_lex.common.wrappers import MultiDiscreteToBox
from sb3_lex.evaluation import LexEvalCallback, make_test_env

SPEC = "[2R0,R1]"  # objective 1 is twice component R0: the objective and the component sums differ


def lex_choice(episode_length: int = 5) -> gym.Env:
    return MultiObjectiveReward(LexChoiceEnv(episode_length=episode_length), SPEC)


def scalars(folder) -> dict:
    frame = SummaryReader(str(folder)).scalars
    return {tag: (group["step"].to_numpy(), group["value"].to_numpy()) for tag, group in frame.groupby("tag")}


class RecordTrainCalls(BaseCallback):
    """Keeps (num_timesteps, objective_losses) of every train() call, read at the next rollout's start."""

    def __init__(self):
        super().__init__()
        self.calls, self._n_updates = [], 0

    def _on_rollout_start(self) -> None:
        if self.model._n_updates > self._n_updates:
            self._n_updates = self.model._n_updates
            self.calls.append((self.num_timesteps, self.model.objective_losses.copy()))

    def _on_step(self) -> bool:
        return True


@pytest.mark.parametrize("lex_update", ["joint", "threshold"])
def test_every_episode_of_every_env_is_logged_at_its_step(tmp_path, one_thread, lex_update):
    env = make_vec_env(lex_choice, n_envs=2, seed=0)
    # threshold 1e9: no loss is ever above it, so only the last objective is back-propagated; objective 1 never is
    model = LexDQN(
        "MlpPolicy", env, seed=0, learning_starts=60, train_freq=1, lex_update=lex_update, loss_threshold=1e9,
        policy_kwargs=dict(net_arch=[32]), tensorboard_log=str(tmp_path),
    )  # fmt: skip
    components, train_calls = RewardComponentsCallback(), RecordTrainCalls()
    model.learn(400, callback=[components, train_calls], log_interval=8)
    logged = scalars(tmp_path)

    # 2 envs x 40 episodes of 5 steps; both envs end an episode every 10 timesteps
    steps, lengths = logged["episode/length"]
    assert len(steps) == 80 == model._finished_episodes and set(lengths) == {5.0}
    assert sorted(steps) == sorted(np.repeat(np.arange(10, 401, 10), 2))
    for key in ("episode/R0", "episode/R1", "episode/obj1", "episode/obj2", "episode/reward", "rollout/ep_obj1_mean"):
        assert np.array_equal(np.sort(logged[key][0]), np.sort(steps)), key
    order = np.argsort(steps, kind="stable")
    r0, r1, obj1, obj2, reward = (logged[f"episode/{k}"][1][order] for k in ("R0", "R1", "obj1", "obj2", "reward"))
    np.testing.assert_allclose(obj1, 2 * r0, rtol=1e-5)
    np.testing.assert_allclose(obj2, r1, rtol=1e-5)
    np.testing.assert_allclose(reward, obj1 + obj2, rtol=1e-4)
    assert np.all(obj1 <= 10 + 1e-6) and np.ptp(obj1) > 0  # at most 1.0 x 2 per step: real sums, not a constant
    # SB3's Monitor-based mean return agrees with the sums, at its own dump points
    for step, mean in zip(*logged["rollout/ep_rew_mean"], strict=True):
        assert mean == pytest.approx(np.mean(reward[steps[order] <= step][-100:]), rel=1e-4)
    assert logged["rollout/ep_obj1_mean"][1][-1] == pytest.approx(np.mean(obj1), rel=1e-4)
    assert components.last_episodes[1]["length"] == 5

    # losses: the mean over the gradient steps made during the episode (after the step that ended the previous one)
    def expected_loss(end: int, k: int) -> float | None:
        losses = np.concatenate([losses for t, losses in train_calls.calls if end - 10 <= t < end] or [np.zeros((0, 2))])
        trained = losses[:, k][~np.isnan(losses[:, k])]
        return float(trained.mean()) if len(trained) else None

    loss_steps, loss_values = logged["episode/loss_obj2"]
    first_trained = min(t for t, _ in train_calls.calls)
    assert sorted(set(loss_steps)) == [end for end in range(10, 401, 10) if end > first_trained]
    for end, value in zip(loss_steps, loss_values, strict=True):
        assert value == pytest.approx(expected_loss(end, 1), rel=1e-5)
    share_steps, shares = logged["episode/update_share_obj1"]
    if lex_update == "joint":
        assert np.array_equal(logged["episode/loss_obj1"][0], loss_steps) and set(shares) == {1.0}
    else:
        assert "episode/loss_obj1" not in logged  # never back-propagated: no value at all, not 0 or NaN
        assert np.array_equal(share_steps, loss_steps) and set(shares) == {0.0}
        assert set(logged["episode/update_share_obj2"][1]) == {1.0}
        assert not any(np.isnan(values).any() for _, values in logged.values())


def test_binned_dqn_on_the_env_reward_logs_return_and_length_only(tmp_path, one_thread):
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=3, learning_starts=50, seed=0, tensorboard_log=str(tmp_path))
    model.learn(400, callback=RewardComponentsCallback())
    logged = scalars(tmp_path)
    assert [key for key in logged if key.startswith("episode/")] == ["episode/length", "episode/reward"]
    assert logged["episode/length"][0].tolist() == [200, 400] and set(logged["episode/length"][1]) == {200.0}
    # BinnedDQN wraps Pendulum in Monitor itself: its returns are the same sums
    monitor_returns = [episode["r"] for episode in model.ep_info_buffer]
    np.testing.assert_allclose(logged["episode/reward"][1], monitor_returns, rtol=1e-5)


def test_window_size_is_checked():
    with pytest.raises(ValueError, match="window_size must be an int >= 1, got 0"):
        RewardComponentsCallback(window_size=0)


def eval_env(patience: int | None) -> DummyVecEnv:
    env = DummyVecEnv([lambda: make_test_env(LexChoiceEnv(episode_length=5), SPEC, patience=patience)])
    env.seed(7)
    return env


@pytest.mark.parametrize("patience, inactive, length", [(1, 1.0, 1.0), (None, None, 5.0)])
def test_eval_logs_components_objectives_and_inactive_terminations(tmp_path, one_thread, patience, inactive, length):
    model = LexDQN("MlpPolicy", lex_choice(), seed=0, learning_starts=50, tensorboard_log=str(tmp_path))
    callback = LexEvalCallback(eval_env(patience), n_eval_episodes=4, eval_freq=100, verbose=0)
    model.learn(300, callback=callback)
    logged = scalars(tmp_path)
    for key in ("eval/mean_reward", "eval/mean_ep_length", "eval/mean_R0", "eval/mean_obj1", "eval/mean_obj2"):
        assert logged[key][0].tolist() == [100, 200, 300], key
    assert set(logged["eval/mean_ep_length"][1]) == {length}
    # Monitor's returns (SB3's mean) and the callback's objective sums agree
    objective_sum = logged["eval/mean_obj1"][1] + logged["eval/mean_obj2"][1]
    np.testing.assert_allclose(logged["eval/mean_reward"][1], objective_sum, rtol=1e-4)
    np.testing.assert_allclose(logged["eval/mean_obj1"][1], 2 * logged["eval/mean_R0"][1], rtol=1e-5)
    if inactive is None:
        assert "eval/inactive_terminations" not in logged
    else:
        assert set(logged["eval/inactive_terminations"][1]) == {inactive}
    assert len(callback.last_episodes) == 4


def test_the_best_model_follows_the_chosen_metric(tmp_path, one_thread):
    model = LexDQN(
        "MlpPolicy", lex_choice(), seed=1, tensorboard_log=str(tmp_path / "tb"),
        **{**LEX_CHOICE_HYPERPARAMS, "learning_starts": 50, "train_freq": 4},
    )  # fmt: skip
    saved: dict[str | None, list[int]] = {}

    class OnNewBest(BaseCallback):
        def _on_step(self) -> bool:
            saved.setdefault(self.parent.best_metric, []).append(self.parent.num_timesteps)
            return True

    # one evaluation callback per metric, on identically seeded envs: the greedy episodes are the same for all three
    metrics = {"obj1": "eval/mean_obj1", "obj2": "eval/mean_obj2", "reward": "eval/mean_reward"}
    callbacks = [
        LexEvalCallback(
            eval_env(None), best_metric=metric, callback_on_new_best=OnNewBest(), n_eval_episodes=5, eval_freq=100,
            best_model_save_path=str(tmp_path / str(metric)), log_path=str(tmp_path / str(metric)), verbose=0,
        )
        for metric in metrics
    ]  # fmt: skip
    model.learn(600, callback=callbacks)
    logged = SummaryReader(str(tmp_path / "tb")).scalars
    for metric, key in metrics.items():
        per_step = logged[logged["tag"] == key].groupby("step")["value"]
        assert per_step.nunique().max() == 1  # the three evaluations agree
        steps, values = per_step.first().index.to_numpy(), per_step.first().to_numpy()
        assert steps.tolist() == list(range(100, 601, 100))
        # a new best exactly where the metric beats every earlier value (TensorBoard keeps float32: a tie there may be
        # a float64 improvement of the order of rounding)
        best_before = [max(values[:i], default=-1e30) for i in range(len(values))]
        improvements = [int(s) for s, v, b in zip(steps, values, best_before, strict=True) if v > b + 1e-5 * abs(b)]
        ties = [int(s) for s, v, b in zip(steps, values, best_before, strict=True) if abs(v - b) <= 1e-5 * abs(b)]
        name = metric or "obj1"
        assert set(improvements) <= set(saved[name]) <= set(improvements) | set(ties) and improvements[0] == steps[0]
        folder = tmp_path / str(metric)
        record = json.loads((folder / "best_model.json").read_text())
        assert record == {"metric": name, "value": pytest.approx(values.max(), rel=1e-5), "num_timesteps": saved[name][-1]}
        assert LexDQN.load(folder / "best_model.zip").num_timesteps == saved[name][-1]
        assert np.load(folder / "evaluations.npz")["timesteps"].tolist() == steps.tolist()
    assert saved["obj1"] != saved["reward"] or saved["obj2"] != saved["reward"]  # the metric makes a difference


# Objective 1 is 1 per step whatever the bin: every evaluation ties on it exactly, and objective 2 decides
TIED_FIRST_OBJECTIVE = np.array([[1.0, 0.0], [1.0, 1.0], [1.0, 2.0], [1.0, 0.5], [1.0, 3.0]], dtype=np.float32)


def test_the_default_best_model_of_a_lex_model_is_lexicographic(tmp_path, one_thread):
    def tied_env() -> DummyVecEnv:
        env = DummyVecEnv([lambda: make_test_env(LexChoiceEnv(table=TIED_FIRST_OBJECTIVE), "[R0,R1]", patience=None)])
        env.seed(7)
        return env

    model = LexDQN("MlpPolicy", MultiObjectiveReward(LexChoiceEnv(table=TIED_FIRST_OBJECTIVE), "[R0,R1]"), seed=0,
                   tensorboard_log=str(tmp_path / "tb"), **{**LEX_CHOICE_HYPERPARAMS, "learning_starts": 50})  # fmt: skip
    saved: dict[str, list[int]] = {}

    class OnNewBest(BaseCallback):
        def _on_step(self) -> bool:
            saved.setdefault(self.parent.best_metric, []).append(self.parent.num_timesteps)
            return True

    callbacks = {
        metric: LexEvalCallback(tied_env(), best_metric=metric, callback_on_new_best=OnNewBest(), n_eval_episodes=5,
                                eval_freq=100, best_model_save_path=str(tmp_path / str(metric)), verbose=0)
        for metric in (None, "obj1")
    }  # fmt: skip
    model.learn(1000, callback=list(callbacks.values()))
    assert callbacks[None].best_metric == "lexicographic"
    logged = SummaryReader(str(tmp_path / "tb")).scalars
    first = logged[logged["tag"] == "eval/mean_obj1"].groupby("step")["value"].first()
    second = logged[logged["tag"] == "eval/mean_obj2"].groupby("step")["value"].first()
    assert (first == 5.0).all()
    # "obj1" keeps the first model for good; the lexicographic metric follows objective 2 where objective 1 ties
    assert saved["obj1"] == [100]
    improvements = [int(step) for i, (step, v) in enumerate(second.items()) if i == 0 or v > second.iloc[:i].max()]
    assert saved["lexicographic"] == improvements and len(improvements) >= 2
    record = json.loads((tmp_path / "None" / "best_model.json").read_text())
    assert record == {"metric": "lexicographic", "value": [5.0, pytest.approx(second.max(), rel=1e-5)],
                      "num_timesteps": improvements[-1]}  # fmt: skip
    # a resumed run reads the saved best back as the same tuple
    resumed = LexEvalCallback(tied_env(), best_model_save_path=str(tmp_path / "None"), eval_freq=100, verbose=0)
    resumed.init_callback(model)
    assert resumed.best_metric_value == pytest.approx((5.0, second.max()), rel=1e-5)
    assert isinstance(resumed.best_metric_value, tuple)


def monitored_below_the_reward_wrapper(seed: int | None = None) -> DummyVecEnv:
    """rl_zoo3's layout: Monitor on the env's own reward, then a reward wrapper (here: its negation) on top."""
    negated = lambda: gym.wrappers.TransformReward(Monitor(gym.make("Pendulum-v1")), lambda r: -r)  # noqa: E731
    env = DummyVecEnv([lambda: MultiDiscreteToBox(negated(), 3)])
    if seed is not None:
        env.seed(seed)
    return env


def test_the_default_best_model_of_a_scalar_model_follows_the_reward_it_learns_from(tmp_path, one_thread):
    model = BinnedDQN("MlpPolicy", monitored_below_the_reward_wrapper(), learning_starts=50, seed=0)
    callback = LexEvalCallback(monitored_below_the_reward_wrapper(3), n_eval_episodes=2, eval_freq=100,
                               best_model_save_path=str(tmp_path), log_path=str(tmp_path), verbose=0)  # fmt: skip
    model.learn(400, callback=callback)
    assert callback.best_metric == "scalar_reward"
    # the learned reward is the negated Monitor return: the metric is minus SB3's mean, so its best is SB3's worst
    assert callback.last_metric_value == pytest.approx(-callback.last_mean_reward, rel=1e-5) and callback.last_metric_value > 0
    evaluations = np.load(tmp_path / "evaluations.npz")
    monitored = evaluations["results"].mean(axis=1)
    assert len(monitored) == 4 and np.unique(monitored).size == 4
    record = json.loads((tmp_path / "best_model.json").read_text())
    assert record == {"metric": "scalar_reward", "value": pytest.approx(-monitored.min(), rel=1e-5),
                      "num_timesteps": int(evaluations["timesteps"][monitored.argmin()])}  # fmt: skip
    # a run resumed from a checkpoint keeps the metric its best model was chosen by
    (tmp_path / "best_model.json").write_text(json.dumps({**record, "metric": "reward", "value": -1e9}))
    resumed = LexEvalCallback(monitored_below_the_reward_wrapper(3), best_model_save_path=str(tmp_path), verbose=0)
    resumed.init_callback(model)
    assert (resumed.best_metric, resumed.best_metric_value) == ("reward", -1e9)


def test_the_lexicographic_metric_needs_objectives(one_thread):
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=3, learning_starts=10)
    env = DummyVecEnv([lambda: make_test_env(gym.make("Pendulum-v1"), None, patience=None)])
    with pytest.raises(ValueError, match=r"best_metric='lexicographic' needs the objectives obj1..objK .*n_objectives=0"):
        model.learn(20, callback=LexEvalCallback(env, best_metric="lexicographic", n_eval_episodes=1, eval_freq=10))


def test_an_unknown_best_metric_names_the_available_ones(one_thread):
    model = LexDQN("MlpPolicy", lex_choice(), learning_starts=1000)
    with pytest.raises(ValueError, match=r"best_metric='FWD' is not a quantity .* \['R0', 'R1', 'length', 'obj1', 'obj2'"):
        model.learn(20, callback=LexEvalCallback(eval_env(None), best_metric="FWD", n_eval_episodes=1, eval_freq=10))


def test_checkpoints_are_complete_pruned_and_found(tmp_path, one_thread):
    model = LexDQN("MlpPolicy", lex_choice(), seed=0, learning_starts=50, buffer_size=1000)
    callback = ResumableCheckpointCallback(save_freq=100, save_path=str(tmp_path), keep_replay_buffers=2)
    model.learn(552, callback=callback)
    names = sorted(os.listdir(tmp_path))
    zips = [f"model_{step}_steps.zip" for step in (100, 200, 300, 400, 500, 552)]  # and one at the end
    # the two newest checkpoints keep their replay buffer and resume state
    buffers = [f"model_{kind}_{step}_steps.pkl" for step in (500, 552) for kind in ("replay_buffer", "resume_state")]
    assert names == sorted(zips + buffers)
    # a checkpoint being written (temporary files) is not a checkpoint
    (tmp_path / "model_600_steps.zip.tmp").write_bytes(b"partial")
    (tmp_path / "model_replay_buffer_600_steps.pkl.tmp").write_bytes(b"partial")
    checkpoint = latest_checkpoint(tmp_path)
    assert checkpoint.num_timesteps == 552 and checkpoint.model_path.name == "model_552_steps.zip"
    assert checkpoint.replay_buffer_path.name == "model_replay_buffer_552_steps.pkl" and checkpoint.vecnormalize_path is None
    assert checkpoint.resume_state_path.name == "model_resume_state_552_steps.pkl"
    assert latest_checkpoint(tmp_path.parent) is None
    with pytest.raises(ValueError, match="save_freq must be an int >= 1, got 0"):
        ResumableCheckpointCallback(save_freq=0, save_path=str(tmp_path))


def test_run_record_and_hparams(tmp_path, one_thread):
    hyperparams = dict(learning_starts=1000, policy_kwargs=dict(net_arch=[16, 16]), lex_update="threshold")
    record = make_run_record("lex_dqn", "LexChoice", hyperparams, SPEC, seed=3)
    model = LexDQN("MlpPolicy", lex_choice(), seed=3, tensorboard_log=str(tmp_path), **hyperparams)
    model.learn(20, callback=RunRecordCallback(tmp_path, record))
    assert json.loads((tmp_path / "run.json").read_text()) == record
    assert record["label"] == "LexChoice [LEX] [LT-5] [SL-01] [TS1] | [2R0,R1] [16,32]"  # LexDQN's default slacks
    hparams = SummaryReader(str(tmp_path)).hparams
    values = dict(zip(hparams["tag"], hparams["value"], strict=True))
    assert values["label"] == record["label"] and values["lex_update"] == "threshold"
    assert values["policy_kwargs.net_arch"] == "[16, 16]" and values["learning_starts"] == 1000


def test_the_last_episodes_reach_the_event_file_when_training_ends(tmp_path, one_thread, monkeypatch):
    # The writer's thread writes queued events when it gets to them; learn() must not return before they are written
    from torch.utils.tensorboard import SummaryWriter

    flushed = []
    flush = SummaryWriter.flush
    monkeypatch.setattr(SummaryWriter, "flush", lambda writer: (flushed.append(writer), flush(writer)))
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=3, learning_starts=50, seed=0, tensorboard_log=str(tmp_path))
    callback = RewardComponentsCallback()
    model.learn(400, callback=callback)  # two episodes: no logger.dump (log_interval 4) flushes the writer
    assert flushed == [callback._writer]

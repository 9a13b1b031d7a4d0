import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnvMultiDiscrete

from sb3_lex import LexDQN, MultiObjectiveReward
from sb3_lex.common.envs import LEX_CHOICE_HYPERPARAMS, LexChoiceEnv, evaluate_lex_choice
from sb3_lex.common.selection import lexicographic_argmax

SMALL = dict(learning_starts=50, batch_size=16, buffer_size=1000, policy_kwargs=dict(net_arch=[32]))


def ant(spec="[5FWD,HLT,CST]"):
    return MultiObjectiveReward(gym.make("Ant-v4"), spec)


def test_shapes_and_inferred_objectives():
    model = LexDQN("MlpPolicy", ant(), n_bins=5, **SMALL)
    assert model.n_objectives == 3
    assert model.q_net(th.zeros(4, 27)).shape == (4, 3, 8, 5)
    assert model.replay_buffer.rewards.shape == (1000, 1, 3)
    action, _ = model.predict(np.zeros(27, np.float32), deterministic=True)
    assert action.shape == (8,) and model.action_space.contains(action)


def test_objective_count_errors():
    with pytest.raises(ValueError, match="reward_space"):
        LexDQN("MlpPolicy", IdentityEnvMultiDiscrete(3))
    with pytest.raises(ValueError, match="n_objectives=2 but the env's reward_space has 3"):
        LexDQN("MlpPolicy", ant(), n_objectives=2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(lex_update="sum"), "lex_update"),
        (dict(selection="union"), "selection"),
        (dict(slack=-0.1), "slack"),
        (dict(loss_threshold=float("nan")), "loss_threshold"),
        (dict(n_steps=0), "n_steps"),
    ],
)
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LexDQN("MlpPolicy", LexChoiceEnv(), **kwargs)


def test_missing_or_wrong_vector_reward_fails_at_first_step():
    model = LexDQN("MlpPolicy", IdentityEnvMultiDiscrete(3), n_objectives=2, **SMALL)
    with pytest.raises(KeyError, match="vector_reward"):
        model.learn(5)

    class TwoRewards(gym.Wrapper):
        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            return obs, reward, terminated, truncated, {**info, "vector_reward": np.array([reward, 0.0])}

    model = LexDQN("MlpPolicy", TwoRewards(IdentityEnvMultiDiscrete(3)), n_objectives=3, **SMALL)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        model.learn(5)


def test_ant_vector_rewards_reach_the_buffer():
    model = LexDQN("MlpPolicy", ant(), n_bins=5, **SMALL)
    model.learn(200)
    rewards = model.replay_buffer.rewards[:200, 0]
    assert set(np.unique(rewards[:, 1])) <= {0.0, 1.0} and rewards[:, 1].sum() > 150  # HLT
    assert np.all(rewards[:, 2] <= 0) and np.all(rewards[:, 2] >= -0.5 * 8)  # CST
    assert np.abs(rewards[:, 0]).max() > 0  # 5FWD
    assert np.isfinite(model.objective_losses).all() and model.objective_losses.shape == (1, 3)
    for k in (1, 2, 3):
        assert model.logger.name_to_value[f"train/update_share_obj{k}"] == 1.0


def _one_step(model):
    """One gradient step on a filled buffer; returns the change of each objective's output rows."""
    model.learn(100)
    last = model.q_net.q_net[-1]
    before = last.weight.detach().clone().view(model.n_objectives, -1, last.in_features)
    model.policy.optimizer = type(model.policy.optimizer)(model.q_net.parameters(), lr=1e-3)  # fresh moments
    model.train(gradient_steps=1, batch_size=16)
    after = last.weight.detach().view(model.n_objectives, -1, last.in_features)
    return (after - before).abs().flatten(1).sum(-1)


@pytest.mark.parametrize("threshold, trained", [(0.0, 0), (1e9, 2)])
def test_threshold_rule_back_propagates_one_objective(threshold, trained):
    model = LexDQN("MlpPolicy", ant(), lex_update="threshold", loss_threshold=threshold, n_bins=3, **SMALL)
    changes = _one_step(model)
    assert changes[trained] > 0
    assert all(changes[k] == 0 for k in range(3) if k != trained), "masked objectives must get no gradient"
    losses = model.objective_losses[0]
    assert np.isfinite(losses[trained]) and np.isnan(np.delete(losses, trained)).all()
    model.learn(100, reset_num_timesteps=False)
    shares = [model.logger.name_to_value[f"train/update_share_obj{k}"] for k in (1, 2, 3)]
    assert shares == [float(k == trained) for k in range(3)]


def test_threshold_rule_picks_first_loss_not_below_threshold():
    model = LexDQN("MlpPolicy", LexChoiceEnv(), lex_update="threshold", **SMALL)
    losses = th.tensor([[[0.1], [5.0]]])  # (B=1, K=2, 1): Huber 0.005 and 4.5
    model._step_losses = []
    model.loss_threshold = 0.01
    assert model._loss(losses, th.zeros_like(losses)).item() == pytest.approx(4.5)
    model.loss_threshold = 0.001
    assert model._loss(losses, th.zeros_like(losses)).item() == pytest.approx(0.005)
    np.testing.assert_allclose(model._step_losses, [[np.nan, 4.5], [0.005, np.nan]])


def test_joint_rule_trains_every_objective():
    model = LexDQN("MlpPolicy", ant(), n_bins=3, **SMALL)
    assert (_one_step(model) > 0).all()


def test_loss_matches_hand_computed_lexicographic_target():
    model = LexDQN("MlpPolicy", LexChoiceEnv(), gamma=0.9, slack=0.05, **SMALL)
    model.learn(100)
    data = model.replay_buffer.sample(16)
    with th.no_grad():
        next_bins = lexicographic_argmax(model.q_net(data.next_observations), 0.05, "sequential")
        index = next_bins[:, None, :, None].expand(-1, 2, -1, 1)
        next_values = model.q_net_target(data.next_observations).gather(-1, index)[..., 0].mean(-1)  # (B, K)
        target = data.rewards + 0.9 * (1 - data.dones) * next_values
        current_index = data.actions.long()[:, None, :, None].expand(-1, 2, -1, 1)
        current = model.q_net(data.observations).gather(-1, current_index)[..., 0].mean(-1)
        expected = [th.nn.functional.smooth_l1_loss(current[:, k], target[:, k]).item() for k in range(2)]
    model.replay_buffer.sample = lambda *args, **kwargs: data
    model.train(gradient_steps=1, batch_size=16)
    np.testing.assert_allclose(model.objective_losses[0], expected, rtol=1e-5)
    assert model.logger.name_to_value["train/loss"] == pytest.approx(sum(expected), rel=1e-5)


def test_losses_are_available_to_callbacks():
    seen = []

    def record(locals_, globals_):
        if model.num_timesteps > 60:
            seen.append(model.objective_losses.copy())
        return True

    model = LexDQN("MlpPolicy", LexChoiceEnv(), lex_update="threshold", loss_threshold=1e9, **SMALL)
    model.learn(100, callback=record)
    assert len(seen) > 30 and all(s.shape == (1, 2) and np.isnan(s[0, 0]) and s[0, 1] >= 0 for s in seen)


def test_save_load_round_trip(tmp_path):
    model = LexDQN("MlpPolicy", LexChoiceEnv(), selection="intersection", slack=0.2, seed=0, **SMALL)
    model.learn(100)
    obs = np.stack([model.observation_space.sample() for _ in range(16)])
    actions, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "lex.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")

    loaded = LexDQN.load(tmp_path / "lex.zip", env=model.get_env())
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    assert (loaded.n_objectives, loaded.selection, loaded.slack) == (2, "intersection", 0.2)
    assert (loaded.q_net.selection, loaded.q_net.slack) == ("intersection", 0.2)
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, loaded.policy.state_dict()[key]), key
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)
    np.testing.assert_array_equal(loaded.replay_buffer.rewards, model.replay_buffer.rewards)
    assert loaded.replay_buffer.sample(8).rewards.shape == (8, 2)
    loaded.learn(20, reset_num_timesteps=False)


def test_n_envs_and_optimize_memory_usage():
    env = make_vec_env(LexChoiceEnv, n_envs=2)
    model = LexDQN(
        "MlpPolicy",
        env,
        optimize_memory_usage=True,
        replay_buffer_kwargs=dict(handle_timeout_termination=False),
        n_objectives=2,
        **SMALL,
    )
    model.learn(100)
    assert model.replay_buffer.rewards.shape == (500, 2, 2)
    filled = model.replay_buffer.rewards[:50]
    assert np.all(filled.sum(-1) > 0)  # every stored vector is a real reward of the table (none sums to 0)
    assert model.replay_buffer.sample(8).rewards.shape == (8, 2)


def test_learns_lexicographic_optimum(one_thread):
    """
    The optimum of the sum and of objective 2 alone is bin 2; the lexicographic optimum is bin 1 (context 0),
    which a random or untrained agent picks 1/5 of the time and a scalar agent never.
    """
    shares = []
    for seed in range(4):
        model = LexDQN("MlpPolicy", LexChoiceEnv(), seed=seed, **LEX_CHOICE_HYPERPARAMS)
        if seed == 0:
            assert evaluate_lex_choice(model)[0] < 0.5
        model.learn(5000)
        shares.append(evaluate_lex_choice(model)[0])
    assert sum(share > 0.95 for share in shares) >= 3, shares


def test_reward_space_of_lex_choice_env():
    env = LexChoiceEnv(n_dims=3)
    assert env.reward_space == spaces.Box(-np.inf, np.inf, (2,), np.float32)
    obs, _ = env.reset(seed=0)
    contexts = obs[:6].reshape(3, 2).argmax(-1)
    best = np.where(contexts == 0, 1, 3)
    _, reward, *_, info = env.step(best)
    np.testing.assert_allclose(info["vector_reward"], [1.0, 0.6])
    assert reward == pytest.approx(1.6) and info["lexicographic_share"] == 1.0


def test_ant_with_defaults():
    model = LexDQN("MlpPolicy", MultiObjectiveReward(gym.make("Ant-v4"), "[5FWD,HLT,CST]")).learn(2000)
    assert (model.n_objectives, model.lex_update, model.selection, model.slack) == (3, "joint", "sequential", 0.01)
    assert model._n_updates == (2000 - 100) // 4
    assert model.replay_buffer.rewards[:2000, 0].shape == (2000, 3)


@pytest.mark.parametrize("selection", ["sequential", "intersection"])
def test_missing_bins_of_uneven_dimensions_are_never_chosen(selection):
    from stable_baselines3.common.utils import ConstantSchedule

    from sb3_lex.lex_dqn.policies import LexDQNPolicy

    policy = LexDQNPolicy(
        spaces.Box(-1, 1, (4,), np.float32), spaces.MultiDiscrete([2, 7]), ConstantSchedule(1e-3),
        net_arch=[8], n_objectives=3, selection=selection,
    )  # fmt: skip
    actions = policy._predict(th.randn(500, 4, generator=th.Generator().manual_seed(0)))
    assert actions[:, 0].max() <= 1 and actions[:, 1].max() <= 6
    assert len(actions[:, 1].unique()) > 2  # the wide dimension does use its bins

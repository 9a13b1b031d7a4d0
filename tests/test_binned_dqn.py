import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnv, IdentityEnvMultiDiscrete
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.utils import ConstantSchedule

from sb3_lex import BinnedDQN, MultiDiscreteToBox
from sb3_lex.binned_dqn.policies import BinnedDQNPolicy

SMALL = dict(learning_starts=50, batch_size=16, buffer_size=1000, policy_kwargs=dict(net_arch=[32]))


@pytest.mark.parametrize("nvec", [[3], [5, 5], [2, 7, 4], [11] * 8])
def test_q_shapes_and_greedy_bins(nvec):
    obs_space = spaces.Box(-1, 1, (4,), np.float32)
    policy = BinnedDQNPolicy(obs_space, spaces.MultiDiscrete(nvec), ConstantSchedule(1e-3), net_arch=[16])
    obs = th.rand(6, 4)
    q_values = policy.q_net(obs)
    assert q_values.shape == (6, len(nvec), max(nvec))
    actions = policy._predict(obs)
    assert actions.shape == (6, len(nvec))
    np.testing.assert_array_equal(actions.numpy(), q_values.argmax(-1).numpy())
    # bins past a dimension's size are never chosen
    assert np.all(actions.numpy() < np.array(nvec))
    assert th.isneginf(q_values[:, np.argmin(nvec), min(nvec) :]).all() if min(nvec) < max(nvec) else True
    single, _ = policy.predict(obs[0].numpy())
    assert single.shape == (len(nvec),) and policy.action_space.contains(single)


def test_discrete_action_space():
    model = BinnedDQN("MlpPolicy", IdentityEnv(4), **SMALL)
    assert model.q_net(th.tensor([2])).shape == (1, 1, 4)
    action, _ = model.predict(np.array(2), deterministic=True)
    assert action.shape == () and model.action_space.contains(int(action))


def test_box_env_is_binned():
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=7, **SMALL)
    assert model.action_space == spaces.MultiDiscrete([7])
    model = BinnedDQN("MlpPolicy", gym.make("Ant-v4"), **SMALL)
    assert model.action_space == spaces.MultiDiscrete([11] * 8)
    assert model.env.get_attr("n_bins") == [11]


def test_env_errors():
    with pytest.raises(TypeError, match="wrapper_class=MultiDiscreteToBox"):
        BinnedDQN("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=2))
    with pytest.raises(ValueError, match="n_bins=5 applies to Box"):
        BinnedDQN("MlpPolicy", IdentityEnvMultiDiscrete(3), n_bins=5)
    with pytest.raises(ValueError, match="n_bins"):
        BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=1)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(exploration_schedule="cosine"), "exploration_schedule"),
        (dict(target_update_interval=0), "target_update_interval"),
        (dict(target_update_interval="step"), "target_update_interval"),
        (dict(exploration_decay=1.5), "exploration_decay"),
        (dict(exploration_initial_eps=-0.1), "exploration_initial_eps"),
        (dict(n_steps=0), "n_steps"),
        (dict(n_steps=2.0), "n_steps"),
        (dict(exploration_warmup_episodes=-1), "exploration_warmup_episodes"),
        (dict(per_dimension_exploration=1), "per_dimension_exploration must be True or False, got 1"),
    ],
)
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BinnedDQN("MlpPolicy", "Pendulum-v1", **kwargs)


def test_bias_free_layers():
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[32, 16], bias=False, activation_fn=th.nn.Tanh))
    linears = [m for m in model.q_net.q_net if isinstance(m, th.nn.Linear)]
    assert [layer.out_features for layer in linears] == [32, 16, 11]
    assert all(layer.bias is None for layer in linears)
    assert any(isinstance(m, th.nn.Tanh) for m in model.q_net.q_net)


@pytest.mark.parametrize("bias", [True, False])
def test_layer_norm_trunk(tmp_path, bias):
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[32, 16], layer_norm=True, bias=bias))
    kinds = [type(m).__name__ for m in model.q_net.q_net]
    assert kinds == ["Linear", "LayerNorm", "ReLU", "Linear", "LayerNorm", "ReLU", "Linear"]
    norms = [m for m in model.q_net.q_net if isinstance(m, th.nn.LayerNorm)]
    assert all((norm.bias is not None) == bias for norm in norms)
    # every hidden layer's features are normalised: zero mean, unit variance per sample
    features = model.q_net.q_net[:2](th.rand(5, 3) * 100)
    th.testing.assert_close(features.mean(-1), th.zeros(5), atol=1e-4, rtol=0)
    model.save(tmp_path / "model.zip")
    loaded = BinnedDQN.load(tmp_path / "model.zip")
    assert loaded.policy.q_net_kwargs["layer_norm"] and isinstance(loaded.q_net.q_net[1], th.nn.LayerNorm)
    # the default trunk has none
    assert not any(isinstance(m, th.nn.LayerNorm) for m in BinnedDQN("MlpPolicy", "Pendulum-v1").q_net.modules())


@pytest.mark.parametrize("layer_norm", ["all", "first", 1, None])
def test_layer_norm_rejects_other_values(layer_norm):
    with pytest.raises(ValueError, match=f"layer_norm must be True or False, got {layer_norm!r}"):
        BinnedDQN("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(layer_norm=layer_norm))


@pytest.mark.parametrize("per_dimension", [False, True])
def test_per_dimension_exploration(per_dimension):
    """Whole-action epsilon changes all 8 dimensions at once; per-dimension epsilon changes each one alone."""
    model = BinnedDQN("MlpPolicy", "Ant-v4", n_bins=5, per_dimension_exploration=per_dimension, seed=0, **SMALL)
    obs = np.stack([model.observation_space.sample() for _ in range(4000)])
    greedy, _ = model.predict(obs, deterministic=True)
    model.exploration_rate = 0.3
    np.random.seed(0)
    changed = [np.flatnonzero(model.predict(o[None])[0][0] != g) for o, g in zip(obs, greedy, strict=True)]
    changed_dims = np.array([len(c) for c in changed])
    # a random bin equals the greedy one with probability 1/5: 0.3 * 4/5 = 24% of the dimensions change
    assert changed_dims.mean() / 8 == pytest.approx(0.24, abs=0.02)
    if per_dimension:
        # dimensions change independently: a single changed dimension is the most common case
        assert np.mean(changed_dims == 1) > 0.25 and np.mean(changed_dims >= 5) < 0.1
    else:
        # the whole action is resampled: when it is, most dimensions change together
        assert np.mean(changed_dims == 1) < 0.01 and np.mean(changed_dims >= 5) > 0.2
    model.exploration_rate = 1.0
    # every bin, both ends included, is drawn equally often
    counts = np.bincount(model.predict(obs)[0].ravel(), minlength=6)
    assert counts[5] == 0 and np.all(np.abs(counts[:5] / counts.sum() - 0.2) < 0.01)
    model.exploration_rate = 0.0
    np.testing.assert_array_equal(model.predict(obs)[0], greedy)


def test_train_changes_weights_and_target_is_double_dqn():
    model = BinnedDQN("MlpPolicy", "Ant-v4", n_bins=5, **SMALL)
    model.learn(60)  # fill the buffer past learning_starts
    before = [p.detach().clone() for p in model.q_net.parameters()]
    target_before = [p.detach().clone() for p in model.q_net_target.parameters()]
    model.train(gradient_steps=5, batch_size=16)
    after = list(model.q_net.parameters())
    assert all(not th.equal(b, a) for b, a in zip(before, after, strict=True)), "every layer must receive a gradient"
    # the target network only moves on its own schedule
    assert all(th.equal(b, a) for b, a in zip(target_before, model.q_net_target.parameters(), strict=True))


def test_loss_matches_hand_computed_double_dqn_target():
    model = BinnedDQN("MlpPolicy", "Ant-v4", n_bins=5, gamma=0.9, **SMALL)
    model.learn(60)
    data = model.replay_buffer.sample(16)
    with th.no_grad():
        next_bins = model.q_net(data.next_observations).argmax(-1)  # online network chooses
        next_values = model.q_net_target(data.next_observations).gather(-1, next_bins[..., None])[..., 0].mean(-1)
        target = data.rewards[:, 0] + 0.9 * (1 - data.dones[:, 0]) * next_values
        current = model.q_net(data.observations).gather(-1, data.actions.long()[..., None])[..., 0].mean(-1)
    expected = th.nn.functional.smooth_l1_loss(current, target)
    model.replay_buffer.sample = lambda *args, **kwargs: data
    model.train(gradient_steps=1, batch_size=16)
    assert model.logger.name_to_value["train/loss"] == pytest.approx(expected.item(), rel=1e-5)


def test_episodic_exploration_and_episode_target_updates():
    env = gym.wrappers.TimeLimit(MultiDiscreteToBox(gym.make("Pendulum-v1").unwrapped, 3), max_episode_steps=10)
    model = BinnedDQN(
        "MlpPolicy",
        env,
        exploration_schedule="episodic",
        exploration_initial_eps=0.9,
        exploration_decay=0.5,
        exploration_warmup_episodes=2,
        exploration_final_eps=0.1,
        target_update_interval="episode",
        learning_starts=5,
        train_freq=1,
        **{k: v for k, v in SMALL.items() if k != "learning_starts"},
    )
    rates, target_updates = [], []
    update_target = model._update_target

    def record_update():
        target_updates.append(model.num_timesteps)
        update_target()

    model._update_target = record_update
    model.learn(60, callback=lambda locals_, globals_: rates.append(model.exploration_rate) or True)
    # the rate that acts at each step: 0.9 during the warm-up episodes, then x0.5 per episode, floor 0.1
    episode_rates = rates[::10]
    assert episode_rates == pytest.approx([0.9, 0.9, 0.9, 0.45, 0.225, 0.1125])
    assert rates[:30] == [0.9] * 30 and rates[30:40] == [0.45] * 10
    # the target network is copied at the end of each episode, and only then
    assert target_updates == [10, 20, 30, 40, 50, 60]
    assert all(th.equal(a, b) for a, b in zip(model.q_net.parameters(), model.q_net_target.parameters(), strict=True)) is False


def test_linear_exploration_matches_sb3_schedule():
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", exploration_fraction=0.5, exploration_final_eps=0.2, **SMALL)
    rates = []
    model.learn(100, callback=lambda locals_, globals_: rates.append(model.exploration_rate) or True)
    # rates[t] acts at step t + 1: SB3's linear schedule at progress t / 100
    assert rates[0] == 1.0 and rates[1] == pytest.approx(1.0 - 0.8 / 50)
    assert rates[25] == pytest.approx(0.6)
    assert rates[50:] == pytest.approx([0.2] * 50)


def test_save_load_round_trip(tmp_path):
    model = BinnedDQN("MlpPolicy", "Ant-v4", n_bins=5, seed=1, **SMALL)
    model.learn(100)
    obs = np.stack([model.observation_space.sample() for _ in range(8)])
    actions, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")

    loaded = BinnedDQN.load(tmp_path / "model.zip", env=model.get_env())
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    for key, value in model.policy.state_dict().items():
        assert th.equal(value, loaded.policy.state_dict()[key]), key
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)
    assert loaded.replay_buffer.size() == model.replay_buffer.size() == 100
    np.testing.assert_array_equal(loaded.replay_buffer.actions, model.replay_buffer.actions)
    np.testing.assert_array_equal(loaded.replay_buffer.observations, model.replay_buffer.observations)
    assert loaded.policy.optimizer.state_dict()["state"].keys() == model.policy.optimizer.state_dict()["state"].keys()
    # training resumes
    loaded.learn(52, reset_num_timesteps=False)
    assert loaded.num_timesteps == 152 and loaded.replay_buffer.size() == 152


def test_n_step_model_loads_without_the_ignored_n_steps_warning(tmp_path, recwarn):
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_steps=5, **SMALL)
    assert model.replay_buffer_class is NStepReplayBuffer and model.replay_buffer.n_steps == 5
    model.save(tmp_path / "model.zip")
    loaded = BinnedDQN.load(tmp_path / "model.zip")
    assert loaded.replay_buffer.n_steps == 5
    assert not [w for w in recwarn if "is ignored" in str(w.message)]
    # a buffer class the user chose still gets SB3's warning: n_steps does not configure it
    with pytest.warns(UserWarning, match="`n_steps=5` is ignored"):
        BinnedDQN("MlpPolicy", "Pendulum-v1", n_steps=5, replay_buffer_class=ReplayBuffer, **SMALL)


def _rollout(seed):
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=5, seed=seed, train_freq=1, **SMALL)
    actions, rewards = [], []

    def record(locals_, globals_):
        actions.append(locals_["actions"].copy())
        rewards.append(locals_["rewards"].copy())
        return True

    model.learn(200, callback=record)
    return np.array(actions), np.array(rewards), model.q_net.state_dict()


def test_seeded_determinism():
    actions, rewards, params = _rollout(3)
    actions2, rewards2, params2 = _rollout(3)
    np.testing.assert_array_equal(actions, actions2)
    np.testing.assert_array_equal(rewards, rewards2)
    assert all(th.equal(params[k], params2[k]) for k in params)
    actions3, _, _ = _rollout(4)
    assert not np.array_equal(actions, actions3)


def test_n_envs():
    env = make_vec_env("Pendulum-v1", n_envs=2, wrapper_class=MultiDiscreteToBox, wrapper_kwargs=dict(n_bins=5))
    model = BinnedDQN("MlpPolicy", env, target_update_interval=10, **SMALL)
    model.learn(200)
    assert model.num_timesteps == 200
    assert model.replay_buffer.size() == 100 and model.replay_buffer.actions.shape[1:] == (2, 1)
    actions, _ = model.predict(env.reset(), deterministic=True)
    assert actions.shape == (2, 1)


def test_learns_pendulum(one_thread):
    """A random policy scores about -1200 on Pendulum; a learned one better than -400."""
    model = BinnedDQN(
        "MlpPolicy",
        "Pendulum-v1",
        n_bins=5,
        learning_rate=1e-3,
        buffer_size=20_000,
        learning_starts=1000,
        batch_size=64,
        train_freq=1,
        gamma=0.98,
        target_update_interval=300,
        exploration_fraction=0.2,
        policy_kwargs=dict(net_arch=[64, 64]),
        seed=0,
    )
    random_return, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=5, deterministic=True)
    model.learn(12_000)
    mean_return, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=10, deterministic=True)
    assert random_return < -700
    assert mean_return > -400


@pytest.mark.parametrize("head", [{}, dict(layer_norm=True)])
def test_learns_identity_multi_discrete(one_thread, head):
    """Reward 1 per step when every dimension matches the observation: random play gets ~1/16 of the steps."""
    env = IdentityEnvMultiDiscrete(dim=4, ep_length=100)
    model = BinnedDQN(
        "MlpPolicy",
        env,
        learning_rate=1e-3,
        learning_starts=500,
        batch_size=64,
        train_freq=1,
        target_update_interval=250,
        exploration_fraction=0.3,
        policy_kwargs=dict(net_arch=[64], **head),
        seed=0,
    )
    untrained, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=5)
    model.learn(6000)
    mean_return, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=10)
    assert untrained < 40
    assert mean_return > 90


def test_ant_with_defaults():
    model = BinnedDQN("MlpPolicy", "Ant-v4").learn(1000)
    assert model.num_timesteps == 1000 and model.replay_buffer.size() == 1000
    assert model._n_updates == (1000 - 100) // 4  # learning_starts=100, train_freq=4, gradient_steps=1
    actions = model.replay_buffer.actions[:1000, 0]
    assert actions.shape == (1000, 8) and actions.min() == 0 and actions.max() == 10


def test_cnn_and_multi_input_policies():
    from stable_baselines3.common.envs import FakeImageEnv, SimpleMultiObsEnv

    cnn = BinnedDQN("CnnPolicy", FakeImageEnv(screen_height=36, screen_width=36, discrete=True), **SMALL)
    assert type(cnn.q_net.features_extractor).__name__ == "NatureCNN"
    multi = BinnedDQN("MultiInputPolicy", SimpleMultiObsEnv(random_start=False), **SMALL)
    assert type(multi.q_net.features_extractor).__name__ == "CombinedExtractor"
    for model in (cnn, multi):
        model.learn(60)
        assert model._n_updates == 3  # after steps 52, 56 and 60
        obs = model.observation_space.sample()
        action, _ = model.predict(obs, deterministic=True)
        assert model.action_space.contains(int(action))


def test_learn_defaults_and_bad_timesteps(monkeypatch):
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", **SMALL)
    seen = {}
    monkeypatch.setattr(
        BinnedDQN.__mro__[1], "learn", lambda self, total_timesteps, **kwargs: seen.update(kwargs, steps=total_timesteps)
    )
    model.learn()
    assert seen["steps"] == 100_000 and seen["tb_log_name"] == "BinnedDQN"
    model.learn(1e3)
    assert seen["steps"] == 1000 and isinstance(seen["steps"], int)
    for bad in (0, -5, 2.5, True):
        with pytest.raises(ValueError, match="total_timesteps"):
            model.learn(bad)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(bin_noise_std=0.3), "'bin_noise_std' was retired .* commit 70e0d37 .* section 'The Ant recipe study"),
        (dict(target_network=False), "'target_network' was retired .* CrossQ's ingredients"),
        (dict(reset_interval=70000), "'reset_interval' moved; use callback PeriodicResetCallback"),
        (dict(policy_kwargs=dict(n_quantiles=8)), "'n_quantiles' was retired .* a distributional head"),
        (dict(policy_kwargs=dict(dueling=True)), "'dueling' was retired"),
    ],
)
def test_retired_options_raise_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BinnedDQN("MlpPolicy", "Pendulum-v1", **kwargs)


def test_unknown_options_still_raise_type_errors():
    with pytest.raises(TypeError, match="unexpected keyword argument 'n_bin'"):
        BinnedDQN("MlpPolicy", "Pendulum-v1", n_bin=5)


def test_a_model_saved_with_retired_options_at_their_defaults_loads(tmp_path):
    """Models saved before the options were retired keep them in policy_kwargs, at their defaults."""
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=5, **SMALL)
    model.policy_kwargs = {**model.policy_kwargs, "n_critics": 1, "dueling": False, "n_quantiles": None}
    model.save(tmp_path / "old")
    loaded = BinnedDQN.load(tmp_path / "old")
    assert "n_critics" not in loaded.policy_kwargs and loaded.q_net.q_net[-1].out_features == 5
    model.policy_kwargs = {**model.policy_kwargs, "n_critics": 2}
    model.save(tmp_path / "twin")
    with pytest.raises(ValueError, match="'n_critics' was retired"):
        BinnedDQN.load(tmp_path / "twin")

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnvMultiDiscrete
from tbparse import SummaryReader

from sb3_lex import LexDQN, MultiObjectiveReward
from sb3_lex.common.envs import LexChoiceEnv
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
        (dict(slack=[0.1, 0.1]), r"slack has 2 values, but 2 objectives with selection='sequential' need 1"),
        (dict(absolute_slack=[0.1], selection="intersection"), r"absolute_slack has 1 values.* need 2"),
        (dict(td_error_slack=float("inf")), "td_error_slack"),
        (dict(td_error_slack="1"), "td_error_slack"),
        (dict(loss_threshold=float("nan")), "loss_threshold"),
        (dict(n_steps=0), "n_steps"),
        (dict(bootstrap="per_objective"), "'bootstrap' was retired .* commit 70e0d37"),
        (dict(scalarised_exploration=0.5), "'scalarised_exploration' was retired"),
        (dict(td_error_decay=0.9), "'td_error_decay' was retired"),
        (dict(lagrangian_base_weights=[1, 1]), r"'lagrangian_base_weights' moved; use lagrangian_kwargs=dict\(base_weights"),
        (dict(lagrangian_kwargs=dict(relax=0.5)), "lagrangian_kwargs=.* needs selection='lagrangian'"),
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
    model.loss_threshold = 0.01
    loss, first, weighted = model._loss(losses, th.zeros_like(losses))
    assert loss.item() == pytest.approx(4.5) and weighted is None
    model.loss_threshold = 0.001
    loss, second, _ = model._loss(losses, th.zeros_like(losses))
    assert loss.item() == pytest.approx(0.005)
    np.testing.assert_allclose([first, second], [[np.nan, 4.5], [0.005, np.nan]])


def test_loss_has_no_side_effects():
    model = LexDQN("MlpPolicy", LexChoiceEnv(), lex_update="weighted", **SMALL)
    state = {name: value.clone() for name, value in model.q_net.state_dict().items()}
    attributes = dict(vars(model))
    current, target = th.tensor([[[0.1], [5.0]]]), th.zeros(1, 2, 1)
    first, second = model._loss(current, target), model._loss(current, target)
    # the weighted term: the Huber loss of the summed values, 5.1 against 0
    assert first[0].item() == second[0].item() and first[2] == second[2] == pytest.approx(5.1 - 0.5)
    assert all(th.equal(value, model.q_net.state_dict()[name]) for name, value in state.items())
    assert vars(model).keys() == attributes.keys() and all(vars(model)[k] is v for k, v in attributes.items())


def test_joint_rule_trains_every_objective():
    model = LexDQN("MlpPolicy", ant(), n_bins=3, **SMALL)
    assert (_one_step(model) > 0).all()


def hand_computed_losses(model: LexDQN, data, next_bins: th.Tensor) -> list[float]:
    """The two objectives' Huber losses of a gamma=0.9 Double-DQN step with these next bins, ``(B, K, D)``."""
    with th.no_grad():
        next_values = model.q_net_target(data.next_observations).gather(-1, next_bins[..., None])[..., 0].mean(-1)
        target = data.rewards + 0.9 * (1 - data.dones) * next_values  # (B, K)
        current_index = data.actions.long()[:, None, :, None].expand(-1, 2, -1, 1)
        current = model.q_net(data.observations).gather(-1, current_index)[..., 0].mean(-1)
        return [th.nn.functional.smooth_l1_loss(current[:, k], target[:, k]).item() for k in range(2)]


def train_one_step_on(model: LexDQN, data) -> None:
    model.replay_buffer.sample = lambda *args, **kwargs: data
    model.train(gradient_steps=1, batch_size=16)


def test_loss_matches_hand_computed_lexicographic_target():
    model = LexDQN("MlpPolicy", LexChoiceEnv(), gamma=0.9, slack=0.05, td_error_slack=0.0, **SMALL)
    model.learn(100)
    data = model.replay_buffer.sample(16)
    with th.no_grad():
        next_bins = lexicographic_argmax(model.q_net(data.next_observations), 0.05, "sequential")
    expected = hand_computed_losses(model, data, next_bins[:, None].expand(-1, 2, -1))
    train_one_step_on(model, data)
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


def test_learns_lexicographic_optimum(lex_choice_shares):
    """
    The optimum of the sum and of objective 2 alone is bin 2; the lexicographic optimum is bin 1 (context 0),
    which a random or untrained agent picks 1/5 of the time and a scalar agent never.
    """
    untrained, shares = lex_choice_shares({})
    assert untrained < 0.5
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
    assert (model.n_objectives, model.lex_update, model.selection) == (3, "joint", "sequential")
    assert (model.slack, model.absolute_slack, model.td_error_slack) == (0.01, 0.0, 1.0)
    assert model.q_net.tracks_td_error and model.q_net.td_error_updates.item() == model._n_updates
    assert model._n_updates == (2000 - 100) // 4
    assert model.replay_buffer.rewards[:2000, 0].shape == (2000, 3)


@pytest.mark.parametrize("selection", ["sequential", "intersection", "lagrangian"])
def test_missing_bins_of_uneven_dimensions_are_never_chosen(selection):
    from stable_baselines3.common.utils import ConstantSchedule

    from sb3_lex.lex_dqn.policies import LexDQNPolicy

    policy = LexDQNPolicy(
        spaces.Box(-1, 1, (4,), np.float32), spaces.MultiDiscrete([2, 7]), ConstantSchedule(1e-3),
        net_arch=[8], n_objectives=3, selection=selection,
    )  # fmt: skip
    if selection == "lagrangian":  # a weight of 0 must not turn the missing bins' -inf into NaN
        policy.q_net.objective_weights.copy_(th.tensor([0.0, 2.0, 1.0]))
    actions = policy._predict(th.randn(500, 4, generator=th.Generator().manual_seed(0)))
    assert actions[:, 0].max() <= 1 and actions[:, 1].max() <= 6
    assert len(actions[:, 1].unique()) > 2  # the wide dimension does use its bins


def test_td_error_slack_drives_the_double_dqn_target():
    """The next action of the target is chosen with the TD-error slack in effect before the step, which the step
    then updates from the TD errors of its own batch (no extra forward pass)."""
    model = LexDQN("MlpPolicy", LexChoiceEnv(), gamma=0.9, slack=0.0, td_error_slack=2.0, **SMALL)
    model.learn(100)
    net = model.q_net
    assert net.td_error_updates.item() == model._n_updates > 0
    rms = net.td_error_rms()
    # sequential, K = 2: only objective 1 has a preferred set, so only its slack is in effect
    assert (rms > 0).all() and net.effective_absolute_slacks == pytest.approx((2.0 * rms[0].item(), 0.0))
    # Give objective 1 a slack that keeps most bins, so that a wrong slack would change the next actions
    # rms 0.5 after the bias correction: slack 2 * 0.5
    net.td_error_mean_square.fill_(0.25 * (1 - 0.99 ** net.td_error_updates.item()))
    net._refresh_slacks()
    assert net.effective_absolute_slacks[0] == pytest.approx(1.0)
    data = model.replay_buffer.sample(16)
    with th.no_grad():
        q_next = net(data.next_observations)
        next_bins = lexicographic_argmax(q_next, 0.0, "sequential", absolute_slack=[1.0, 0.0])
        assert not th.equal(next_bins, lexicographic_argmax(q_next, 0.0)), "the slack must matter on this batch"
        index = next_bins[:, None, :, None].expand(-1, 2, -1, 1)
        next_values = model.q_net_target(data.next_observations).gather(-1, index)[..., 0].mean(-1)
        target = data.rewards + 0.9 * (1 - data.dones) * next_values
        current_index = data.actions.long()[:, None, :, None].expand(-1, 2, -1, 1)
        current = net(data.observations).gather(-1, current_index)[..., 0].mean(-1)
        expected = [th.nn.functional.smooth_l1_loss(current[:, k], target[:, k]).item() for k in range(2)]
        ms_before, steps = net.td_error_mean_square.clone(), net.td_error_updates.item()
    model.replay_buffer.sample = lambda *args, **kwargs: data
    model.train(gradient_steps=1, batch_size=16)
    np.testing.assert_allclose(model.objective_losses[0], expected, rtol=1e-5)
    expected_ms = 0.99 * ms_before + 0.01 * (target - current).square().mean(0)
    np.testing.assert_allclose(net.td_error_mean_square.numpy(), expected_ms.numpy(), rtol=1e-5)
    assert net.td_error_updates.item() == steps + 1
    assert model.logger.name_to_value["train/td_error_rms_obj1"] == pytest.approx(net.td_error_rms()[0].item())


def test_slack_options_survive_save_load(tmp_path):
    model = LexDQN(
        "MlpPolicy", ant(), n_bins=3, slack=[0.05, 0.0], absolute_slack=(0.0, 0.2), td_error_slack=[1.5, 0.5],
        seed=0, **SMALL,
    )  # fmt: skip
    model.learn(120)
    model.save(tmp_path / "lex.zip")
    loaded = LexDQN.load(tmp_path / "lex.zip", env=model.get_env())
    # (JSON gives the tuple back as a list)
    for net in (loaded.q_net, loaded.q_net_target):
        expanded = ((0.05, 0.0, 0.0), (0.0, 0.2, 0.0), (1.5, 0.5, 0.0))  # the last objective has none (sequential)
        assert (net.relative_slacks, net.absolute_slacks, net.td_error_slacks) == expanded
    given = [list(v) for v in (loaded.slack, loaded.absolute_slack, loaded.td_error_slack)]
    assert given == [[0.05, 0.0], [0.0, 0.2], [1.5, 0.5]]
    assert th.equal(loaded.q_net.td_error_mean_square, model.q_net.td_error_mean_square)
    assert loaded.q_net.td_error_updates.item() == model._n_updates
    # the floats the selection reads are rebuilt from the loaded statistics
    assert loaded.q_net.effective_absolute_slacks == pytest.approx(model.q_net.effective_absolute_slacks)
    assert loaded.q_net.effective_absolute_slacks[1] > 0.2
    obs = th.as_tensor(np.stack([model.observation_space.sample() for _ in range(32)]))
    np.testing.assert_array_equal(loaded.predict(obs.numpy(), deterministic=True)[0], model.predict(obs.numpy(), True)[0])


def _preferred_bins_logged(tmp_path, **kwargs):
    model = LexDQN("MlpPolicy", LexChoiceEnv(), tensorboard_log=str(tmp_path), seed=0, **{**SMALL, **kwargs})
    model.learn(300, log_interval=1)
    scalars = SummaryReader(str(tmp_path)).scalars
    return {tag: values["value"].to_numpy() for tag, values in scalars.groupby("tag") if "preferred_bins" in tag}


def test_preferred_set_sizes_are_logged(tmp_path, one_thread):
    # A slack that keeps every bin: all 5 bins of each dimension are preferred at every greedy step
    logged = _preferred_bins_logged(tmp_path / "wide", absolute_slack=1e9)
    assert set(logged) == {"rollout/preferred_bins_obj1"}  # sequential, K = 2: the last objective has no set
    assert len(logged["rollout/preferred_bins_obj1"]) > 20 and (logged["rollout/preferred_bins_obj1"] == 5.0).all()
    # No tolerance at all: one bin, unless values tie exactly; intersection: both objectives have a preferred set
    logged = _preferred_bins_logged(tmp_path / "tight", slack=0.0, td_error_slack=0.0, selection="intersection")
    assert set(logged) == {"rollout/preferred_bins_obj1", "rollout/preferred_bins_obj2"}
    for sizes in logged.values():
        assert len(sizes) > 20 and (sizes == 1.0).all()


def test_the_original_rule_has_no_other_tolerance():
    # slack=0.01, td_error_slack=0: exactly the relative rule, no TD-error statistics in the state
    original = LexDQN("MlpPolicy", LexChoiceEnv(), slack=0.01, td_error_slack=0, **SMALL)
    assert not original.q_net.tracks_td_error and "q_net.td_error_mean_square" not in original.policy.state_dict()
    assert original.q_net.relative_slacks == (0.01, 0.0) and original.q_net.effective_absolute_slacks == (0.0, 0.0)
    original.learn(60)
    assert original.q_net.effective_absolute_slacks == (0.0, 0.0)
    assert "q_net.td_error_mean_square" in LexDQN("MlpPolicy", LexChoiceEnv(), **SMALL).policy.state_dict()



"""The distributional head (``policy_kwargs=dict(n_quantiles=...)``) of BinnedDQN and LexDQN; BinnedDQN's identity
learning test is a parameter of tests/test_binned_dqn.py's."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces

from sb3_lex import BinnedDQN, LexDQN
from sb3_lex.common.envs import LexChoiceEnv

SMALL = dict(learning_starts=50, batch_size=16, buffer_size=1000)


def quantile_huber(current: th.Tensor, target: th.Tensor) -> th.Tensor:
    """QR-DQN's loss written out: current (batch, Q), target (batch, Q'); summed over current quantiles."""
    taus = (th.arange(current.shape[-1]) + 0.5) / current.shape[-1]
    delta = target[:, None, :] - current[:, :, None]  # (batch, Q, Q')
    huber = th.where(delta.abs() <= 1, 0.5 * delta**2, delta.abs() - 0.5)
    weight = (taus[None, :, None] - (delta < 0).float()).abs()
    return (weight * huber).sum(dim=1).mean()


def test_quantile_head_shapes_means_and_save_load(tmp_path):
    model = BinnedDQN("MlpPolicy", "Ant-v4", n_bins=5, policy_kwargs=dict(net_arch=[16], n_quantiles=4), **SMALL)
    assert model.q_net.q_net[-1].out_features == 8 * 5 * 4
    obs = th.rand(3, 27)
    quantiles = model.q_net.quantile_values(obs)
    assert quantiles.shape == (3, 8, 5, 4)
    # the Q-values, which choose the bins, are the quantiles' means
    th.testing.assert_close(model.q_net(obs), quantiles.mean(-1))
    model.save(tmp_path / "model.zip")
    loaded = BinnedDQN.load(tmp_path / "model.zip")
    assert loaded.q_net.n_quantiles == loaded.q_net_target.n_quantiles == 4
    th.testing.assert_close(loaded.q_net.quantile_values(obs), quantiles)
    lex = LexDQN("MlpPolicy", LexChoiceEnv(), policy_kwargs=dict(net_arch=[16], n_quantiles=3), **SMALL)
    lex_obs = th.as_tensor(np.stack([lex.observation_space.sample() for _ in range(3)]))
    assert lex.q_net.quantile_values(lex_obs).shape == (3, 2, 2, 5, 3)  # (batch, K, D, N, Q)
    th.testing.assert_close(lex.q_net(lex_obs), lex.q_net.quantile_values(lex_obs).mean(-1))
    with pytest.raises(ValueError, match="needs a distributional head"):
        BinnedDQN("MlpPolicy", "Pendulum-v1").q_net.quantile_values(th.zeros(1, 3))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n_quantiles=1), "n_quantiles must be None or an int >= 2, got 1"),
        (dict(n_quantiles=True), "n_quantiles must be None or an int >= 2, got True"),
        (dict(n_quantiles=8.0), "n_quantiles must be None or an int >= 2, got 8.0"),
        (dict(n_quantiles=8, n_critics=2), "takes one critic and no dueling head, got n_critics=2"),
        (dict(n_quantiles=8, dueling=True), "dueling=True"),
    ],
)
def test_bad_quantile_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BinnedDQN("MlpPolicy", "Pendulum-v1", policy_kwargs=kwargs)


@pytest.mark.parametrize("dim_combination", ["mean", "independent"])
def test_quantile_loss_matches_hand_computed_double_dqn_target(dim_combination):
    kwargs = {**SMALL, "policy_kwargs": dict(net_arch=[32], n_quantiles=4)}
    model = BinnedDQN("MlpPolicy", "Ant-v4", n_bins=5, gamma=0.9, dim_combination=dim_combination, **kwargs)
    model.learn(60)
    data = model.replay_buffer.sample(16)
    with th.no_grad():
        next_bins = model.q_net(data.next_observations).argmax(-1)  # the online means choose, (batch, D)
        index = next_bins[:, :, None, None].expand(16, 8, 1, 4)
        next_quantiles = model.q_net_target.quantile_values(data.next_observations).gather(2, index)[:, :, 0]  # (B, D, Q)
        taken = data.actions.long()[:, :, None, None].expand(16, 8, 1, 4)
        current = model.q_net.quantile_values(data.observations).gather(2, taken)[:, :, 0]
        if dim_combination == "mean":
            next_quantiles, current = next_quantiles.mean(1, keepdim=True), current.mean(1, keepdim=True)
        target = data.rewards[:, :, None] + 0.9 * (1 - data.dones[:, :, None]) * next_quantiles
        # one quantile regression per row (the mean: one per transition; independent: one per dimension)
        expected = quantile_huber(current.flatten(0, 1), target.flatten(0, 1))
    model.replay_buffer.sample = lambda *args, **kwargs: data
    model.train(gradient_steps=1, batch_size=16)
    assert model.logger.name_to_value["train/loss"] == pytest.approx(expected.item(), rel=1e-5)


@pytest.mark.parametrize("selection, lex_update", [("sequential", "joint"), ("lagrangian", "weighted")])
def test_lex_quantile_losses_match_hand_computed_target(selection, lex_update):
    kwargs = {**SMALL, "policy_kwargs": dict(net_arch=[32], n_quantiles=4)}
    model = LexDQN("MlpPolicy", LexChoiceEnv(), gamma=0.9, selection=selection, lex_update=lex_update, **kwargs)
    model.learn(100)
    if selection == "lagrangian":
        model.q_net.objective_weights.copy_(th.tensor([1.5, 0.5]))
    data = model.replay_buffer.sample(16)
    with th.no_grad():
        next_bins = model.q_net.select_bins(model.q_net(data.next_observations))  # (batch, D): one choice for both
        n_dims = next_bins.shape[1]
        index = next_bins[:, None, :, None, None].expand(16, 2, n_dims, 1, 4)
        next_quantiles = model.q_net_target.quantile_values(data.next_observations).gather(3, index)[:, :, :, 0]
        taken = data.actions.long()[:, None, :, None, None].expand(16, 2, n_dims, 1, 4)
        current = model.q_net.quantile_values(data.observations).gather(3, taken)[:, :, :, 0].mean(2)  # (B, K, Q)
        target = data.rewards[:, :, None] + 0.9 * (1 - data.dones[:, :, None]) * next_quantiles.mean(2)
        expected = [quantile_huber(current[:, k], target[:, k]).item() for k in range(2)]
        weights = th.tensor([1.5, 0.5])[None, :, None]
        weighted = quantile_huber((weights * current).sum(1), (weights * target).sum(1)).item()
    model.replay_buffer.sample = lambda *args, **kwargs: data
    model.train(gradient_steps=1, batch_size=16)
    np.testing.assert_allclose(model.objective_losses[0], expected, rtol=1e-5)
    total = sum(expected) + (weighted if lex_update == "weighted" else 0.0)
    assert model.logger.name_to_value["train/loss"] == pytest.approx(total, rel=1e-5)


def test_cvar_quantiles_value_bins_by_their_lowest_quantiles(tmp_path):
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=2, policy_kwargs=dict(net_arch=[4], n_quantiles=4, cvar_quantiles=2))
    head = model.q_net.q_net[-1]
    with th.no_grad():
        head.weight.zero_()
        # bin 0: a sure 0; bin 1: mean 1.25 with a bad tail, given out of order (quantile regression may)
        head.bias.copy_(th.tensor([0.0, 0.0, 0.0, 0.0, 5.0, -10.0, 5.0, 5.0]))
    obs = th.zeros(1, 3)
    th.testing.assert_close(model.q_net(obs), th.tensor([[[0.0, -2.5]]]))  # the mean of the lowest two
    assert model.q_net.select_bins(model.q_net(obs)).item() == 0
    model.save(tmp_path / "model.zip")
    loaded = BinnedDQN.load(tmp_path / "model.zip")
    assert loaded.q_net.cvar_quantiles == 2 and loaded.q_net.select_bins(loaded.q_net(obs)).item() == 0
    # without it, the mean chooses the risky bin
    model.q_net.cvar_quantiles = None
    th.testing.assert_close(model.q_net(obs), th.tensor([[[0.0, 1.25]]]))


@pytest.mark.parametrize(
    "kwargs", [dict(cvar_quantiles=2), dict(n_quantiles=4, cvar_quantiles=5), dict(n_quantiles=4, cvar_quantiles=0)]
)
def test_bad_cvar_quantiles(kwargs):
    with pytest.raises(ValueError, match="cvar_quantiles must be None or an int in \\[1, n_quantiles\\]"):
        BinnedDQN("MlpPolicy", "Pendulum-v1", policy_kwargs=kwargs)


class RiskyChoiceEnv(gym.Env):
    """One-step episodes: action 0 pays 1 for sure, action 1 pays 4 or -1 with equal chances (mean 1.5)."""

    observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.ones(1, np.float32), {}

    def step(self, action):
        reward = 1.0 if action == 0 else float(self.np_random.choice([4.0, -1.0]))
        return np.ones(1, np.float32), reward, True, False, {}


@pytest.mark.parametrize("cvar_quantiles, safe_share", [(None, 0.0), (4, 1.0)])
def test_cvar_agent_learns_the_safe_action(one_thread, cvar_quantiles, safe_share):
    """The mean prefers the risky action; the CVaR of its lower half (-1) is below the safe action's 1."""
    policy_kwargs = dict(net_arch=[16], n_quantiles=8, cvar_quantiles=cvar_quantiles)
    model = BinnedDQN(
        "MlpPolicy", RiskyChoiceEnv(), learning_rate=3e-3, learning_starts=200, batch_size=64, train_freq=1, gamma=0.0,
        target_update_interval=100, exploration_fraction=0.5, policy_kwargs=policy_kwargs, seed=0,
    )  # fmt: skip
    model.learn(1200)
    action, _ = model.predict(np.ones((1, 1), np.float32), deterministic=True)
    assert (action == 0).mean() == safe_share
    values = model.q_net(th.ones(1, 1))[0, 0].detach()
    # the sure 1, and the risky action's mean (1.5) or the mean of its lower half (-1; Huber's quantiles sit higher)
    np.testing.assert_allclose(values, [1.0, 1.5] if cvar_quantiles is None else [1.0, -0.6], atol=0.15)


def test_lex_learns_lexicographic_optimum_with_quantiles(lex_choice_shares):
    """tests/test_lex_dqn.py's optimum test with the distributional head: the rule reads the quantiles' means."""
    untrained, shares = lex_choice_shares(dict(n_quantiles=8))
    assert untrained < 0.5
    assert sum(share > 0.95 for share in shares) >= 3, shares

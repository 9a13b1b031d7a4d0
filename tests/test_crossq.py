"""CrossQ's ingredients: batch renormalisation in the Q-network (``policy_kwargs=dict(batch_norm=True)``) and the update
without a target network (``target_network=False``), for BinnedDQN and LexDQN."""

import copy

import pytest
import torch as th
from stable_baselines3.common.envs import IdentityEnvMultiDiscrete
from stable_baselines3.common.evaluation import evaluate_policy
from torch import nn

from sb3_lex import BinnedDQN, LexDQN
from sb3_lex.binned_dqn.policies import ResettableBatchRenorm1d
from sb3_lex.common.envs import LexChoiceEnv

BATCH_NORM = dict(net_arch=[32, 16], batch_norm=True)
SMALL = dict(learning_starts=50, batch_size=16, buffer_size=1000, policy_kwargs=BATCH_NORM)


def test_batch_renorm_precedes_every_linear_layer_and_is_saved(tmp_path):
    model = BinnedDQN("MlpPolicy", "Ant-v4", n_bins=5, target_network=False, **SMALL)
    layers = [type(layer) for layer in model.q_net.q_net]
    norm, linear, relu = ResettableBatchRenorm1d, nn.Linear, nn.ReLU
    assert layers == [norm, linear, relu, norm, linear, relu, norm, linear]
    assert [layer.num_features for layer in model.q_net.q_net if isinstance(layer, norm)] == [27, 32, 16]
    model.learn(100)  # 13 gradient steps: one forward pass in training mode each
    first = model.q_net.q_net[0]
    assert first.steps.item() == 13 and not th.equal(first.ra_mean, th.zeros(27))
    model.save(tmp_path / "model.zip")
    loaded = BinnedDQN.load(tmp_path / "model.zip")
    assert loaded.target_network is False and loaded.q_net.batch_norm
    for name, buffer in model.q_net.state_dict().items():
        th.testing.assert_close(loaded.q_net.state_dict()[name], buffer)
    # acting uses the running statistics: the same observation gets the same values alone or in a batch
    obs = th.rand(4, 27)
    loaded.policy.set_training_mode(False)
    th.testing.assert_close(loaded.q_net(obs[:1]), loaded.q_net(obs)[:1])


@pytest.mark.parametrize(
    "policy_kwargs, kwargs, match",
    [
        (dict(batch_norm=1), {}, "batch_norm must be True or False, got 1"),
        (dict(batch_norm=True, layer_norm=True), {}, "pass layer_norm=False, got layer_norm=True"),
        (dict(batch_norm=True, batch_norm_momentum=0.0), {}, r"batch_norm_momentum must lie in \(0, 1\], got 0.0"),
        (dict(batch_norm=True, renorm_warmup_steps=-1), {}, "renorm_warmup_steps must be an int >= 0, got -1"),
        ({}, dict(target_network="no"), "target_network must be True or False, got 'no'"),
        ({}, dict(target_network=False, tau=0.005), "tau=0.005 is the target network's update"),
    ],
)
def test_bad_options(policy_kwargs, kwargs, match):
    with pytest.raises(ValueError, match=match):
        BinnedDQN("MlpPolicy", "Pendulum-v1", policy_kwargs=policy_kwargs, **kwargs)


def test_loss_matches_hand_computed_target_of_one_joint_pass():
    model = BinnedDQN("MlpPolicy", "Ant-v4", n_bins=5, gamma=0.9, target_network=False, **SMALL)
    model.learn(60)
    data = model.replay_buffer.sample(16)
    network = copy.deepcopy(model.q_net)
    network.train()  # the statistics of the batch of current and next observations together
    with th.no_grad():
        values = network(th.cat([data.observations, data.next_observations]))
        current, following = values[:16], values[16:]
        next_bins = following.argmax(-1)  # the same network chooses and values
        next_values = following.gather(-1, next_bins[..., None])[..., 0].mean(-1)
        target = data.rewards[:, 0] + 0.9 * (1 - data.dones[:, 0]) * next_values
        taken = current.gather(-1, data.actions.long()[..., None])[..., 0].mean(-1)
    expected = th.nn.functional.smooth_l1_loss(taken, target)
    target_before = [p.detach().clone() for p in model.q_net_target.parameters()]
    model.replay_buffer.sample = lambda *args, **kwargs: data
    model.train(gradient_steps=1, batch_size=16)
    assert model.logger.name_to_value["train/loss"] == pytest.approx(expected.item(), rel=1e-5)
    model._n_calls = model.target_update_interval - 1
    model._on_step()  # a step at which a target network would be copied: there is none to copy
    assert all(th.equal(b, a) for b, a in zip(target_before, model.q_net_target.parameters(), strict=True))


def test_lex_dqn_chooses_the_next_bins_by_its_rule_on_the_joint_pass(monkeypatch):
    model = LexDQN("MlpPolicy", LexChoiceEnv(), target_network=False, **SMALL)
    model.learn(60)
    passes, chosen_from = [], []
    head_values, next_bins = model.q_net.head_values, model._next_bins

    def recording_head_values(obs):
        passes.append(obs.shape[0])
        return head_values(obs)

    def recording_next_bins(next_q_values):
        chosen_from.append(next_q_values)
        return next_bins(next_q_values)

    monkeypatch.setattr(model.q_net, "head_values", recording_head_values)
    monkeypatch.setattr(model, "_next_bins", recording_next_bins)
    before = [p.detach().clone() for p in model.q_net.parameters()]
    model.train(gradient_steps=2, batch_size=16)
    assert passes == [32, 32]  # one pass of current and next observations per gradient step, nothing else
    assert [q.shape for q in chosen_from] == [(16, 2, 2, 5)] * 2  # (batch, K, D, N): the lexicographic rule's input
    assert all(not th.equal(b, a) for b, a in zip(before, model.q_net.parameters(), strict=True))


def test_whole_network_reset_restarts_the_statistics():
    model = BinnedDQN("MlpPolicy", "Ant-v4", n_bins=5, target_network=False, **SMALL).learn(100)
    model.reset_q_net()
    for layer in model.q_net.q_net:
        if isinstance(layer, ResettableBatchRenorm1d):
            assert layer.steps.item() == 0 and th.equal(layer.ra_var, th.ones(layer.num_features))


def test_learns_identity_multi_discrete(one_thread):
    """tests/test_binned_dqn.py's identity test (random play: ~1/16 of 100) with CrossQ's update and network."""
    env = IdentityEnvMultiDiscrete(dim=4, ep_length=100)
    model = BinnedDQN(
        "MlpPolicy", env, learning_rate=1e-3, learning_starts=500, batch_size=64, train_freq=1, target_network=False,
        exploration_fraction=0.3, policy_kwargs=dict(net_arch=[64], batch_norm=True), seed=0,
    )  # fmt: skip
    untrained, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=5)
    model.learn(6000)
    mean_return, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=10)
    assert untrained < 40
    assert mean_return > 90

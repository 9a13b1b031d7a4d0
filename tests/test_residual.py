"""SimBa's residual blocks after the hidden layers (``policy_kwargs=dict(residual_blocks=N)``), for BinnedDQN and LexDQN."""

import pytest
import torch as th
from torch import nn

from sb3_lex import BinnedDQN, LexDQN
from sb3_lex.binned_dqn.policies import ResidualBlock
from sb3_lex.common.envs import LexChoiceEnv

RESIDUAL = dict(net_arch=[32, 16], layer_norm=True, residual_blocks=2, residual_expansion=3)
SMALL = dict(learning_starts=50, batch_size=16, buffer_size=1000, policy_kwargs=RESIDUAL)


def test_blocks_follow_the_hidden_layers_and_are_saved(tmp_path):
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=5, **SMALL)
    linear, norm, relu, block = nn.Linear, nn.LayerNorm, nn.ReLU, ResidualBlock
    layers = list(model.q_net.q_net)
    assert [type(layer) for layer in layers] == [linear, norm, relu, linear, norm, relu, block, block, norm, linear]
    inner = layers[6].branch
    assert [type(layer) for layer in inner] == [norm, linear, relu, linear]
    assert (inner[1].in_features, inner[1].out_features, inner[3].out_features) == (16, 48, 16)
    assert layers[-1].in_features == 16
    model.learn(100)
    model.save(tmp_path / "model.zip")
    loaded = BinnedDQN.load(tmp_path / "model.zip")
    assert (loaded.q_net.residual_blocks, loaded.q_net.residual_expansion) == (2, 3)
    obs = th.rand(4, 3)
    th.testing.assert_close(loaded.q_net(obs), model.q_net(obs))


def test_a_block_adds_its_branch_to_the_stream():
    block = ResidualBlock(8, expansion=2)
    features = th.randn(5, 8)
    th.testing.assert_close(block(features), features + block.branch(features))
    with th.no_grad():
        block.branch[-1].weight.zero_()
        block.branch[-1].bias.zero_()
    th.testing.assert_close(block(features), features)  # a silent branch leaves the stream as it is
    block(features).sum().backward()
    assert block.branch[1].weight.grad is not None


def test_without_layer_norm_only_the_blocks_normalise():
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", **{**SMALL, "policy_kwargs": dict(net_arch=[32], residual_blocks=1)})
    layers = [type(layer) for layer in model.q_net.q_net]
    assert layers == [nn.Linear, nn.ReLU, ResidualBlock, nn.LayerNorm, nn.Linear]


def test_reset_counts_a_block_as_one_layer():
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=5, reset_layers=2, seed=0, **SMALL)
    model.learn(200)
    layers = list(model.q_net.q_net)  # ..., block 6, block 7, LayerNorm 8, Linear 9
    before = [[p.clone() for p in layer.parameters()] for layer in layers]
    model.reset_q_net()
    changed = [
        not all(th.equal(a, b) for a, b in zip(old, layer.parameters(), strict=True))
        for old, layer in zip(before, layers, strict=True)
    ]
    assert changed == [False] * 7 + [True, True, True]  # the last block, the post-norm and the output layer
    assert not any(p in model.policy.optimizer.state for p in layers[7].parameters())
    assert all(p in model.policy.optimizer.state for p in layers[6].parameters())
    for online, target in zip(layers[7:], list(model.q_net_target.q_net)[7:], strict=True):
        assert all(th.equal(a, b) for a, b in zip(online.parameters(), target.parameters(), strict=True))


def test_lex_dqn_takes_the_blocks():
    model = LexDQN("MlpPolicy", LexChoiceEnv(), **SMALL)
    assert sum(isinstance(layer, ResidualBlock) for layer in model.q_net.q_net) == 2
    assert model.q_net(th.as_tensor(model.observation_space.sample()[None])).shape[1:] == model.q_net.q_shape
    model.learn(100)


@pytest.mark.parametrize(
    "policy_kwargs, match",
    [
        (dict(residual_blocks=-1), "residual_blocks must be an int >= 0, got -1"),
        (dict(residual_blocks=1.0), "residual_blocks must be an int >= 0, got 1.0"),
        (dict(residual_blocks=1, residual_expansion=0), "residual_expansion must be an int >= 1, got 0"),
        (dict(residual_blocks=1, batch_norm=True), "residual_blocks=1 carry their own LayerNorms: not combined with batch"),
    ],
)
def test_bad_options(policy_kwargs, match):
    with pytest.raises(ValueError, match=match):
        BinnedDQN("MlpPolicy", "Pendulum-v1", policy_kwargs=policy_kwargs)

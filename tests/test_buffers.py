import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import NStepReplayBuffer

from sb3_lex import LexDQN, MultiObjectiveReward
from sb3_lex.common.buffers import VectorRewardNStepReplayBuffer, VectorRewardReplayBuffer
from sb3_lex.common.envs import LexChoiceEnv

OBS_SPACE = spaces.Box(-10, 10, (3,), np.float32)
ACTION_SPACE = spaces.MultiDiscrete([5, 5])


def _fill(buffers, steps, n_envs, rng):
    """The same transitions into a vector-reward buffer and into one scalar SB3 buffer per objective."""
    vector, scalars = buffers
    for _ in range(steps):
        obs, next_obs = rng.normal(size=(2, n_envs, 3)).astype(np.float32)
        action = rng.integers(0, 5, (n_envs, 2))
        reward = rng.normal(size=(n_envs, len(scalars))).astype(np.float32)
        done = rng.random(n_envs) < 0.15
        truncated = done & (rng.random(n_envs) < 0.3)
        infos = [{"vector_reward": r, "TimeLimit.truncated": t} for r, t in zip(reward, truncated, strict=True)]
        vector.add(obs, next_obs, action, reward[:, 0], done, infos)
        for k, scalar in enumerate(scalars):
            scalar.add(obs, next_obs, action, reward[:, k], done, infos)


@pytest.mark.parametrize("n_envs, buffer_size, steps", [(1, 100, 60), (2, 50, 130)])  # the second wraps around
def test_vector_n_step_returns_match_sb3_per_objective(n_envs, buffer_size, steps):
    kwargs = dict(buffer_size=buffer_size, observation_space=OBS_SPACE, action_space=ACTION_SPACE, n_envs=n_envs)
    vector = VectorRewardNStepReplayBuffer(**kwargs, n_objectives=3, n_steps=3, gamma=0.9)
    scalars = [NStepReplayBuffer(**kwargs, n_steps=3, gamma=0.9) for _ in range(3)]
    _fill((vector, scalars), steps, n_envs, np.random.default_rng(0))

    batch_inds = np.random.default_rng(1).integers(0, vector.size(), 64)
    np.random.seed(2)
    sample = vector._get_samples(batch_inds)
    assert sample.rewards.shape == (64, 3) and sample.discounts.shape == (64, 1)
    for k, scalar in enumerate(scalars):
        np.random.seed(2)  # the same env index per sample
        expected = scalar._get_samples(batch_inds)
        th.testing.assert_close(sample.rewards[:, k : k + 1], expected.rewards)
        for field in ("observations", "actions", "next_observations", "dones", "discounts"):
            th.testing.assert_close(getattr(sample, field), getattr(expected, field), msg=field)
    # some samples were cut short by an episode end, the others bootstrap after 3 steps
    assert (sample.discounts > 0.8).any() and ((sample.discounts - 0.729).abs() < 1e-6).any()


def test_vector_n_step_bad_n_steps():
    with pytest.raises(ValueError, match="n_steps"):
        VectorRewardNStepReplayBuffer(10, OBS_SPACE, ACTION_SPACE, n_objectives=2, n_steps=0)


def test_lex_dqn_n_step_buffer_and_target():
    model = LexDQN("MlpPolicy", LexChoiceEnv(), n_steps=3, gamma=0.5, learning_starts=20, batch_size=8)
    assert type(model.replay_buffer) is VectorRewardNStepReplayBuffer
    assert model.replay_buffer.n_steps == 3 and model.replay_buffer.gamma == 0.5
    model.learn(40)
    # LexChoiceEnv's episodes last 5 steps: 3-step returns sum three reward vectors unless the episode ends first
    sample = model.replay_buffer.sample(256)
    full = sample.discounts[:, 0] == 0.125
    assert full.any() and (~full).any()
    one_step = LexDQN("MlpPolicy", LexChoiceEnv(), learning_starts=20)
    assert type(one_step.replay_buffer) is VectorRewardReplayBuffer


def test_lex_dqn_n_step_on_ant_vector_rewards():
    env = MultiObjectiveReward(gym.make("Ant-v4"), "[5FWD,HLT,CST]")
    model = LexDQN("MlpPolicy", env, n_bins=5, n_steps=3, learning_starts=30, batch_size=16, buffer_size=500)
    model.learn(60)
    assert model.replay_buffer.sample(16).rewards.shape == (16, 3)

"""Coarse-to-fine bins (``bin_schedule``, Growing Q-Networks): which bins the agents act on, learn towards and keep."""

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.envs import IdentityEnvMultiDiscrete
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_lex import BinnedDQN, LexDQN
from sb3_lex.common.envs import LexChoiceEnv

SMALL = dict(learning_starts=50, batch_size=16, buffer_size=1000, policy_kwargs=dict(net_arch=[32]))
SCHEDULE = [(0, 3), (200, 5), (400, 9)]


@pytest.mark.parametrize("exploration", [dict(per_dimension_exploration=True), dict(per_dimension_exploration=False)])
def test_every_action_keeps_to_the_bins_in_use(exploration):
    model = BinnedDQN(
        "MlpPolicy", "Pendulum-v1", n_bins=9, bin_schedule=SCHEDULE, exploration_final_eps=0.5, **exploration, **SMALL
    )
    model.learn(500)  # warm-up random actions to 50, then exploration around the greedy bins
    actions = model.replay_buffer.actions[:500, 0, 0]
    assert set(actions[:200]) == {0, 4, 8}  # -1, 0, 1
    assert set(actions[200:400]) == {0, 2, 4, 6, 8}
    assert set(actions[400:500]) - {0, 2, 4, 6, 8}  # the odd bins come in at 400 steps
    assert model._bin_stride == 1 and model.q_net.bin_mask is None


def test_greedy_and_double_dqn_bins_keep_to_the_bins_in_use():
    model = BinnedDQN("MlpPolicy", "Ant-v4", n_bins=9, bin_schedule=[(0, 3), (10_000, 9)], **SMALL)
    obs = th.rand(64, 27)
    for network in (model.q_net, model.q_net_target):
        values = network(obs)
        assert th.isneginf(values[..., [1, 2, 3, 5, 6, 7]]).all() and th.isfinite(values[..., [0, 4, 8]]).all()
    assert set(model.q_net._predict(obs).unique().tolist()) <= {0, 4, 8}
    assert set(model.q_net.select_bins(model.q_net(obs)).unique().tolist()) <= {0, 4, 8}  # the Double-DQN choice
    model.learn(100)  # the TD update reads the taken and the chosen bins only: its loss stays finite
    assert np.isfinite(model.logger.name_to_value["train/loss"])


def test_the_schedule_survives_save_and_load(tmp_path):
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=9, bin_schedule=SCHEDULE, **SMALL)
    model.learn(250)
    model.save(tmp_path / "model.zip")
    loaded = BinnedDQN.load(tmp_path / "model.zip", env=model.get_env())
    assert loaded.bin_schedule == SCHEDULE and loaded._bin_stride == 2
    assert th.equal(loaded.q_net.bin_mask, model.q_net.bin_mask)
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded._bin_stride == 1


@pytest.mark.parametrize("selection", ["sequential", "intersection", "lagrangian"])
def test_lex_dqn_chooses_among_the_bins_in_use(selection):
    kwargs = dict(lex_update="weighted") if selection == "lagrangian" else {}
    model = LexDQN("MlpPolicy", LexChoiceEnv(), selection=selection, bin_schedule=[(0, 3), (10_000, 5)], **kwargs, **SMALL)
    if selection == "lagrangian":
        model.q_net.objective_weights.copy_(th.tensor([1.0, 0.0]))  # a zero weight times -inf must not choose
    obs = th.as_tensor(np.stack([model.observation_space.sample() for _ in range(32)]))
    assert set(model.q_net._predict(obs).unique().tolist()) <= {0, 2, 4}
    model.learn(200)
    assert set(model.replay_buffer.actions[:200].ravel().tolist()) == {0, 2, 4}


@pytest.mark.parametrize(
    "schedule, match",
    [
        ([], "a non-empty list of"),
        ([(0, 3, 1)], "a non-empty list of"),
        ([(0, 2.5)], "a non-empty list of"),
        ([(100, 3), (200, 9)], "steps must start at 0 and rise"),
        ([(0, 5), (100, 3)], "bins start at >= 2 and rise"),
        ([(0, 1), (100, 9)], "bins start at >= 2 and rise"),
        ([(0, 3), (100, 7)], r"must end at the action space's 9 bins, and bins - 1 must divide 8"),
        ([(0, 4), (100, 9)], r"bins - 1 must divide 8"),
    ],
)
def test_bad_schedules(schedule, match):
    with pytest.raises(ValueError, match=match):
        BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=9, bin_schedule=schedule)


def test_learns_identity_multi_discrete_after_the_bins_grow(one_thread):
    """Each dimension must match the observation's 4 values; the first 1000 steps can reach only two of them"""
    env = IdentityEnvMultiDiscrete(dim=4, ep_length=100)
    model = BinnedDQN(
        "MlpPolicy", env, learning_rate=1e-3, learning_starts=500, batch_size=64, train_freq=1, target_update_interval=250,
        exploration_fraction=0.3, policy_kwargs=dict(net_arch=[64]), seed=0, bin_schedule=[(0, 2), (1000, 4)],
    )  # fmt: skip
    model.learn(1000)
    coarse, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=5)
    model.learn(5000, reset_num_timesteps=False)
    grown, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=10)
    assert coarse < 40  # at most one observation in four can be matched with bins 0 and 3 only
    assert grown > 90

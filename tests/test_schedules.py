import pytest
import torch as th
from stable_baselines3.common.envs import IdentityEnvMultiDiscrete
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_lex import BinnedDQN
from sb3_lex.common.schedules import PeriodicResetCallback, reset_q_network

SMALL = dict(learning_starts=50, batch_size=16, buffer_size=1000, policy_kwargs=dict(net_arch=[32]))


@pytest.mark.parametrize("layers", [1, 2, None])
def test_reset_reinitialises_the_last_layers_for_both_networks_and_forgets_their_moments(layers):
    model = BinnedDQN(
        "MlpPolicy", "Pendulum-v1", n_bins=5, seed=0,
        **{**SMALL, "policy_kwargs": dict(net_arch=[16, 8], layer_norm=True)},
    )  # fmt: skip
    model.learn(100)  # the optimizer has moments for every parameter
    modules = list(model.q_net.q_net)  # Linear, LayerNorm, ReLU, Linear, LayerNorm, ReLU, Linear
    kept = {None: 0, 1: 6, 2: 3}[layers]
    kept_params = [p for module in modules[:kept] for p in module.parameters()]
    reset_params = [p for module in modules[kept:] for p in module.parameters()]
    assert all(p in model.policy.optimizer.state for p in kept_params + reset_params)
    before = {name: p.detach().clone() for name, p in model.q_net.named_parameters()}
    reset_q_network(model, layers)
    for name, p in model.q_net.named_parameters():
        index = int(name.split(".")[1]) if name.startswith("q_net.") else -1
        changed = not th.equal(before[name], p)
        # LayerNorm weights restart at 1 and biases at 0: those may equal what they were if they never moved
        if "weight" in name and isinstance(modules[index] if index >= 0 else None, th.nn.Linear):
            assert changed == (layers is None or index >= kept), name
    for online, target in zip(modules[kept:], list(model.q_net_target.q_net)[kept:], strict=True):
        assert all(th.equal(a, b) for a, b in zip(online.parameters(), target.parameters(), strict=True))
    assert all(p in model.policy.optimizer.state for p in kept_params)
    assert not any(p in model.policy.optimizer.state for p in reset_params)


def test_reset_layers_beyond_the_network_is_an_error():
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", **SMALL)  # net_arch [32]: two linear layers
    with pytest.raises(ValueError, match="layers=3, but the Q-network has 2 linear layers"):
        reset_q_network(model, 3)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(interval=0), "interval must be an int >= 1, got 0"),
        (dict(interval=1e5), "interval must be an int >= 1, got 100000.0"),
        (dict(interval=True), "interval must be an int >= 1"),
        (dict(interval=100, layers=0), "layers .* must be an int >= 1, got 0"),
    ],
)
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PeriodicResetCallback(**kwargs)


def test_resets_follow_the_timesteps_and_continue_after_load(tmp_path):
    callback = PeriodicResetCallback(interval=100, layers=1)
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=5, **SMALL)
    model.learn(150, callback=callback)
    assert callback.n_resets == 1 and model.logger.name_to_value.get("train/n_resets", 1) == 1
    model.save(tmp_path / "model")
    loaded = BinnedDQN.load(tmp_path / "model", env=model.get_env())
    more = PeriodicResetCallback(interval=100, layers=1)  # -i: the resets passed count as done
    loaded.learn(160, reset_num_timesteps=False, callback=more)  # to 310 steps: resets at 200 and 300
    assert more.n_resets == 3


def test_resume_state_keeps_the_count():
    callback = PeriodicResetCallback(interval=100)
    callback.load_resume_state({"n_resets": 0})
    model = BinnedDQN("MlpPolicy", "Pendulum-v1", n_bins=5, **SMALL)
    model.num_timesteps = 100  # a checkpoint saved at the reset's step, before the reset
    model.learn(10, reset_num_timesteps=False, callback=callback)
    assert callback.n_resets == 1 and callback.resume_state() == {"n_resets": 1}


def test_relearns_from_the_kept_buffer_after_a_whole_network_reset(one_thread):
    """An identity task, reset as a whole at 4000 steps: a new network's play, then relearned from the kept buffer."""
    env = IdentityEnvMultiDiscrete(dim=4, ep_length=100)
    model = BinnedDQN(
        "MlpPolicy", env, learning_rate=1e-3, learning_starts=500, batch_size=64, train_freq=1,
        target_update_interval=250, exploration_fraction=0.3, policy_kwargs=dict(net_arch=[64]), seed=0,
    )  # fmt: skip
    callback = PeriodicResetCallback(interval=4000)
    model.learn(4000, callback=callback)
    assert callback.n_resets == 1
    just_reset, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=5)
    model.learn(2000, reset_num_timesteps=False, callback=callback)
    relearned, _ = evaluate_policy(model, model.get_env(), n_eval_episodes=10)
    assert callback.n_resets == 1 and model.replay_buffer.size() == 6000
    assert just_reset < 40  # a new network's greedy play
    assert relearned > 90

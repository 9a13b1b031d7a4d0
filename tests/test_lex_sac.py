"""
LexSAC: K = 1 is SB3's SAC on the same batch, the entropy's share in the K targets, the batched critics, learning on
Pendulum-v1 (K = 1) and the Box-action toy's lexicographic optimum, the multipliers' direction, save/load, resume,
registration, and bad options.
"""

import argparse

import gymnasium as gym
import numpy as np
import pytest
import torch as th
import yaml
from gymnasium import spaces
from rl_zoo3.utils import ALGOS as rl_zoo3_algos
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv
from tbparse import SummaryReader
from torch import nn

from sb3_lex import ALGOS, LexSAC
from sb3_lex.common.checkpoints import ResumableCheckpointCallback, latest_checkpoint, resume
from sb3_lex.common.envs import LEX_CHOICE_BOX_HYPERPARAMS, LEX_CHOICE_BOX_STEPS, LexChoiceBoxEnv, evaluate_lex_choice_box
from sb3_lex.common.naming import make_run_record
from sb3_lex.evaluation.callbacks import LexEvalCallback
from sb3_lex.lex_sac.lex_sac import soft_targets, twin_min, weighted_min
from sb3_lex.lex_sac.policies import LexContinuousCritic
from sb3_lex.zoo import HYPERPARAMS_DIR
from sb3_lex.zoo.experiment import LexExperimentManager
from sb3_lex.zoo.registration import register

SMALL = dict(learning_starts=50, batch_size=16, buffer_size=1000, policy_kwargs=dict(net_arch=[32, 32]))


@pytest.fixture(autouse=True)
def _one_torch_thread(one_thread):
    """Every test here trains or steps small networks: one torch thread (as fast, and reproducible)."""


class ScalarAsVector(gym.Wrapper):
    """The env's own reward as a 1-vector in ``info["vector_reward"]``, with a ``reward_space`` of shape (1,)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.reward_space = spaces.Box(-np.inf, np.inf, (1,), np.float32)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, {**info, "vector_reward": np.array([reward], np.float32)}


def _pendulum() -> gym.Env:
    return ScalarAsVector(gym.make("Pendulum-v1"))


def _copy_sac_weights(sac: SAC, lex: LexSAC) -> None:
    """LexSAC's stacked critics (and actor, entropy coefficient) set to SAC's weights."""
    lex.actor.load_state_dict(sac.actor.state_dict())
    with th.no_grad():
        for critic, source in ((lex.critic, sac.critic), (lex.critic_target, sac.critic_target)):
            for i, q_net in enumerate(source.q_networks):
                linears = [module for module in q_net if isinstance(module, nn.Linear)]
                for weight, bias, linear in zip(critic.weights, critic.biases, linears, strict=True):
                    weight[i].copy_(linear.weight.T)
                    bias[i, 0].copy_(linear.bias)
        lex.log_ent_coef.copy_(sac.log_ent_coef)


def _fill(models: list, n: int = 200, seed: int = 0) -> None:
    """The same random transitions of Pendulum-v1 in every model's buffer."""
    env = _pendulum()
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(n):
        action = env.action_space.sample()
        next_obs, reward, terminated, truncated, info = env.step(action)
        for model in models:
            model.replay_buffer.add(obs, next_obs, action, np.array([reward]), np.array([terminated]), [info])
        obs = env.reset()[0] if terminated or truncated else next_obs


@pytest.mark.parametrize("optimizer_kwargs", [None, {}], ids=["fused_adam", "sb3_adam"])
def test_k1_is_sac_on_the_same_batch(optimizer_kwargs):
    kwargs = dict(batch_size=32, seed=0, policy_kwargs=dict(net_arch=[32, 32]))
    sac = SAC("MlpPolicy", _pendulum(), **kwargs)
    lex = LexSAC("MlpPolicy", _pendulum(), **{**kwargs, "policy_kwargs": {**kwargs["policy_kwargs"],
                 "optimizer_kwargs": optimizer_kwargs}})  # fmt: skip
    assert lex.n_objectives == 1 and lex.objective_weights().tolist() == [1.0]
    _copy_sac_weights(sac, lex)
    _fill([sac, lex])
    for model in (sac, lex):
        model.set_logger(configure(None, []))
        np.random.seed(1), th.manual_seed(1)  # the same batches and the same sampled actions
        model.train(gradient_steps=3, batch_size=32)  # three steps: the Polyak update and Adam's moments count too
    values = sac.logger.name_to_value, lex.logger.name_to_value
    for key in ("train/critic_loss", "train/actor_loss", "train/ent_coef_loss", "train/ent_coef"):
        assert values[1][key] == pytest.approx(values[0][key], rel=1e-5, abs=1e-6), key
    assert values[1]["train/critic_loss_obj1"] == pytest.approx(values[0]["train/critic_loss"], rel=1e-5)
    reference = LexSAC("MlpPolicy", _pendulum(), **kwargs)
    _copy_sac_weights(sac, reference)  # SAC's weights after the steps, stacked as LexSAC's
    for ours, theirs in zip(lex.policy.state_dict().values(), reference.policy.state_dict().values(), strict=True):
        th.testing.assert_close(ours, theirs, rtol=1e-5, atol=1e-6)
    th.testing.assert_close(lex.log_ent_coef, sac.log_ent_coef, rtol=1e-5, atol=1e-6)


def test_with_slack_constraints_the_targets_are_sacs_soft_target_on_the_base_weighted_reward():
    """
    With c = 1 / sum_j beta_j in every objective's target and the critics' minimum taken on the weighted sum,
    sum_k beta_k y_k is SAC's soft target on the reward sum_k beta_k r_k for critics i with values
    sum_k beta_k Q_ik, even where the critics disagree on every objective.
    """
    generator = th.Generator().manual_seed(0)
    beta = th.tensor([0.2, 1.0, 1.0])
    rewards, q, log_prob = th.randn(8, 3, generator=generator), th.randn(2, 8, 3, generator=generator), th.randn(8)
    not_done_discounts, alpha = 0.99 * (th.rand(8, 1, generator=generator) > 0.2), th.tensor([0.3])
    targets = soft_targets(rewards, not_done_discounts, q, log_prob, alpha, 1 / beta.sum(), beta)
    scalar_q = (q * beta).sum(2, keepdim=True)  # each critic's value of the base-weighted reward, (2, 8, 1)
    sac = (rewards * beta).sum(1, keepdim=True) + not_done_discounts * (
        scalar_q.min(0).values - alpha * log_prob.view(-1, 1)
    )
    th.testing.assert_close((targets * beta).sum(1, keepdim=True), sac)


def test_the_critics_minimum_is_taken_on_the_weighted_sum():
    two = th.tensor([[[1.0, 5.0]], [[2.0, 3.0]]])  # critic 0 lower on objective 1, critic 1 on objective 2
    assert weighted_min(two, th.tensor([1.0, 1.0])).tolist() == [[2.0, 3.0]]  # critic 1: 5 < 6
    assert weighted_min(two, th.tensor([1.0, 0.1])).tolist() == [[1.0, 5.0]]  # critic 0: 1.5 < 2.3
    assert soft_targets(th.zeros(1, 2), 1.0, two, th.zeros(1), 0.0, 1.0, th.tensor([1.0, 1.0])).tolist() == [[2.0, 3.0]]
    # the first design, kept as an option: the minimum per objective, lower than either critic's values
    assert twin_min(two, th.tensor([1.0, 1.0]), "per_objective").tolist() == [[1.0, 3.0]]
    per_objective = soft_targets(th.zeros(1, 2), 1.0, two, th.zeros(1), 0.0, 1.0, th.tensor([1.0, 1.0]), "per_objective")
    assert per_objective.tolist() == [[1.0, 3.0]]


def test_the_batched_critics_are_separate_networks_with_k_outputs():
    model = LexSAC("MlpPolicy", LexChoiceBoxEnv(), **SMALL)
    critic = model.critic
    obs, actions = th.rand(5, 3), th.rand(5, 1) * 2 - 1
    values = critic(obs, actions)
    assert isinstance(critic, LexContinuousCritic) and values.shape == (2, 5, 2)
    # each critic is the MLP of its own slice of the stacked weights
    for i in range(2):
        x = th.cat([obs, actions], dim=1)
        for layer, (weight, bias) in enumerate(zip(critic.weights, critic.biases, strict=True)):
            x = x @ weight[i] + bias[i]
            x = th.relu(x) if layer < len(critic.weights) - 1 else x
        th.testing.assert_close(values[i], x)
    # frozen: the same values, gradients for the actions only
    actions.requires_grad_(True)
    critic(obs, actions, frozen=True).sum().backward()
    assert actions.grad is not None and all(p.grad is None for p in critic.parameters())
    assert model.critic.optimizer.defaults.get("fused") is True  # fused Adam by default


class ScriptedReturns(gym.Env):
    """Episodes of 5 steps paying (1, 0) per step for the first ``switch`` episodes and (0, 1) after, whatever the action."""

    def __init__(self, switch: int = 10) -> None:
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.reward_space = spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.switch, self.episodes, self.t = switch, 0, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        vector = np.array([1.0, 0.0] if self.episodes < self.switch else [0.0, 1.0], np.float32)
        done = self.t == 5
        self.episodes += done
        return np.zeros(1, np.float32), float(vector.sum()), done, False, {"vector_reward": vector}


@pytest.mark.parametrize("switch", [10, 1000], ids=["violated", "held"])
def test_a_violated_constraint_raises_its_objectives_weight(switch):
    # no gradient step (learning_starts beyond the run): only the multipliers move, at each episode's end
    rule = dict(base_weights=[1.0, 0.5], smoothing=0.5)
    model = LexSAC("MlpPolicy", ScriptedReturns(switch), learning_starts=10_000, buffer_size=500, lagrangian_kwargs=rule,
                   policy_kwargs=dict(net_arch=[8]))  # fmt: skip
    model.learn(200)  # 40 episodes
    state, weights = model.lagrangian_state, model.objective_weights()
    assert state.episodes == 40 and state.best[0] == 5.0
    np.testing.assert_allclose(model._objective_weights.numpy(), weights, rtol=1e-6)  # what the actor's loss uses
    if switch == 10:  # objective 1's return fell from 5 to 0: its weight 1 + mu_1 * 0.5 rises, objective 2's stays
        assert not state.holds[0] and state.multipliers[0] > 1.0 and weights[0] > 1.5 and weights[1] == 0.5
    else:  # it held: the base weights
        assert state.holds[0] and state.multipliers[0] == 0.0 and weights.tolist() == [1.0, 0.5]


def test_state_logs_save_load_and_predict(tmp_path):
    model = LexSAC("MlpPolicy", LexChoiceBoxEnv(), lagrangian_kwargs=dict(base_weights=[1.0, 0.5], warmup_steps=20),
                   twin_minimum="per_objective", tensorboard_log=str(tmp_path / "tb"), seed=0, **SMALL)  # fmt: skip
    model.learn(150)
    state = model.lagrangian_state
    assert state.episodes == 27 and not np.isnan(state.best[0])  # the 3 episodes that end before step 20 do not count
    state.multipliers[0] = 0.7  # as if the constraint had been violated
    model._apply_objective_weights()
    model.save(tmp_path / "model.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    loaded = LexSAC.load(tmp_path / "model.zip", env=model.get_env())
    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    assert loaded.lagrangian_state is not state and loaded.n_objectives == 2 and loaded.twin_minimum == "per_objective"
    assert loaded.lagrangian_kwargs == model.lagrangian_kwargs and loaded.lagrangian.settings.warmup_steps == 20
    for name in ("mean_return", "best", "integral", "multipliers", "variance", "scale"):
        np.testing.assert_array_equal(getattr(loaded.lagrangian_state, name), getattr(state, name))
    np.testing.assert_allclose(loaded.objective_weights(), [1.0 + 0.7 * 0.5, 0.5])
    np.testing.assert_allclose(loaded._objective_weights.numpy(), [1.35, 0.5])
    obs = np.stack([model.observation_space.sample() for _ in range(16)])
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    assert loaded.replay_buffer.rewards.shape[-1] == 2 and loaded.replay_buffer.size() == 150
    loaded.learn(50, reset_num_timesteps=False)
    assert loaded.lagrangian_state.episodes == 37

    tags = set(SummaryReader(str(tmp_path / "tb")).scalars["tag"])
    assert {"train/critic_loss", "train/critic_loss_obj1", "train/critic_loss_obj2", "train/actor_loss", "train/ent_coef",
            "train/ent_coef_loss", "rollout/weight_obj1", "rollout/weight_obj2", "train/lagrange_obj1"} <= tags  # fmt: skip


def test_a_resumed_run_goes_on_as_the_run_never_stopped(tmp_path):
    """A checkpoint at 150 steps (its resume state too) resumed to 300: the uninterrupted run's weights and multipliers."""

    def make_env() -> DummyVecEnv:
        return DummyVecEnv([lambda: Monitor(LexChoiceBoxEnv())])

    settings = dict(seed=0, lagrangian_kwargs=dict(smoothing=0.5), tensorboard_log=str(tmp_path), **SMALL)
    model = LexSAC("MlpPolicy", make_env(), **settings)
    # every checkpoint keeps its replay buffer and resume state (by default only the newest does)
    model.learn(300, callback=ResumableCheckpointCallback(150, str(tmp_path / "checkpoints"), keep_replay_buffers=None))
    for path in (tmp_path / "checkpoints").glob("*_300_steps*"):
        path.unlink()  # as if stopped between 150 and 300 steps
    checkpoint = latest_checkpoint(tmp_path)
    assert checkpoint.num_timesteps == 150
    resumed = resume(checkpoint, LexSAC, make_env(), 300)
    assert resumed.num_timesteps == 300 and resumed.lagrangian_state.episodes == model.lagrangian_state.episodes == 60
    np.testing.assert_array_equal(resumed.lagrangian_state.multipliers, model.lagrangian_state.multipliers)
    np.testing.assert_array_equal(resumed.lagrangian_state.mean_return, model.lagrangian_state.mean_return)
    for ours, theirs in zip(resumed.policy.state_dict().values(), model.policy.state_dict().values(), strict=True):
        th.testing.assert_close(ours, theirs, rtol=0, atol=0)


def _evaluation(tmp_path, eval_freq: int = 50) -> LexEvalCallback:
    eval_env = DummyVecEnv([lambda: Monitor(LexChoiceBoxEnv())])
    return LexEvalCallback(eval_env, n_eval_episodes=3, eval_freq=eval_freq, log_path=str(tmp_path), verbose=0)


def test_evaluation_feedback_folds_in_the_greedy_episodes_only(tmp_path):
    feedback = dict(lagrangian_kwargs=dict(feedback="evaluation", smoothing=0.5, warmup_steps=100), seed=0, **SMALL)
    model = LexSAC("MlpPolicy", LexChoiceBoxEnv(), **feedback)
    with pytest.raises(ValueError, match=r"\['feedback'\]='evaluation' feeds the constraints .* but learn\(\) has none"):
        model.learn(10, callback=_evaluation(tmp_path, eval_freq=0))
    evaluation = _evaluation(tmp_path)
    model.learn(200, callback=[ResumableCheckpointCallback(1000, str(tmp_path / "checkpoints")), evaluation])
    # the evaluations at 100, 150 and 200 steps (not the one at 50, before the warm-up), 3 episodes each; none of
    # the 40 training episodes
    assert model.lagrangian_state.episodes == 9
    last = [[episode["obj1"], episode["obj2"]] for episode in evaluation.last_episodes]
    assert len(last) == 3 and np.all(np.isfinite(model.lagrangian_state.best[:1]))
    # the smoothed returns end on the last evaluation's episodes: at most their spread away from their mean
    assert np.all(np.abs(model.lagrangian_state.mean_return - np.mean(last, axis=0)) <= np.ptp(last, axis=0) + 1e-9)


def test_a_resumed_run_fed_by_evaluations_goes_on_as_the_run_never_stopped(tmp_path):
    """A checkpoint at an evaluation's step (150) holds what that evaluation folded in: the uninterrupted run's state."""

    def make_env() -> DummyVecEnv:
        return DummyVecEnv([lambda: Monitor(LexChoiceBoxEnv())])

    settings = dict(seed=0, lagrangian_kwargs=dict(feedback="evaluation", smoothing=0.5), **SMALL)
    model = LexSAC("MlpPolicy", make_env(), **settings)
    checkpoints = ResumableCheckpointCallback(150, str(tmp_path / "checkpoints"), keep_replay_buffers=None)
    model.learn(300, callback=[_evaluation(tmp_path / "a", eval_freq=75), checkpoints])
    for path in (tmp_path / "checkpoints").glob("*_300_steps*"):
        path.unlink()  # as if stopped between 150 and 300 steps
    checkpoint = latest_checkpoint(tmp_path)
    resumed = resume(checkpoint, LexSAC, make_env(), 300, callback=_evaluation(tmp_path / "b", eval_freq=75))
    assert resumed.lagrangian_state.episodes == model.lagrangian_state.episodes == 12
    np.testing.assert_array_equal(resumed.lagrangian_state.multipliers, model.lagrangian_state.multipliers)
    np.testing.assert_array_equal(resumed.lagrangian_state.mean_return, model.lagrangian_state.mean_return)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n_objectives=0), "n_objectives must be an int >= 1, got 0"),
        (dict(n_objectives=3), "n_objectives=3 but the env's reward_space has 2 objectives"),
        (dict(lagrangian_kwargs=dict(priority=True)), r"lagrangian_kwargs: unknown option\(s\) \['priority'\]; allowed:"),
        (dict(lagrangian_kwargs=dict(base_weights=[1.0, 2.0, 3.0])), r"\['base_weights'\] has 3 values, but there are 2"),
        (dict(lagrangian_kwargs=dict(relax=0.0)), r"\['relax'\] must be a finite number in \(0, 1\], got 0.0"),
        (dict(lagrangian_kwargs=[("relax", 0.1)]), "lagrangian_kwargs must be a dict of options or None"),
        (dict(lagrangian_kwargs=dict(feedback="greedy")), r"\[.feedback.\] must be one of .* got .greedy."),
        (dict(ent_coef="automatic"), r"ent_coef must be 'auto', 'auto_<initial value > 0>' or a number > 0, got 'automatic'"),
        (dict(ent_coef="auto_0"), r"ent_coef must be .* got 'auto_0'"),
        (dict(ent_coef=-0.1), r"ent_coef must be .* got -0.1"),
        (dict(target_entropy="high"), r"target_entropy must be 'auto' or a finite number, got 'high'"),
        (dict(twin_minimum="min"), r"twin_minimum must be one of \('weighted_sum', 'per_objective'\), got 'min'"),
    ],
)
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LexSAC("MlpPolicy", LexChoiceBoxEnv(), **kwargs, **SMALL)


def test_bad_envs_and_buffers():
    with pytest.raises(ValueError, match=r"LexSAC needs n_objectives or an env with a reward_space: wrap the env in sb3_lex"):
        LexSAC("MlpPolicy", "Pendulum-v1", **SMALL)
    with pytest.raises(TypeError, match="LexSAC needs a VectorRewardReplayBuffer"):
        LexSAC("MlpPolicy", LexChoiceBoxEnv(), replay_buffer_class=ReplayBuffer, **SMALL)
    with pytest.raises(KeyError, match=r"needs info\['vector_reward'\] at every step: wrap the env in sb3_lex.MultiObjective"):
        LexSAC("MlpPolicy", "Pendulum-v1", n_objectives=1, **SMALL).learn(5)
    with pytest.raises(AssertionError, match=r"only supports .*Box"):  # SB3's check
        LexSAC("MlpPolicy", "CartPole-v1", n_objectives=1, **SMALL)


def test_registered_with_the_zoo_its_yaml_and_label(tmp_path):
    register()
    assert ALGOS["lex_sac"] is LexSAC and rl_zoo3_algos["lex_sac"] is LexSAC
    record = make_run_record("lex_sac", "Ant-v4", {"batch_size": 256}, "[5FWD,HLT,CST]", seed=0)
    assert record["label"].startswith("Ant-v4 [LEXSAC] | ") and record["tags"]["model"] == ["LEXSAC"]
    for env_id in yaml.safe_load((HYPERPARAMS_DIR / "lex_sac.yml").read_text()):
        manager = LexExperimentManager(argparse.Namespace(algo="lex_sac", env=env_id), "lex_sac", env_id, str(tmp_path),
                                       eval_freq=-1, config=str(HYPERPARAMS_DIR / "lex_sac.yml"), verbose=0,
                                       hyperparams={"buffer_size": 100})  # fmt: skip
        model, _ = manager.setup_experiment()
        assert isinstance(model, LexSAC) and model.n_objectives == model.get_env().get_attr("reward_space")[0].shape[0]
        assert model.get_env().observation_space.shape != (105,)  # 27 dims on Ant-v5 as in the study
        if env_id.startswith("Ant"):
            assert model.n_objectives == 3 and model.objective_weights().tolist() == [0.2, 1.0, 1.0]
            assert model.learning_starts == 10_000 and model.lagrangian.settings.warmup_steps == 30_000
        model.get_env().close()


def test_the_toys_lexicographic_optimum_differs_from_the_weighted_sums():
    env = LexChoiceBoxEnv()
    env.reset(seed=0)
    rewards = {}
    for action in (-1.0, 0.0, 0.5, 1.0):
        env._contexts[:] = 0
        rewards[action] = env.step(np.array([action], np.float32))[4]["vector_reward"].tolist()
    # objective 1's plateau ends at 0.5, where objective 2 is best among its ties; the sum (and objective 2) is best at 1
    assert rewards == {-1.0: [1.0, -3.0], 0.0: [1.0, 0.0], 0.5: [1.0, 1.5], 1.0: [0.0, 3.0]}
    env._contexts[:] = 1  # mirrored
    assert env.lexicographic_actions().tolist() == [-0.5]
    assert env.step(np.array([-0.55], np.float32))[4]["lexicographic_share"] == 1.0
    with pytest.raises(ValueError, match=r"needs -1 < kink < 1 and 0 < drop < rise, got kink=0.5, drop=3.0, rise=2.0"):
        LexChoiceBoxEnv(drop=3.0, rise=2.0)


def test_takes_the_lexicographic_optimum_where_the_weighted_sum_differs():
    """
    The base weights (1, 1) make the agent start on the sum, whose optimum is a = 1 (0.5 in context 0, -0.5 in context
    1, is the lexicographic one); objective 1's constraint must raise its weight past the switch 3 / 2 and hold the
    actor at the plateau's end. benchmarks/lex_sac_toy.py: 10 of 10 fresh seeds.
    """
    env = LexChoiceBoxEnv()
    shares = []
    for seed in range(3):
        model = LexSAC("MlpPolicy", LexChoiceBoxEnv(), seed=seed, **LEX_CHOICE_BOX_HYPERPARAMS)
        if seed == 0:
            assert evaluate_lex_choice_box(model)[0] < 0.5  # untrained
        model.learn(LEX_CHOICE_BOX_STEPS)
        shares.append(evaluate_lex_choice_box(model)[0])
        weights = model.objective_weights()
        assert weights[0] * env.drop > weights[1] * env.rise or shares[-1] < 0.95  # the weights make the kink optimal
        if sum(share > 0.95 for share in shares) >= 2:
            break  # most of the 3 seeds already: the third cannot change the outcome
    assert sum(share > 0.95 for share in shares) >= 2, shares


def test_k1_learns_pendulum():
    """K = 1 (Pendulum's own reward as the vector): a greedy return that a random policy (about -1200) misses by far."""

    def greedy_return(model: LexSAC) -> float:
        env = _pendulum()
        env.reset(seed=100)
        return evaluate_policy(model, Monitor(env), n_eval_episodes=5)[0]

    hyperparams = dict(learning_rate=3e-3, learning_starts=200, batch_size=128, tau=0.02, ent_coef="auto_0.1",
                       policy_kwargs=dict(net_arch=[64, 64]))  # fmt: skip
    model = LexSAC("MlpPolicy", _pendulum(), seed=0, **hyperparams)
    assert greedy_return(model) < -900
    model.learn(2500)
    assert greedy_return(model) > -400

"""
LexDQN's return-level rule, ``selection="lagrangian"``: the multipliers' update (direction, clamp, warm-up, the
tracked best), the weighted choice and its Double-DQN target, the state through save/load, the logs, bad
options, and learning the lexicographic optimum where the weighted sum's optimum differs.
"""

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv
from tbparse import SummaryReader

from sb3_lex import LexDQN
from sb3_lex.common.envs import LEX_CHOICE_HYPERPARAMS, LEX_TIES_TABLE, LexChoiceEnv, evaluate_lex_choice
from sb3_lex.common.lagrangian import (
    LagrangianRule,
    LagrangianSettings,
    LagrangianState,
    first_order_weights,
    update_lagrangian,
)
from sb3_lex.evaluation.callbacks import LexEvalCallback

SMALL = dict(learning_starts=50, batch_size=16, buffer_size=1000, policy_kwargs=dict(net_arch=[32]))
NO_TOLERANCE = dict(relative=[0.0, 0.0], absolute=[0.0, 0.0], noise=[0.0, 0.0])


def _warmed_up(returns: list[list[float]], smoothing: float = 0.5, **kwargs) -> LagrangianState:
    state = LagrangianState(2)
    for episode_return in returns:
        update_lagrangian(state, episode_return, smoothing=smoothing, **{**NO_TOLERANCE, **kwargs})
    return state


def test_first_order_weights():
    # w_k = beta_k + mu_k * sum_{j>k} beta_j; the last multiplier has no constraint
    np.testing.assert_allclose(first_order_weights([1.0, 2.0, 3.0], [0.5, 2.0, 9.0]), [1 + 0.5 * 5, 2 + 2 * 3, 3])
    np.testing.assert_allclose(first_order_weights([0.2, 1.0, 1.0], [0.0, 0.0, 0.0]), [0.2, 1.0, 1.0])


def test_multipliers_wait_for_the_warm_up():
    state = _warmed_up([[5.0, 0.0]], smoothing=0.5)  # 1 / (1 - 0.5) = 2 episodes of warm-up
    assert state.episodes == 1 and np.isnan(state.best[0]) and state.multipliers[0] == 0.0
    update_lagrangian(state, [5.0, 0.0], smoothing=0.5, **NO_TOLERANCE)
    assert state.best[0] == 5.0 and state.multipliers[0] == 0.0  # it holds: J = Jhat


def test_a_violated_constraint_raises_its_multiplier_and_a_held_one_lowers_it():
    state = _warmed_up([[4.0, 0.0], [4.0, 0.0]])
    pid = (0.0, 0.5, 0.0)
    update_lagrangian(state, [0.0, 3.0], pid=pid, smoothing=0.5, **NO_TOLERANCE)  # J drops to 2 < Jhat = 4
    assert state.mean_return[0] == 2.0 and state.best[0] == 4.0 and not state.holds[0]
    # error = (4 - 2) / unit: the unit is the larger of the smoothed |return| (2) and the spread, sqrt(0.5 * 4^2)
    unit = np.sqrt(8.0)
    assert state.scale[0] == 2.0 and state.variance[0] == 8.0
    assert state.integral[0] == pytest.approx(0.5 * 2 / unit) and state.multipliers[0] == pytest.approx(0.5 * 2 / unit)
    raised = state.multipliers[0]
    for _ in range(3):
        update_lagrangian(state, [4.0, 0.0], [0.5, 0], [0, 0], [0, 0], pid=pid, relax=1.0, smoothing=0.5)
    assert state.holds[0] and 0.0 <= state.multipliers[0] < raised


def test_the_integral_falls_relax_times_slower_and_never_below_zero():
    fast = _warmed_up([[4.0, 0.0]] * 2 + [[0.0, 0.0]])
    slow = _warmed_up([[4.0, 0.0]] * 2 + [[0.0, 0.0]])
    assert fast.integral[0] > 0
    for state, relax in ((fast, 1.0), (slow, 0.1)):
        update_lagrangian(state, [8.0, 0.0], pid=(0.0, 0.05, 0.0), relax=relax, smoothing=0.5, relative=[0.2, 0],
                          absolute=[0, 0], noise=[0, 0])  # fmt: skip
    assert 0 < fast.integral[0] < slow.integral[0]
    for _ in range(200):
        update_lagrangian(fast, [8.0, 0.0], relax=1.0, smoothing=0.5, relative=[0.9, 0], absolute=[0, 0], noise=[0, 0])
    assert fast.integral[0] == 0.0 and fast.multipliers[0] == 0.0  # clamped


def test_the_best_is_tracked_only_while_the_constraints_above_hold():
    state = LagrangianState(3)
    tolerances = dict(relative=[0.0] * 3, absolute=[0.5] * 3, noise=[0.0] * 3)
    for episode_return in ([5.0, 1.0, 0.0], [5.0, 1.0, 0.0]):
        update_lagrangian(state, episode_return, smoothing=0.5, **tolerances)
    # Objective 1 falls far below its bound while objective 2 rises: objective 2's best waits for objective 1
    update_lagrangian(state, [0.0, 9.0, 0.0], smoothing=0.5, **tolerances)
    assert not state.holds[0] and state.mean_return[1] == 5.0 and state.best[1] == 1.0
    for _ in range(10):
        update_lagrangian(state, [5.0, 9.0, 0.0], smoothing=0.5, **tolerances)
    assert state.holds[0] and state.best[1] > 8.9


def test_forgetting_gives_up_a_best_not_reached_again():
    exact = _warmed_up([[10.0, 0.0], [10.0, 0.0]] + [[4.0, 0.0]] * 30)
    forgetting = _warmed_up([[10.0, 0.0], [10.0, 0.0]] + [[4.0, 0.0]] * 30, forgetting=0.1)
    assert exact.best[0] == 10.0 and not exact.holds[0]  # the exact best holds the bound where the agent no longer is
    # each episode gives up 10% of the gap to J: after 30 episodes the bound is near J and the constraint holds again
    assert 4.0 < forgetting.best[0] < 4.5 and forgetting.multipliers[0] < exact.multipliers[0]
    again = _warmed_up([[10.0, 0.0], [10.0, 0.0]] + [[4.0, 0.0]] * 30 + [[12.0, 0.0]] * 10, forgetting=0.1)
    assert again.best[0] > 11.0  # a new best is tracked at once


def test_forgetting_per_objective():
    """One share per objective: the first keeps its exact best, the second gives its up."""
    state = LagrangianState(3)
    tolerances = dict(relative=[0.0] * 3, absolute=[0.5] * 3, noise=[0.0] * 3)
    for episode_return in [[10.0, 10.0, 0.0]] * 2 + [[4.0, 4.0, 0.0]] * 30:
        update_lagrangian(state, episode_return, smoothing=0.5, forgetting=[0.0, 0.1, 0.0], **tolerances)
    assert state.best[0] == 10.0 and 4.0 < state.best[1] < 4.5


def test_the_noise_tolerance_lowers_the_bound_of_a_noisy_objective():
    state = _warmed_up([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0], [10.0, 0.0]])
    assert state.standard_error()[0] > 0
    quiet, noisy = state.bounds([0, 0], [0, 0], [0, 0]), state.bounds([0, 0], [0, 0], [2, 0])
    assert noisy[0] == pytest.approx(quiet[0] - 2 * state.standard_error()[0]) and np.isnan(quiet[1])


def test_a_known_optimum_is_the_bound_and_pushes_the_objective_up():
    """A tracked best holds a steady return's constraint; a known optimum above it is violated until reached."""
    settings = dict(tolerance=0.05, noise_tolerance=2.0, smoothing=0.5)
    tracked = LagrangianRule(LagrangianSettings(**settings), 3)
    known = LagrangianRule(LagrangianSettings(**settings, optimum=[10.0, None]), 3)
    integrals = []
    for episode in range(20):
        for rule in (tracked, known):
            rule.end_episode([4.0 + episode % 2, 1.0, 0.0], num_timesteps=episode)  # noisy, around 4.5
        integrals.append(known.state.integral[0])
    assert tracked.state.holds[0] and tracked.state.multipliers[0] < 0.1
    # the bound is the optimum less 5%, without the noise term; the objective without an optimum keeps its tracked best
    assert known.bounds()[0] == pytest.approx(9.5) and not known.state.holds[0]
    assert known.state.best[1] == pytest.approx(1.0) and known.bounds()[1] < 1.0
    assert np.all(np.diff(integrals[2:]) > 0) and known.weights()[0] > tracked.weights()[0] + 1
    raised = known.state.multipliers[0]
    for _ in range(30):
        known.end_episode([10.0, 1.0, 0.0], num_timesteps=99)
    assert known.state.holds[0] and known.state.multipliers[0] < raised  # reached: the multiplier falls


def test_the_weighted_choice_and_its_double_dqn_target():
    model = LexDQN("MlpPolicy", LexChoiceEnv(), selection="lagrangian", **SMALL)
    # Objective 1 prefers bin 1 by 0.1, objective 2 prefers bin 2 by 1: the choice switches at w_1 = 10 w_2
    q_values = th.tensor([[[[0.0, 1.0, 0.9, 0, 0]] * 2, [[0.0, 0.0, 1.0, 0, 0]] * 2]])  # (1, K=2, D=2, 5)
    assert model.objective_weights().tolist() == [1.0, 1.0]
    for multiplier, bins in ((0.0, 2), (8.9, 2), (9.1, 1)):
        model.lagrangian_state.multipliers[:] = [multiplier, 0.0]  # w = (1 + mu * 1, 1)
        model._apply_objective_weights()
        assert model.q_net.choose(q_values).bins.tolist() == [[bins, bins]] == model.q_net.select_bins(q_values).tolist()
    assert model.policy.predict(np.zeros(5, np.float32), deterministic=True)[0].shape == (2,)


@pytest.mark.parametrize("selection, weights", [("lagrangian", [2.0, 1.0]), ("sequential", [1.0, 1.0])])
def test_the_weighted_update_adds_the_loss_of_the_acted_on_values(selection, weights):
    kwargs = dict(lagrangian_kwargs=dict(base_weights=weights)) if selection == "lagrangian" else {}
    model = LexDQN("MlpPolicy", LexChoiceEnv(), selection=selection, lex_update="weighted", **kwargs, **SMALL)
    generator = th.Generator().manual_seed(0)
    current, target = th.randn(8, 2, 1, generator=generator), 3 * th.randn(8, 2, 1, generator=generator)
    per_objective = sum(th.nn.functional.smooth_l1_loss(current[:, k], target[:, k]) for k in range(2))
    w = th.tensor(weights).view(1, 2, 1)
    acted_on = th.nn.functional.smooth_l1_loss((w * current).sum(dim=1), (w * target).sum(dim=1))
    loss, losses, weighted = model._loss(current, target)
    assert loss.item() == pytest.approx((per_objective + acted_on).item(), rel=1e-5)
    assert weighted == pytest.approx(acted_on.item(), rel=1e-5) and losses.shape == (2,)
    # objective_loss_weight scales the per-objective terms only
    model.objective_loss_weight = 0.1
    assert model._loss(current, target)[0].item() == pytest.approx((0.1 * per_objective + acted_on).item(), rel=1e-5)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(lex_update="weighted", objective_loss_weight=0.0), "must be a finite number > 0, got 0.0"),
        (dict(lex_update="weighted", objective_loss_weight=True), "must be a finite number > 0, got True"),
        (dict(lex_update="joint", objective_loss_weight=0.5), "it needs lex_update='weighted', got 'joint'"),
    ],
)
def test_objective_loss_weight_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LexDQN("MlpPolicy", LexChoiceEnv(), **kwargs, **SMALL)


def test_state_logs_and_save_load(tmp_path):
    model = LexDQN("MlpPolicy", LexChoiceEnv(), selection="lagrangian", lagrangian_kwargs=dict(base_weights=[1.0, 0.5]),
                   tensorboard_log=str(tmp_path / "tb"), seed=0, **SMALL)  # fmt: skip
    model.learn(400)
    state = model.lagrangian_state
    assert state.episodes == 80 and not np.isnan(state.best[0])
    state.multipliers[0] = 0.7  # as if a constraint had been violated
    model._apply_objective_weights()
    model.save(tmp_path / "lag.zip")
    loaded = LexDQN.load(tmp_path / "lag.zip", env=model.get_env())
    assert loaded.lagrangian_state is not state
    for name in ("mean_return", "best", "integral", "multipliers", "variance", "scale"):
        np.testing.assert_array_equal(getattr(loaded.lagrangian_state, name), getattr(state, name))
    np.testing.assert_allclose(loaded.objective_weights(), [1.0 + 0.7 * 0.5, 0.5])
    np.testing.assert_allclose(loaded.q_net.objective_weights.numpy(), [1.35, 0.5])
    obs = np.stack([model.observation_space.sample() for _ in range(16)])
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0])
    loaded.learn(50, reset_num_timesteps=False)
    assert loaded.lagrangian_state.episodes == 90

    scalars = SummaryReader(str(tmp_path / "tb")).scalars
    tags = set(scalars["tag"])
    assert {"train/lagrange_obj1", "rollout/weight_obj1", "rollout/weight_obj2", "rollout/constraint_obj1",
            "rollout/bound_obj1", "rollout/return_obj1"} <= tags  # fmt: skip
    assert "train/lagrange_obj2" not in tags  # the last objective has no constraint


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(tolerance=-0.1), r"lagrangian_kwargs\['tolerance'\] must be a finite number >= 0 or a list"),
        (dict(tolerance=[0.1, 0.1]), r"lagrangian_kwargs\['tolerance'\] has 2 values, but 2 objectives"),
        (dict(absolute_tolerance=float("inf")), r"lagrangian_kwargs\['absolute_tolerance'\] must be a finite"),
        (dict(noise_tolerance="2"), r"lagrangian_kwargs\['noise_tolerance'\] must be a finite number"),
        (dict(base_weights=[1.0, 2.0, 3.0]), r"lagrangian_kwargs\['base_weights'\] has 3 values, but there are 2"),
        (dict(base_weights=0.0), r"lagrangian_kwargs\['base_weights'\] must not all be 0"),
        (dict(base_weights=-1.0), r"lagrangian_kwargs\['base_weights'\] must be a finite number >= 0"),
        (dict(pid=(1.0, 0.1)), r"lagrangian_kwargs\['pid'\] must be three finite gains >= 0 \(kp, ki, kd\), got \(1.0, 0.1\)"),
        (dict(pid=(1.0, -0.1, 0.0)), r"lagrangian_kwargs\['pid'\] must be a finite number >= 0"),
        (dict(relax=0.0), r"lagrangian_kwargs\['relax'\] must be a finite number in \(0, 1\], got 0.0"),
        (dict(smoothing=1.0), r"lagrangian_kwargs\['smoothing'\] must be a finite number in \[0, 1\), got 1.0"),
        (dict(forgetting=1.0), r"\['forgetting'\] must be a finite number in \[0, 1\) or a list of them, got 1.0"),
        (dict(forgetting=-0.01), r"lagrangian_kwargs\['forgetting'\] must be .*got -0.01"),
        (dict(forgetting=[0.0, 1.0]), r"lagrangian_kwargs\['forgetting'\] must be .*got \[0.0, 1.0\]"),
        (dict(forgetting=[0.0, 0.01]), r"lagrangian_kwargs\['forgetting'\] has 2 values, but 2 objectives"),
        (dict(optimum=10.0), r"\['optimum'\] must be None or a list with one entry per objective but .*got 10.0"),
        (dict(optimum=[float("nan")]), r"\['optimum'\] must be None or a list .* or None \(unknown\), got \[nan\]"),
        (dict(optimum=["1000"]), r"lagrangian_kwargs\['optimum'\] must be .*got \['1000'\]"),
        (dict(optimum=[10.0, None]), r"\['optimum'\] has 2 entries, but 2 objectives need 1 .*got \[10.0, None\]"),
        (dict(warmup_steps=-1), r"lagrangian_kwargs\['warmup_steps'\] must be an int >= 0, got -1"),
        (dict(warmup_steps=1e4), r"lagrangian_kwargs\['warmup_steps'\] must be an int >= 0"),
        (dict(warmup_steps=True), r"lagrangian_kwargs\['warmup_steps'\] must be an int >= 0"),
        (dict(priority=True), r"lagrangian_kwargs: unknown option\(s\) \['priority'\]; allowed: \['base_weights'"),
        (dict(greedy_episodes=0.5), r"unknown option\(s\) \['greedy_episodes'\]"),
    ],
)
def test_bad_lagrangian_kwargs(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LexDQN("MlpPolicy", LexChoiceEnv(), selection="lagrangian", lagrangian_kwargs=kwargs, **SMALL)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(selection="sequential", lagrangian_kwargs=dict(warmup_steps=9)), "needs selection='lagrangian'"),
        (dict(lagrangian_kwargs=[("relax", 0.1)]), "lagrangian_kwargs must be a dict of options or None"),
        (dict(lagrangian_priority=True), "'lagrangian_priority' was retired .* commit 70e0d37"),
        (dict(lagrangian_greedy_episodes=0.5), "'lagrangian_greedy_episodes' was retired"),
        (dict(selection="weighted"), "selection must be one of"),
        (dict(lex_update="sum"), "lex_update must be one of"),
    ],
)
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LexDQN("MlpPolicy", LexChoiceEnv(), **{"selection": "lagrangian", **kwargs}, **SMALL)


def test_episodes_before_the_warmup_do_not_feed_the_constraints(tmp_path):
    # LexChoiceEnv's episodes last 5 steps: 200 end in 1000 steps, 101 of them at or after step 500
    warmup = dict(lagrangian_kwargs=dict(warmup_steps=500))
    warm = LexDQN("MlpPolicy", LexChoiceEnv(), selection="lagrangian", **warmup, **SMALL).learn(1000)
    assert warm.lagrangian_state.episodes == 101
    plain = LexDQN("MlpPolicy", LexChoiceEnv(), selection="lagrangian", **SMALL).learn(1000)
    assert plain.lagrangian_state.episodes == 200
    warm.save(tmp_path / "model.zip")
    assert LexDQN.load(tmp_path / "model.zip").lagrangian.settings.warmup_steps == 500


def test_evaluation_feedback_needs_an_evaluation_and_folds_in_its_episodes(tmp_path):
    model = LexDQN("MlpPolicy", LexChoiceEnv(), selection="lagrangian", lagrangian_kwargs=dict(feedback="evaluation"),
                   **SMALL)  # fmt: skip
    with pytest.raises(ValueError, match=r"feedback'\]='evaluation' .* LexEvalCallback with eval_freq > 0"):
        model.learn(100)
    evaluation = LexEvalCallback(DummyVecEnv([lambda: Monitor(LexChoiceEnv())]), n_eval_episodes=4, eval_freq=250,
                                 verbose=0)  # fmt: skip
    model.learn(1000, callback=evaluation)
    assert model.lagrangian_state.episodes == 16  # 4 evaluations of 4 episodes, none of the 200 training episodes


def test_other_rules_have_no_multipliers():
    model = LexDQN("MlpPolicy", LexChoiceEnv(), **SMALL)
    assert model.lagrangian_state is None and "q_net.objective_weights" not in model.policy.state_dict()
    with pytest.raises(ValueError, match="needs selection='lagrangian', got selection='sequential'"):
        model.objective_weights()


# The rule's own defaults (1% + 1 standard error), on both tables; 5% + 2 standard errors admitted a mix at the
# switching weight on the ties table (0.53 and 0.49 of the choices optimal on seeds 0 and 1, benchmarks/RESULTS.md)
@pytest.mark.parametrize("table", [None, LEX_TIES_TABLE], ids=["lex_choice", "three_objectives_with_ties"])
def test_learns_the_lexicographic_optimum_where_the_weighted_sum_differs(table, one_thread):
    """
    The base weights (1 for every objective) make the agent start on the sum, whose optimum is bin 2 on both
    tables (a random agent picks the lexicographic bin 1/5 of the time); the constraint on objective 1 (and, with
    ties, objective 2) must move the weights to the lexicographic optimum, bin 1.
    """
    shares = []
    for seed in range(3):
        env = LexChoiceEnv(table=table)
        model = LexDQN("MlpPolicy", env, selection="lagrangian", seed=seed, **LEX_CHOICE_HYPERPARAMS)
        model.learn(5000)
        shares.append(evaluate_lex_choice(model, table=table)[0])
        weighted_sum_optimum = (env.table * model.objective_weights()).sum(axis=1).argmax()
        assert weighted_sum_optimum == env.lexicographic_bins[0] or shares[-1] < 0.95
        assert (env.table.sum(axis=1).argmax(), env.lexicographic_bins[0]) == (2, 1)
        if sum(share > 0.95 for share in shares) >= 2:
            break  # most of the 3 seeds already: the third cannot change the outcome
    assert sum(share > 0.95 for share in shares) >= 2, shares


def test_settings_take_lists_and_tuples_alike_and_give_kwargs_back():
    settings = LagrangianSettings.from_kwargs(dict(base_weights=[1, 0.2, 1], pid=[0.5, 0.05, 0.5]))
    assert settings == LagrangianSettings(base_weights=(1, 0.2, 1), pid=(0.5, 0.05, 0.5))
    assert settings.as_kwargs()["base_weights"] == [1, 0.2, 1]
    assert LagrangianSettings.from_kwargs(None) == LagrangianSettings() == LagrangianSettings.from_kwargs(settings.__class__())


def test_the_defaults_are_the_toy_envs_tolerances_and_ants_are_written_out():
    from sb3_lex.zoo import load_hyperparams

    assert (LagrangianSettings().tolerance, LagrangianSettings().noise_tolerance) == (0.01, 1.0)
    ant = load_hyperparams("lex_dqn", "Ant-v4")["lagrangian_kwargs"]
    assert (ant["tolerance"], ant["noise_tolerance"]) == (0.05, 2.0)

import pytest
from stable_baselines3.common.vec_env import VecNormalize

from sb3_lex import BinnedDQN, LexDQN, MultiDiscreteToBox, MultiObjectiveReward
from sb3_lex.common.schedules import PeriodicResetCallback
from sb3_lex.zoo import HyperparameterError, load_hyperparams
from sb3_lex.zoo.recipe import recipe


def _wrappers(vec_env) -> list[type]:
    env, found = vec_env.venv.envs[0], []
    while hasattr(env, "env"):
        found.append(type(env))
        env = env.env
    return found


def test_a_study_point_in_one_call_is_the_grids_configuration():
    kwargs, callbacks = recipe("lex_dqn", "Ant-v4", point="lex [HLT,5FWD,CST]", seed=3)
    assert isinstance(kwargs["env"], VecNormalize) and not kwargs["env"].norm_reward
    assert MultiObjectiveReward in _wrappers(kwargs["env"]) and MultiDiscreteToBox in _wrappers(kwargs["env"])
    assert kwargs["env"].get_attr("objectives")[0][0].component == "HLT"
    assert (kwargs["train_freq"], kwargs["objective_loss_weight"], kwargs["seed"]) == (3, 1.0, 3)
    assert [type(c) for c in callbacks][-1] is PeriodicResetCallback and callbacks[-1].interval == 70000
    model = LexDQN(**{**kwargs, "learning_starts": 50, "buffer_size": 500}).learn(200, callback=callbacks)
    assert model.lagrangian.settings.base_weights == (1, 0.2, 1) and model.num_timesteps >= 200


def test_the_zoo_entry_and_the_scalar_point():
    kwargs, _ = recipe("lex_dqn", "Ant-v4")
    zoo = load_hyperparams("lex_dqn", "Ant-v4")
    assert {key: kwargs[key] for key in ("bin_schedule", "lagrangian_kwargs")} == {
        key: zoo[key] for key in ("bin_schedule", "lagrangian_kwargs")
    }
    scalar, _ = recipe("binned_dqn", "Ant-v4", point="scalar [5FWD] [HLT] [CST]")
    assert "bin_schedule" not in scalar and scalar["env"].get_attr("scalar_reward")[0] == "sum"
    assert BinnedDQN(**{**scalar, "learning_starts": 10, "buffer_size": 100}).learn(20).num_timesteps == 20


def test_an_unknown_point_names_the_points_there_are():
    with pytest.raises(HyperparameterError, match=r"no point 'lex' of lex_dqn on Ant-v4; its points: .*lex \[HLT,5FWD,CST\]"):
        recipe("lex_dqn", "Ant-v4", point="lex")
    with pytest.raises(HyperparameterError, match=r"has no point 'scalar .* of lex_dqn"):
        recipe("lex_dqn", "Ant-v4", point="scalar [5FWD] [HLT] [CST]")  # a BinnedDQN point

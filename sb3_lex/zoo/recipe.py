"""
A zoo entry or a study configuration in Python, with the wrappers and hyperparameters ``sb3-lex train`` uses::

    from sb3_lex import LexDQN
    from sb3_lex.zoo.recipe import recipe

    kwargs, callbacks = recipe("lex_dqn", "Ant-v4", point="lex [HLT,5FWD,CST]")  # the study's health-first agent
    model = LexDQN(**kwargs).learn(300_000, callback=callbacks)
"""

from pathlib import Path
from typing import Any

from rl_zoo3.utils import get_callback_list, get_wrapper_class
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

from sb3_lex.zoo.grid import load_grid
from sb3_lex.zoo.hyperparams_files import HyperparameterError, load_hyperparams, read_yaml

#: the study grid (sb3-lex benchmark study), whose points ``recipe(point=...)`` reads
STUDY_GRID = Path(__file__).parents[1] / "benchmark" / "grids" / "study.yml"
#: rl_zoo3's keys that say how to build the env or train, not what the algorithm is
_ZOO_KEYS = ("n_timesteps", "n_envs", "env_wrapper", "callback", "normalize", "env_kwargs", "frame_stack")


def recipe(
    algo: str, env_id: str = "Ant-v4", point: str | None = None, seed: int | None = None, grid: str | Path = STUDY_GRID
) -> tuple[dict[str, Any], list[BaseCallback]]:
    """
    :param algo: ``"binned_dqn"``, ``"lex_dqn"``, or another algorithm with a zoo file
    :param env_id: the env, an entry of ``zoo_hyperparams/<algo>.yml``
    :param point: None: that zoo entry; else the name of a point of ``grid`` (the study's by default), e.g.
        ``"scalar [5FWD] [HLT] [CST]"``, ``"lex [5FWD,HLT,CST]"`` or ``"lex [HLT,5FWD,CST]"``
    :param seed: the seed of the env and the model
    :param grid: the grid file whose points ``point`` names
    :return: the constructor's keyword arguments (``policy``, ``env``: the entry's wrappers, env kwargs and
        observation normalisation, and every hyperparameter) and the entry's callbacks, for ``learn``
    :raises HyperparameterError: naming the entries or points there are, for an unknown one
    """
    if point is None:
        hyperparams = load_hyperparams(algo, env_id)
    else:
        points = {p.name: p for p in load_grid(grid, budget=_first_budget(grid))}
        if point not in points or points[point].algo != algo or points[point].env != env_id:
            known = sorted(f"{p.name} ({p.algo}, {p.env})" for p in points.values())
            raise HyperparameterError(f"{grid} has no point {point!r} of {algo} on {env_id}; its points: {known}")
        hyperparams = dict(points[point].hyperparams)
    env = make_vec_env(
        env_id,
        n_envs=hyperparams.get("n_envs", 1),
        seed=seed,
        env_kwargs=hyperparams.get("env_kwargs"),
        wrapper_class=get_wrapper_class(hyperparams),
    )
    normalize = hyperparams.get("normalize", False)
    if normalize:
        env = VecNormalize(env, **({} if normalize is True else normalize))
    kwargs = {key: value for key, value in hyperparams.items() if key not in _ZOO_KEYS}
    return {**kwargs, "env": env, "seed": seed}, get_callback_list(hyperparams)


def _first_budget(grid: str | Path) -> str:
    return next(iter(read_yaml(grid).get("budgets") or {"episodes": None}))


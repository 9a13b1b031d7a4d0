"""
Reward components, objective specs and the ``MultiObjectiveReward`` wrapper, one module each:

- :mod:`~sb3_lex.common.rewards.registry`: :class:`RewardComponent`, :func:`register_reward_component`,
  :data:`REWARD_COMPONENTS`;
- :mod:`~sb3_lex.common.rewards.objectives`: :class:`Objective` and the spec syntax (:func:`parse_objectives`,
  :func:`format_objectives`);
- :mod:`~sb3_lex.common.rewards.components`: the built-in components (how FWD, HLT, CST, ORG, DST and CNT are
  computed);
- :mod:`~sb3_lex.common.rewards.wrapper`: :class:`MultiObjectiveReward`.

A *reward component* is a small named function ``fn(prev_info, action, info, env) -> float`` of the previous
step's info, the action, the new info and the wrapper (``env``; ``env.unwrapped`` is the MuJoCo env).
An *objective* is a weighted component; a spec such as ``"[5FWD,HLT,CST]"`` lists objectives in priority order.
``MultiObjectiveReward`` computes the objectives at every step, puts the weighted vector in
``info["vector_reward"]`` and returns a scalar reward, so that Monitor, ``check_env`` and SB3 keep working.
"""

from sb3_lex.common.rewards import components as components  # registers the built-in components
from sb3_lex.common.rewards.objectives import Objective, ObjectivesSpec, format_objectives, parse_objectives
from sb3_lex.common.rewards.registry import (
    REWARD_COMPONENTS,
    BindFn,
    CheckFn,
    ComponentUnavailableError,
    RewardComponent,
    RewardFn,
    register_reward_component,
)
from sb3_lex.common.rewards.wrapper import SCALAR_REWARDS, MultiObjectiveReward

__all__ = [
    "REWARD_COMPONENTS",
    "SCALAR_REWARDS",
    "BindFn",
    "CheckFn",
    "ComponentUnavailableError",
    "MultiObjectiveReward",
    "Objective",
    "ObjectivesSpec",
    "RewardComponent",
    "RewardFn",
    "format_objectives",
    "parse_objectives",
    "register_reward_component",
]

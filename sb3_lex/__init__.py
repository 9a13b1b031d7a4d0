"""Binned and lexicographic multi-objective DQN for Stable-Baselines3."""

from sb3_lex.binned_dqn import BinnedDQN
from sb3_lex.common.rewards import (
    REWARD_COMPONENTS,
    MultiObjectiveReward,
    Objective,
    format_objectives,
    parse_objectives,
    register_reward_component,
)
from sb3_lex.common.wrappers import MultiDiscreteToBox
from sb3_lex.lex_dqn import LexDQN

__version__ = "0.1.0"

__all__ = [
    "REWARD_COMPONENTS",
    "BinnedDQN",
    "LexDQN",
    "MultiDiscreteToBox",
    "MultiObjectiveReward",
    "Objective",
    "__version__",
    "format_objectives",
    "parse_objectives",
    "register_reward_component",
]

"""Binned and lexicographic multi-objective DQN for Stable-Baselines3."""

from sb3_lex.binned_dqn import BinnedDQN
from sb3_lex.common.wrappers import MultiDiscreteToBox

__version__ = "0.1.0"

__all__ = ["BinnedDQN", "MultiDiscreteToBox", "__version__"]

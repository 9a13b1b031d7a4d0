"""
The package's algorithms by name (rl_zoo3's names), the one map that the zoo commands, the test phase and the run
label read. Importing it hands each class to :func:`sb3_lex.common.naming.register_label_defaults`, so that a label
counts a left-out constructor argument as the algorithm's default while ``sb3_lex.common`` imports no algorithm.
"""

from stable_baselines3 import DQN, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_lex.binned_dqn import BinnedDQN
from sb3_lex.common.naming import register_label_defaults
from sb3_lex.lex_dqn import LexDQN
from sb3_lex.lex_sac import LexSAC

__all__ = ["ALGOS"]

#: algorithm name -> class
ALGOS: dict[str, type[BaseAlgorithm]] = {"binned_dqn": BinnedDQN, "lex_dqn": LexDQN, "lex_sac": LexSAC}

for _name, _algo_class in ALGOS.items():
    register_label_defaults(_name, _algo_class)

# SB3's own algorithms that the benchmark's grids train (a scalar SAC, say): their labels read their defaults too
for _name, _algo_class in {"dqn": DQN, "sac": SAC, "td3": TD3}.items():
    register_label_defaults(_name, _algo_class)

"""
RL Zoo integration: ``sb3-lex train / enjoy / record-video`` (rl_zoo3's commands with the package's algorithms
registered, ``-i`` that continues a run), the YAML hyperparameters and the original study's grid.

Importing this package is light (YAML only); :mod:`sb3_lex.zoo.commands` imports rl_zoo3.
"""

from sb3_lex.zoo.hyperparams_files import (
    HYPERPARAMS_DIR,
    HyperparameterError,
    hyperparams_path,
    load_hyperparams,
    read_yaml,
)

__all__ = ["HYPERPARAMS_DIR", "HyperparameterError", "hyperparams_path", "load_hyperparams", "read_yaml"]

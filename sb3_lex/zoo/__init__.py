"""
RL Zoo integration: ``sb3-lex train / enjoy / record-video`` (rl_zoo3's commands with the package's algorithms
registered, ``-i`` that continues a run), the YAML hyperparameters and the original study's grid.

Importing this package is light (YAML and gymnasium); it registers the package's small envs with gymnasium
(``LexChoice-v0``), so that rl_zoo3's own commands find them with ``--gym-packages sb3_lex.zoo``.
:mod:`sb3_lex.zoo.commands` imports rl_zoo3.
"""

import gymnasium as gym

from sb3_lex.zoo.hyperparams_files import (
    HYPERPARAMS_DIR,
    HyperparameterError,
    hyperparams_path,
    load_hyperparams,
    read_yaml,
)

#: the package's small envs, by gymnasium id
SB3_LEX_ENVS: dict[str, str] = {
    "LexChoice-v0": "sb3_lex.common.envs:LexChoiceEnv",
    "LexChoiceBox-v0": "sb3_lex.common.envs:LexChoiceBoxEnv",
}


def register_envs() -> None:
    """Register :data:`SB3_LEX_ENVS` with gymnasium (idempotent)."""
    for env_id, entry_point in SB3_LEX_ENVS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=entry_point)


register_envs()

__all__ = [
    "HYPERPARAMS_DIR",
    "SB3_LEX_ENVS",
    "HyperparameterError",
    "hyperparams_path",
    "load_hyperparams",
    "read_yaml",
    "register_envs",
]

"""
Registration with rl_zoo3, which has no plug-in point for algorithms: its ``ALGOS`` dict (read when its parsers are
built), ``HYPERPARAMS_SAMPLER`` and ``HYPERPARAMS_CONVERTER`` (read by ``-optimize`` and ``--trial-id``) are
extended in place, as sbx does, and the package's small envs are registered with gymnasium.
"""

from rl_zoo3 import hyperparams_opt
from rl_zoo3.utils import ALGOS

from sb3_lex.algos import ALGOS as SB3_LEX_ALGOS
from sb3_lex.zoo import register_envs, samplers

__all__ = ["SB3_LEX_ALGOS", "register"]


def register() -> None:
    """
    Make ``binned_dqn`` and ``lex_dqn`` rl_zoo3 algorithms (training, loading, ``-optimize``) and register the
    package's envs (``LexChoice-v0``) with gymnasium. Idempotent.
    """
    ALGOS.update(SB3_LEX_ALGOS)
    hyperparams_opt.HYPERPARAMS_SAMPLER.update(
        binned_dqn=samplers.sample_binned_dqn_params, lex_dqn=samplers.sample_lex_dqn_params
    )
    hyperparams_opt.HYPERPARAMS_CONVERTER.update(
        binned_dqn=samplers.convert_binned_dqn_params, lex_dqn=samplers.convert_lex_dqn_params
    )
    register_envs()

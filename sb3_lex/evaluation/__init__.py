"""
Evaluation: everything that plays greedy episodes of an agent and says how they went.

- :mod:`~sb3_lex.evaluation.cutoffs`: the test-phase cut-offs (:class:`InactivityTermination`,
  :class:`RewardCeiling`, :class:`StepCap`) and :func:`episode_cutoff`;
- :mod:`~sb3_lex.evaluation.callbacks`: :class:`LexEvalCallback`, the evaluation during training;
- :mod:`~sb3_lex.evaluation.test_phase`: :func:`make_test_env`, :func:`run_test_phase` and the ``sb3-lex test-phase``
  command.
"""

from sb3_lex.evaluation.callbacks import LexEvalCallback
from sb3_lex.evaluation.cutoffs import CUTOFFS, InactivityTermination, RewardCeiling, StepCap, episode_cutoff, wrap_cutoffs
from sb3_lex.evaluation.test_phase import DEFAULT_TEST_EPISODES, make_test_env, play_test_episodes, run_test_phase

__all__ = [
    "CUTOFFS",
    "DEFAULT_TEST_EPISODES",
    "InactivityTermination",
    "LexEvalCallback",
    "RewardCeiling",
    "StepCap",
    "episode_cutoff",
    "make_test_env",
    "play_test_episodes",
    "run_test_phase",
    "wrap_cutoffs",
]

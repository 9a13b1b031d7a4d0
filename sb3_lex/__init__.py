"""Binned and lexicographic multi-objective DQN, and lexicographic SAC, for Stable-Baselines3."""

from sb3_lex.algos import ALGOS
from sb3_lex.binned_dqn import BinnedDQN
from sb3_lex.common.callbacks import RewardComponentsCallback, RunRecordCallback
from sb3_lex.common.checkpoints import (
    ResumableCheckpointCallback,
    latest_checkpoint,
    load_checkpoint,
    resume,
    resume_learning,
)
from sb3_lex.common.naming import folder_name, make_run_record, run_label
from sb3_lex.common.rewards import (
    REWARD_COMPONENTS,
    MultiObjectiveReward,
    Objective,
    format_objectives,
    parse_objectives,
    register_reward_component,
)
from sb3_lex.common.wrappers import MultiDiscreteToBox
from sb3_lex.evaluation import (
    InactivityTermination,
    LexEvalCallback,
    RewardCeiling,
    StepCap,
    make_test_env,
    run_test_phase,
)
from sb3_lex.lex_dqn import LexDQN
from sb3_lex.lex_sac import LexSAC

__version__ = "0.1.0"

__all__ = [
    "ALGOS",
    "REWARD_COMPONENTS",
    "BinnedDQN",
    "InactivityTermination",
    "LexDQN",
    "LexEvalCallback",
    "LexSAC",
    "MultiDiscreteToBox",
    "MultiObjectiveReward",
    "Objective",
    "ResumableCheckpointCallback",
    "RewardCeiling",
    "RewardComponentsCallback",
    "RunRecordCallback",
    "StepCap",
    "__version__",
    "folder_name",
    "format_objectives",
    "latest_checkpoint",
    "load_checkpoint",
    "make_run_record",
    "make_test_env",
    "parse_objectives",
    "register_reward_component",
    "resume",
    "resume_learning",
    "run_label",
    "run_test_phase",
]

import os
from collections.abc import Callable
from typing import Any

import pytest
import torch as th

from sb3_lex import LexDQN
from sb3_lex.common.envs import LEX_CHOICE_HYPERPARAMS, LexChoiceEnv, evaluate_lex_choice

if os.environ.get("PYTEST_XDIST_WORKER"):
    # make test runs one pytest-xdist worker per core: one torch thread each, so that they do not fight for cores
    th.set_num_threads(1)


@pytest.fixture
def one_thread():
    """Learning tests run on one torch thread: as fast on these small networks, and reproducible."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)


@pytest.fixture
def lex_choice_shares(one_thread) -> Callable[[dict[str, Any]], tuple[float, list[float]]]:
    """
    Train LexDQN on LexChoiceEnv (LEX_CHOICE_HYPERPARAMS, 3000 steps) for seeds 0-3 with the given extra
    ``policy_kwargs``: the untrained seed 0's share of optimal choices, and each trained seed's share. Shared by the
    learning tests of tests/test_lex_dqn.py and tests/test_quantiles.py, which xdist runs on different workers.
    """
    def shares(head: dict[str, Any]) -> tuple[float, list[float]]:
        hyperparams = {**LEX_CHOICE_HYPERPARAMS, "policy_kwargs": {**LEX_CHOICE_HYPERPARAMS["policy_kwargs"], **head}}
        untrained, trained = float("nan"), []
        for seed in range(4):
            model = LexDQN("MlpPolicy", LexChoiceEnv(), seed=seed, **hyperparams)
            if seed == 0:
                untrained = evaluate_lex_choice(model)[0]
            model.learn(3000)  # 2000 steps already reached > 0.95 on seeds 0-5 with either head
            trained.append(evaluate_lex_choice(model)[0])
        return untrained, trained

    return shares

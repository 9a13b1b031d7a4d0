"""
What the multi-objective algorithms (LexDQN, LexSAC) share about their objectives: how many there are, and a
replay buffer that keeps the reward vectors.
"""

import contextlib
from typing import Any

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.vec_env import VecEnv

from sb3_lex.common.buffers import VectorRewardNStepReplayBuffer, VectorRewardReplayBuffer
from sb3_lex.common.checks import check_int


def n_objectives_of(env: VecEnv | None, n_objectives: int | None, algo: str) -> int:
    """
    :param env: the algorithm's env (its ``reward_space``, mo-gymnasium's convention, gives K), or None
    :param n_objectives: K as given, or None
    :param algo: the algorithm's name, for the messages
    :return: K
    :raises ValueError: when neither gives K, or the two disagree
    """
    reward_size = None
    if env is not None:
        with contextlib.suppress(AttributeError):  # no reward_space: K must be given
            reward_size = int(np.prod(env.get_attr("reward_space", indices=0)[0].shape))
    if n_objectives is None:
        if reward_size is None:
            raise ValueError(
                f"{algo} needs n_objectives or an env with a reward_space: wrap the env in "
                "sb3_lex.MultiObjectiveReward(env, '[5FWD,HLT,CST]') or pass n_objectives=K"
            )
        return reward_size
    check_int("n_objectives", n_objectives, minimum=1)
    if reward_size is not None and reward_size != n_objectives:
        raise ValueError(f"n_objectives={n_objectives} but the env's reward_space has {reward_size} objectives")
    return n_objectives


def vector_reward_buffer(
    replay_buffer_class: type[ReplayBuffer] | None, replay_buffer_kwargs: dict[str, Any], n_steps: int, gamma: float,
    n_objectives: int, algo: str,
) -> tuple[type[ReplayBuffer], dict[str, Any]]:  # fmt: skip
    """
    :return: the replay buffer class (a :class:`VectorRewardReplayBuffer`, n-step when ``n_steps > 1``) and its kwargs
    :raises TypeError: for a given class that does not keep reward vectors
    """
    kwargs = dict(replay_buffer_kwargs)
    if replay_buffer_class is None:
        if n_steps > 1:
            replay_buffer_class = VectorRewardNStepReplayBuffer
            kwargs.update(n_steps=n_steps, gamma=gamma)
        else:
            replay_buffer_class = VectorRewardReplayBuffer
    elif not issubclass(replay_buffer_class, VectorRewardReplayBuffer):
        raise TypeError(f"{algo} needs a VectorRewardReplayBuffer (sub)class, got {replay_buffer_class}")
    return replay_buffer_class, {**kwargs, "n_objectives": n_objectives}

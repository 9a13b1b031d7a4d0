from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize


class VectorRewardReplayBuffer(ReplayBuffer):
    """
    SB3's ``ReplayBuffer`` that stores the reward vector of each transition, read from ``info["vector_reward"]``
    (the convention of :class:`~sb3_lex.MultiObjectiveReward` and mo-gymnasium); the scalar reward is not kept.
    Samples carry ``rewards`` of shape ``(batch_size, n_objectives)``.

    :param buffer_size: Max number of elements in the buffer
    :param observation_space: Observation space
    :param action_space: Action space
    :param n_objectives: size K of the reward vector
    :param device: PyTorch device
    :param n_envs: Number of parallel environments
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer
    :param handle_timeout_termination: Handle timeout termination (due to timelimit) separately
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        n_objectives: int,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
    ) -> None:
        if isinstance(n_objectives, bool) or not isinstance(n_objectives, int | np.integer) or n_objectives < 1:
            raise ValueError(f"n_objectives must be an int >= 1, got {n_objectives!r}")
        super().__init__(
            buffer_size, observation_space, action_space, device, n_envs, optimize_memory_usage, handle_timeout_termination
        )
        self.n_objectives = int(n_objectives)
        # ReplayBuffer.add() writes ``rewards[pos] = reward``: with this shape it takes the (n_envs, K) vectors
        self.rewards = np.zeros((self.buffer_size, self.n_envs, self.n_objectives), dtype=np.float32)

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        try:
            vectors = np.array([info["vector_reward"] for info in infos], dtype=np.float32)
        except KeyError:
            raise KeyError(
                "LexDQN needs info['vector_reward'] at every step: wrap the env in sb3_lex.MultiObjectiveReward "
                f"(info keys seen: {sorted(infos[0])})"
            ) from None
        if vectors.shape != (self.n_envs, self.n_objectives):
            raise ValueError(
                f"info['vector_reward'] must have shape ({self.n_objectives},) in each of the {self.n_envs} envs, "
                f"got {[np.shape(info['vector_reward']) for info in infos]}"
            )
        super().add(obs, next_obs, action, vectors, done, infos)

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        if env is not None and env.norm_reward:
            raise ValueError("VecNormalize(norm_reward=True) normalises a scalar reward; it cannot scale reward vectors")
        samples = super()._get_samples(batch_inds, env)
        # ReplayBuffer flattens the picked rewards to (batch * K, 1)
        return samples._replace(rewards=samples.rewards.view(-1, self.n_objectives))

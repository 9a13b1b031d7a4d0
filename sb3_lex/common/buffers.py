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
                "The replay buffer of a multi-objective agent (LexDQN, LexSAC) needs info['vector_reward'] at every step: "
                "wrap the env in sb3_lex.MultiObjectiveReward "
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


class VectorRewardNStepReplayBuffer(VectorRewardReplayBuffer):
    """
    :class:`VectorRewardReplayBuffer` with SB3's n-step returns (``NStepReplayBuffer``), one per objective: each
    sample's ``rewards`` row is ``sum_{i < m} gamma^i r_{t+i}`` of shape ``(n_objectives,)``, with ``m <= n_steps``
    cut at the first termination or truncation, and ``discounts`` is ``gamma^m``.

    :param n_steps: Number of steps to accumulate rewards for n-step returns
    :param gamma: Discount factor for future rewards
    :param kwargs: the arguments of :class:`VectorRewardReplayBuffer` (``optimize_memory_usage`` is not supported,
        as in SB3's ``NStepReplayBuffer``)
    """

    def __init__(self, *args: Any, n_steps: int = 3, gamma: float = 0.99, **kwargs: Any) -> None:
        if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 1:
            raise ValueError(f"n_steps must be an int >= 1, got {n_steps!r}")
        super().__init__(*args, **kwargs)
        if self.optimize_memory_usage:
            raise NotImplementedError("n-step returns do not support optimize_memory_usage=True (nor does SB3's)")
        self.n_steps, self.gamma = int(n_steps), gamma

    def _get_samples(self, batch_inds: np.ndarray, env: VecNormalize | None = None) -> ReplayBufferSamples:
        if env is not None and env.norm_reward:
            raise ValueError("VecNormalize(norm_reward=True) normalises a scalar reward; it cannot scale reward vectors")
        # SB3's NStepReplayBuffer._get_samples, with a trailing objective axis on the rewards
        env_indices = np.random.randint(0, self.n_envs, size=batch_inds.shape)
        # The transition before self.pos is not followed by its own episode's next step: treat it as truncated
        last_valid_index = self.pos - 1
        original_timeout_values = self.timeouts[last_valid_index].copy()
        self.timeouts[last_valid_index] = np.logical_or(original_timeout_values, np.logical_not(self.dones[last_valid_index]))

        indices = (batch_inds[:, None] + np.arange(self.n_steps)[None]) % self.buffer_size  # (batch, n)
        steps_at = (indices, env_indices[:, None])
        done_or_truncated = np.logical_or(self.dones[steps_at], self.timeouts[steps_at])
        rewards_seq = self.rewards[steps_at]  # (batch, n, K)
        done_idx = np.where(done_or_truncated.any(axis=1), done_or_truncated.argmax(axis=1), self.n_steps - 1)
        mask = np.arange(self.n_steps)[None] <= done_idx[:, None]  # (batch, n): up to the first end, inclusive
        target_q_discounts = self.gamma ** mask.sum(axis=1, keepdims=True).astype(np.float32)
        step_discounts = (self.gamma ** np.arange(self.n_steps, dtype=np.float32))[None] * mask  # (batch, n)
        n_step_returns = np.einsum("bnk,bn->bk", rewards_seq, step_discounts.astype(np.float32))

        last_indices = (batch_inds + done_idx) % self.buffer_size
        next_obs = self._normalize_obs(self.next_observations[last_indices, env_indices], env)
        next_dones = self.dones[last_indices, env_indices][:, None].astype(np.float32)
        next_timeouts = self.timeouts[last_indices, env_indices][:, None].astype(np.float32)
        self.timeouts[last_valid_index] = original_timeout_values

        obs = self._normalize_obs(self.observations[batch_inds, env_indices], env)
        return ReplayBufferSamples(
            observations=self.to_torch(obs),  # type: ignore[arg-type]
            actions=self.to_torch(self.actions[batch_inds, env_indices]),
            next_observations=self.to_torch(next_obs),  # type: ignore[arg-type]
            dones=self.to_torch(next_dones * (1.0 - next_timeouts)),
            rewards=self.to_torch(n_step_returns),
            discounts=self.to_torch(target_q_discounts),
        )

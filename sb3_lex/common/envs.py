"""Small envs with known lexicographic optima, for tests and benchmarks."""

from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

# Reward vectors (objective 1, objective 2) of the 5 bins in context 0; context 1 mirrors them (bin b <-> 4 - b).
# Lexicographic optimum: bin 1 (best objective 1, tied with bin 0, then best objective 2).
# Optimum of the sum and of objective 2 alone: bin 2.
LEX_CHOICE_TABLE = np.array([[1.0, 0.0], [1.0, 0.6], [0.0, 3.0], [0.6, 1.5], [0.7, 0.2]], dtype=np.float32)
# Three objectives with exact ties: objective 1 ties bins 0, 1 and 4, objective 2 ties bins 0 and 1 among them,
# objective 3 decides. Lexicographic optimum: bin 1 (1, 1, 0.5); the sum's and objective 3's optimum: bin 2.
LEX_TIES_TABLE = np.array(
    [[1.0, 1.0, 0.0], [1.0, 1.0, 0.5], [0.5, 1.0, 2.0], [0.0, 2.0, 1.0], [1.0, 0.0, 0.0]], dtype=np.float32
)
# Training settings under which LexDQN's defaults find the optimum in ~5000 steps (tests, benchmarks/lex_choice.py)
LEX_CHOICE_HYPERPARAMS: dict[str, Any] = dict(
    learning_rate=1e-3,
    learning_starts=500,
    batch_size=64,
    train_freq=1,
    target_update_interval=200,
    exploration_fraction=0.3,
    policy_kwargs=dict(net_arch=[64]),
)


class LexChoiceEnv(gym.Env):
    """
    A contextual choice whose lexicographic optimum differs from the optimum of the weighted sum and from the
    optimum of objective 2 alone.

    Each of the ``n_dims`` action dimensions picks one of 5 bins in a context (0 or 1) drawn at every step and
    shown in the observation (one-hot per dimension, plus the elapsed fraction of the episode). The reward vector
    is the mean over dimensions of :data:`LEX_CHOICE_TABLE` (mirrored in context 1); the scalar reward is its sum.
    Episodes end (terminate) after ``episode_length`` steps.

    Lexicographic optimum per step: bin 1 in context 0 and bin 3 in context 1, worth (1.0, 0.6);
    the sum's and objective 2's optimum: bin 2, worth (0.0, 3.0).

    Another table (one row per bin, one column per objective) gives another choice, e.g. :data:`LEX_TIES_TABLE`
    (three objectives, exact ties); its lexicographic optimum is found exactly, ties broken by the next objective.

    :param n_dims: number of action dimensions
    :param episode_length: steps per episode
    :param table: the reward vectors of the bins in context 0, ``(n_bins, K)``; default :data:`LEX_CHOICE_TABLE`
    """

    def __init__(self, n_dims: int = 2, episode_length: int = 5, table: np.ndarray | None = None) -> None:
        self.table = np.asarray(LEX_CHOICE_TABLE if table is None else table, dtype=np.float32)
        if self.table.ndim != 2 or len(self.table) < 2:
            raise ValueError(f"table must have one row per bin (>= 2) and one column per objective, got {self.table.shape}")
        n_bins, n_objectives = self.table.shape
        # The lexicographic optimum: keep the bins that tie on each objective's best, in order (per context)
        best = np.arange(n_bins)
        for column in self.table.T:
            best = best[column[best] == column[best].max()]
        self.lexicographic_bins = (int(best[0]), n_bins - 1 - int(best[0]))
        self.n_dims, self.episode_length = n_dims, episode_length
        self.action_space = spaces.MultiDiscrete([n_bins] * n_dims)
        self.observation_space = spaces.Box(0.0, 1.0, (2 * n_dims + 1,), np.float32)
        self.reward_space = spaces.Box(-np.inf, np.inf, (n_objectives,), np.float32)
        self._contexts = np.zeros(n_dims, dtype=np.int64)
        self._t = 0

    def _observation(self) -> np.ndarray:
        obs = np.zeros(self.observation_space.shape, np.float32)
        obs[2 * np.arange(self.n_dims) + self._contexts] = 1.0
        obs[-1] = self._t / self.episode_length
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._t = 0
        self._contexts = self.np_random.integers(0, 2, self.n_dims)
        return self._observation(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        action = np.asarray(action)
        bins = np.where(self._contexts == 0, action, len(self.table) - 1 - action)
        vector_reward = self.table[bins].mean(axis=0)
        lexicographic = np.mean(action == np.array(self.lexicographic_bins)[self._contexts])
        self._t += 1
        self._contexts = self.np_random.integers(0, 2, self.n_dims)
        info = {"vector_reward": vector_reward, "lexicographic_share": float(lexicographic)}
        return self._observation(), float(vector_reward.sum()), self._t >= self.episode_length, False, info


class Predictor(Protocol):
    def predict(self, observation: np.ndarray, deterministic: bool = False) -> tuple[np.ndarray, Any]: ...


def evaluate_lex_choice(
    model: Predictor, episodes: int = 40, seed: int = 12345, table: np.ndarray | None = None
) -> tuple[float, np.ndarray]:
    """
    Greedy episodes on :class:`LexChoiceEnv`.

    :param model: anything with SB3's ``predict``
    :param episodes: number of episodes
    :param seed: seed of the contexts
    :param table: the env's table (default :data:`LEX_CHOICE_TABLE`)
    :return: the share of lexicographically optimal choices, and the mean per-episode sums of the objectives
    """
    env = LexChoiceEnv(table=table)
    env.reset(seed=seed)
    shares, sums = [], np.zeros(env.table.shape[1])
    for _ in range(episodes):
        obs, _ = env.reset()
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, done, _, info = env.step(action)
            shares.append(info["lexicographic_share"])
            sums += info["vector_reward"]
    return float(np.mean(shares)), sums / episodes


# LexSAC's training settings on LexChoiceBoxEnv (tests, benchmarks/lex_sac_toy.py, the zoo's LexChoiceBox-v0 entry)
LEX_CHOICE_BOX_HYPERPARAMS: dict[str, Any] = dict(
    learning_rate=3e-3,
    learning_starts=200,
    batch_size=128,
    buffer_size=10_000,
    tau=0.02,
    ent_coef="auto_0.1",
    policy_kwargs=dict(net_arch=[64, 64]),
)
LEX_CHOICE_BOX_STEPS = 1000


class LexChoiceBoxEnv(gym.Env):
    """
    :class:`LexChoiceEnv` with a Box action: a contextual choice in ``[-1, 1]`` per dimension whose lexicographic
    optimum differs from the optimum of the weighted sum and from the optimum of objective 2 alone.

    In context 0, an action ``a`` of one dimension is worth ``(1 - drop * max(0, a - kink), rise * a)``: objective 1
    is best (1) on the whole plateau ``a <= kink`` and falls beyond it, objective 2 grows with ``a``. The
    lexicographic optimum is the plateau's end ``a = kink`` (the best objective 1, then the best objective 2), worth
    ``(1, rise * kink)``; the sum's optimum, and objective 2's, is ``a = 1`` (``rise > drop``), worth
    ``(1 - drop * (1 - kink), rise)``. Context 1 mirrors it (``a <-> -a``). As in :class:`LexChoiceEnv`, a context is
    drawn per dimension at every step and shown in the observation (one-hot per dimension, plus the elapsed fraction
    of the episode), the reward vector is the mean over dimensions, the scalar reward its sum, and an episode ends
    (terminates) after ``episode_length`` steps. ``info["lexicographic_share"]`` is the share of dimensions whose
    action is within ``0.1`` of the lexicographic optimum.

    :param n_dims: number of action dimensions
    :param episode_length: steps per episode
    :param kink: where objective 1 starts to fall, in (-1, 1): the lexicographic optimum in context 0
    :param drop: objective 1's slope beyond the kink (> 0)
    :param rise: objective 2's slope (> ``drop``, so that the sum's optimum is ``a = 1``)
    """

    #: how far from the lexicographic optimum an action still counts as taking it
    OPTIMUM_RADIUS = 0.1

    def __init__(
        self, n_dims: int = 1, episode_length: int = 5, kink: float = 0.5, drop: float = 2.0, rise: float = 3.0
    ) -> None:
        if not -1.0 < kink < 1.0 or not 0.0 < drop < rise:
            raise ValueError(f"LexChoiceBoxEnv needs -1 < kink < 1 and 0 < drop < rise, got {kink=}, {drop=}, {rise=}")
        self.n_dims, self.episode_length = n_dims, episode_length
        self.kink, self.drop, self.rise = float(kink), float(drop), float(rise)
        self.action_space = spaces.Box(-1.0, 1.0, (n_dims,), np.float32)
        self.observation_space = spaces.Box(0.0, 1.0, (2 * n_dims + 1,), np.float32)
        self.reward_space = spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self._contexts = np.zeros(n_dims, dtype=np.int64)
        self._t = 0

    def lexicographic_actions(self) -> np.ndarray:
        """:return: the lexicographic optimum of each dimension in the current contexts, ``(n_dims,)``"""
        return np.where(self._contexts == 0, self.kink, -self.kink).astype(np.float32)

    def _observation(self) -> np.ndarray:
        obs = np.zeros(self.observation_space.shape, np.float32)
        obs[2 * np.arange(self.n_dims) + self._contexts] = 1.0
        obs[-1] = self._t / self.episode_length
        return obs

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._t = 0
        self._contexts = self.np_random.integers(0, 2, self.n_dims)
        return self._observation(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        lexicographic = np.mean(np.abs(action - self.lexicographic_actions()) <= self.OPTIMUM_RADIUS)
        mirrored = np.where(self._contexts == 0, action, -action)
        first = 1.0 - self.drop * np.maximum(0.0, mirrored - self.kink)
        vector_reward = np.array([first.mean(), (self.rise * mirrored).mean()], dtype=np.float32)
        self._t += 1
        self._contexts = self.np_random.integers(0, 2, self.n_dims)
        info = {"vector_reward": vector_reward, "lexicographic_share": float(lexicographic)}
        return self._observation(), float(vector_reward.sum()), self._t >= self.episode_length, False, info


def evaluate_lex_choice_box(
    model: Predictor, episodes: int = 40, seed: int = 12345, **env_kwargs: Any
) -> tuple[float, np.ndarray]:
    """
    Greedy episodes on :class:`LexChoiceBoxEnv`.

    :param model: anything with SB3's ``predict``
    :param episodes: number of episodes
    :param seed: seed of the contexts
    :param env_kwargs: the env's arguments (``n_dims``, ``kink``, ...)
    :return: the share of actions within ``LexChoiceBoxEnv.OPTIMUM_RADIUS`` of the lexicographic optimum, and the
        mean per-episode sums of the objectives
    """
    env = LexChoiceBoxEnv(**env_kwargs)
    env.reset(seed=seed)
    shares, sums = [], np.zeros(2)
    for _ in range(episodes):
        obs, _ = env.reset()
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, done, _, info = env.step(action)
            shares.append(info["lexicographic_share"])
            sums += info["vector_reward"]
    return float(np.mean(shares)), sums / episodes

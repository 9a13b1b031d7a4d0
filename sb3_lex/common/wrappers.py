"""
Action wrappers: let a DQN-family agent that speaks bin indices drive a continuous-control env.

The test-phase cut-offs (inactivity, reward ceiling, step cap) are in :mod:`sb3_lex.evaluation.cutoffs`.
"""

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.type_aliases import GymEnv
from stable_baselines3.common.vec_env import VecEnv

#: bins per dimension when a Box env is binned without ``n_bins``
DEFAULT_N_BINS = 11


def bin_values(low: np.ndarray, high: np.ndarray, n_bins: int) -> np.ndarray:
    """
    The action value of every bin: ``low + i * (high - low) / (n_bins - 1)``, ``i = 0 .. n_bins - 1``.

    Both bounds are reachable exactly, and on symmetric bounds the bins are exactly symmetric (the upper half is
    measured from ``high``, the lower half from ``low``), so 0.0 is hit exactly for an odd ``n_bins``.

    :param low: lower bounds, shape (D,)
    :param high: upper bounds, shape (D,)
    :param n_bins: number of bins per dimension (>= 2)
    :return: array of shape (D, n_bins), float64
    """
    low = np.asarray(low, dtype=np.float64)[:, None]
    high = np.asarray(high, dtype=np.float64)[:, None]
    steps = np.arange(n_bins)
    from_low = low + (high - low) * (steps / (n_bins - 1))
    from_high = high - (high - low) * (steps[::-1] / (n_bins - 1))
    return np.where(2 * steps < n_bins - 1, from_low, from_high)


class MultiDiscreteToBox(gym.ActionWrapper):
    """
    Expose a ``Box`` action space as ``MultiDiscrete([n_bins] * D)``: the agent picks one bin per dimension
    and the env receives ``low + i * (high - low) / (n_bins - 1)``.

    Unlike gymnasium's ``DiscretizeAction`` (interval midpoints), both bounds are reachable and the bins are
    symmetric, so 0.0 is an action when ``n_bins`` is odd and the bounds are symmetric.
    A Box of any shape is flattened to ``D = prod(shape)`` dimensions.

    :param env: environment with a bounded ``Box`` action space
    :param n_bins: number of bins per action dimension (an int >= 2)
    """

    def __init__(self, env: gym.Env, n_bins: int) -> None:
        super().__init__(env)
        box = env.action_space
        if not isinstance(box, spaces.Box):
            raise TypeError(f"MultiDiscreteToBox needs a Box action space, got {box}")
        if isinstance(n_bins, bool) or not isinstance(n_bins, int | np.integer) or n_bins < 2:
            raise ValueError(f"n_bins must be an int >= 2, got {n_bins!r}")
        if not (np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high))):
            raise ValueError(f"MultiDiscreteToBox needs finite action bounds, got low={box.low}, high={box.high}")
        self.n_bins = int(n_bins)
        self.box_space = box
        self.values = bin_values(box.low.ravel(), box.high.ravel(), self.n_bins).astype(box.dtype)
        self._dims = np.arange(self.values.shape[0])
        self.action_space = spaces.MultiDiscrete(np.full(self.values.shape[0], self.n_bins), seed=None)

    def action(self, action: Any) -> np.ndarray:
        """
        :param action: bin indices, shape (D,)
        :return: the Box action
        """
        indices = np.asarray(action)
        if indices.shape != self._dims.shape or not np.issubdtype(indices.dtype, np.integer):
            raise ValueError(f"Expected {self._dims.size} integer bin indices, got {action!r}")
        if indices.min() < 0 or indices.max() >= self.n_bins:
            raise ValueError(f"Bin indices must lie in [0, {self.n_bins - 1}], got {indices}")
        return self.values[self._dims, indices].reshape(self.box_space.shape)

    def reverse_action(self, action: np.ndarray) -> np.ndarray:
        """
        :param action: a Box action
        :return: the index of the nearest bin, per dimension
        """
        flat = np.asarray(action, dtype=np.float64).reshape(-1)
        low, high = self.values[:, 0].astype(np.float64), self.values[:, -1].astype(np.float64)
        fractions = (np.clip(flat, low, high) - low) / (high - low)
        return np.rint(fractions * (self.n_bins - 1)).astype(np.int64)


def wrap_box_env(env: GymEnv | str | None, n_bins: int | None) -> GymEnv | None:
    """
    Wrap an env with a ``Box`` action space in :class:`MultiDiscreteToBox` (what BinnedDQN does with a Box env).

    :param env: env id, ``gym.Env`` or ``VecEnv`` (a ``VecEnv`` must already speak bins)
    :param n_bins: bins per action dimension for a Box env (None: ``DEFAULT_N_BINS``); giving it for an env that is
        not Box is an error
    :return: the env, wrapped where needed
    """
    if env is None:
        return None
    if isinstance(env, str):
        env = gym.make(env)
    is_box = isinstance(env.action_space, spaces.Box)
    if n_bins is not None and not is_box:
        raise ValueError(f"n_bins={n_bins} applies to Box action spaces only; this env's action space is {env.action_space}")
    if not is_box:
        return env
    if isinstance(env, VecEnv):
        raise TypeError(
            "A VecEnv with a Box action space must be binned per env, e.g. "
            "make_vec_env(env_id, n_envs, wrapper_class=MultiDiscreteToBox, wrapper_kwargs=dict(n_bins=11))"
        )
    return MultiDiscreteToBox(env, DEFAULT_N_BINS if n_bins is None else n_bins)

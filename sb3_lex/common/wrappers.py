"""
Action wrappers (let a DQN-family agent that speaks bin indices drive a continuous-control env) and the
test-phase cut-offs (inactivity, reward ceiling, step cap).
"""

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit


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


# ----------------------------------------------------------------------------------------------------------------
# Test-phase cut-offs: each truncates an episode and marks, in the info of the step that ends it, why

#: info flag set by :class:`InactivityTermination` on the step it cuts
INACTIVE_TERMINATION = "inactive_termination"
#: info flag set by :class:`RewardCeiling` on the step it cuts
REWARD_CEILING = "reward_ceiling"
#: info flag set by :class:`StepCap` on the step it cuts
STEP_CAP = "step_cap"
#: how an episode ended, as :func:`episode_cutoff` names it
CUTOFFS = ("terminated", "inactive", "ceiling", "step_cap", "time_limit")


class InactivityTermination(gym.Wrapper):
    """
    Truncate an episode when the agent has taken the same action on ``patience`` consecutive steps: it has stopped.

    The cut happens at the step where the run of identical actions reaches ``patience`` (``patience=2``: at the
    second identical step, the original study's rule), which returns ``truncated=True`` and
    ``info["inactive_termination"] = True``. A step that terminates the episode anyway is not marked.
    Actions are compared exactly (put the wrapper outside :class:`MultiDiscreteToBox` to compare bin indices).

    :param env: the environment
    :param patience: the number of consecutive identical actions that ends the episode (an int >= 1)
    """

    def __init__(self, env: gym.Env, patience: int = 2) -> None:
        super().__init__(env)
        if isinstance(patience, bool) or not isinstance(patience, int | np.integer) or patience < 1:
            raise ValueError(f"patience must be an int >= 1, got {patience!r}")
        self.patience = int(patience)
        self._last_action: np.ndarray | None = None
        self._repeats = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        self._last_action, self._repeats = None, 0
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        current = np.array(action, copy=True)
        same = self._last_action is not None and np.array_equal(current, self._last_action)
        self._repeats = self._repeats + 1 if same else 1
        self._last_action = current
        if self._repeats >= self.patience and not terminated:
            truncated = True
            info[INACTIVE_TERMINATION] = True
        return observation, reward, terminated, truncated, info


class RewardCeiling(gym.Wrapper):
    """
    Truncate an episode once its return (the sum of the rewards ``step`` returned) reaches ``ceiling``.

    The step that reaches it returns ``truncated=True`` and ``info["reward_ceiling"] = True``; a step that
    terminates the episode anyway is not marked.

    :param env: the environment
    :param ceiling: the return at which the episode ends (a finite number)
    """

    def __init__(self, env: gym.Env, ceiling: float) -> None:
        super().__init__(env)
        if isinstance(ceiling, bool) or not isinstance(ceiling, int | float | np.integer | np.floating):
            raise ValueError(f"ceiling must be a finite number, got {ceiling!r}")
        if not np.isfinite(ceiling):
            raise ValueError(f"ceiling must be a finite number, got {ceiling!r}")
        self.ceiling = float(ceiling)
        self._return = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        self._return = 0.0
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        if self._return >= self.ceiling and not terminated:
            truncated = True
            info[REWARD_CEILING] = True
        return observation, reward, terminated, truncated, info


class StepCap(TimeLimit):
    """
    gymnasium's ``TimeLimit`` that also sets ``info["step_cap"] = True`` on the step it truncates, so that the
    test phase tells its own step cap from the env's time limit.

    :param env: the environment
    :param max_episode_steps: the most steps an episode may last (an int >= 1)
    """

    def __init__(self, env: gym.Env, max_episode_steps: int) -> None:
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int | np.integer) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be an int >= 1, got {max_episode_steps!r}")
        super().__init__(env, int(max_episode_steps))

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        observation, reward, terminated, truncated, info = super().step(action)
        if self._elapsed_steps >= self._max_episode_steps and not terminated:
            info[STEP_CAP] = True
        return observation, reward, terminated, truncated, info


def wrap_cutoffs(
    env: gym.Env, patience: int | None = 2, reward_ceiling: float | None = None, max_episode_steps: int | None = None
) -> gym.Env:
    """
    Wrap an env in the test-phase cut-offs: :class:`InactivityTermination`, :class:`RewardCeiling`, :class:`StepCap`.

    Put ``Monitor`` *outside* them (SB3's ``evaluate_policy`` counts an episode only when Monitor sees its end).

    :param env: the environment (already binned, so that inactivity compares bin indices)
    :param patience: see :class:`InactivityTermination`; None: no inactivity cut
    :param reward_ceiling: see :class:`RewardCeiling`; None: no ceiling
    :param max_episode_steps: see :class:`StepCap`; None: no step cap of its own (the env's time limit remains)
    :return: the wrapped env
    """
    if max_episode_steps is not None:
        env = StepCap(env, max_episode_steps)
    if reward_ceiling is not None:
        env = RewardCeiling(env, reward_ceiling)
    if patience is not None:
        env = InactivityTermination(env, patience)
    return env


def episode_cutoff(terminated: bool, truncated: bool, info: dict[str, Any]) -> str:
    """
    Why an episode ended, from the last step's result: one of :data:`CUTOFFS`.

    :param terminated: the step's ``terminated``
    :param truncated: the step's ``truncated`` (SB3's VecEnv: ``info["TimeLimit.truncated"]``)
    :param info: the step's info
    :return: ``"terminated"``, ``"inactive"``, ``"ceiling"``, ``"step_cap"`` or ``"time_limit"`` (any other truncation)
    :raises ValueError: when the episode did not end at this step
    """
    if terminated:
        return "terminated"
    if not truncated:
        raise ValueError("episode_cutoff needs the step that ended the episode (terminated or truncated)")
    for flag, name in ((INACTIVE_TERMINATION, "inactive"), (REWARD_CEILING, "ceiling"), (STEP_CAP, "step_cap")):
        if info.get(flag, False):
            return name
    return "time_limit"

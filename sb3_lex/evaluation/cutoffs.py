"""
The test-phase cut-offs, gymnasium wrappers that each truncate an episode and mark, in the info of the step that
ends it, why: :class:`InactivityTermination` (the same action on consecutive steps), :class:`RewardCeiling` (the
return reached a ceiling), :class:`StepCap` (a step cap of the test phase's own); :func:`episode_cutoff` names the
cut-off that ended an episode.
"""

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import TimeLimit

__all__ = [
    "CUTOFFS",
    "INACTIVE_TERMINATION",
    "REWARD_CEILING",
    "STEP_CAP",
    "InactivityTermination",
    "RewardCeiling",
    "StepCap",
    "episode_cutoff",
    "wrap_cutoffs",
]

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

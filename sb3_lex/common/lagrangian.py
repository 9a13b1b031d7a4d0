"""
The return-level rule of lexicographic priority, shared by LexDQN (``selection="lagrangian"``) and
LexSAC: Lagrange multipliers on the
constraints ``J_k >= Jhat_k - tol_k`` for every objective but the last, turned into the weights of a scalarisation
that the agent acts on greedily.

- ``J_k``: objective k's return per training episode, smoothed (an exponential moving average over episodes).
- ``Jhat_k``: the best that objective k is known to reach under the constraints above it: the highest ``J_k``
  seen while every constraint ``j < k`` held. A tracked best rather than a value head, because a head's estimate
  of objective k's optimum is an estimate of a policy that may not be learnable (on Ant, forward progress alone
  flails: benchmarks/RESULTS.md), while the tracked best is a return that the agent's own policy reached.
- ``tol_k = relative_k * |Jhat_k| + absolute_k + noise_k * sigma_k``, ``sigma_k`` the standard error of the
  smoothed return (from the episodes' spread): a best of a noisy average lies above its mean, and without this
  term a noisy objective's constraint would never hold.
- Where objective k's optimum is known (``optimum``: health on Ant, one per step of a full episode), ``Jhat_k`` is
  that optimum rather than a tracked best, and ``tol_k`` has no noise term (a known optimum is not the best of a
  noisy average). A tracked best only keeps ``J_k`` from falling; the optimum pushes it up, until the constraint holds.
- ``J_k`` comes from the training episodes (``feedback="training"``) or from the greedy episodes of a
  :class:`~sb3_lex.evaluation.callbacks.LexEvalCallback` (``feedback="evaluation"``): the policy that the test phase
  measures. An exploring policy may never reach a bound that its greedy policy reaches (on Ant, SAC's stochastic
  episodes stay short of 950 steps of health), and its multiplier then winds up without a stop.
- With ``forgetting > 0``, a best not reached again decays towards the current ``J_k`` (a share of the gap per
  episode). A learner's returns are not stationary: on Ant, forward progress peaks in a phase whose health the
  agent does not keep, and an exact best then holds a constraint violated for the rest of training, whose
  multiplier winds up (benchmarks/RESULTS.md). The constraint then keeps ``J_k`` from falling fast, while a best
  that the agent cannot return to is given up slowly.
- The multipliers follow a PID controller on the normalised violation (Stooke, Achiam and Abbeel, ICML 2020):
  ``e_k = (Jhat_k - tol_k - J_k) / scale_k`` (``scale_k`` the smoothed ``|return|`` of objective k, or the spread
  of its episode returns when larger), the integral
  clamped at 0, the derivative one-sided (a falling ``J_k`` raises the multiplier). A greedy policy on a weighted
  sum is deterministic, so plain dual ascent would flip it around the switching weight: the integral falls
  ``relax`` times slower than it rises, which keeps the multiplier above the switch once a violation put it there.
- The weights are Skalse et al.'s first-order weights (IJCAI 2022): ``w_k = beta_k + mu_k * sum_{j>k} beta_j``
  with base weights ``beta`` (``lagrangian_kwargs=dict(base_weights=...)``): with every constraint slack the agent acts on
  the base scalarisation, and a multiplier of 1 makes objective k count as much again as all the later ones.

The state is plain numpy (saved with the model), and :func:`update_lagrangian` is a pure function of it.
:class:`LagrangianSettings` holds the rule's options (an algorithm's ``lagrangian_kwargs``, checked here once) and
:class:`LagrangianRule` the settings, the state and what an algorithm asks of them: the weights to act on, an
episode's return folded in, and the values to log.
"""

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import Logger

from sb3_lex.common.checks import check_int, check_number, check_numbers, is_number
from sb3_lex.common.selection import per_objective_slacks

#: Defaults of the rule's options: the tolerances that find LexChoiceEnv's optimum on 10 of 10 fresh seeds (5% and
#: 2 standard errors found it on 7; benchmarks/RESULTS.md, twelfth session). Ant's YAML entries set 5% and 2.
DEFAULT_TOLERANCE = 0.01
DEFAULT_ABSOLUTE_TOLERANCE = 0.0
DEFAULT_PID = (0.5, 0.05, 0.5)
DEFAULT_RELAX = 0.01
DEFAULT_SMOOTHING = 0.9
DEFAULT_NOISE_TOLERANCE = 1.0
DEFAULT_FORGETTING = 0.0
#: where the returns ``J_k`` come from: the training episodes, or the greedy episodes of a LexEvalCallback
FEEDBACKS = ("training", "evaluation")


@dataclass
class LagrangianState:
    """
    The multipliers and return estimates of the ``"lagrangian"`` selection, one entry per objective (the last
    objective's constraint entries stay unused).
    """

    n_objectives: int
    episodes: int = 0
    mean_return: np.ndarray = field(init=False)  # J_k, smoothed
    scale: np.ndarray = field(init=False)  # smoothed |return|, the unit of the errors
    variance: np.ndarray = field(init=False)  # smoothed squared deviation of the episode returns from J_k
    best: np.ndarray = field(init=False)  # Jhat_k
    integral: np.ndarray = field(init=False)
    multipliers: np.ndarray = field(init=False)  # mu_k >= 0
    holds: np.ndarray = field(init=False)  # whether each constraint held at the last update

    def __post_init__(self) -> None:
        k = self.n_objectives
        self.mean_return, self.scale, self.variance = np.zeros(k), np.zeros(k), np.zeros(k)
        self.smoothing = DEFAULT_SMOOTHING
        self.best = np.full(k, np.nan)
        self.integral, self.multipliers = np.zeros(k), np.zeros(k)
        self.holds = np.ones(k, dtype=bool)

    def standard_error(self) -> np.ndarray:
        """:return: the standard error of each smoothed return, ``(K,)``"""
        s = self.smoothing
        return np.sqrt(self.variance * (1 - s) / (1 + s))

    def bounds(self, relative: Sequence[float], absolute: Sequence[float], noise: Sequence[float]) -> np.ndarray:
        """:return: each constrained objective's bound ``Jhat_k - tol_k`` (NaN before the warm-up ends; the last: NaN)"""
        tolerance = np.asarray(relative) * np.abs(self.best) + np.asarray(absolute) + np.asarray(noise) * self.standard_error()
        bounds = self.best - tolerance
        bounds[-1] = np.nan
        return bounds


def first_order_weights(base_weights: Sequence[float], multipliers: Sequence[float]) -> np.ndarray:
    """
    Skalse et al.'s first-order weights: ``w_k = beta_k + mu_k * sum_{j>k} beta_j`` (the last objective's
    multiplier is ignored: it has no constraint).

    :param base_weights: ``beta``, K numbers >= 0
    :param multipliers: ``mu``, K numbers >= 0
    :return: K weights
    """
    beta = np.asarray(base_weights, dtype=np.float64)
    mu = np.asarray(multipliers, dtype=np.float64).copy()
    mu[-1] = 0.0
    later = np.concatenate([np.cumsum(beta[::-1])[::-1][1:], [0.0]])  # sum_{j>k} beta_j
    return beta + mu * later


def update_lagrangian(
    state: LagrangianState,
    episode_return: Sequence[float],
    relative: Sequence[float],
    absolute: Sequence[float],
    noise: Sequence[float],
    pid: tuple[float, float, float] = DEFAULT_PID,
    relax: float = DEFAULT_RELAX,
    smoothing: float = DEFAULT_SMOOTHING,
    forgetting: float | Sequence[float] = DEFAULT_FORGETTING,
    optimum: Sequence[float] | None = None,
) -> None:
    """
    Fold one finished episode's return vector into the state, in place, and update the multipliers.

    The first ``1 / (1 - smoothing)`` episodes only fill the moving averages; then ``Jhat`` starts from the
    smoothed returns and the multipliers move.

    :param state: the state to update
    :param episode_return: the episode's K objective returns (as weighted in the reward spec)
    :param relative: K relative tolerances (the last unused)
    :param absolute: K absolute tolerances (the last unused)
    :param noise: K tolerances in standard errors of the smoothed return (the last unused)
    :param pid: the gains ``(kp, ki, kd)`` on the normalised violation
    :param relax: how much slower the integral falls than it rises, in (0, 1]
    :param smoothing: the weight of the past in the moving averages over episodes, in [0, 1)
    :param forgetting: in [0, 1), the share of the gap between ``Jhat_k`` and a lower ``J_k`` that ``Jhat_k``
        gives up per episode (0: ``Jhat_k`` is the exact tracked best); one for all, or K (the last unused)
    :param optimum: K known optima, NaN where unknown (None: none known): a known one is ``Jhat_k``, not tracked
    """
    episode_return = np.asarray(episode_return, dtype=np.float64)
    previous = state.mean_return.copy()
    state.smoothing = smoothing
    if state.episodes == 0:
        state.mean_return[:] = episode_return
        state.scale[:] = np.abs(episode_return)
    else:
        deviation = episode_return - state.mean_return
        state.variance[:] = smoothing * state.variance + (1 - smoothing) * deviation**2
        state.mean_return[:] = smoothing * state.mean_return + (1 - smoothing) * episode_return
        state.scale[:] = smoothing * state.scale + (1 - smoothing) * np.abs(episode_return)
    state.episodes += 1
    if state.episodes < 1.0 / (1.0 - smoothing):
        return
    kp, ki, kd = pid
    forgetting = np.broadcast_to(np.asarray(forgetting, dtype=np.float64), (state.n_objectives,))
    known = np.full(state.n_objectives, np.nan) if optimum is None else np.asarray(optimum, dtype=np.float64)
    above_hold = True
    standard_error = state.standard_error()
    for k in range(state.n_objectives - 1):
        # Jhat_k: the best smoothed return reached while every constraint above held
        if not np.isnan(known[k]):
            state.best[k] = known[k]
        elif np.isnan(state.best[k]) or (above_hold and state.mean_return[k] > state.best[k]):
            state.best[k] = state.mean_return[k]
        elif state.mean_return[k] < state.best[k]:
            state.best[k] -= forgetting[k] * (state.best[k] - state.mean_return[k])
        bound = state.best[k] - relative[k] * abs(state.best[k]) - absolute[k] - noise[k] * standard_error[k]
        # The unit of the errors: the objective's typical |return|, or its spread when that is larger (a return
        # near 0 would otherwise turn noise into large violations)
        unit = max(state.scale[k], np.sqrt(state.variance[k]), 1e-8)
        error = (bound - state.mean_return[k]) / unit
        drop = max(0.0, (previous[k] - state.mean_return[k]) / unit)
        state.holds[k] = error <= 0
        state.integral[k] = max(0.0, state.integral[k] + ki * error * (1.0 if error > 0 else relax))
        state.multipliers[k] = max(0.0, kp * error + state.integral[k] + kd * drop)
        above_hold = above_hold and bool(state.holds[k])


@dataclass(frozen=True)
class LagrangianSettings:
    """
    The return-level rule's options: an algorithm's ``lagrangian_kwargs`` (LexDQN's with
    ``selection="lagrangian"``, LexSAC's), checked in one place.

    :param base_weights: the base weights ``beta`` (one number for all, or K), >= 0 and not all 0, on the objectives
        as weighted in the reward spec: the agent acts on ``sum_k beta_k Q_k`` while every constraint holds, and a
        constraint's multiplier ``mu_k`` adds ``mu_k * sum_{j>k} beta_j`` to its weight
    :param tolerance: relative tolerance of each constraint, a fraction of ``|Jhat_k|``: one number >= 0 for all,
        or a list with one per objective but the last
    :param absolute_tolerance: absolute tolerance, in units of the objective's returns (like ``tolerance``; the
        tolerances add up)
    :param noise_tolerance: tolerance in standard errors of the smoothed return (like ``tolerance``): it keeps a
        noisy objective's tracked best, which lies above its mean, from making its constraint unsatisfiable
    :param pid: the multipliers' PID gains ``(kp, ki, kd)`` on the violation in units of the objective's smoothed
        absolute return
    :param relax: in (0, 1], how much slower the integral falls while a constraint holds than it rises while
        violated (1: plain PID); below 1 it damps the flipping of a greedy policy
    :param smoothing: in [0, 1), the weight of the past in the moving average of the episode returns (about
        ``1 / (1 - smoothing)`` episodes; that many episodes pass before the multipliers move)
    :param forgetting: in [0, 1), the share of the gap to a lower smoothed return that the tracked best ``Jhat_k``
        gives up per episode (0: the exact best, a fixed bound); one number for all, or one per objective but the
        last
    :param optimum: None, or one entry per objective but the last: the best return that objective can reach where
        it is known (a number), None where not. A known optimum is that constraint's ``Jhat_k`` in place of the
        tracked best, without the noise tolerance: the constraint then pushes the objective up to the optimum less
        its tolerance instead of only keeping it from falling (on Ant, health: a full episode of 1000 steps). The
        returns are the training episodes': where the exploring policy cannot reach the bound, the multiplier rises
        without a stop (LexSAC on Ant stood still with it: benchmarks/RESULTS.md), unless ``feedback="evaluation"``
    :param feedback: where the episode returns come from: ``"training"`` (the training episodes, exploration
        included) or ``"evaluation"`` (the greedy episodes of a :class:`~sb3_lex.evaluation.callbacks.LexEvalCallback`
        passed to ``learn``, which feeds the rule after each evaluation). The unit of ``smoothing`` and of the PID's
        steps is then an evaluation episode
    :param warmup_steps: episodes that end before this many env steps do not feed the constraints (0: every
        episode does). While exploration decays, the returns change with it rather than with the policy: on Ant a
        health multiplier wound up in the first 10k steps and held the agent still (benchmarks/RESULTS.md)
    """

    base_weights: float | tuple[float, ...] = 1.0
    tolerance: float | tuple[float, ...] = DEFAULT_TOLERANCE
    absolute_tolerance: float | tuple[float, ...] = DEFAULT_ABSOLUTE_TOLERANCE
    noise_tolerance: float | tuple[float, ...] = DEFAULT_NOISE_TOLERANCE
    pid: tuple[float, float, float] = DEFAULT_PID
    relax: float = DEFAULT_RELAX
    smoothing: float = DEFAULT_SMOOTHING
    forgetting: float | tuple[float, ...] = DEFAULT_FORGETTING
    optimum: tuple[float | None, ...] | None = None
    feedback: str = "training"
    warmup_steps: int = 0

    def __post_init__(self) -> None:
        for name in ("base_weights", "tolerance", "absolute_tolerance", "noise_tolerance"):
            check_numbers(f"lagrangian_kwargs[{name!r}]", getattr(self, name))
        pid = self.pid
        if isinstance(pid, str) or not isinstance(pid, Sequence) or len(pid) != 3:
            raise ValueError(f"lagrangian_kwargs['pid'] must be three finite gains >= 0 (kp, ki, kd), got {pid!r}")
        check_numbers("lagrangian_kwargs['pid']", pid)
        check_number("lagrangian_kwargs['relax']", self.relax, 0.0, 1.0, low_open=True)
        check_number("lagrangian_kwargs['smoothing']", self.smoothing, 0.0, 1.0, high_open=True)
        check_numbers("lagrangian_kwargs['forgetting']", self.forgetting, 0.0, 1.0, high_open=True)
        check_int("lagrangian_kwargs['warmup_steps']", self.warmup_steps)
        if self.feedback not in FEEDBACKS:
            raise ValueError(f"lagrangian_kwargs['feedback'] must be one of {list(FEEDBACKS)}, got {self.feedback!r}")
        optimum = self.optimum
        if optimum is not None and (
            isinstance(optimum, str)
            or not isinstance(optimum, Sequence)
            or not optimum
            or not all(value is None or is_number(value) for value in optimum)
        ):
            raise ValueError(
                "lagrangian_kwargs['optimum'] must be None or a list with one entry per objective but the last, each "
                f"a finite number (the objective's known optimum) or None (unknown), got {optimum!r}"
            )
        for name in ("base_weights", "tolerance", "absolute_tolerance", "noise_tolerance", "pid", "forgetting", "optimum"):
            value = getattr(self, name)
            if isinstance(value, list):  # hashable, and equal whether given as a list or a tuple
                object.__setattr__(self, name, tuple(value))

    @classmethod
    def from_kwargs(cls, kwargs: "Mapping[str, Any] | LagrangianSettings | None") -> "LagrangianSettings":
        """
        :param kwargs: the options by name (None: the defaults), or settings
        :return: the settings
        :raises ValueError: naming an unknown option and the allowed ones, or a bad value and what is allowed
        """
        if isinstance(kwargs, LagrangianSettings):
            return kwargs
        if kwargs is None:
            return cls()
        if not isinstance(kwargs, Mapping):
            raise ValueError(f"lagrangian_kwargs must be a dict of options or None, got {kwargs!r}")
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(kwargs) - set(allowed))
        if unknown:
            raise ValueError(f"lagrangian_kwargs: unknown option(s) {unknown}; allowed: {allowed}")
        return cls(**kwargs)

    def as_kwargs(self) -> dict[str, Any]:
        """:return: the options by name, lists for tuples (as a YAML file or ``lagrangian_kwargs`` writes them)"""
        return {key: list(value) if isinstance(value, tuple) else value for key, value in asdict(self).items()}


class LagrangianRule:
    """
    The return-level rule for K objectives: its settings, expanded per objective, and its state.

    :param settings: the options (``lagrangian_kwargs``)
    :param n_objectives: K
    :param state: the state to go on from (a loaded model's), None for a new one
    :raises ValueError: for per-objective options of the wrong length, all-zero base weights or a state for
        another K
    """

    def __init__(self, settings: LagrangianSettings, n_objectives: int, state: LagrangianState | None = None) -> None:
        k = n_objectives
        self.settings = settings
        self.n_objectives = k
        option = "lagrangian_kwargs[{!r}]".format
        self.tolerances = per_objective_slacks(option("tolerance"), settings.tolerance, k, "sequential")
        self.absolute_tolerances = per_objective_slacks(
            option("absolute_tolerance"), settings.absolute_tolerance, k, "sequential"
        )
        self.noise_tolerances = per_objective_slacks(option("noise_tolerance"), settings.noise_tolerance, k, "sequential")
        self.forgettings = per_objective_slacks(option("forgetting"), settings.forgetting, k, "sequential")
        self.optima = np.full(k, np.nan)
        if settings.optimum is not None:
            if len(settings.optimum) != k - 1:
                raise ValueError(
                    f"lagrangian_kwargs['optimum'] has {len(settings.optimum)} entries, but {k} objectives need {k - 1} "
                    f"(one per objective but the last, None where unknown): got {list(settings.optimum)}"
                )
            self.optima[:-1] = [np.nan if value is None else value for value in settings.optimum]
            # a known optimum is not the best of a noisy average: no noise tolerance below it
            noise = zip(self.optima, self.noise_tolerances, strict=True)
            self.noise_tolerances = tuple(n if np.isnan(optimum) else 0.0 for optimum, n in noise)
        base = settings.base_weights
        if isinstance(base, tuple) and len(base) != k:
            raise ValueError(
                f"lagrangian_kwargs['base_weights'] has {len(base)} values, but there are {k} objectives: got {list(base)}"
            )
        self.base_weights = np.broadcast_to(np.asarray(base, dtype=np.float64), (k,)).copy()
        if not self.base_weights.sum() > 0:
            raise ValueError(f"lagrangian_kwargs['base_weights'] must not all be 0, got {base!r}")
        if state is not None and state.n_objectives != k:
            raise ValueError(f"the saved multipliers are for {state.n_objectives} objectives, not {k}")
        self.state = LagrangianState(k) if state is None else state

    def weights(self) -> np.ndarray:
        """:return: the weights ``w`` to act on now, ``(K,)``"""
        return first_order_weights(self.base_weights, self.state.multipliers)

    def bounds(self) -> np.ndarray:
        """:return: each constraint's bound ``Jhat_k - tol_k`` now, ``(K,)`` (NaN: the last objective; before the warm-up)"""
        return self.state.bounds(self.tolerances, self.absolute_tolerances, self.noise_tolerances)

    def end_episode(self, episode_return: Sequence[float], num_timesteps: int) -> bool:
        """
        Fold a finished training episode's return vector in (once ``warmup_steps`` env steps have passed).

        :return: whether it was folded in (the weights may have changed)
        """
        if num_timesteps < self.settings.warmup_steps:
            return False
        s = self.settings
        update_lagrangian(
            self.state, episode_return, self.tolerances, self.absolute_tolerances, self.noise_tolerances,
            s.pid, s.relax, s.smoothing, self.forgettings, self.optima,
        )  # fmt: skip
        return True

    def observe(
        self, episode_returns: np.ndarray, infos: Sequence[dict[str, Any]], dones: np.ndarray, num_timesteps: int
    ) -> bool:
        """
        With ``feedback="training"``: add one env step's reward vectors (``info["vector_reward"]``) to each env's
        running episode return, and fold in the episodes that ended (:meth:`end_episode`), starting those envs'
        returns again from 0.

        :param episode_returns: each env's return vector of its running episode, ``(n_envs, K)``, updated in place
        :param infos: the step's infos, one per env
        :param dones: which envs' episodes ended at this step
        :param num_timesteps: the env steps so far
        :return: whether an episode was folded in (the weights may have changed; never with ``feedback="evaluation"``)
        """
        if self.settings.feedback != "training":
            return False
        episode_returns += np.stack([np.asarray(info["vector_reward"], dtype=np.float64) for info in infos])
        folded = False
        for env_index in np.flatnonzero(dones):
            folded = self.end_episode(episode_returns[env_index], num_timesteps) or folded
            episode_returns[env_index] = 0.0
        return folded

    def fold_evaluation(self, episode_returns: Sequence[Sequence[float]], num_timesteps: int) -> bool:
        """
        With ``feedback="evaluation"``: fold in an evaluation's greedy episodes (:meth:`end_episode`), in order.

        :param episode_returns: each episode's K objective returns
        :param num_timesteps: the env steps so far
        :return: whether an episode was folded in (the weights may have changed; never with ``feedback="training"``)
        """
        if self.settings.feedback != "evaluation":
            return False
        folded = False
        for episode_return in episode_returns:
            folded = self.end_episode(episode_return, num_timesteps) or folded
        return folded

    def check_callback(self, callback: BaseCallback) -> None:
        """
        :param callback: the callback of ``learn`` (after ``_setup_learn``)
        :raises ValueError: ``feedback="evaluation"`` without a LexEvalCallback that evaluates (nothing would feed the
            constraints)
        """
        if self.settings.feedback != "evaluation":
            return
        from sb3_lex.evaluation.callbacks import LexEvalCallback

        def every(callback: BaseCallback) -> list[BaseCallback]:
            inner = callback.callbacks if isinstance(callback, CallbackList) else []
            return [callback, *(c for each in inner for c in every(each))]

        if not any(isinstance(c, LexEvalCallback) and c.eval_freq > 0 for c in every(callback)):
            raise ValueError(
                "lagrangian_kwargs['feedback']='evaluation' feeds the constraints from the greedy episodes of a "
                "LexEvalCallback with eval_freq > 0, but learn() has none: pass one (sb3-lex train: --eval-freq > 0), "
                "or use feedback='training'"
            )

    def record(self, logger: Logger) -> None:
        """Log each objective's weight and smoothed return, and each constraint's multiplier, bound and margin."""
        weights, bounds, state = self.weights(), self.bounds(), self.state
        for k in range(self.n_objectives):
            logger.record(f"rollout/weight_obj{k + 1}", float(weights[k]))
            logger.record(f"rollout/return_obj{k + 1}", float(state.mean_return[k]))
            if k < self.n_objectives - 1 and not np.isnan(bounds[k]):
                logger.record(f"train/lagrange_obj{k + 1}", float(state.multipliers[k]))
                logger.record(f"rollout/bound_obj{k + 1}", float(bounds[k]))
                # >= 0 while the constraint holds
                logger.record(f"rollout/constraint_obj{k + 1}", float(state.mean_return[k] - bounds[k]))


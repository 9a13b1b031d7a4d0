"""
Return-level lexicographic priority for LexDQN (``selection="lagrangian"``): Lagrange multipliers on the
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
- With ``priority``, a constraint below a violated one does not raise its multiplier (its violation counts as 0,
  its integral may only fall): with two constraints violated at once, first-order weights raise a later objective
  with a small base weight by more than the earlier one (on Ant, ``[HLT,5FWD,CST]``: forward progress's weight
  rose tenfold over its base, health's threefold; benchmarks/RESULTS.md), and the priority is lost.
- The weights are Skalse et al.'s first-order weights (IJCAI 2022): ``w_k = beta_k + mu_k * sum_{j>k} beta_j``
  with base weights ``beta`` (LexDQN's ``lagrangian_base_weights``): with every constraint slack the agent acts on
  the base scalarisation, and a multiplier of 1 makes objective k count as much again as all the later ones.

The state is plain numpy (saved with the model), and :func:`update_lagrangian` is a pure function of it.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

#: Defaults of LexDQN's lagrangian options (benchmarks/lex_choice.py and the Ant study of benchmarks/RESULTS.md)
DEFAULT_TOLERANCE = 0.05
DEFAULT_ABSOLUTE_TOLERANCE = 0.0
DEFAULT_PID = (0.5, 0.05, 0.5)
DEFAULT_RELAX = 0.01
DEFAULT_SMOOTHING = 0.9
DEFAULT_NOISE_TOLERANCE = 2.0
DEFAULT_FORGETTING = 0.0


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
    priority: bool = False,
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
    :param priority: whether a constraint below a violated one holds its multiplier: its error counts as at most
        0 and its derivative term as 0, so that its multiplier does not rise until every constraint above holds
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
    above_hold = True
    standard_error = state.standard_error()
    for k in range(state.n_objectives - 1):
        # Jhat_k: the best smoothed return reached while every constraint above held
        if np.isnan(state.best[k]) or (above_hold and state.mean_return[k] > state.best[k]):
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
        if priority and not above_hold:
            error, drop = min(error, 0.0), 0.0
        state.integral[k] = max(0.0, state.integral[k] + ki * error * (1.0 if error > 0 else relax))
        state.multipliers[k] = max(0.0, kp * error + state.integral[k] + kd * drop)
        above_hold = above_hold and bool(state.holds[k])

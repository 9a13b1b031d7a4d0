"""
Lexicographic action selection over binned Q-values, as pure tensor functions, and the per-objective slacks
(tolerances) that define each objective's preferred bins.

Objective k prefers, within a candidate set C, the bins ``{b in C : Q_k(b) >= m - slack_k * |m| - absolute_k}``
with ``m = max over C of Q_k``: a relative tolerance ``slack_k`` (the original rule when ``absolute_k = 0``) plus
an absolute one ``absolute_k`` (LexDQN's absolute slack and its TD-error slack, already in units of Q).
"""

import math
from collections.abc import Sequence
from typing import NamedTuple

import torch as th

SELECTION_RULES = ("sequential", "intersection")

# A slack: one number for every objective, or one per objective that has a preferred set
SlackSpec = float | Sequence[float]


def slack_count(n_objectives: int, rule: str) -> int:
    """
    How many objectives have a preferred set, and so a slack: all but the last under ``"sequential"`` (the last
    objective takes the argmax of what is left), all K under ``"intersection"`` (it intersects K sets).

    :param n_objectives: K
    :param rule: ``"sequential"`` or ``"intersection"``
    :return: K - 1 or K
    """
    if rule not in SELECTION_RULES:
        raise ValueError(f"rule must be one of {SELECTION_RULES}, got {rule!r}")
    return n_objectives - 1 if rule == "sequential" else n_objectives


def per_objective_slacks(name: str, slack: SlackSpec, n_objectives: int, rule: str) -> tuple[float, ...]:
    """
    Check a slack and expand it to one value per objective.

    :param name: the argument's name, for the error messages
    :param slack: one number >= 0 for every objective, or a list / tuple of them, one per objective that has a
        preferred set (see :func:`slack_count`)
    :param n_objectives: K
    :param rule: ``"sequential"`` or ``"intersection"``
    :return: K floats (under ``"sequential"`` the last one is 0.0 and unused)
    """
    count = slack_count(n_objectives, rule)
    if isinstance(slack, int | float) and not isinstance(slack, bool):
        values = [float(slack)] * count
    elif isinstance(slack, Sequence) and not isinstance(slack, str):
        if len(slack) != count:
            detail = "one per objective but the last" if rule == "sequential" else "one per objective"
            raise ValueError(
                f"{name} has {len(slack)} values, but {n_objectives} objectives with selection={rule!r} need {count} "
                f"({detail}), or a single number for all: got {list(slack)}"
            )
        values = list(slack)
        if any(isinstance(v, bool) or not isinstance(v, int | float) for v in values):
            raise ValueError(f"{name} must hold numbers, got {list(slack)}")
    else:
        raise ValueError(f"{name} must be a number >= 0 or a list of them, got {slack!r}")
    if not all(math.isfinite(v) and v >= 0 for v in values):
        raise ValueError(f"{name} must be finite and >= 0, got {slack!r}")
    return tuple(float(v) for v in values) + (0.0,) * (n_objectives - count)


def preferred_bins(
    q_values: th.Tensor, candidates: th.Tensor | None, slack: float, absolute_slack: float = 0.0
) -> th.Tensor:
    """
    The bins that one objective prefers within a candidate set:
    ``{b in C : Q(b) >= m - slack * |m| - absolute_slack}``, ``m = max over C of Q``.

    :param q_values: Q-values of one objective, shape ``(..., N)``
    :param candidates: boolean mask of the candidate set C, broadcastable to ``q_values`` (non-empty per row);
        None for all bins
    :param slack: relative tolerance, >= 0
    :param absolute_slack: absolute tolerance, in units of Q, >= 0
    :return: boolean mask, shape of ``q_values``
    """
    if candidates is not None:
        q_values = th.where(candidates, q_values, -th.inf)
    best = q_values.amax(dim=-1, keepdim=True)
    # Zero terms are skipped, so that a purely relative slack is exactly the original rule
    if absolute_slack == 0.0:
        threshold = best - slack * best.abs()
    elif slack == 0.0:
        threshold = best - absolute_slack
    else:
        threshold = best - slack * best.abs() - absolute_slack
    return q_values >= threshold


class LexicographicChoice(NamedTuple):
    """The result of :func:`lexicographic_selection`."""

    bins: th.Tensor
    """the chosen bin per dimension, ``(B, D)``, long"""
    preferred: list[th.Tensor]
    """each objective's preferred set, boolean ``(B, D, N)``: P_k(C_k) for k < K under ``"sequential"``,
    P_k over all bins for every k under ``"intersection"``"""


def _per_objective(name: str, slack: SlackSpec, n_objectives: int) -> Sequence[float]:
    if isinstance(slack, int | float):
        if not slack >= 0:
            raise ValueError(f"{name} must be >= 0, got {slack}")
        return [slack] * n_objectives
    if len(slack) < n_objectives - 1 or min(slack) < 0:
        raise ValueError(f"{name} must be >= 0, with at least {n_objectives - 1} values, got {slack}")
    return slack


def lexicographic_selection(
    q_values: th.Tensor,
    slack: SlackSpec,
    rule: str = "sequential",
    valid_bins: th.Tensor | None = None,
    absolute_slack: SlackSpec = 0.0,
) -> LexicographicChoice:
    """
    Lexicographic greedy bins, per action dimension, for K objectives in priority order, with the preferred
    sets they came from.

    - ``"sequential"`` (lmorl's LDQN): C_1 = all bins, C_{k+1} = P_k(C_k); the argmax of Q_K over C_K.
    - ``"intersection"`` (the original study): each P_k is taken over all bins; S = P_1, then for k = 2..K,
      S = S ∩ P_k whenever that intersection is non-empty; the argmax of Q_1 over S.

    P_k(C) is :func:`preferred_bins` with objective k's slacks. Ties break to the lowest index; K = 1 is a plain
    argmax for both rules.

    :param q_values: shape ``(B, K, D, N)``
    :param slack: relative tolerance of the preferred sets, >= 0: one for all objectives or one per objective
        (index k for objective k + 1; see :func:`per_objective_slacks` for a checked expansion)
    :param rule: ``"sequential"`` or ``"intersection"``
    :param valid_bins: optional boolean mask ``(D, N)`` of the bins that exist (dimensions with fewer bins)
    :param absolute_slack: absolute tolerance, in units of Q, >= 0, like ``slack``
    :return: the chosen bins and the preferred sets
    """
    if q_values.dim() != 4:
        raise ValueError(f"q_values must have shape (B, K, D, N), got {tuple(q_values.shape)}")
    n_objectives = q_values.shape[1]
    relative = _per_objective("slack", slack, n_objectives)
    absolute = _per_objective("absolute_slack", absolute_slack, n_objectives)
    preferred = []
    if rule == "sequential":
        candidates = valid_bins
        for k in range(n_objectives - 1):
            candidates = preferred_bins(q_values[:, k], candidates, relative[k], absolute[k])
            preferred.append(candidates)
        last = q_values[:, -1] if candidates is None else th.where(candidates, q_values[:, -1], -th.inf)
        return LexicographicChoice(last.argmax(dim=-1), preferred)
    if rule == "intersection":
        chosen = preferred_bins(q_values[:, 0], valid_bins, relative[0], absolute[0])
        preferred.append(chosen)
        for k in range(1, n_objectives):
            preferred.append(preferred_bins(q_values[:, k], valid_bins, relative[k], absolute[k]))
            both = chosen & preferred[-1]
            chosen = th.where(both.any(dim=-1, keepdim=True), both, chosen)
        return LexicographicChoice(th.where(chosen, q_values[:, 0], -th.inf).argmax(dim=-1), preferred)
    raise ValueError(f"rule must be one of {SELECTION_RULES}, got {rule!r}")


def lexicographic_argmax(
    q_values: th.Tensor,
    slack: SlackSpec,
    rule: str = "sequential",
    valid_bins: th.Tensor | None = None,
    absolute_slack: SlackSpec = 0.0,
) -> th.Tensor:
    """
    The bins of :func:`lexicographic_selection` (same arguments).

    :return: the chosen bin per dimension, shape ``(B, D)``, long
    """
    return lexicographic_selection(q_values, slack, rule, valid_bins, absolute_slack).bins


def preferred_set_sizes(preferred: list[th.Tensor]) -> th.Tensor:
    """
    Mean size of each preferred set, in bins per action dimension.

    :param preferred: the ``preferred`` masks of a :class:`LexicographicChoice`, each ``(B, D, N)``
    :return: one mean per mask (averaged over the batch and the dimensions), float, shape ``(len(preferred),)``
    """
    if not preferred:
        return th.zeros(0)
    stacked = th.stack(preferred, dim=1)  # (B, K', D, N)
    return stacked.sum(dim=(0, 2, 3), dtype=th.float32) / (stacked.shape[0] * stacked.shape[2])


def update_td_error_mean_square(
    mean_square: th.Tensor, updates: th.Tensor, td_errors: th.Tensor, decay: float
) -> None:
    """
    Update, in place, an exponential moving average of each objective's mean squared TD error.

    The state lives in tensors that the caller owns (LexDQN: registered buffers of its Q-network, so that they are
    saved and loaded with it); :func:`td_error_scale` reads it.

    :param mean_square: ``(K,)`` float, the (biased) moving average of the squared TD errors
    :param updates: ``()`` float, the number of updates so far
    :param td_errors: one batch of TD errors, shape ``(batch, K, ...)``; averaged over all but dimension 1
    :param decay: weight of the past at each update, in (0, 1)
    """
    dims = [d for d in range(td_errors.dim()) if d != 1]
    batch_mean_square = td_errors.detach().square().mean(dim=dims).to(mean_square)
    mean_square.mul_(decay).add_(batch_mean_square, alpha=1.0 - decay)
    updates.add_(1.0)


def td_error_scale(mean_square: th.Tensor, updates: th.Tensor, decay: float) -> th.Tensor:
    """
    Each objective's root mean square TD error over the last ~``1 / (1 - decay)`` updates, with Adam's bias
    correction: ``sqrt(mean_square / (1 - decay^t))`` after t updates; zeros before the first.

    :param mean_square: ``(K,)``, as updated by :func:`update_td_error_mean_square`
    :param updates: ``()``, the number t of updates
    :param decay: the decay of those updates
    :return: ``(K,)``
    """
    if updates.item() == 0:
        return th.zeros_like(mean_square)
    return (mean_square / (1.0 - decay**updates)).sqrt()

"""Lexicographic action selection over binned Q-values, as pure tensor functions."""

import torch as th

SELECTION_RULES = ("sequential", "intersection")


def preferred_bins(q_values: th.Tensor, candidates: th.Tensor | None, slack: float) -> th.Tensor:
    """
    The bins that one objective prefers within a candidate set: ``{b in C : Q(b) >= m - slack * |m|}``,
    ``m = max over C of Q``.

    :param q_values: Q-values of one objective, shape ``(..., N)``
    :param candidates: boolean mask of the candidate set C, broadcastable to ``q_values`` (non-empty per row);
        None for all bins
    :param slack: relative tolerance, >= 0
    :return: boolean mask, shape of ``q_values``
    """
    if candidates is not None:
        q_values = th.where(candidates, q_values, -th.inf)
    best = q_values.amax(dim=-1, keepdim=True)
    return q_values >= best - slack * best.abs()


def lexicographic_argmax(
    q_values: th.Tensor, slack: float, rule: str = "sequential", valid_bins: th.Tensor | None = None
) -> th.Tensor:
    """
    Lexicographic greedy bins, per action dimension, for K objectives in priority order.

    - ``"sequential"`` (lmorl's LDQN): C_1 = all bins, C_{k+1} = P_k(C_k); the argmax of Q_K over C_K.
    - ``"intersection"`` (the original study): each P_k is taken over all bins; S = P_1, then for k = 2..K,
      S = S ∩ P_k whenever that intersection is non-empty; the argmax of Q_1 over S.

    P_k(C) is :func:`preferred_bins`. Ties break to the lowest index; K = 1 is a plain argmax for both rules.

    :param q_values: shape ``(B, K, D, N)``
    :param slack: relative tolerance of the preferred sets, >= 0
    :param rule: ``"sequential"`` or ``"intersection"``
    :param valid_bins: optional boolean mask ``(D, N)`` of the bins that exist (dimensions with fewer bins)
    :return: the chosen bin per dimension, shape ``(B, D)``, long
    """
    if q_values.dim() != 4:
        raise ValueError(f"q_values must have shape (B, K, D, N), got {tuple(q_values.shape)}")
    if slack < 0:
        raise ValueError(f"slack must be >= 0, got {slack}")
    n_objectives = q_values.shape[1]
    if rule == "sequential":
        candidates = valid_bins
        for k in range(n_objectives - 1):
            candidates = preferred_bins(q_values[:, k], candidates, slack)
        last = q_values[:, -1] if candidates is None else th.where(candidates, q_values[:, -1], -th.inf)
        return last.argmax(dim=-1)
    if rule == "intersection":
        chosen = preferred_bins(q_values[:, 0], valid_bins, slack)
        for k in range(1, n_objectives):
            both = chosen & preferred_bins(q_values[:, k], valid_bins, slack)
            chosen = th.where(both.any(dim=-1, keepdim=True), both, chosen)
        return th.where(chosen, q_values[:, 0], -th.inf).argmax(dim=-1)
    raise ValueError(f"rule must be one of {SELECTION_RULES}, got {rule!r}")

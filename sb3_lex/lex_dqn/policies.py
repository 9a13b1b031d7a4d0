from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, NatureCNN
from torch import nn

from sb3_lex.binned_dqn.policies import BinnedDQNPolicy, BinnedQNetwork
from sb3_lex.common.selection import SELECTION_RULES, lexicographic_argmax


class LexQNetwork(BinnedQNetwork):
    """
    Binned Q-network with one head per objective on a shared trunk: output shape ``(batch, K, D, n_bins)``.
    The greedy action is the lexicographic choice of :func:`~sb3_lex.common.selection.lexicographic_argmax`.

    Takes the arguments of :class:`~sb3_lex.binned_dqn.policies.BinnedQNetwork`, plus:

    :param n_objectives: number K of objectives, in priority order
    :param slack: relative tolerance of each objective's preferred bins (>= 0)
    :param selection: ``"sequential"`` (default) or ``"intersection"`` (the original study's rule)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete | spaces.MultiDiscrete,
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        bias: bool = True,
        layer_norm: bool = False,
        n_objectives: int = 1,
        slack: float = 0.01,
        selection: str = "sequential",
    ) -> None:
        if isinstance(n_objectives, bool) or not isinstance(n_objectives, int) or n_objectives < 1:
            raise ValueError(f"n_objectives must be an int >= 1, got {n_objectives!r}")
        if selection not in SELECTION_RULES:
            raise ValueError(f"selection must be one of {SELECTION_RULES}, got {selection!r}")
        if not slack >= 0:
            raise ValueError(f"slack must be >= 0, got {slack}")
        # Read by q_shape while the parent builds the output layer
        self.n_objectives, self.slack, self.selection = n_objectives, float(slack), selection
        super().__init__(
            observation_space, action_space, features_extractor, features_dim, net_arch, activation_fn, normalize_images, bias,
            layer_norm,
        )

    @property
    def q_shape(self) -> tuple[int, ...]:
        return (self.n_objectives, self.action_dims, self.n_bins)

    def select_bins(self, q_values: th.Tensor) -> th.Tensor:
        # forward() already padded missing bins with -inf, which no preferred set or argmax picks
        return lexicographic_argmax(q_values, self.slack, self.selection)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(n_objectives=self.n_objectives, slack=self.slack, selection=self.selection)
        return data


class LexDQNPolicy(BinnedDQNPolicy):
    """
    LexDQN policy: :class:`~sb3_lex.binned_dqn.policies.BinnedDQNPolicy` with a :class:`LexQNetwork`.
    ``n_objectives``, ``slack`` and ``selection`` are passed through to the network.
    """

    q_net: LexQNetwork  # type: ignore[assignment]
    q_net_target: LexQNetwork  # type: ignore[assignment]
    q_net_class = LexQNetwork


MlpPolicy = LexDQNPolicy


class CnnPolicy(LexDQNPolicy):
    """LexDQN policy with SB3's ``NatureCNN`` features extractor."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any) -> None:
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)

"""
LexSAC's policies: SB3's SAC actor beside twin critics with one output per objective, both computed in one batched
pass (:class:`LexContinuousCritic`).
"""

import itertools
import math
from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, NatureCNN
from stable_baselines3.common.type_aliases import Schedule
from stable_baselines3.sac.policies import SACPolicy
from torch import nn


class LexContinuousCritic(BaseModel):
    """
    ``n_critics`` Q-networks with ``n_objectives`` outputs each, as SB3's ``ContinuousCritic`` with K outputs per
    network instead of 1. The networks' layers are stacked (one weight tensor of shape ``(n_critics, in, out)``
    per layer), so that all critics run in one batched pass: the first layer, whose input the critics share, is one
    matrix product, the others one batched product each.

    Each stacked layer is initialised as ``nn.Linear`` would initialise each critic's layer.

    :param observation_space: Observation space
    :param action_space: Action space
    :param net_arch: Network architecture (hidden layers of each critic)
    :param features_extractor: Network to extract features (a CNN when using images, a nn.Flatten() layer otherwise)
    :param features_dim: Number of features
    :param n_objectives: K, the outputs of each critic
    :param activation_fn: Activation function
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param n_critics: Number of critic networks to create.
    :param share_features_extractor: Whether the features extractor is shared or not between the actor and the critic
    """

    features_extractor: BaseFeaturesExtractor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        n_objectives: int = 1,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_critics: int = 2,
        share_features_extractor: bool = True,
    ) -> None:
        super().__init__(
            observation_space, action_space, features_extractor=features_extractor, normalize_images=normalize_images
        )
        self.share_features_extractor = share_features_extractor
        self.n_critics, self.n_objectives = n_critics, n_objectives
        self.activation = activation_fn()
        sizes = [features_dim + get_action_dim(self.action_space), *net_arch, n_objectives]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in itertools.pairwise(sizes):
            # nn.Linear's default initialisation: U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights and biases
            bound = 1.0 / math.sqrt(fan_in)
            self.weights.append(nn.Parameter(th.empty(n_critics, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(th.empty(n_critics, 1, fan_out).uniform_(-bound, bound)))

    def forward(self, obs: th.Tensor, actions: th.Tensor, frozen: bool = False) -> th.Tensor:
        """
        :param obs: observations, ``(batch, ...)``
        :param actions: actions, ``(batch, action_dim)``
        :param frozen: use the layers' weights detached, so that a backward pass computes the gradient of the inputs
            (the actions, for the actor's loss) and not of the weights
        :return: every critic's values of every objective, ``(n_critics, batch, n_objectives)``
        """
        # Learn the features extractor using the policy loss only when the features_extractor is shared with the actor
        with th.set_grad_enabled(not self.share_features_extractor):
            features = self.extract_features(obs, self.features_extractor)
        x = th.cat([features, actions], dim=1)
        layers = [(w.detach(), b.detach()) if frozen else (w, b) for w, b in zip(self.weights, self.biases, strict=True)]
        first, *others = layers
        # (batch, in) @ (in, n_critics * out): one product for the shared input, then (n_critics, batch, out)
        weight, bias = first
        n, fan_in, fan_out = weight.shape
        x = (x @ weight.transpose(0, 1).reshape(fan_in, n * fan_out)).view(-1, n, fan_out).transpose(0, 1) + bias
        for weight, bias in others:
            x = th.baddbmm(bias, self.activation(x), weight)
        return x

    def q1_forward(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """:return: the first critic's values, ``(batch, n_objectives)`` (computed without gradients, as SB3's)"""
        with th.no_grad():
            return self(obs, actions)[0]

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(n_objectives=self.n_objectives, n_critics=self.n_critics)
        return data


class LexSACPolicy(SACPolicy):
    """
    SB3's ``SACPolicy`` with :class:`LexContinuousCritic` critics of ``n_objectives`` outputs each, and fused Adam
    (one kernel for all parameters) when no ``optimizer_kwargs`` are given.

    :param observation_space: Observation space
    :param action_space: Action space
    :param lr_schedule: Learning rate schedule (could be constant)
    :param n_objectives: K, the outputs of each critic
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
        (None: ``{"fused": True}`` for Adam and AdamW)
    :param kwargs: the other arguments of SB3's ``SACPolicy`` (``net_arch``, ``activation_fn``, ``use_sde``, ...)
    """

    critic: LexContinuousCritic  # type: ignore[assignment]
    critic_target: LexContinuousCritic  # type: ignore[assignment]

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        n_objectives: int = 1,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        self.n_objectives = n_objectives
        if optimizer_kwargs is None and optimizer_class in (th.optim.Adam, th.optim.AdamW):
            optimizer_kwargs = {"fused": True}
        super().__init__(
            observation_space, action_space, lr_schedule, optimizer_class=optimizer_class, optimizer_kwargs=optimizer_kwargs,
            **kwargs,
        )  # fmt: skip

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> LexContinuousCritic:  # type: ignore[override]
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return LexContinuousCritic(**critic_kwargs, n_objectives=self.n_objectives).to(self.device)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(n_objectives=self.n_objectives)
        return data


MlpPolicy = LexSACPolicy


class CnnPolicy(LexSACPolicy):
    """:class:`LexSACPolicy` with SB3's NatureCNN features extractor (for image observations)."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any) -> None:
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


__all__ = ["CnnPolicy", "LexContinuousCritic", "LexSACPolicy", "MlpPolicy"]

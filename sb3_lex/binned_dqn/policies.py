from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.dqn.policies import DQNPolicy
from torch import nn

from sb3_lex.common.checks import check_bool
from sb3_lex.common.retired import rejects_retired


def action_bins(action_space: spaces.Space) -> np.ndarray:
    """
    Number of bins of each action dimension.

    :param action_space: ``Discrete(n)`` (one dimension of n bins) or a 1-D ``MultiDiscrete``
    :return: the bins per dimension, shape (D,)
    """
    if isinstance(action_space, spaces.Discrete):
        if action_space.start != 0:
            raise ValueError(f"Discrete action spaces must start at 0, got start={action_space.start}")
        return np.array([action_space.n], dtype=np.int64)
    if isinstance(action_space, spaces.MultiDiscrete):
        if action_space.nvec.ndim != 1 or np.any(action_space.start != 0):
            raise ValueError(f"Only 1-D MultiDiscrete action spaces starting at 0 are supported, got {action_space}")
        return action_space.nvec.astype(np.int64)
    raise TypeError(f"Binned Q-networks need a Discrete or MultiDiscrete action space, got {action_space}")


class BinnedQNetwork(BasePolicy):
    """
    Q-network with one row of bin values per action dimension: output shape ``(batch, D, n_bins)``.

    Where the dimensions have different numbers of bins, the missing bins are padded with ``-inf``.

    :param observation_space: Observation space
    :param action_space: Discrete or MultiDiscrete action space
    :param features_extractor: Features extractor
    :param features_dim: Number of features
    :param net_arch: The hidden layers
    :param activation_fn: Activation function
    :param normalize_images: Whether to normalize images or not, dividing by 255.0 (True by default)
    :param bias: Whether the linear layers learn an additive bias (False is the [NOB] variant)
    :param layer_norm: Whether each hidden layer is followed by a ``LayerNorm`` before its activation (as in CQN); it
        keeps the trunk's features on one scale while the value targets grow
    """

    action_space: spaces.Discrete | spaces.MultiDiscrete

    @rejects_retired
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
    ) -> None:
        super().__init__(
            observation_space, action_space, features_extractor=features_extractor, normalize_images=normalize_images
        )
        check_bool("policy_kwargs' bias", bias)
        check_bool("policy_kwargs' layer_norm", layer_norm)
        self.net_arch = [64, 64] if net_arch is None else net_arch
        self.activation_fn = activation_fn
        self.features_dim = features_dim
        self.bias = bias
        self.layer_norm = layer_norm
        bins = action_bins(action_space)
        self.action_dims, self.n_bins = len(bins), int(bins.max())
        self.q_net = nn.Sequential(*self._make_mlp(int(np.prod(self.q_shape))))
        # Pad dimensions with fewer bins with -inf so that argmax never picks a bin that does not exist
        self.invalid_bins: th.Tensor | None
        if np.all(bins == self.n_bins):
            self.invalid_bins = None
        else:
            self.register_buffer("invalid_bins", th.as_tensor(np.arange(self.n_bins)[None] >= bins[:, None]))
        # The bins that the greedy choice never takes: the padding, and those out of use (set_bin_stride). Not saved:
        # BinnedDQN sets it again from its bin_schedule
        self.register_buffer("bin_mask", self.invalid_bins, persistent=False)

    def _make_mlp(self, output_dim: int) -> list[nn.Module]:
        if not self.layer_norm:
            return create_mlp(self.features_dim, output_dim, self.net_arch, self.activation_fn, with_bias=self.bias)
        layers: list[nn.Module] = []
        for in_dim, out_dim in zip([self.features_dim, *self.net_arch[:-1]], self.net_arch, strict=True):
            layers += [nn.Linear(in_dim, out_dim, bias=self.bias), nn.LayerNorm(out_dim, bias=self.bias), self.activation_fn()]
        layers.append(nn.Linear(self.net_arch[-1] if self.net_arch else self.features_dim, output_dim, bias=self.bias))
        return layers

    def set_bin_stride(self, stride: int) -> None:
        """
        Let the Q-values offer every ``stride``-th bin only (bins 0, stride, 2 * stride, ...; 1: all of them): the
        others are ``-inf``, as the padding is, so that the greedy choice and the Double-DQN target keep to a coarser
        grid (BinnedDQN's ``bin_schedule``).

        :param stride: an int >= 1
        """
        out_of_use = th.as_tensor(np.arange(self.n_bins) % stride != 0, device=self.device).expand(self.action_dims, -1)
        if self.invalid_bins is not None:
            out_of_use = out_of_use | self.invalid_bins
        self.bin_mask = out_of_use if out_of_use.any() else None

    @property
    def q_shape(self) -> tuple[int, ...]:
        """Shape of the Q-values of one observation."""
        return (self.action_dims, self.n_bins)

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """
        :param obs: Observation
        :return: Q-values, shape ``(batch, *q_shape)``, ``-inf`` at the bins that do not exist or are out of use
        """
        values = self.q_net(self.extract_features(obs, self.features_extractor)).view(-1, *self.q_shape)
        if self.bin_mask is not None:
            values = values.masked_fill(self.bin_mask, -th.inf)
        return values

    def select_bins(self, q_values: th.Tensor) -> th.Tensor:
        """
        Greedy bins: the per-dimension argmax (ties to the lowest index).

        :param q_values: shape ``(batch, *q_shape)``
        :return: bin indices, shape ``(batch, D)``
        """
        return q_values.argmax(dim=-1)

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        return self.select_bins(self(observation))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                features_dim=self.features_dim,
                activation_fn=self.activation_fn,
                features_extractor=self.features_extractor,
                bias=self.bias,
                layer_norm=self.layer_norm,
            )
        )
        return data


class BinnedDQNPolicy(DQNPolicy):
    """
    DQN policy (Q-network and target network) over binned actions; see :class:`BinnedQNetwork`.

    Takes the arguments of SB3's ``DQNPolicy``, plus:

    :param bias: Whether the linear layers learn an additive bias (False is the [NOB] variant)
    :param layer_norm: Whether each hidden layer of the Q-network is followed by a ``LayerNorm``
    :param q_net_kwargs: further arguments of the Q-network class (a subclass's, e.g. LexDQN's objectives)
    """

    q_net: BinnedQNetwork  # type: ignore[assignment]
    q_net_target: BinnedQNetwork  # type: ignore[assignment]
    q_net_class: type[BinnedQNetwork] = BinnedQNetwork

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete | spaces.MultiDiscrete,
        lr_schedule: Schedule,
        net_arch: list[int] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        bias: bool = True,
        layer_norm: bool = False,
        **q_net_kwargs: Any,
    ) -> None:
        # Read by make_q_net(), which DQNPolicy.__init__ calls
        self.q_net_kwargs = {"bias": bias, "layer_norm": layer_norm, **q_net_kwargs}
        if optimizer_kwargs is None and optimizer_class in (th.optim.Adam, th.optim.AdamW):
            # One fused kernel instead of a Python loop over the parameters: ~10% of a gradient step on CPU
            optimizer_kwargs = {"fused": True}
        super().__init__(
            observation_space,
            action_space,  # type: ignore[arg-type]
            lr_schedule,
            net_arch=net_arch,
            activation_fn=activation_fn,
            features_extractor_class=features_extractor_class,
            features_extractor_kwargs=features_extractor_kwargs,
            normalize_images=normalize_images,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
        )

    def make_q_net(self) -> BinnedQNetwork:  # type: ignore[override]
        # Make sure we always have separate networks for features extractors etc
        net_args = self._update_features_extractor(self.net_args, features_extractor=None)
        return self.q_net_class(**net_args, **self.q_net_kwargs).to(self.device)

    def set_training_mode(self, mode: bool) -> None:
        # Called at every env step (predict) and every train(): walking all submodules each time is measurable
        if mode != self.training:
            super().set_training_mode(mode)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(self.q_net_kwargs)
        return data


MlpPolicy = BinnedDQNPolicy


class CnnPolicy(BinnedDQNPolicy):
    """Binned DQN policy with SB3's ``NatureCNN`` features extractor; see :class:`BinnedDQNPolicy`."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any) -> None:
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


class MultiInputPolicy(BinnedDQNPolicy):
    """Binned DQN policy for Dict observations (SB3's ``CombinedExtractor``); see :class:`BinnedDQNPolicy`."""

    def __init__(
        self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor, **kwargs: Any
    ) -> None:
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)

from functools import partial
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.torch_layers import BatchRenorm1d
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


def check_trunk_options(
    layer_norm: bool | str,
    batch_norm: bool,
    batch_norm_momentum: float,
    renorm_warmup_steps: int,
    residual_blocks: int,
    residual_expansion: int,
) -> None:
    """Raise a ``ValueError`` naming the first bad option of a :class:`BinnedQNetwork`'s hidden layers."""
    if not (isinstance(layer_norm, bool) or layer_norm == "first"):
        raise ValueError(f"layer_norm must be True, False or 'first', got {layer_norm!r}")
    if not isinstance(batch_norm, bool):
        raise ValueError(f"batch_norm must be True or False, got {batch_norm!r}")
    if batch_norm and layer_norm:
        raise ValueError(f"batch_norm=True replaces the LayerNorms: pass layer_norm=False, got layer_norm={layer_norm!r}")
    if isinstance(batch_norm_momentum, bool) or not (
        isinstance(batch_norm_momentum, int | float) and 0.0 < batch_norm_momentum <= 1.0
    ):
        raise ValueError(f"batch_norm_momentum must lie in (0, 1], got {batch_norm_momentum!r}")
    if isinstance(renorm_warmup_steps, bool) or not isinstance(renorm_warmup_steps, int) or renorm_warmup_steps < 0:
        raise ValueError(f"renorm_warmup_steps must be an int >= 0, got {renorm_warmup_steps!r}")
    if isinstance(residual_blocks, bool) or not isinstance(residual_blocks, int) or residual_blocks < 0:
        raise ValueError(f"residual_blocks must be an int >= 0, got {residual_blocks!r}")
    if isinstance(residual_expansion, bool) or not isinstance(residual_expansion, int) or residual_expansion < 1:
        raise ValueError(f"residual_expansion must be an int >= 1, got {residual_expansion!r}")
    if residual_blocks and batch_norm:
        raise ValueError(f"residual_blocks={residual_blocks} carry their own LayerNorms: not combined with batch_norm=True")


class ResettableBatchRenorm1d(BatchRenorm1d):
    """sb3-contrib's ``BatchRenorm1d`` (CrossQ's normalisation) with ``reset_parameters()``, which a periodic reset calls."""

    def reset_parameters(self) -> None:
        with th.no_grad():
            self.scale.fill_(1.0)
            self.bias.zero_()
            self.ra_mean.zero_()
            self.ra_var.fill_(1.0)
            self.steps.zero_()


class ResidualBlock(nn.Module):
    """
    SimBa's residual block (Lee et al., ICLR 2025): ``x + W2 relu(W1 LayerNorm(x))``, an inverted bottleneck whose
    inner layer is ``expansion`` times wider than the residual stream. The skip path keeps the trunk's features
    (and their gradients) intact while the block learns a correction.

    :param width: size of the residual stream
    :param expansion: inner width, as a multiple of ``width``
    :param activation_fn: activation of the inner layer
    :param bias: whether the linear layers (and the LayerNorm) learn an additive bias
    """

    def __init__(self, width: int, expansion: int = 4, activation_fn: type[nn.Module] = nn.ReLU, bias: bool = True) -> None:
        super().__init__()
        self.branch = nn.Sequential(
            nn.LayerNorm(width, bias=bias),
            nn.Linear(width, expansion * width, bias=bias),
            activation_fn(),
            nn.Linear(expansion * width, width, bias=bias),
        )

    def forward(self, features: th.Tensor) -> th.Tensor:
        return features + self.branch(features)


class DuelingHead(nn.Module):
    """
    BDQ's dueling output layer: one state value per row of bins that share it (per critic, and per objective in a
    LexQNetwork) plus each bin's advantage, ``Q_d(s, b) = V(s) + A_d(s, b) - mean_b A_d(s, b)``. The value, large
    when the discount is close to 1, is learned once instead of in every bin; the per-dimension argmax is that of
    the advantages.

    :param in_features: size of the trunk's last hidden layer
    :param out_shape: the Q-values' shape per observation, ``(..., D, n_bins)`` (its leading axes get one value
        each)
    :param bias: whether the linear layers learn an additive bias
    """

    def __init__(self, in_features: int, out_shape: tuple[int, ...], bias: bool = True) -> None:
        super().__init__()
        self.out_shape = out_shape
        self.advantages = nn.Linear(in_features, int(np.prod(out_shape)), bias=bias)
        self.values = nn.Linear(in_features, int(np.prod(out_shape[:-2])), bias=bias)

    def forward(self, features: th.Tensor) -> th.Tensor:
        advantages = self.advantages(features).view(-1, *self.out_shape)
        values = self.values(features).view(-1, *self.out_shape[:-2], 1, 1)
        return (values + advantages - advantages.mean(dim=-1, keepdim=True)).flatten(1)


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
    :param layer_norm: Whether each hidden layer is followed by a ``LayerNorm`` before its activation (True; as in
        CQN), only the first one (``"first"``; DecQN's trunk, about half the cost, but it learned worse on Ant:
        benchmarks/RESULTS.md), or none (False); it keeps the trunk's features on one scale while the value targets
        grow
    :param n_critics: Number of Q-value heads on the shared trunk (2: twin critics, whose targets are combined as
        the algorithm's ``critic_target`` says); the greedy action uses their mean
    :param dueling: Whether the output layer is BDQ's dueling head (:class:`DuelingHead`: a shared state value plus
        per-bin advantages) instead of one linear layer
    :param n_quantiles: None (default): one value per bin. An int >= 2: a distributional head (QR-DQN's quantile
        regression, per bin): ``n_quantiles`` quantiles of the return per bin (:meth:`quantile_values`); the
        Q-values, which the greedy action and the Double-DQN choice use, are their means. Not combined with twin
        critics or the dueling head
    :param cvar_quantiles: with ``n_quantiles``: how many of a bin's lowest quantiles its Q-value averages (None,
        the default: all of them, the mean). Fewer make the choice risk-averse: each bin is valued by the CVaR of its
        return at level ``cvar_quantiles / n_quantiles``, so bins whose returns have a bad tail (e.g. an early end)
        lose to safer ones of the same mean. The TD targets stay the quantiles of the bins so chosen
    :param batch_norm: Whether every linear layer is preceded by batch renormalisation (sb3-contrib's
        ``BatchRenorm1d``, as in CrossQ's critic: Bhatt et al., ICLR 2024), the input layer included. Not combined with
        ``layer_norm``. Meant for the algorithm's ``target_network=False``, whose one forward pass normalises the
        current and the next observations together
    :param batch_norm_momentum: the rate at which the running statistics follow the batches' (CrossQ's 0.01)
    :param renorm_warmup_steps: forward passes in training mode that normalise with the batch's statistics alone,
        before batch renormalisation corrects them towards the running ones (CrossQ's 100k)
    :param residual_blocks: number of SimBa residual blocks (:class:`ResidualBlock`) after the hidden layers, on a
        residual stream of the last hidden layer's width, followed by a LayerNorm before the output layer (SimBa's
        post-norm); 0 (default): none. Not combined with ``batch_norm``
    :param residual_expansion: inner width of each block, as a multiple of the stream's width (SimBa's 4)
    """

    action_space: spaces.Discrete | spaces.MultiDiscrete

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
        layer_norm: bool | str = False,
        n_critics: int = 1,
        dueling: bool = False,
        n_quantiles: int | None = None,
        cvar_quantiles: int | None = None,
        batch_norm: bool = False,
        batch_norm_momentum: float = 0.01,
        renorm_warmup_steps: int = 100_000,
        residual_blocks: int = 0,
        residual_expansion: int = 4,
    ) -> None:
        super().__init__(
            observation_space, action_space, features_extractor=features_extractor, normalize_images=normalize_images
        )
        check_trunk_options(
            layer_norm, batch_norm, batch_norm_momentum, renorm_warmup_steps, residual_blocks, residual_expansion
        )
        if not isinstance(dueling, bool):
            raise ValueError(f"dueling must be True or False, got {dueling!r}")
        if isinstance(n_critics, bool) or not isinstance(n_critics, int) or n_critics < 1:
            raise ValueError(f"n_critics must be an int >= 1, got {n_critics!r}")
        if n_quantiles is not None:
            if isinstance(n_quantiles, bool) or not isinstance(n_quantiles, int) or n_quantiles < 2:
                raise ValueError(f"n_quantiles must be None or an int >= 2, got {n_quantiles!r}")
            if n_critics != 1 or dueling:
                raise ValueError(
                    f"n_quantiles (a distributional head) takes one critic and no dueling head, got n_critics={n_critics}, "
                    f"dueling={dueling}"
                )
        if cvar_quantiles is not None and not (
            n_quantiles is not None
            and isinstance(cvar_quantiles, int)
            and not isinstance(cvar_quantiles, bool)
            and 1 <= cvar_quantiles <= n_quantiles
        ):
            raise ValueError(
                f"cvar_quantiles must be None or an int in [1, n_quantiles] with n_quantiles set, got "
                f"cvar_quantiles={cvar_quantiles!r}, n_quantiles={n_quantiles!r}"
            )
        if net_arch is None:
            net_arch = [64, 64]
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.features_dim = features_dim
        self.bias = bias
        self.layer_norm = layer_norm
        self.n_critics = n_critics
        self.dueling = dueling
        self.n_quantiles = n_quantiles
        self.cvar_quantiles = cvar_quantiles
        self.batch_norm = batch_norm
        self.batch_norm_momentum = batch_norm_momentum
        self.renorm_warmup_steps = renorm_warmup_steps
        self.residual_blocks = residual_blocks
        self.residual_expansion = residual_expansion
        bins = action_bins(action_space)
        self.action_dims, self.n_bins = len(bins), int(bins.max())
        layers = self._make_mlp(n_critics * int(np.prod(self.q_shape)) * (n_quantiles or 1))
        if dueling:
            output = layers.pop()
            layers.append(DuelingHead(output.in_features, (n_critics, *self.q_shape), bias=self.bias))
        self.q_net = nn.Sequential(*layers)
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
        if self.batch_norm:  # before every linear layer, as CrossQ's critic
            batch_renorm = partial(
                ResettableBatchRenorm1d, momentum=self.batch_norm_momentum, warmup_steps=self.renorm_warmup_steps
            )
            return create_mlp(
                self.features_dim, output_dim, self.net_arch, self.activation_fn, with_bias=self.bias,
                pre_linear_modules=[batch_renorm],  # type: ignore[list-item]
            )  # fmt: skip
        if not self.layer_norm and not self.residual_blocks:
            return create_mlp(self.features_dim, output_dim, self.net_arch, self.activation_fn, with_bias=self.bias)
        layers: list[nn.Module] = []
        for index, (in_dim, out_dim) in enumerate(zip([self.features_dim, *self.net_arch[:-1]], self.net_arch, strict=True)):
            layers.append(nn.Linear(in_dim, out_dim, bias=self.bias))
            if self.layer_norm is True or (index == 0 and self.layer_norm == "first"):
                layers.append(nn.LayerNorm(out_dim, bias=self.bias))
            layers.append(self.activation_fn())
        width = self.net_arch[-1] if self.net_arch else self.features_dim
        if self.residual_blocks:
            for _ in range(self.residual_blocks):
                layers.append(ResidualBlock(width, self.residual_expansion, self.activation_fn, bias=self.bias))
            layers.append(nn.LayerNorm(width, bias=self.bias))
        layers.append(nn.Linear(width, output_dim, bias=self.bias))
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

    def critic_values(self, obs: PyTorchObs) -> th.Tensor:
        """
        :param obs: Observation
        :return: the Q-values of every critic, shape ``(batch, n_critics, *q_shape)``
        """
        values = self.head_values(obs)
        return values if self.n_critics > 1 else values.unsqueeze(1)

    def quantile_values(self, obs: PyTorchObs) -> th.Tensor:
        """
        :param obs: Observation
        :return: the return's quantiles per bin (a network with ``n_quantiles``), shape ``(batch, *q_shape,
            n_quantiles)``; missing bins are not masked (the TD update reads taken and greedy bins only)
        """
        if self.n_quantiles is None:
            raise ValueError("quantile_values() needs a distributional head: build the network with n_quantiles >= 2")
        return self.head_values(obs)

    def head_values(self, obs: PyTorchObs) -> th.Tensor:
        """
        The output of every head, before the heads are reduced to one Q-value per bin (:meth:`q_values_from_heads`).

        :param obs: Observation
        :return: ``(batch, n_critics, *q_shape)`` with twin critics (missing bins masked, as :meth:`critic_values`),
            ``(batch, *q_shape, n_quantiles)`` with quantiles (unmasked, as :meth:`quantile_values`), else the Q-values
            ``(batch, *q_shape)``
        """
        output = self.q_net(self.extract_features(obs, self.features_extractor))
        if self.n_quantiles is not None:
            return output.view(-1, *self.q_shape, self.n_quantiles)
        values = output.view(-1, self.n_critics, *self.q_shape) if self.n_critics > 1 else output.view(-1, *self.q_shape)
        if self.bin_mask is not None:
            values = values.masked_fill(self.bin_mask, -th.inf)
        return values

    def q_values_from_heads(self, head_values: th.Tensor) -> th.Tensor:
        """
        :param head_values: the output of :meth:`head_values`
        :return: Q-values (the mean of the critics, or of the quantiles: of the lowest ``cvar_quantiles``), shape
            ``(batch, *q_shape)``
        """
        if self.n_critics > 1:
            return head_values.mean(dim=1)
        if self.n_quantiles is None:
            return head_values
        quantiles = head_values
        if self.cvar_quantiles is not None and self.cvar_quantiles < self.n_quantiles:
            # Quantile regression does not keep its outputs in order: sort before taking the lowest
            quantiles = quantiles.sort(dim=-1).values[..., : self.cvar_quantiles]
        q_values = quantiles.mean(dim=-1)
        if self.bin_mask is not None:
            q_values = q_values.masked_fill(self.bin_mask, -th.inf)
        return q_values

    def forward(self, obs: PyTorchObs) -> th.Tensor:
        """
        :param obs: Observation
        :return: Q-values (:meth:`q_values_from_heads` of :meth:`head_values`), shape ``(batch, *q_shape)``
        """
        return self.q_values_from_heads(self.head_values(obs))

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
                n_critics=self.n_critics,
                dueling=self.dueling,
                n_quantiles=self.n_quantiles,
                cvar_quantiles=self.cvar_quantiles,
                batch_norm=self.batch_norm,
                batch_norm_momentum=self.batch_norm_momentum,
                renorm_warmup_steps=self.renorm_warmup_steps,
                residual_blocks=self.residual_blocks,
                residual_expansion=self.residual_expansion,
            )
        )
        return data


class BinnedDQNPolicy(DQNPolicy):
    """
    DQN policy (Q-network and target network) over binned actions; see :class:`BinnedQNetwork`.

    Takes the arguments of SB3's ``DQNPolicy``, plus:

    :param bias: Whether the linear layers learn an additive bias (False is the [NOB] variant)
    :param layer_norm: Whether each hidden layer of the Q-network is followed by a ``LayerNorm`` (True), only the
        first one (``"first"``), or none (False)
    :param n_critics: Number of Q-value heads on the shared trunk (2: twin critics)
    :param q_net_kwargs: further arguments of the Q-network, e.g. ``dueling=True`` or ``n_quantiles=8`` (see
        :class:`BinnedQNetwork`)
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
        layer_norm: bool | str = False,
        n_critics: int = 1,
        **q_net_kwargs: Any,
    ) -> None:
        # Read by make_q_net(), which DQNPolicy.__init__ calls; n_critics only when used, so that networks that do
        # not take it (LexQNetwork) still build
        self.q_net_kwargs = {"bias": bias, "layer_norm": layer_norm, **q_net_kwargs}
        if n_critics != 1:
            self.q_net_kwargs["n_critics"] = n_critics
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

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, NatureCNN
from stable_baselines3.common.type_aliases import PyTorchObs
from torch import nn

from sb3_lex.binned_dqn.policies import BinnedDQNPolicy, BinnedQNetwork
from sb3_lex.common.checks import check_choice, check_int
from sb3_lex.common.retired import rejects_retired
from sb3_lex.common.selection import (
    SELECTION_RULES,
    LexicographicChoice,
    SlackSpec,
    lexicographic_selection,
    per_objective_slacks,
    td_error_scale,
    update_td_error_mean_square,
)

# The per-step rules of sb3_lex.common.selection, and the return-level rule (LexDQN's multipliers set the weights)
SELECTIONS = (*SELECTION_RULES, "lagrangian")
# LexDQN's defaults (the best of benchmarks/lex_choice.py); the original study's rule is slack=0.01 alone
DEFAULT_SLACK = 0.01
DEFAULT_ABSOLUTE_SLACK = 0.0
DEFAULT_TD_ERROR_SLACK = 1.0
#: the weight of the past in the running mean square of the TD errors (td_error_slack's unit)
TD_ERROR_DECAY = 0.99


class LexQNetwork(BinnedQNetwork):
    """
    Binned Q-network with one head per objective on a shared trunk: output shape ``(batch, K, D, n_bins)``.
    The greedy action is the lexicographic choice of :func:`~sb3_lex.common.selection.lexicographic_selection`.

    Objective k's preferred bins are those with ``Q_k >= m - slack_k * |m| - absolute_slack_k
    - td_error_slack_k * rms_k``, ``m`` the best value left to it and ``rms_k`` the running root mean square of its
    TD errors (:meth:`update_td_error_statistics`, kept in registered buffers when ``td_error_slack`` is used).
    Each slack is one number for all objectives or a list with one per objective that has a preferred set (all
    but the last under ``"sequential"``, all under ``"intersection"``).

    With ``selection="lagrangian"`` the greedy bins are instead the per-dimension argmax of ``sum_k w_k Q_k``, with
    the weights ``w`` in the registered buffer ``objective_weights`` (set by LexDQN from its Lagrange multipliers,
    saved with the network); the slacks are then unused.

    Takes the arguments of :class:`~sb3_lex.binned_dqn.policies.BinnedQNetwork`, plus:

    :param n_objectives: number K of objectives, in priority order
    :param slack: relative tolerance (>= 0), a fraction of ``|m|``
    :param selection: ``"sequential"`` (default), ``"intersection"`` (the original study's rule) or
        ``"lagrangian"`` (a weighted sum)
    :param absolute_slack: absolute tolerance (>= 0), in units of the objective's Q-values
    :param td_error_slack: tolerance (>= 0) in units of the objective's running RMS TD error, a mean over about
        the last ``1 / (1 - TD_ERROR_DECAY)`` gradient steps
    """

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
        n_objectives: int = 1,
        slack: SlackSpec = DEFAULT_SLACK,
        selection: str = "sequential",
        absolute_slack: SlackSpec = DEFAULT_ABSOLUTE_SLACK,
        td_error_slack: SlackSpec = DEFAULT_TD_ERROR_SLACK,
    ) -> None:
        check_int("n_objectives", n_objectives, minimum=1)
        check_choice("selection", selection, SELECTIONS)
        # Checked and expanded to K floats each (the last unused under "sequential"; all unused under "lagrangian")
        slack_rule = "sequential" if selection == "lagrangian" else selection
        self.relative_slacks = per_objective_slacks("slack", slack, n_objectives, slack_rule)
        self.absolute_slacks = per_objective_slacks("absolute_slack", absolute_slack, n_objectives, slack_rule)
        self.td_error_slacks = per_objective_slacks("td_error_slack", td_error_slack, n_objectives, slack_rule)
        # Read by q_shape while the parent builds the output layer
        self.n_objectives, self.selection = n_objectives, selection
        self.slack, self.absolute_slack, self.td_error_slack = slack, absolute_slack, td_error_slack
        super().__init__(
            observation_space, action_space, features_extractor, features_dim, net_arch, activation_fn, normalize_images, bias,
            layer_norm,
        )  # fmt: skip
        self.tracks_td_error = any(self.td_error_slacks) and selection != "lagrangian"
        if selection == "lagrangian":
            self.register_buffer("objective_weights", th.ones(n_objectives))
        if self.tracks_td_error:
            self.register_buffer("td_error_mean_square", th.zeros(n_objectives))
            self.register_buffer("td_error_updates", th.zeros(()))
            self.register_load_state_dict_post_hook(lambda module, incompatible_keys: module._refresh_slacks())
        # The absolute tolerance in effect per objective, as Python floats: the selection reads them at every call,
        # and they change only when the TD-error statistics do
        self.effective_absolute_slacks = self.absolute_slacks
        # The preferred sets of the last greedy step (_predict), for LexDQN's diagnostics
        self.last_preferred: list[th.Tensor] | None = None

    @property
    def q_shape(self) -> tuple[int, ...]:
        return (self.n_objectives, self.action_dims, self.n_bins)

    def td_error_rms(self) -> th.Tensor:
        """:return: each objective's running root mean square TD error, ``(K,)`` (zeros if it is not tracked)"""
        if not self.tracks_td_error:
            return th.zeros(self.n_objectives)
        return td_error_scale(self.td_error_mean_square, self.td_error_updates, TD_ERROR_DECAY)

    def update_td_error_statistics(self, td_errors: th.Tensor) -> None:
        """
        Fold one batch of TD errors into the running statistics (a no-op unless ``td_error_slack`` is used).

        :param td_errors: ``(batch, K, ...)``, target minus current value
        """
        if self.tracks_td_error:
            update_td_error_mean_square(self.td_error_mean_square, self.td_error_updates, td_errors, TD_ERROR_DECAY)
            self._refresh_slacks()

    def _refresh_slacks(self) -> None:
        rms = self.td_error_rms().tolist()
        self.effective_absolute_slacks = tuple(
            a + c * s for a, c, s in zip(self.absolute_slacks, self.td_error_slacks, rms, strict=True)
        )

    def choose(self, q_values: th.Tensor) -> LexicographicChoice:
        """
        The lexicographic choice under this network's rule and slacks.

        :param q_values: ``(batch, K, D, n_bins)``
        :return: the chosen bins ``(batch, D)`` and the preferred sets
        """
        if self.selection == "lagrangian":
            weighted = th.einsum("k,bkdn->bdn", self.objective_weights, q_values)
            # forward() padded missing bins with -inf: keep them out even where a weight is 0
            weighted = weighted.masked_fill(q_values[:, 0].isneginf(), -th.inf)
            return LexicographicChoice(weighted.argmax(dim=-1), [])
        # forward() already padded missing bins with -inf, which no preferred set or argmax picks
        return lexicographic_selection(q_values, self.relative_slacks, self.selection, None, self.effective_absolute_slacks)

    def select_bins(self, q_values: th.Tensor) -> th.Tensor:
        return self.choose(q_values).bins

    def _predict(self, observation: PyTorchObs, deterministic: bool = True) -> th.Tensor:
        choice = self.choose(self(observation))
        self.last_preferred = choice.preferred
        return choice.bins

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            n_objectives=self.n_objectives,
            slack=self.slack,
            selection=self.selection,
            absolute_slack=self.absolute_slack,
            td_error_slack=self.td_error_slack,
        )
        return data


class LexDQNPolicy(BinnedDQNPolicy):
    """
    LexDQN policy: :class:`~sb3_lex.binned_dqn.policies.BinnedDQNPolicy` with a :class:`LexQNetwork`.
    ``n_objectives``, ``selection`` and the slacks are passed through to the network.
    """

    q_net: LexQNetwork  # type: ignore[assignment]
    q_net_target: LexQNetwork  # type: ignore[assignment]
    q_net_class = LexQNetwork


MlpPolicy = LexDQNPolicy


class CnnPolicy(LexDQNPolicy):
    """LexDQN policy with SB3's ``NatureCNN`` features extractor."""

    def __init__(self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any) -> None:
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)

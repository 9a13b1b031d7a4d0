import math
import warnings
from typing import Any, ClassVar

import numpy as np
import torch as th
from sb3_contrib.common.utils import quantile_huber_loss
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, ReplayBufferSamples
from torch.nn import functional as F

from sb3_lex.binned_dqn.binned_dqn import BinnedDQN, _check_choice
from sb3_lex.common.buffers import VectorRewardNStepReplayBuffer, VectorRewardReplayBuffer
from sb3_lex.common.lagrangian import LagrangianRule, LagrangianSettings, LagrangianState
from sb3_lex.common.selection import SlackSpec, preferred_set_sizes
from sb3_lex.lex_dqn.policies import (
    DEFAULT_ABSOLUTE_SLACK,
    DEFAULT_SLACK,
    DEFAULT_TD_ERROR_DECAY,
    DEFAULT_TD_ERROR_SLACK,
    SELECTIONS,
    CnnPolicy,
    LexDQNPolicy,
    LexQNetwork,
    MlpPolicy,
)

LEX_UPDATES = ("joint", "threshold", "weighted")
BOOTSTRAPS = ("lexicographic", "per_objective")


class LexDQN(BinnedDQN):
    """
    Lexicographic multi-objective DQN over binned actions: K objectives in strict priority order.

    The Q-network has one head per objective on a shared trunk (output ``(K, D, n_bins)``); the greedy action,
    and the Double-DQN next action, is the lexicographic choice of
    :func:`~sb3_lex.common.selection.lexicographic_argmax`. Each objective's target is
    ``r_k + gamma * (1 - done) * Q_target_k(s', a*)``, combined over dimensions as in :class:`BinnedDQN`, with
    ``a*`` that choice (or, with ``bootstrap="per_objective"``, objective k's own best bins within what the
    objectives before it prefer).
    Rewards are read from ``info["vector_reward"]`` (see :class:`~sb3_lex.MultiObjectiveReward`).

    :param policy: The policy model to use (MlpPolicy, CnnPolicy)
    :param env: The environment to learn from; it must put the K-vector reward in ``info["vector_reward"]``
    :param n_objectives: K; inferred from the env's ``reward_space`` when None
    :param lex_update: ``"joint"`` (default): back-propagate the sum of all K TD losses at every gradient step;
        ``"threshold"`` (the original study): back-propagate only the first objective's loss that is not below
        ``loss_threshold`` (the last one if all are); ``"weighted"``: ``"joint"`` plus the Huber loss of the values
        that the agent acts on, ``sum_k w_k Q_k`` against ``sum_k w_k`` times the targets (``w``: the
        ``"lagrangian"`` weights, 1 for the other rules). Per objective, a Huber loss's gradient is small where
        that objective's TD errors are (a low-reward objective beside a large one); the weighted term gives the
        acted-on values the gradient of a scalar DQN on the weighted reward
    :param objective_loss_weight: ``"weighted"``: the factor (> 0) on the K per-objective losses beside the
        weighted one (1, the default: all terms count alike). Below 1 the update is mostly the scalar DQN's on the
        weighted reward, and the per-objective losses keep each head's share of the value identified, which the
        weights need when the multipliers move
    :param loss_threshold: the threshold of the ``"threshold"`` rule
    :param slack: relative tolerance of each objective's preferred bins, a fraction of ``|m|``: objective k keeps
        the bins with ``Q_k >= m - slack * |m| - absolute_slack - td_error_slack * rms_k``, ``m`` the best value
        that the earlier objectives left it. Each of the three slacks is one number >= 0 for every objective, or a
        list with one per objective but the last (``"sequential"``; all K with ``"intersection"``). The three
        tolerances add up; the original study's rule (the previous default) is ``slack=0.01, td_error_slack=0``
    :param selection: ``"sequential"`` (default, each objective refines what the earlier ones allow),
        ``"intersection"`` (the original study: intersect the preferred sets, falling back to objective 1's), or
        ``"lagrangian"``: priority on returns instead of per-step Q-values. The agent acts greedily, per dimension,
        on ``sum_k w_k Q_k`` (and so does its Double-DQN target), with weights from Lagrange multipliers on the
        constraints ``J_k >= Jhat_k - tol_k`` for every objective but the last (:mod:`sb3_lex.lex_dqn.lagrangian`):
        ``J_k`` the smoothed training-episode return, ``Jhat_k`` the best one reached while the constraints above
        held. The per-step slacks are unused
    :param absolute_slack: absolute tolerance, in units of each objective's Q-values
    :param td_error_slack: tolerance in units of each objective's own value uncertainty: ``rms_k`` is the running
        root mean square of objective k's TD errors, updated at every gradient step from the batch's errors (no
        extra forward pass) and saved with the network (0 before the first gradient step). The default 1 with
        ``slack=0.01`` is the best setting of ``benchmarks/lex_choice.py``
    :param td_error_decay: weight of the past in that running mean, in (0, 1): it averages over the last
        ~``1 / (1 - td_error_decay)`` gradient steps
    :param bootstrap: which next bins each objective's target values: ``"lexicographic"`` (default, as in lmorl's
        LDQN) the lexicographic choice for every objective, so that each Q_k is its value under the lexicographic
        policy; ``"per_objective"`` objective k's own best bins among those the objectives before it prefer at the
        next state (the first objective's plain argmax), so that Q_k is the best value left to it by the earlier
        objectives (tabular lexicographic Q-learning). ``"per_objective"`` needs ``selection="sequential"``
    :param scalarised_exploration: share, in [0, 1], of training episodes (drawn per env at each episode start)
        that act greedily on the sum of the objectives' values, ``sum_k Q_k`` (the objectives as weighted in the
        reward spec), instead of the lexicographic choice; epsilon and ``bin_noise_std`` apply on top. 0
        (default): every episode is lexicographic. The lexicographic choice can stay where the first objective's
        one-step gains are below its slack (an Ant that stands); these episodes give every head the data of the
        scalar trade-off. Greedy evaluation (``deterministic=True``) is always lexicographic
    :param lagrangian_kwargs: ``"lagrangian"``: the rule's options (:class:`~sb3_lex.common.lagrangian.LagrangianSettings`:
        ``base_weights``, ``tolerance``, ``absolute_tolerance``, ``noise_tolerance``, ``pid``, ``relax``,
        ``smoothing``, ``forgetting``, ``warmup_steps``); None: its defaults
    :param kwargs: every other argument of :class:`BinnedDQN` (``n_bins``, ``learning_rate``, ``buffer_size``, ...)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MlpPolicy, "CnnPolicy": CnnPolicy}
    q_net: LexQNetwork
    q_net_target: LexQNetwork
    policy: LexDQNPolicy
    replay_buffer: VectorRewardReplayBuffer

    def __init__(
        self,
        policy: str | type[LexDQNPolicy],
        env: GymEnv | str,
        n_objectives: int | None = None,
        lex_update: str = "joint",
        objective_loss_weight: float = 1.0,
        loss_threshold: float = 0.5,
        slack: SlackSpec = DEFAULT_SLACK,
        selection: str = "sequential",
        absolute_slack: SlackSpec = DEFAULT_ABSOLUTE_SLACK,
        td_error_slack: SlackSpec = DEFAULT_TD_ERROR_SLACK,
        td_error_decay: float = DEFAULT_TD_ERROR_DECAY,
        bootstrap: str = "lexicographic",
        scalarised_exploration: float = 0.0,
        lagrangian_kwargs: dict[str, Any] | None = None,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        _check_choice("lex_update", lex_update, LEX_UPDATES)
        _check_choice("selection", selection, SELECTIONS)
        _check_choice("bootstrap", bootstrap, BOOTSTRAPS)
        if bootstrap == "per_objective" and selection != "sequential":
            raise ValueError(
                f"bootstrap='per_objective' needs selection='sequential' (each objective's candidates are what the "
                f"earlier ones prefer), got selection={selection!r}"
            )
        if isinstance(objective_loss_weight, bool) or not (
            isinstance(objective_loss_weight, int | float) and 0.0 < objective_loss_weight < math.inf
        ):
            raise ValueError(f"objective_loss_weight must be a finite number > 0, got {objective_loss_weight!r}")
        if objective_loss_weight != 1.0 and lex_update != "weighted":
            raise ValueError(
                f"objective_loss_weight={objective_loss_weight!r} weighs the per-objective losses beside the weighted one: "
                f"it needs lex_update='weighted', got {lex_update!r}"
            )
        if not (math.isfinite(loss_threshold) and loss_threshold >= 0):
            raise ValueError(f"loss_threshold must be a finite number >= 0, got {loss_threshold}")
        if not 0.0 < td_error_decay < 1.0:
            raise ValueError(f"td_error_decay must lie in (0, 1), got {td_error_decay}")
        if isinstance(scalarised_exploration, bool) or not (
            isinstance(scalarised_exploration, int | float) and 0.0 <= scalarised_exploration <= 1.0
        ):
            raise ValueError(f"scalarised_exploration must be a share in [0, 1], got {scalarised_exploration!r}")
        settings = LagrangianSettings.from_kwargs(lagrangian_kwargs)
        if lagrangian_kwargs and selection != "lagrangian":
            raise ValueError(f"lagrangian_kwargs={lagrangian_kwargs!r} needs selection='lagrangian', got {selection!r}")
        slacks = dict(
            slack=slack, absolute_slack=absolute_slack, td_error_slack=td_error_slack,
        )  # fmt: skip
        for name, value in slacks.items():
            # The count per objective is checked once K is known (_setup_model); the values here
            values = list(value) if isinstance(value, list | tuple) else [value]
            if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v >= 0 for v in values):
                raise ValueError(f"{name} must be a finite number >= 0 or a list of them, got {value!r}")
        super().__init__(policy, env, _init_setup_model=False, **kwargs)
        self.n_objectives = n_objectives
        self.lex_update = lex_update
        self.objective_loss_weight = objective_loss_weight
        self.loss_threshold = loss_threshold
        self.slack = slack
        self.selection = selection
        self.absolute_slack = absolute_slack
        self.td_error_slack = td_error_slack
        self.td_error_decay = td_error_decay
        self.bootstrap = bootstrap
        self.scalarised_exploration = scalarised_exploration
        self.lagrangian_kwargs = settings.as_kwargs() if selection == "lagrangian" else None
        # The multipliers and return estimates ("lagrangian"): made by _setup_model, kept by load (saved data)
        self.lagrangian_state: LagrangianState | None = None
        self.lagrangian: LagrangianRule | None = None
        # Per gradient step of the last train() call: each objective's loss, NaN where it was not back-propagated
        self.objective_losses = np.zeros((0, 0), dtype=np.float32)
        if _init_setup_model:
            self._setup_model()

    def _env_reward_size(self) -> int | None:
        if self.env is None:
            return None
        try:
            reward_space = self.env.get_attr("reward_space", indices=0)[0]
        except AttributeError:
            return None
        return int(np.prod(reward_space.shape))

    def _setup_model(self) -> None:
        reward_size = self._env_reward_size()
        if self.n_objectives is None:
            if reward_size is None:
                raise ValueError(
                    "LexDQN needs n_objectives or an env with a reward_space: wrap the env in "
                    "sb3_lex.MultiObjectiveReward(env, '[5FWD,HLT,CST]') or pass n_objectives=K"
                )
            self.n_objectives = reward_size
        if isinstance(self.n_objectives, bool) or not isinstance(self.n_objectives, int) or self.n_objectives < 1:
            raise ValueError(f"n_objectives must be an int >= 1, got {self.n_objectives!r}")
        if reward_size is not None and reward_size != self.n_objectives:
            raise ValueError(f"n_objectives={self.n_objectives} but the env's reward_space has {reward_size} objectives")

        if self.replay_buffer_class is None:
            if self.n_steps > 1:
                self.replay_buffer_class = VectorRewardNStepReplayBuffer
                self.replay_buffer_kwargs = {**self.replay_buffer_kwargs, "n_steps": self.n_steps, "gamma": self.gamma}
            else:
                self.replay_buffer_class = VectorRewardReplayBuffer
        elif not issubclass(self.replay_buffer_class, VectorRewardReplayBuffer):
            raise TypeError(f"LexDQN needs a VectorRewardReplayBuffer (sub)class, got {self.replay_buffer_class}")
        self.replay_buffer_kwargs = {**self.replay_buffer_kwargs, "n_objectives": self.n_objectives}
        self.policy_kwargs = {
            **self.policy_kwargs,
            "n_objectives": self.n_objectives,
            "slack": self.slack,
            "selection": self.selection,
            "absolute_slack": self.absolute_slack,
            "td_error_slack": self.td_error_slack,
            "td_error_decay": self.td_error_decay,
        }
        with warnings.catch_warnings():
            # OffPolicyAlgorithm warns that n_steps is ignored with a replay_buffer_class: here it chose the class
            warnings.filterwarnings("ignore", message="`n_steps=")
            super()._setup_model()
        # Which envs' current episodes act on the summed values (scalarised_exploration), and whether predict() is
        # choosing a training action
        self._scalarised_envs = np.zeros(self.n_envs, dtype=bool)
        # Which envs' current episodes act greedily and feed the constraints (lagrangian_greedy_episodes)
        self._greedy_envs = np.zeros(self.n_envs, dtype=bool)
        self._in_rollout = False
        if self.selection == "lagrangian":
            self._setup_lagrangian()

    def _setup_lagrangian(self) -> None:
        settings = LagrangianSettings.from_kwargs(self.lagrangian_kwargs)
        self.lagrangian = LagrangianRule(settings, self.n_objectives, self.lagrangian_state)
        self.lagrangian_state = self.lagrangian.state
        # Each env's return vector of its running episode
        self._episode_vector_returns = np.zeros((self.n_envs, self.n_objectives))
        self._apply_objective_weights()

    def objective_weights(self) -> np.ndarray:
        """:return: the weights ``w`` that the ``"lagrangian"`` selection acts on now, ``(K,)``"""
        if self.lagrangian is None:
            raise ValueError(f"objective_weights() needs selection='lagrangian', got selection={self.selection!r}")
        return self.lagrangian.weights()

    def lagrangian_bounds(self) -> np.ndarray:
        """:return: each constraint's bound ``Jhat_k - tol_k`` now, ``(K,)`` (NaN: the last objective; before the warm-up)"""
        if self.lagrangian is None:
            raise ValueError(f"lagrangian_bounds() needs selection='lagrangian', got selection={self.selection!r}")
        return self.lagrangian.bounds()

    def _apply_objective_weights(self) -> None:
        weights = th.as_tensor(self.objective_weights(), dtype=th.float32, device=self.device)
        self.q_net.objective_weights.copy_(weights)
        self.q_net_target.objective_weights.copy_(weights)

    def _store_transition(
        self,
        replay_buffer: Any,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        if self.lagrangian is not None:
            self._episode_vector_returns += np.stack([np.asarray(info["vector_reward"], dtype=np.float64) for info in infos])
            for env_index in np.flatnonzero(dones):
                if self.lagrangian.end_episode(self._episode_vector_returns[env_index], self.num_timesteps):
                    self._apply_objective_weights()
                    self.lagrangian.record(self.logger)
                self._episode_vector_returns[env_index] = 0.0
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def _next_bins(self, next_q_values: th.Tensor) -> th.Tensor:
        if self.bootstrap == "lexicographic":
            return super()._next_bins(next_q_values)
        # Objective k's candidates are the preferred set of objective k - 1 (all bins for the first objective)
        preferred = self.q_net.choose(next_q_values).preferred
        bins = [next_q_values[:, 0].argmax(dim=-1)]
        for k, candidates in enumerate(preferred, start=1):
            bins.append(th.where(candidates, next_q_values[:, k], -th.inf).argmax(dim=-1))
        return th.stack(bins, dim=1)  # (batch, K, D)

    def _rewards(self, replay_data: ReplayBufferSamples) -> th.Tensor:
        """:return: the reward vectors times ``reward_scale``, as ``(batch, K, 1)`` to broadcast against each objective's Q"""
        return replay_data.rewards.unsqueeze(-1) * self.reward_scale

    def _loss(self, current_q_values: th.Tensor, target_q_values: th.Tensor) -> th.Tensor:
        # One Huber loss per objective, shape (K,); with quantiles, (batch, K, 1 or D, n_quantiles), a quantile
        # Huber loss per objective and TD errors of the quantiles' means
        distributional = self.q_net.n_quantiles is not None
        if distributional:
            per_objective = zip(current_q_values.unbind(dim=1), target_q_values.unbind(dim=1), strict=True)
            losses = th.stack([quantile_huber_loss(current, target) for current, target in per_objective])
            td_errors = (target_q_values - current_q_values).mean(dim=-1)
        else:
            losses = F.smooth_l1_loss(current_q_values, target_q_values, reduction="none").mean(dim=(0, 2))
            td_errors = target_q_values - current_q_values
        # The TD-error slack's statistics, from the errors this step computes anyway
        self.q_net.update_td_error_statistics(td_errors)
        values = losses.detach().cpu().numpy()
        if self.lex_update == "joint":
            self._step_losses.append(values)
            return losses.sum()
        if self.lex_update == "weighted":
            self._step_losses.append(values)
            weights = getattr(self.q_net, "objective_weights", None)
            if weights is None:
                weights = th.ones(self.n_objectives, device=current_q_values.device)
            shape = (1, -1) + (1,) * (current_q_values.dim() - 2)
            weighted_loss = quantile_huber_loss if distributional else F.smooth_l1_loss
            weighted = weighted_loss((weights.view(shape) * current_q_values).sum(dim=1),
                                     (weights.view(shape) * target_q_values).sum(dim=1))  # fmt: skip
            self._weighted_losses.append(float(weighted.detach()))
            return self.objective_loss_weight * losses.sum() + weighted
        not_below = np.flatnonzero(values >= self.loss_threshold)
        chosen = int(not_below[0]) if len(not_below) else self.n_objectives - 1
        masked = np.full_like(values, np.nan)
        masked[chosen] = values[chosen]
        self._step_losses.append(masked)
        return losses[chosen]

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self._step_losses: list[np.ndarray] = []
        self._weighted_losses: list[float] = []
        super().train(gradient_steps, batch_size)
        for loss in self._weighted_losses:
            self.logger.record_mean("train/loss_weighted", loss)
        self.objective_losses = np.stack(self._step_losses)
        for k, losses in enumerate(self.objective_losses.T, start=1):
            for loss in losses:
                trained = not np.isnan(loss)
                # record_mean skips None: the mean is over the steps that back-propagated objective k
                self.logger.record_mean(f"train/loss_obj{k}", float(loss) if trained else None)
                self.logger.record_mean(f"train/update_share_obj{k}", float(trained))
        if self.q_net.tracks_td_error:
            for k, rms in enumerate(self.q_net.td_error_rms().tolist(), start=1):
                self.logger.record(f"train/td_error_rms_obj{k}", rms)

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        resets = reset_num_timesteps or self._last_obs is None  # as OffPolicyAlgorithm decides to reset the env
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        if resets:
            self._draw_episode_modes(np.ones(self.n_envs, dtype=bool))
            if self.lagrangian is not None:
                self._episode_vector_returns[:] = 0.0
        return result

    def _draw_episode_modes(self, starting: np.ndarray) -> None:
        """Draws, for the envs whose episodes start, whether they act on the summed values, and whether greedily."""
        if self.scalarised_exploration == 0:
            self._scalarised_envs[starting] = False
        elif starting.any():
            self._scalarised_envs[starting] = np.random.rand(int(starting.sum())) < self.scalarised_exploration
        # Before learning_starts the actions are random whatever the draw: such an episode measures nothing

    def _on_episodes_end(self, ended: np.ndarray) -> None:
        self._draw_episode_modes(ended)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """:meth:`BinnedDQN.predict`, greedy also in the training episodes drawn by ``lagrangian_greedy_episodes``."""
        # One forward pass unless the envs mix greedy and exploring episodes (several envs)
        greedy = self._greedy_envs if self._in_rollout and not deterministic else None
        if greedy is None or not greedy.any():
            return super().predict(observation, state, episode_start, deterministic)
        greedy_action, greedy_state = super().predict(observation, state, episode_start, deterministic=True)
        if greedy.all():
            return greedy_action, greedy_state
        action, state = super().predict(observation, state, episode_start, deterministic)
        return np.where(greedy.reshape(-1, *([1] * (action.ndim - 1))), greedy_action, action), state

    def _behaviour_greedy(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None,
        episode_start: np.ndarray | None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        action, state = super()._behaviour_greedy(observation, state, episode_start)
        if self._in_rollout and self._scalarised_envs.any():
            with th.no_grad():
                obs_tensor, _ = self.policy.obs_to_tensor(observation)
                scalar_bins = self.q_net(obs_tensor).sum(dim=1).argmax(dim=-1).cpu().numpy().reshape(action.shape)
            scalarised = self._scalarised_envs.reshape(-1, *([1] * (action.ndim - 1)))
            action = np.where(scalarised, scalar_bins, action)
        return action, state

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        # The preferred-set diagnostics: recorded at the rollout steps that computed a greedy action
        self.q_net.last_preferred = None
        self._in_rollout = True
        try:
            actions = super()._sample_action(learning_starts, action_noise, n_envs)
        finally:
            self._in_rollout = False
        if self.scalarised_exploration > 0:
            self.logger.record_mean("rollout/scalarised_share", float(self._scalarised_envs.mean()))
        if self.q_net.last_preferred is not None:
            for k, size in enumerate(preferred_set_sizes(self.q_net.last_preferred).tolist(), start=1):
                self.logger.record_mean(f"rollout/preferred_bins_obj{k}", size)
        return actions


import warnings
from typing import Any, ClassVar

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback
from torch.nn import functional as F

from sb3_lex.binned_dqn.binned_dqn import BinnedDQN, action_values
from sb3_lex.common.buffers import VectorRewardReplayBuffer
from sb3_lex.common.checks import check_choice, check_int, check_number, check_numbers
from sb3_lex.common.lagrangian import LagrangianRule, LagrangianSettings, LagrangianState
from sb3_lex.common.objectives import n_objectives_of, vector_reward_buffer
from sb3_lex.common.selection import SlackSpec, preferred_set_sizes
from sb3_lex.lex_dqn.policies import (
    DEFAULT_ABSOLUTE_SLACK,
    DEFAULT_SLACK,
    DEFAULT_TD_ERROR_SLACK,
    SELECTIONS,
    CnnPolicy,
    LexDQNPolicy,
    LexQNetwork,
    MlpPolicy,
)

LEX_UPDATES = ("joint", "threshold", "weighted")


class LexDQN(BinnedDQN):
    """
    Lexicographic multi-objective DQN over binned actions: K objectives in strict priority order.

    The Q-network has one head per objective on a shared trunk (output ``(K, D, n_bins)``); the greedy action,
    and the Double-DQN next action, is the lexicographic choice of
    :func:`~sb3_lex.common.selection.lexicographic_argmax`. Each objective's target is
    ``r_k + gamma * (1 - done) * Q_target_k(s', a*)``, combined over dimensions as in :class:`BinnedDQN`, with
    ``a*`` that choice, so that each Q_k learns its value under the lexicographic policy (lmorl's LDQN).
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
        constraints ``J_k >= Jhat_k - tol_k`` for every objective but the last (:mod:`sb3_lex.common.lagrangian`):
        ``J_k`` the smoothed training-episode return, ``Jhat_k`` the best one reached while the constraints above
        held. The per-step slacks are unused
    :param absolute_slack: absolute tolerance, in units of each objective's Q-values
    :param td_error_slack: tolerance in units of each objective's own value uncertainty: ``rms_k`` is the running
        root mean square of objective k's TD errors over about the last 100 gradient steps, updated at every gradient
        step from the batch's errors (no extra forward pass) and saved with the network (0 before the first gradient
        step). The default 1 with ``slack=0.01`` is the best setting of ``benchmarks/lex_choice.py``
    :param lagrangian_kwargs: ``"lagrangian"``: the rule's options (:class:`~sb3_lex.common.lagrangian.LagrangianSettings`:
        ``base_weights``, ``tolerance``, ``absolute_tolerance``, ``noise_tolerance``, ``pid``, ``relax``,
        ``smoothing``, ``forgetting``, ``optimum``, ``warmup_steps``); None: its defaults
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
        lagrangian_kwargs: dict[str, Any] | None = None,
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        check_choice("lex_update", lex_update, LEX_UPDATES)
        check_choice("selection", selection, SELECTIONS)
        if n_objectives is not None:
            check_int("n_objectives", n_objectives, minimum=1)
        check_number("objective_loss_weight", objective_loss_weight, 0.0, low_open=True)
        if objective_loss_weight != 1.0 and lex_update != "weighted":
            raise ValueError(
                f"objective_loss_weight={objective_loss_weight!r} weighs the per-objective losses beside the weighted one: "
                f"it needs lex_update='weighted', got {lex_update!r}"
            )
        check_number("loss_threshold", loss_threshold, 0.0)
        # The count per objective is checked once K is known (_setup_model); the values here
        for name, value in dict(slack=slack, absolute_slack=absolute_slack, td_error_slack=td_error_slack).items():
            check_numbers(name, value)
        settings = LagrangianSettings.from_kwargs(lagrangian_kwargs)
        if lagrangian_kwargs and selection != "lagrangian":
            raise ValueError(f"lagrangian_kwargs={lagrangian_kwargs!r} needs selection='lagrangian', got {selection!r}")
        super().__init__(policy, env, _init_setup_model=False, **kwargs)
        self.n_objectives = n_objectives
        self.lex_update = lex_update
        self.objective_loss_weight = objective_loss_weight
        self.loss_threshold = loss_threshold
        self.slack = slack
        self.selection = selection
        self.absolute_slack = absolute_slack
        self.td_error_slack = td_error_slack
        self.lagrangian_kwargs = settings.as_kwargs() if selection == "lagrangian" else None
        # The multipliers and return estimates ("lagrangian"): made by _setup_model, kept by load (saved data)
        self.lagrangian_state: LagrangianState | None = None
        self.lagrangian: LagrangianRule | None = None
        # Per gradient step of the last train() call: each objective's loss, NaN where it was not back-propagated
        self.objective_losses = np.zeros((0, 0), dtype=np.float32)
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        self.n_objectives = n_objectives_of(self.env, self.n_objectives, "LexDQN")
        self.replay_buffer_class, self.replay_buffer_kwargs = vector_reward_buffer(
            self.replay_buffer_class, self.replay_buffer_kwargs, self.n_steps, self.gamma, self.n_objectives, "LexDQN"
        )
        self.policy_kwargs = {
            **self.policy_kwargs,
            "n_objectives": self.n_objectives,
            "slack": self.slack,
            "selection": self.selection,
            "absolute_slack": self.absolute_slack,
            "td_error_slack": self.td_error_slack,
        }
        with warnings.catch_warnings():
            # OffPolicyAlgorithm warns that n_steps is ignored with a replay_buffer_class: here it chose the class
            warnings.filterwarnings("ignore", message="`n_steps=")
            super()._setup_model()
        if self.selection == "lagrangian":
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
        rule = self.lagrangian
        if rule is not None and rule.observe(self._episode_vector_returns, infos, dones, self.num_timesteps):
            self._apply_objective_weights()
            rule.record(self.logger)
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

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
        if self.lagrangian is not None:
            self.lagrangian.check_callback(result[1])
            if resets:
                self._episode_vector_returns[:] = 0.0
        return result

    def _loss(self, current_q_values: th.Tensor, target_q_values: th.Tensor) -> tuple[th.Tensor, np.ndarray, float | None]:
        """
        :param current_q_values: each objective's value of the taken bins, ``(batch, K, 1)``
        :param target_q_values: their TD targets, ``(batch, K, 1)``
        :return: the loss to back-propagate; each objective's Huber loss, NaN where it is not back-propagated; and the
            weighted term's value (``"weighted"``; else None)
        """
        losses = F.smooth_l1_loss(current_q_values, target_q_values, reduction="none").mean(dim=(0, 2))
        values = losses.detach().cpu().numpy()
        if self.lex_update == "joint":
            return losses.sum(), values, None
        if self.lex_update == "weighted":
            # The values the agent acts on, sum_k w_k Q_k, against the same sum of the targets
            weights = getattr(self.q_net, "objective_weights", None)
            if weights is None:
                weights = th.ones(self.n_objectives, device=current_q_values.device)
            weights = weights.view(1, -1, 1)
            weighted = F.smooth_l1_loss((weights * current_q_values).sum(dim=1), (weights * target_q_values).sum(dim=1))
            return self.objective_loss_weight * losses.sum() + weighted, values, float(weighted.detach())
        # The original study's rule: the first objective whose loss is not below the threshold (else the last)
        not_below = np.flatnonzero(values >= self.loss_threshold)
        chosen = int(not_below[0]) if len(not_below) else self.n_objectives - 1
        masked = np.full_like(values, np.nan)
        masked[chosen] = values[chosen]
        return losses[chosen], masked, None

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)

        losses, objective_losses, weighted_losses = [], [], []
        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            # For n-step replay, discount factor is gamma**n_steps (when no early termination)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            with th.no_grad():
                # Double DQN: the online network's lexicographic (or weighted) choice of the next bins, which the target
                # network values for every objective
                next_bins = self.q_net.select_bins(self.q_net(replay_data.next_observations))
                next_q_values = action_values(self.q_net_target(replay_data.next_observations), next_bins)
                # Every objective's TD target, (batch, K, 1)
                not_done_discounts = ((1 - replay_data.dones) * discounts).view(-1, 1, 1)
                target_q_values = replay_data.rewards.unsqueeze(-1) + not_done_discounts * next_q_values

            taken_bins = replay_data.actions.long().view(batch_size, -1)
            current_q_values = action_values(self.q_net(replay_data.observations), taken_bins)
            loss, step_losses, weighted = self._loss(current_q_values, target_q_values)
            # The TD-error slack's statistics, from the errors this step computes anyway
            self.q_net.update_td_error_statistics(target_q_values - current_q_values)
            losses.append(loss.item())
            objective_losses.append(step_losses)
            weighted_losses += [] if weighted is None else [weighted]

            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.q_net.parameters(), self.max_grad_norm, foreach=True)
            self.policy.optimizer.step()

        self._n_updates += gradient_steps
        self.objective_losses = np.stack(objective_losses)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", np.mean(losses))
        for loss in weighted_losses:
            self.logger.record_mean("train/loss_weighted", loss)
        for k, per_step in enumerate(self.objective_losses.T, start=1):
            for loss in per_step:
                # record_mean skips None: the mean is over the steps that back-propagated objective k
                self.logger.record_mean(f"train/loss_obj{k}", None if np.isnan(loss) else float(loss))
                self.logger.record_mean(f"train/update_share_obj{k}", float(not np.isnan(loss)))
        if self.q_net.tracks_td_error:
            for k, rms in enumerate(self.q_net.td_error_rms().tolist(), start=1):
                self.logger.record(f"train/td_error_rms_obj{k}", rms)

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        # The preferred-set diagnostics: recorded at the rollout steps that computed a greedy action
        self.q_net.last_preferred = None
        actions = super()._sample_action(learning_starts, action_noise, n_envs)
        if self.q_net.last_preferred is not None:
            for k, size in enumerate(preferred_set_sizes(self.q_net.last_preferred).tolist(), start=1):
                self.logger.record_mean(f"rollout/preferred_bins_obj{k}", size)
        return actions

    def _excluded_save_params(self) -> list[str]:
        # The rule is made again from lagrangian_kwargs and lagrangian_state (both saved)
        return [*super()._excluded_save_params(), "lagrangian"]

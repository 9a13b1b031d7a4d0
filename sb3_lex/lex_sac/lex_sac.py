import warnings
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback
from stable_baselines3.common.utils import polyak_update

from sb3_lex.common.buffers import VectorRewardReplayBuffer
from sb3_lex.common.checks import check_int, is_number
from sb3_lex.common.lagrangian import LagrangianRule, LagrangianSettings, LagrangianState
from sb3_lex.common.objectives import n_objectives_of, vector_reward_buffer
from sb3_lex.lex_sac.policies import CnnPolicy, LexContinuousCritic, LexSACPolicy, MlpPolicy

SelfLexSAC = TypeVar("SelfLexSAC", bound="LexSAC")


def _check_auto_or_number(name: str, value: Any, positive: bool) -> None:
    """
    :raises ValueError: unless ``value`` is ``"auto"`` or a finite number; with ``positive`` (``ent_coef``), the
        number must be > 0 and ``"auto_<x>"`` (x > 0, the initial value) is allowed too
    """
    if isinstance(value, str):
        initial = value[len("auto_") :] if positive and value.startswith("auto_") else None
        try:
            valid = value == "auto" or (initial is not None and float(initial) > 0)
        except ValueError:
            valid = False
    else:
        valid = is_number(value) and (value > 0 or not positive)
    if not valid:
        allowed = "'auto', 'auto_<initial value > 0>' or a number > 0" if positive else "'auto' or a finite number"
        raise ValueError(f"{name} must be {allowed}, got {value!r}")


TWIN_MINIMUMS = ("weighted_sum", "per_objective")


def weighted_min(q_values: th.Tensor, weights: th.Tensor) -> th.Tensor:
    """
    The twin critics' minimum taken on the weighted sum: per sample, the values of the critic whose
    ``sum_k w_k Q_ik`` is lowest, so that ``sum_k w_k`` of the result is ``min_i sum_k w_k Q_ik``, SAC's minimum of
    the scalarised critic (a minimum per objective would be more pessimistic than SAC's by the critics' disagreement
    on every objective).

    :param q_values: ``(n_critics, batch, K)``
    :param weights: ``w``, ``(K,)``
    :return: ``(batch, K)``
    """
    chosen = (q_values * weights).sum(dim=2).argmin(dim=0)  # (batch,)
    return q_values.gather(0, chosen.view(1, -1, 1).expand(1, -1, q_values.shape[2])).squeeze(0)


def twin_min(q_values: th.Tensor, weights: th.Tensor, twin_minimum: str = "weighted_sum") -> th.Tensor:
    """
    The twin critics' minimum, ``(n_critics, batch, K)`` to ``(batch, K)``: on the weighted sum
    (:func:`weighted_min`, ``"weighted_sum"``) or per objective (``min_i Q_ik``, ``"per_objective"``).
    """
    return weighted_min(q_values, weights) if twin_minimum == "weighted_sum" else q_values.min(dim=0).values


def soft_targets(
    rewards: th.Tensor,
    not_done_discounts: th.Tensor | float,
    next_q_values: th.Tensor,
    next_log_prob: th.Tensor,
    ent_coef: th.Tensor | float,
    entropy_share: float,
    weights: th.Tensor,
    twin_minimum: str = "weighted_sum",
) -> th.Tensor:
    """
    LexSAC's per-objective soft Bellman targets,
    ``y_k = r_k + gamma (1 - done) (Q'_{i*}k(s', a') - c * alpha * log pi(a'|s'))``, ``i*`` the target critic
    whose weighted sum ``sum_k w_k Q'_ik(s', a')`` is lowest (:func:`weighted_min`; with
    ``twin_minimum="per_objective"``, ``min_i Q'_ik`` in place of ``Q'_{i*}k``).

    :param rewards: the reward vectors, ``(batch, K)``
    :param not_done_discounts: ``gamma (1 - done)`` (``gamma^n`` for n-step returns), ``(batch, 1)``
    :param next_q_values: the target critics' values at the next state and its sampled action,
        ``(n_critics, batch, K)``
    :param next_log_prob: ``log pi(a'|s')``, ``(batch,)`` or ``(batch, 1)``
    :param ent_coef: the entropy coefficient alpha
    :param entropy_share: ``c``, the share of the entropy bonus in each objective's target (LexSAC: ``1 / sum_j beta_j``)
    :param weights: ``w``, the weights the actor acts on, ``(K,)``
    :param twin_minimum: where the twin critics' minimum is taken (:func:`twin_min`)
    :return: the targets, ``(batch, K)``
    """
    soft_values = twin_min(next_q_values, weights, twin_minimum) - entropy_share * ent_coef * next_log_prob.reshape(-1, 1)
    return rewards + not_done_discounts * soft_values


class LexSAC(SAC):
    """
    Lexicographic multi-objective Soft Actor-Critic: SAC with K objectives in priority order, on the return-level
    rule of :mod:`sb3_lex.common.lagrangian` (as LexDQN's ``selection="lagrangian"``).

    Each of the twin critics has K outputs (:class:`~sb3_lex.lex_sac.policies.LexContinuousCritic`, both critics in
    one batched pass), and each objective has its own soft Bellman target from the target critic whose weighted sum
    is lowest (:func:`weighted_min`, SAC's minimum of the scalarised critic):
    ``y_k = r_k + gamma * (1 - done) * (Q'_i*k(s', a') - c * alpha * log pi(a'|s'))``, ``a' ~ pi(s')``.
    The actor minimises ``alpha * log pi(a|s) - min_i sum_k w_k Q_ik(s, a)``, ``a ~ pi(s)``, with the rule's weights
    ``w`` (Lagrange multipliers on the constraints ``J_k >= Jhat_k - tol_k`` for every objective but the last, in
    Skalse et al.'s first-order weights ``w_k = beta_k + mu_k * sum_{j>k} beta_j``). The multipliers move at the end
    of each training episode, from its return vector; the entropy coefficient is tuned as in SB3's SAC.
    Rewards are read from ``info["vector_reward"]`` (see :class:`~sb3_lex.MultiObjectiveReward`).

    Where the entropy enters the K targets: each objective's target carries the share ``c = 1 / sum_j beta_j`` of
    the entropy bonus (``beta``: the base weights). Under the base weights, ``sum_k beta_k Q_k`` is then exactly
    the soft value of the base-weighted reward ``sum_k beta_k r_k``, so that with every constraint slack the weighted
    sum of LexSAC's targets and its actor's loss are SAC's on that reward (the critics learn its K parts), and
    K = 1 with ``beta = 1`` is SB3's SAC. As a multiplier raises a weight, the entropy that the critics carry weighs
    ``sum_k w_k / sum_k beta_k`` times more in the actor's objective; the automatic entropy coefficient answers it as
    it answers any change of the values' scale.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy)
    :param env: The environment to learn from; it must put the K-vector reward in ``info["vector_reward"]``
    :param n_objectives: K; inferred from the env's ``reward_space`` when None
    :param lagrangian_kwargs: the return-level rule's options
        (:class:`~sb3_lex.common.lagrangian.LagrangianSettings`: ``base_weights`` (1 by default), ``tolerance``,
        ``absolute_tolerance``, ``noise_tolerance``, ``pid``, ``relax``, ``smoothing``, ``forgetting``, ``optimum``,
        ``warmup_steps``); None: its defaults
    :param twin_minimum: where the twin critics' minimum is taken, in the targets and the actor's loss:
        ``"weighted_sum"`` (the critic whose ``sum_k w_k Q_ik`` is lowest, as SAC takes it on its one value) or
        ``"per_objective"`` (``min_i Q_ik``, ``sum_k w_k min_i Q_ik`` in the actor: more pessimistic by the critics'
        disagreement on every objective; on Ant its episodes shrink where SAC's grow, ``benchmarks/RESULTS.md``)
    :param kwargs: every other argument of SB3's ``SAC`` (``learning_rate``, ``buffer_size``, ``ent_coef``, ...)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {"MlpPolicy": MlpPolicy, "CnnPolicy": CnnPolicy}
    policy: LexSACPolicy
    critic: LexContinuousCritic  # type: ignore[assignment]
    critic_target: LexContinuousCritic  # type: ignore[assignment]
    replay_buffer: VectorRewardReplayBuffer

    def __init__(
        self,
        policy: str | type[LexSACPolicy],
        env: GymEnv | str,
        n_objectives: int | None = None,
        lagrangian_kwargs: dict[str, Any] | None = None,
        twin_minimum: str = "weighted_sum",
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        if n_objectives is not None:
            check_int("n_objectives", n_objectives, minimum=1)
        settings = LagrangianSettings.from_kwargs(lagrangian_kwargs)
        if twin_minimum not in TWIN_MINIMUMS:
            raise ValueError(f"twin_minimum must be one of {TWIN_MINIMUMS}, got {twin_minimum!r}")
        _check_auto_or_number("ent_coef", kwargs.get("ent_coef", "auto"), positive=True)
        _check_auto_or_number("target_entropy", kwargs.get("target_entropy", "auto"), positive=False)
        super().__init__(policy, env, _init_setup_model=False, **kwargs)
        self.n_objectives = n_objectives
        self.lagrangian_kwargs = settings.as_kwargs()
        self.twin_minimum = twin_minimum
        # The multipliers and return estimates: made by _setup_model, kept by load (saved data)
        self.lagrangian_state: LagrangianState | None = None
        self.lagrangian: LagrangianRule | None = None
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        self.n_objectives = n_objectives_of(self.env, self.n_objectives, "LexSAC")
        if isinstance(self.observation_space, spaces.Dict):
            raise ValueError(f"LexSAC does not support Dict observation spaces, got {self.observation_space}")
        self.replay_buffer_class, self.replay_buffer_kwargs = vector_reward_buffer(
            self.replay_buffer_class, self.replay_buffer_kwargs, self.n_steps, self.gamma, self.n_objectives, "LexSAC"
        )
        self.policy_kwargs = {**self.policy_kwargs, "n_objectives": self.n_objectives}
        with warnings.catch_warnings():
            # OffPolicyAlgorithm warns that n_steps is ignored with a replay_buffer_class: here it chose the class
            warnings.filterwarnings("ignore", message="`n_steps=")
            super()._setup_model()
        settings = LagrangianSettings.from_kwargs(self.lagrangian_kwargs)
        self.lagrangian = LagrangianRule(settings, self.n_objectives, self.lagrangian_state)
        self.lagrangian_state = self.lagrangian.state
        # Each env's return vector of its running episode (a loaded model's, when it has one for as many envs)
        if np.shape(getattr(self, "_episode_vector_returns", None)) != (self.n_envs, self.n_objectives):
            self._episode_vector_returns = np.zeros((self.n_envs, self.n_objectives))
        self._objective_weights = th.zeros(self.n_objectives, device=self.device)
        self._apply_objective_weights()

    def objective_weights(self) -> np.ndarray:
        """:return: the weights ``w`` that the actor maximises ``min_i sum_k w_k Q_ik`` with now, ``(K,)``"""
        assert self.lagrangian is not None
        return self.lagrangian.weights()

    def lagrangian_bounds(self) -> np.ndarray:
        """:return: each constraint's bound ``Jhat_k - tol_k`` now, ``(K,)`` (NaN: the last objective; before the warm-up)"""
        assert self.lagrangian is not None
        return self.lagrangian.bounds()

    def _apply_objective_weights(self) -> None:
        self._objective_weights.copy_(th.as_tensor(self.objective_weights(), dtype=th.float32))

    def _store_transition(
        self,
        replay_buffer: Any,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        # First the buffer, whose error names what is missing when an env gives no info["vector_reward"]
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        assert self.lagrangian is not None
        if self.lagrangian.observe(self._episode_vector_returns, infos, dones, self.num_timesteps):
            self._apply_objective_weights()
            self.lagrangian.record(self.logger)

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
        assert self.lagrangian is not None
        self.lagrangian.check_callback(result[1])
        if resets:
            self._episode_vector_returns[:] = 0.0
        return result

    def learn(
        self: SelfLexSAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfLexSAC:
        """SAC's ``learn``; ``tb_log_name`` defaults to the class name."""
        name = tb_log_name or type(self).__name__
        return super().learn(total_timesteps, callback, log_interval, name, reset_num_timesteps, progress_bar)

    def _entropy_coefficient(self, log_prob: th.Tensor) -> tuple[th.Tensor, th.Tensor | None]:
        """
        SB3's entropy coefficient: with ``ent_coef="auto"``, one optimiser step of log alpha towards the target entropy.

        :param log_prob: ``log pi(a|s)`` of the batch's sampled actions, ``(batch, 1)``
        :return: alpha (before the step, as SB3 uses it) and the step's loss (None for a fixed alpha)
        """
        if self.ent_coef_optimizer is None or self.log_ent_coef is None:
            return self.ent_coef_tensor, None
        ent_coef = th.exp(self.log_ent_coef.detach())
        ent_coef_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
        self.ent_coef_optimizer.zero_grad()
        ent_coef_loss.backward()
        self.ent_coef_optimizer.step()
        return ent_coef, ent_coef_loss.detach()

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        self._update_learning_rate([*optimizers, self.ent_coef_optimizer] if self.ent_coef_optimizer else optimizers)
        assert self.lagrangian is not None
        weights = self._objective_weights  # w, (K,)
        entropy_share = float(1.0 / self.lagrangian.base_weights.sum())  # c = 1 / sum_j beta_j
        online, target = list(self.critic.parameters()), list(self.critic_target.parameters())

        ent_coefs, ent_coef_losses, actor_losses, objective_losses = [], [], [], []
        for gradient_step in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            # For n-step replay, discount factor is gamma**n_steps (when no early termination)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
            if self.use_sde:
                self.actor.reset_noise()
            actions_pi, log_prob = self.actor.action_log_prob(replay_data.observations)
            log_prob = log_prob.reshape(-1, 1)
            ent_coef, ent_coef_loss = self._entropy_coefficient(log_prob)
            ent_coefs.append(ent_coef)
            ent_coef_losses += [] if ent_coef_loss is None else [ent_coef_loss]

            with th.no_grad():
                # Each objective's soft Bellman target from the target critics at a' ~ pi(s'), (batch, K)
                next_actions, next_log_prob = self.actor.action_log_prob(replay_data.next_observations)
                next_q_values = self.critic_target(replay_data.next_observations, next_actions)
                not_done_discounts = (1 - replay_data.dones) * discounts
                target_q_values = soft_targets(
                    replay_data.rewards,
                    not_done_discounts,
                    next_q_values,
                    next_log_prob,
                    ent_coef,
                    entropy_share,
                    weights,
                    self.twin_minimum,
                )

            # The critics' loss, per objective 0.5 sum_i mean (Q_ik(s, a) - y_k)^2 (K = 1: SB3's critic loss)
            current_q_values = self.critic(replay_data.observations, replay_data.actions)  # (n_critics, batch, K)
            critic_losses = 0.5 * (current_q_values - target_q_values).square().mean(dim=1).sum(dim=0)
            self.critic.optimizer.zero_grad()
            critic_losses.sum().backward()
            self.critic.optimizer.step()
            objective_losses.append(critic_losses.detach())

            # The actor's loss alpha log pi(a|s) - min_i sum_k w_k Q_ik(s, a) (twin_minimum="weighted_sum"), through the
            # updated critics (frozen: no gradient for their own weights, which the actor's step does not use)
            q_pi = self.critic(replay_data.observations, actions_pi, frozen=True)  # (n_critics, batch, K)
            weighted_q_pi = q_pi * weights  # w_k Q_ik; per objective, sum_k w_k min_i Q_ik = sum_k min_i w_k Q_ik (w >= 0)
            if self.twin_minimum == "weighted_sum":
                min_q_pi = weighted_q_pi.sum(dim=2).min(dim=0).values.view(-1, 1)  # (batch, 1)
            else:
                min_q_pi = weighted_q_pi.min(dim=0).values.sum(dim=1, keepdim=True)
            actor_loss = (ent_coef * log_prob - min_q_pi).mean()
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()
            actor_losses.append(actor_loss.detach())

            if gradient_step % self.target_update_interval == 0:
                with th.no_grad():
                    th._foreach_lerp_(target, online, self.tau)  # Polyak: target += tau * (online - target)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)  # copy running stats (SB3 #996)

        self._n_updates += gradient_steps
        per_objective = th.stack(objective_losses).mean(dim=0).tolist()
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", th.stack(ent_coefs).mean().item())
        self.logger.record("train/actor_loss", th.stack(actor_losses).mean().item())
        self.logger.record("train/critic_loss", sum(per_objective))
        for k, loss in enumerate(per_objective, start=1):
            self.logger.record(f"train/critic_loss_obj{k}", loss)
        if ent_coef_losses:
            self.logger.record("train/ent_coef_loss", th.stack(ent_coef_losses).mean().item())

    def _excluded_save_params(self) -> list[str]:
        # The rule and the weights' tensor are made again from lagrangian_kwargs and lagrangian_state (both saved)
        return [*super()._excluded_save_params(), "lagrangian", "_objective_weights"]

import itertools
import math
import warnings
from collections.abc import Sequence
from typing import Any, ClassVar, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.utils import quantile_huber_loss
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, ReplayBufferSamples, Schedule
from stable_baselines3.common.utils import LinearSchedule, get_parameters_by_name, polyak_update
from stable_baselines3.common.vec_env import VecEnv
from torch import nn
from torch.nn import functional as F

from sb3_lex.binned_dqn.policies import (
    BinnedDQNPolicy,
    BinnedQNetwork,
    CnnPolicy,
    DuelingHead,
    MlpPolicy,
    MultiInputPolicy,
    ResidualBlock,
    action_bins,
)
from sb3_lex.common.wrappers import MultiDiscreteToBox

SelfBinnedDQN = TypeVar("SelfBinnedDQN", bound="BinnedDQN")

DEFAULT_N_BINS = 11
DEFAULT_TOTAL_TIMESTEPS = 100_000
EXPLORATION_SCHEDULES = ("linear", "episodic")
DIM_COMBINATIONS = ("mean", "independent")
CRITIC_TARGETS = ("min", "mean")


def _check_choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def _concatenate(first: th.Tensor | dict[str, th.Tensor], second: th.Tensor | dict[str, th.Tensor]) -> Any:
    """:return: the two batches of observations (tensors, or dicts of them) as one"""
    if isinstance(first, dict):
        return {key: th.cat([first[key], second[key]]) for key in first}  # type: ignore[index]
    return th.cat([first, second])  # type: ignore[list-item]


def _checked_bin_schedule(schedule: Sequence[tuple[int, int]] | None) -> list[tuple[int, int]] | None:
    """:return: ``bin_schedule`` as a list of (step, bins) pairs, or a ``ValueError`` naming what is wrong with it"""
    if schedule is None:
        return None

    def is_int(value: Any) -> bool:
        return isinstance(value, int | np.integer) and not isinstance(value, bool)

    stages = list(schedule) if isinstance(schedule, Sequence) and not isinstance(schedule, str) else None
    if not stages or not all(isinstance(stage, Sequence) and len(stage) == 2 and all(map(is_int, stage)) for stage in stages):
        raise ValueError(f"bin_schedule must be None or a non-empty list of (env step, bins) int pairs, got {schedule!r}")
    steps, bins = [int(step) for step, _ in stages], [int(n) for _, n in stages]
    rising = all(b > a for a, b in itertools.pairwise(steps)) and all(b > a for a, b in itertools.pairwise(bins))
    if steps[0] != 0 or bins[0] < 2 or not rising:
        raise ValueError(f"bin_schedule's steps must start at 0 and rise, its bins start at >= 2 and rise, got {schedule!r}")
    return list(zip(steps, bins, strict=True))


def wrap_box_env(env: GymEnv | str | None, n_bins: int | None) -> GymEnv | None:
    """
    Wrap an env with a ``Box`` action space in :class:`MultiDiscreteToBox`.

    :param env: env id, ``gym.Env`` or ``VecEnv`` (a ``VecEnv`` must already speak bins)
    :param n_bins: bins per action dimension for a Box env (None: ``DEFAULT_N_BINS``);
        giving it for an env that is not Box is an error
    :return: the env, wrapped where needed
    """
    if env is None:
        return None
    if isinstance(env, str):
        env = gym.make(env)
    is_box = isinstance(env.action_space, spaces.Box)
    if n_bins is not None and not is_box:
        raise ValueError(f"n_bins={n_bins} applies to Box action spaces only; this env's action space is {env.action_space}")
    if not is_box:
        return env
    if isinstance(env, VecEnv):
        raise TypeError(
            "A VecEnv with a Box action space must be binned per env, e.g. "
            "make_vec_env(env_id, n_envs, wrapper_class=MultiDiscreteToBox, wrapper_kwargs=dict(n_bins=11))"
        )
    return MultiDiscreteToBox(env, DEFAULT_N_BINS if n_bins is None else n_bins)


class BinnedDQN(OffPolicyAlgorithm):
    """
    Deep Q-Network for multi-dimensional (binned) actions, with a Double DQN target.

    Each action dimension is cut into bins; the Q-network outputs one value per (dimension, bin) and the greedy
    action takes the argmax of each dimension. A Box env (an id or a ``gym.Env``) is wrapped in
    :class:`~sb3_lex.MultiDiscreteToBox` with ``n_bins`` bins per dimension; ``Discrete`` and ``MultiDiscrete``
    envs are used as they are. The constructor follows SB3's ``DQN``; the additions are:

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, ...)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param n_bins: Bins per action dimension when ``env`` has a Box action space (default 11)
    :param learning_rate: The learning rate, it can be a function of the current progress remaining (from 1 to 0)
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1), 1 for a hard copy
    :param gamma: the discount factor
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and unit
        like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (-1: as many as env steps)
    :param replay_buffer_class: Replay buffer class to use (for instance ``HerReplayBuffer``).
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation.
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer
    :param n_steps: When n_step > 1, uses n-step returns (with SB3's NStepReplayBuffer)
    :param target_update_interval: update the target network every ``target_update_interval`` environment steps,
        or ``"episode"``: at the end of every episode (the original recipe)
    :param exploration_schedule: ``"linear"``: epsilon goes from ``exploration_initial_eps`` to
        ``exploration_final_eps`` over ``exploration_fraction`` of training (SB3's DQN);
        ``"episodic"``: epsilon starts at ``exploration_initial_eps`` and is multiplied by ``exploration_decay`` at the
        end of each episode after ``exploration_warmup_episodes``, never below ``exploration_final_eps``
        (the original recipe: 0.9, x0.99, floor 0)
    :param exploration_fraction: fraction of training over which the linear schedule decays
    :param exploration_initial_eps: initial value of random action probability
    :param exploration_final_eps: final value (linear) or floor (episodic) of random action probability
    :param exploration_decay: multiplicative decay per episode of the episodic schedule
    :param exploration_warmup_episodes: episodes before the episodic decay starts
    :param per_dimension_exploration: ``False`` (SB3's DQN): with probability epsilon the whole action is random;
        ``True`` (DecQN): each action dimension independently takes a random bin with probability epsilon, the
        others stay greedy
    :param bin_noise_std: standard deviation, in bins, of Gaussian noise added to every greedy bin while training
        (rounded to a whole bin and clipped to the dimension's bins; 0, the default: none). Noise around the greedy
        bin explores near the current action; epsilon's random bins still apply on top of it
    :param critic_target: with twin critics (``policy_kwargs=dict(n_critics=2)``), how their target values at the
        next bins are combined: ``"min"`` (clipped double Q, as TD3) or ``"mean"``
    :param dim_combination: how the per-dimension values form the TD error: ``"mean"`` (BDQ / DecQN:
        ``Q(s, a) = mean_d Q_d(s, a_d)``, one target per transition) or ``"independent"`` (one TD target per dimension)
    :param reward_scale: factor (> 0) on the rewards of the TD targets, so that the Q-values (and any absolute
        slack) are in scaled units; the env, its logs and the returns reported stay unscaled. 1 (default): none.
        The scale sets which TD errors fall in the Huber loss's linear part: on Ant, 0.1 and 3 both learned worse
        than 1 (benchmarks/RESULTS.md)
    :param reset_interval: re-initialise (part of) the Q-network every ``reset_interval`` env steps, keeping the
        replay buffer (periodic resets: Nikishin et al., ICML 2022; D'Oro et al., ICLR 2023); 0 (default): never
    :param reset_layers: how many of the Q-network's linear layers a reset re-initialises, counted from the output
        (1: the output layer; the LayerNorms between them too), or None (default): the whole network. The target
        network takes the new layers at once, and the optimizer forgets their moments
    :param bin_schedule: coarse-to-fine bins (Growing Q-Networks: Seyde et al., 2024): ``[(step, bins), ...]``, from
        env step ``step`` on, each dimension uses ``bins`` of its bins, evenly spaced with both ends (e.g.
        ``[(0, 3), (50_000, 5), (100_000, 9)]`` on 9 bins: -1, 0, 1 first, then -1, -0.5, ..., 1, then all). The
        greedy choice, the Double-DQN target and exploration keep to the bins in use; the output layer stays that of
        all bins. Steps start at 0 and rise, bins rise to the action space's bins, and ``bins - 1`` must divide
        ``n_bins - 1``. None (default): all bins from the start
    :param target_network: True (default): the Double-DQN target of a target network, copied every
        ``target_update_interval`` steps. False: CrossQ's update (Bhatt et al., ICLR 2024): no target network; the
        current and the next observations go through the Q-network in one batch (so that batch normalisation,
        ``policy_kwargs=dict(batch_norm=True, layer_norm=False)``, sees both), and the next half, detached, both
        chooses the next bins and values them. ``tau`` and ``target_update_interval`` are then unused; CrossQ also
        lowers Adam's first beta (``optimizer_kwargs=dict(betas=(0.5, 0.999))``)
    :param max_grad_norm: The maximum value for the gradient clipping
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments passed to the policy on creation (``net_arch``, ``activation_fn``,
        ``bias``, ...)
    :param verbose: Verbosity level: 0 for no output, 1 for info messages, 2 for debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    q_net: BinnedQNetwork
    q_net_target: BinnedQNetwork
    policy: BinnedDQNPolicy
    replay_buffer: ReplayBuffer

    def __init__(
        self,
        policy: str | type[BinnedDQNPolicy],
        env: GymEnv | str,
        n_bins: int | None = None,
        learning_rate: float | Schedule = 1e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 32,
        tau: float = 1.0,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 4,
        gradient_steps: int = 1,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        target_update_interval: int | str = 10000,
        exploration_schedule: str = "linear",
        exploration_fraction: float = 0.1,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.05,
        exploration_decay: float = 0.99,
        exploration_warmup_episodes: int = 0,
        per_dimension_exploration: bool = False,
        bin_noise_std: float = 0.0,
        critic_target: str = "min",
        dim_combination: str = "mean",
        reward_scale: float = 1.0,
        reset_interval: int = 0,
        reset_layers: int | None = None,
        bin_schedule: Sequence[tuple[int, int]] | None = None,
        target_network: bool = True,
        max_grad_norm: float = 10,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        _check_choice("exploration_schedule", exploration_schedule, EXPLORATION_SCHEDULES)
        _check_choice("dim_combination", dim_combination, DIM_COMBINATIONS)
        _check_choice("critic_target", critic_target, CRITIC_TARGETS)
        if target_update_interval != "episode" and not (
            isinstance(target_update_interval, int | np.integer) and target_update_interval >= 1
        ):
            raise ValueError(f"target_update_interval must be an int >= 1 or 'episode', got {target_update_interval!r}")
        if isinstance(n_steps, bool) or not isinstance(n_steps, int | np.integer) or n_steps < 1:
            raise ValueError(f"n_steps must be an int >= 1, got {n_steps!r}")
        if not 0.0 < exploration_decay <= 1.0:
            raise ValueError(f"exploration_decay must lie in (0, 1], got {exploration_decay}")
        epsilons = dict(exploration_initial_eps=exploration_initial_eps, exploration_final_eps=exploration_final_eps)
        for name, eps in epsilons.items():
            if not 0.0 <= eps <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {eps}")
        if isinstance(reward_scale, bool) or not (isinstance(reward_scale, int | float) and 0 < reward_scale < math.inf):
            raise ValueError(f"reward_scale must be a finite number > 0, got {reward_scale!r}")
        if isinstance(bin_noise_std, bool) or not (isinstance(bin_noise_std, int | float) and 0 <= bin_noise_std < math.inf):
            raise ValueError(f"bin_noise_std must be a finite number >= 0 (a std in bins), got {bin_noise_std!r}")

        if isinstance(reset_interval, bool) or not isinstance(reset_interval, int | np.integer) or reset_interval < 0:
            raise ValueError(f"reset_interval must be an int >= 0 (env steps; 0: no resets), got {reset_interval!r}")
        if reset_layers is not None and (
            isinstance(reset_layers, bool) or not isinstance(reset_layers, int | np.integer) or reset_layers < 1
        ):
            raise ValueError(f"reset_layers must be None (the whole network) or an int >= 1, got {reset_layers!r}")

        bin_schedule = _checked_bin_schedule(bin_schedule)
        if not isinstance(target_network, bool):
            raise ValueError(f"target_network must be True or False, got {target_network!r}")
        if not target_network and tau != 1.0:
            raise ValueError(f"tau={tau!r} is the target network's update: target_network=False has none (leave tau at 1)")

        super().__init__(
            policy,
            wrap_box_env(env, n_bins),  # type: ignore[arg-type]
            learning_rate,
            buffer_size,
            learning_starts,
            batch_size,
            tau,
            gamma,
            train_freq,
            gradient_steps,
            action_noise=None,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            supported_action_spaces=(spaces.Discrete, spaces.MultiDiscrete),
            support_multi_env=True,
        )
        self.n_bins = n_bins
        self.target_update_interval = target_update_interval
        self.exploration_schedule_type = exploration_schedule
        self.exploration_initial_eps = exploration_initial_eps
        self.exploration_final_eps = exploration_final_eps
        self.exploration_fraction = exploration_fraction
        self.exploration_decay = exploration_decay
        self.exploration_warmup_episodes = exploration_warmup_episodes
        self.per_dimension_exploration = per_dimension_exploration
        self.bin_noise_std = bin_noise_std
        self.critic_target = critic_target
        self.dim_combination = dim_combination
        self.reward_scale = reward_scale
        self.reset_interval = int(reset_interval)
        self.reset_layers = reset_layers
        self.bin_schedule = bin_schedule
        self.target_network = target_network
        self.max_grad_norm = max_grad_norm
        self._n_resets = 0  # resets done so far: the schedule is num_timesteps-based, so it survives save/load
        # For updating the target network with multiple envs
        self._n_calls = 0
        # Episodes finished so far, counted at the step that ends them (``_episode_num`` lags by one step)
        self._finished_episodes = 0
        self._target_synced_episodes = 0
        # "epsilon" for the epsilon-greedy exploration (it acts from the first step when learning_starts=0)
        self.exploration_rate = exploration_initial_eps

        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        with warnings.catch_warnings():
            if self._configured_n_step_buffer():
                # A loaded model brings back the NStepReplayBuffer that n_steps chose, with its n_steps: SB3's warning
                # that n_steps is ignored with a replay_buffer_class does not apply
                warnings.filterwarnings("ignore", message="`n_steps=")
            super()._setup_model()
        self._create_aliases()
        self._apply_bin_schedule()
        # Copy running stats, see SB3 GH issue #996 (BatchNorm's running_*, BatchRenorm's ra_*)
        self.batch_norm_stats = get_parameters_by_name(self.q_net, ["running_", "ra_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.q_net_target, ["running_", "ra_"])
        self.exploration_schedule = LinearSchedule(
            self.exploration_initial_eps, self.exploration_final_eps, self.exploration_fraction
        )
        if isinstance(self.target_update_interval, int) and self.n_envs > self.target_update_interval:
            warnings.warn(
                "The number of environments used is greater than the target network "
                f"update interval ({self.n_envs} > {self.target_update_interval}), "
                "therefore the target network will be updated after each call to env.step() "
                f"which corresponds to {self.n_envs} steps."
            )

    def _configured_n_step_buffer(self) -> bool:
        return (
            self.replay_buffer_class is not None
            and issubclass(self.replay_buffer_class, NStepReplayBuffer)
            and (self.replay_buffer_kwargs or {}).get("n_steps") == self.n_steps
        )

    def _create_aliases(self) -> None:
        self.q_net = self.policy.q_net
        self.q_net_target = self.policy.q_net_target
        self._bins_per_dimension = action_bins(self.action_space)

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        self._finished_episodes += int(np.count_nonzero(dones))
        self._on_episodes_end(np.asarray(dones, dtype=bool))

    def _on_episodes_end(self, ended: np.ndarray) -> None:
        """Called after every env step with which envs' episodes just ended, ``(n_envs,)`` (a hook for subclasses)."""

    def _update_target(self) -> None:
        polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)
        # Copy running stats, see SB3 GH issue #996
        polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

    def _on_step(self) -> None:
        """
        Update the exploration rate and the target network if needed.
        Called in ``collect_rollouts()`` after each step in the environment.
        """
        self._n_calls += 1
        if not self.target_network:
            pass  # target_network=False: there is no target to update
        elif self.target_update_interval == "episode":
            if self._finished_episodes > self._target_synced_episodes:
                self._target_synced_episodes = self._finished_episodes
                self._update_target()
        # Each call to step() corresponds to n_envs transitions
        elif self._n_calls % max(self.target_update_interval // self.n_envs, 1) == 0:
            self._update_target()
        if self.reset_interval and self.num_timesteps >= (self._n_resets + 1) * self.reset_interval:
            self.reset_q_net()
            self.logger.record("train/n_resets", self._n_resets)
        if self._next_bin_step is not None and self.num_timesteps >= self._next_bin_step:
            self._apply_bin_schedule()
            self.logger.record("train/bin_stride", self._bin_stride)

        if self.exploration_schedule_type == "episodic":
            decays = max(0, self._finished_episodes - self.exploration_warmup_episodes)
            decayed = self.exploration_initial_eps * self.exploration_decay**decays
            self.exploration_rate = max(self.exploration_final_eps, decayed)
        else:
            self.exploration_rate = self.exploration_schedule(self._current_progress_remaining)
        self.logger.record("rollout/exploration_rate", self.exploration_rate)

    def reset_q_net(self) -> None:
        """
        Re-initialise the Q-network's last ``reset_layers`` linear layers (with the LayerNorms between them; all of it
        when ``reset_layers`` is None) as a new network would be, copy them into the target network, and drop their
        optimizer moments. The replay buffer and the other layers are kept.
        """
        online, target = list(self.q_net.q_net), list(self.q_net_target.q_net)
        if self.reset_layers is None:  # the whole network, with the features extractor (a CNN's)
            online, target = [self.q_net.features_extractor, *online], [self.q_net_target.features_extractor, *target]
            first = 0
        else:
            linear_at = [i for i, module in enumerate(online) if isinstance(module, nn.Linear | DuelingHead | ResidualBlock)]
            if self.reset_layers > len(linear_at):
                raise ValueError(f"reset_layers={self.reset_layers} but the Q-network has {len(linear_at)} linear layers")
            first = linear_at[-self.reset_layers]
        optimizer_state = self.policy.optimizer.state
        for module, target_module in zip(online[first:], target[first:], strict=True):
            for layer in module.modules():
                if hasattr(layer, "reset_parameters"):
                    layer.reset_parameters()
            target_module.load_state_dict(module.state_dict())
            for parameter in module.parameters():
                optimizer_state.pop(parameter, None)
        self._n_resets += 1

    def _apply_bin_schedule(self) -> None:
        """Set the bins in use from ``bin_schedule`` at ``num_timesteps`` (so a loaded model is where it was)."""
        self._bin_stride, self._next_bin_step = 1, None
        self.bin_schedule = _checked_bin_schedule(self.bin_schedule)  # a loaded model's pairs come back as lists
        if self.bin_schedule is None:
            return
        n_bins = self._bins_per_dimension
        if not isinstance(self.action_space, spaces.MultiDiscrete) or np.any(n_bins != n_bins[0]):
            raise ValueError(
                f"bin_schedule needs a MultiDiscrete action space with equal bins per dimension, got {self.action_space}"
            )
        finest = int(n_bins[0])
        last = self.bin_schedule[-1][1]
        if last != finest or any((finest - 1) % (bins - 1) for _, bins in self.bin_schedule):
            raise ValueError(
                f"bin_schedule {self.bin_schedule} must end at the action space's {finest} bins, and bins - 1 must divide "
                f"{finest - 1} at every stage"
            )
        bins = next(bins for step, bins in reversed(self.bin_schedule) if step <= self.num_timesteps)
        self._bin_stride = (finest - 1) // (bins - 1)
        self._next_bin_step = next((step for step, _ in self.bin_schedule if step > self.num_timesteps), None)
        self.q_net.set_bin_stride(self._bin_stride)
        self.q_net_target.set_bin_stride(self._bin_stride)

    def _random_bins(self, shape: tuple[int, ...]) -> np.ndarray:
        """:return: uniform random bins among those in use, of the given shape (``(..., D)``)"""
        # floor(u * n) is uniform over 0..n-1 (and ~4x faster per step than randint with an array of highs)
        in_use = (self._bins_per_dimension - 1) // self._bin_stride + 1
        return (np.random.rand(*shape) * in_use).astype(np.int64) * self._bin_stride

    def _next_bins(self, next_q_values: th.Tensor) -> th.Tensor:
        """
        Double DQN: the bins that the online network's values choose at the next state.

        :param next_q_values: the online network's values of the next observations, ``(batch, *q_shape)``
        :return: bin indices, ``(batch, D)``
        """
        return self.q_net.select_bins(next_q_values)

    def _action_values(self, q_values: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        Values of the taken bins, combined over dimensions as ``dim_combination`` says.

        :param q_values: shape ``(batch, ..., D, N)``
        :param actions: bin indices, shape ``(batch, D)`` (the same bins for every head), or with the axes between
            batch and ``D`` that are not critics, e.g. ``(batch, K, D)`` (one set of bins per objective)
        :return: shape ``(batch, ..., 1)`` ("mean") or ``(batch, ..., D)`` ("independent")
        """
        batch_size, *inner_shape = actions.shape
        leading = [1] * (q_values.dim() - 1 - actions.dim())  # the axes of q_values that actions do not have
        index = actions.view(batch_size, *leading, *inner_shape, 1).expand(*q_values.shape[:-1], 1)
        values = q_values.gather(-1, index).squeeze(-1)
        return values.mean(dim=-1, keepdim=True) if self.dim_combination == "mean" else values

    def _quantile_action_values(self, quantiles: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """
        :meth:`_action_values` of every quantile: each quantile combined over dimensions like a Q-value.

        :param quantiles: shape ``(batch, ..., D, N, n_quantiles)``
        :param actions: bin indices, as for :meth:`_action_values`
        :return: shape ``(batch, ..., 1, n_quantiles)`` ("mean") or ``(batch, ..., D, n_quantiles)`` ("independent")
        """
        return self._action_values(quantiles.movedim(-1, 1), actions).movedim(1, -1)

    def _head_action_values(self, head_values: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """:meth:`_action_values` (or with quantiles :meth:`_quantile_action_values`) of the Q-network's ``head_values()``"""
        if self.q_net.n_quantiles is not None:
            return self._quantile_action_values(head_values, actions)
        return self._action_values(head_values, actions)

    def _rewards(self, replay_data: ReplayBufferSamples) -> th.Tensor:
        """:return: the rewards times ``reward_scale``, shaped to broadcast against :meth:`_action_values` (``(batch, 1)``)"""
        return replay_data.rewards * self.reward_scale

    def _loss(self, current_q_values: th.Tensor, target_q_values: th.Tensor) -> th.Tensor:
        """:return: the loss to back-propagate (Huber; with quantiles, QR-DQN's quantile Huber loss)"""
        if self.q_net.n_quantiles is not None:
            return quantile_huber_loss(current_q_values, target_q_values)
        return F.smooth_l1_loss(current_q_values, target_q_values)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)

        losses = []
        n_critics = self.q_net.n_critics
        distributional = self.q_net.n_quantiles is not None
        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            # For n-step replay, discount factor is gamma**n_steps (when no early termination)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
            actions = replay_data.actions.long().view(batch_size, -1)
            rewards = self._rewards(replay_data)
            if distributional:
                rewards = rewards.unsqueeze(-1)  # a quantile axis, last
            # (batch, 1) -> (batch, 1, ..., 1) so that it broadcasts against the values of every objective
            not_done_discounts = ((1 - replay_data.dones) * discounts).view(-1, *([1] * (rewards.dim() - 1)))

            observations, next_observations = replay_data.observations, replay_data.next_observations
            if self.target_network:
                with th.no_grad():
                    # Double DQN: the online network chooses the next bins (by their means), the target network values them
                    next_actions = self._next_bins(self.q_net(next_observations))
                    next_head_values = self.q_net_target.head_values(next_observations)
                current_head_values = self.q_net.head_values(observations)
            else:
                # CrossQ: one forward pass of both batches; the next half, detached, chooses and values the next bins
                both = _concatenate(observations, next_observations)
                current_head_values, next_head_values = self.q_net.head_values(both).split(batch_size)
                next_head_values = next_head_values.detach()
                with th.no_grad():
                    next_actions = self._next_bins(self.q_net.q_values_from_heads(next_head_values))

            with th.no_grad():
                next_q_values = self._head_action_values(next_head_values, next_actions)
                if n_critics > 1:
                    # Twin critics: one target for all, from their min (or mean) at the chosen bins
                    next_q_values = next_q_values.amin(dim=1) if self.critic_target == "min" else next_q_values.mean(dim=1)
                target_q_values = rewards + not_done_discounts * next_q_values

            current_q_values = self._head_action_values(current_head_values, actions)
            if n_critics > 1:
                # Every critic regresses to the shared target: critics count as more samples of the batch
                current_q_values = current_q_values.flatten(0, 1)
                target_q_values = target_q_values.repeat_interleave(n_critics, dim=0)
            loss = self._loss(current_q_values, target_q_values)
            losses.append(loss.item())

            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.q_net.parameters(), self.max_grad_norm, foreach=True)
            self.policy.optimizer.step()

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", np.mean(losses))

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """
        Epsilon-greedy action (greedy when ``deterministic``): bin indices, shape ``(D,)`` per observation.

        :param observation: the input observation
        :param state: The last states (unused, no recurrent policies)
        :param episode_start: The last masks (unused)
        :param deterministic: Whether or not to return deterministic actions.
        :return: the model's action and the next state
        """
        if not deterministic and self.per_dimension_exploration:
            action, state = self._noisy_greedy(observation, state, episode_start)
            # Discrete: one dimension, so this is the same as whole-action exploration
            explore = np.random.rand(*action.shape) < self.exploration_rate
            if explore.any():
                action = np.where(explore, self._random_bins(action.shape).astype(action.dtype), action)
        elif not deterministic and np.random.rand() < self.exploration_rate:
            if self.policy.is_vectorized_observation(observation):
                if isinstance(observation, dict):
                    n_batch = observation[next(iter(observation.keys()))].shape[0]
                else:
                    n_batch = observation.shape[0]
                if self._bin_stride > 1:  # a coarse stage of bin_schedule: random bins among those in use
                    action = self._random_bins((n_batch, *self.action_space.shape))
                else:
                    action = np.array([self.action_space.sample() for _ in range(n_batch)])
            elif self._bin_stride > 1:
                action = self._random_bins(self.action_space.shape)
            else:
                action = np.array(self.action_space.sample())
        elif not deterministic:
            action, state = self._noisy_greedy(observation, state, episode_start)
        else:
            action, state = self.policy.predict(observation, state, episode_start, deterministic)
        return action, state

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        if self._bin_stride > 1 and self.num_timesteps < learning_starts:  # the warm-up's random actions, on bins in use
            action = self._random_bins((n_envs, len(self._bins_per_dimension)))
            return action, action
        return super()._sample_action(learning_starts, action_noise, n_envs)

    def _behaviour_greedy(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None,
        episode_start: np.ndarray | None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """:return: the bins that exploration starts from while training: the greedy ones (a hook for subclasses)"""
        return self.policy.predict(observation, state, episode_start, deterministic=True)

    def _noisy_greedy(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None,
        episode_start: np.ndarray | None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """:return: the greedy bins, moved by ``bin_noise_std`` Gaussian noise (rounded, clipped to the valid bins)"""
        action, state = self._behaviour_greedy(observation, state, episode_start)
        if self.bin_noise_std > 0:  # in bins in use: a greedy bin moves to another one in use
            shift = np.rint(np.random.standard_normal(action.shape) * self.bin_noise_std).astype(action.dtype)
            action = np.clip(action + shift * self._bin_stride, 0, self._bins_per_dimension - 1).reshape(action.shape)
        return action, state

    def learn(
        self: SelfBinnedDQN,
        total_timesteps: int = DEFAULT_TOTAL_TIMESTEPS,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str | None = None,
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfBinnedDQN:
        """
        SB3's ``learn``; ``total_timesteps`` defaults to 100k steps and ``tb_log_name`` to the class name.
        """
        # 1e5 is a whole number of steps; 2.5 or True is a mistake
        if isinstance(total_timesteps, bool) or not float(total_timesteps).is_integer() or total_timesteps < 1:
            raise ValueError(f"total_timesteps must be a whole number >= 1, got {total_timesteps!r}")
        return super().learn(
            total_timesteps=int(total_timesteps),
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name or type(self).__name__,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "q_net", "q_net_target"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy", "policy.optimizer"], []

import warnings
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import LinearSchedule, polyak_update
from torch.nn import functional as F

from sb3_lex.binned_dqn.bin_schedule import BinSchedule, BinStages
from sb3_lex.binned_dqn.policies import BinnedDQNPolicy, BinnedQNetwork, CnnPolicy, MlpPolicy, MultiInputPolicy, action_bins
from sb3_lex.common.checks import check_bool, check_choice, check_int, check_number
from sb3_lex.common.retired import rejects_retired, without_retired_defaults
from sb3_lex.common.wrappers import DEFAULT_N_BINS as DEFAULT_N_BINS
from sb3_lex.common.wrappers import wrap_box_env

SelfBinnedDQN = TypeVar("SelfBinnedDQN", bound="BinnedDQN")

DEFAULT_TOTAL_TIMESTEPS = 100_000
EXPLORATION_SCHEDULES = ("linear", "episodic")


def action_values(q_values: th.Tensor, bins: th.Tensor) -> th.Tensor:
    """
    The value of taking ``bins``: the mean over dimensions of their bins' values (BDQ / DecQN).

    :param q_values: ``(batch, ..., D, N)`` (e.g. ``(batch, K, D, N)``: one value per objective)
    :param bins: bin indices ``(batch, D)``, the same for every leading axis of ``q_values``
    :return: ``(batch, ..., 1)``
    """
    batch_size, dims = bins.shape
    index = bins.view(batch_size, *[1] * (q_values.dim() - 3), dims, 1).expand(*q_values.shape[:-1], 1)
    return q_values.gather(-1, index).squeeze(-1).mean(dim=-1, keepdim=True)


class BinnedDQN(OffPolicyAlgorithm):
    """
    Deep Q-Network for multi-dimensional (binned) actions, with a Double DQN target.

    Each action dimension is cut into bins; the Q-network outputs one value per (dimension, bin) and the greedy
    action takes the argmax of each dimension. A Box env (an id or a ``gym.Env``) is wrapped in
    :class:`~sb3_lex.MultiDiscreteToBox` with ``n_bins`` bins per dimension; ``Discrete`` and ``MultiDiscrete``
    envs are used as they are. The update is SB3's DQN with a Double-DQN target, the taken action's value being the
    mean of its dimensions' values (BDQ / DecQN: ``Q(s, a) = mean_d Q_d(s, a_d)``). The constructor follows SB3's
    ``DQN``; the additions are ``n_bins``, the episodic exploration schedule of the original study,
    ``per_dimension_exploration`` and ``bin_schedule``. Periodic resets are a callback
    (:class:`~sb3_lex.common.schedules.PeriodicResetCallback`).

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
    :param bin_schedule: coarse-to-fine bins (Growing Q-Networks: Seyde et al., 2024): ``[(step, bins), ...]``, from
        env step ``step`` on, each dimension uses ``bins`` of its bins, evenly spaced with both ends (e.g.
        ``[(0, 3), (50_000, 5), (100_000, 9)]`` on 9 bins: -1, 0, 1 first, then -1, -0.5, ..., 1, then all). The
        greedy choice, the Double-DQN target and exploration keep to the bins in use; the output layer stays that of
        all bins. Steps start at 0 and rise, bins rise to the action space's bins, and ``bins - 1`` must divide
        ``n_bins - 1`` (:class:`~sb3_lex.binned_dqn.bin_schedule.BinSchedule`). None (default): all bins from the start
    :param max_grad_norm: The maximum value for the gradient clipping
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments passed to the policy on creation (``net_arch``, ``activation_fn``,
        ``bias``, ``layer_norm``)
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

    @rejects_retired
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
        bin_schedule: BinStages | None = None,
        max_grad_norm: float = 10,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ) -> None:
        check_choice("exploration_schedule", exploration_schedule, EXPLORATION_SCHEDULES)
        if target_update_interval != "episode":
            check_int("target_update_interval (or 'episode')", target_update_interval, minimum=1)
        check_int("n_steps", n_steps, minimum=1)
        check_number("exploration_decay", exploration_decay, 0.0, 1.0, low_open=True)
        check_number("exploration_initial_eps", exploration_initial_eps, 0.0, 1.0)
        check_number("exploration_final_eps", exploration_final_eps, 0.0, 1.0)
        check_int("exploration_warmup_episodes", exploration_warmup_episodes)
        check_bool("per_dimension_exploration", per_dimension_exploration)
        if bin_schedule is not None:
            bin_schedule = BinSchedule(bin_schedule).stages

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
        self.bin_schedule = bin_schedule
        self.max_grad_norm = max_grad_norm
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
        # A model saved before some options were retired keeps them in its policy_kwargs, at their defaults
        self.policy_kwargs = without_retired_defaults(self.policy_kwargs, f"{type(self).__name__} policy_kwargs")
        with warnings.catch_warnings():
            if self._configured_n_step_buffer():
                # A loaded model brings back the NStepReplayBuffer that n_steps chose, with its n_steps: SB3's warning
                # that n_steps is ignored with a replay_buffer_class does not apply
                warnings.filterwarnings("ignore", message="`n_steps=")
            super()._setup_model()
        self.q_net, self.q_net_target = self.policy.q_net, self.policy.q_net_target
        self._bins_per_dimension = action_bins(self.action_space)
        self._apply_bin_schedule()
        self.exploration_schedule = LinearSchedule(
            self.exploration_initial_eps, self.exploration_final_eps, self.exploration_fraction
        )

    def _configured_n_step_buffer(self) -> bool:
        return (
            self.replay_buffer_class is not None
            and issubclass(self.replay_buffer_class, NStepReplayBuffer)
            and (self.replay_buffer_kwargs or {}).get("n_steps") == self.n_steps
        )

    def _apply_bin_schedule(self) -> None:
        """Set the bins in use from ``bin_schedule`` at ``num_timesteps`` (so a loaded model is where it was)."""
        self._bin_stride, self._next_bin_step = 1, None
        if self.bin_schedule is None:
            return
        if not isinstance(self.action_space, spaces.MultiDiscrete):
            raise ValueError(f"bin_schedule needs a MultiDiscrete action space, got {self.action_space}")
        schedule = BinSchedule(self.bin_schedule)  # a loaded model's pairs come back as lists
        schedule.check_bins(self._bins_per_dimension)
        self.bin_schedule = schedule.stages
        self._bin_stride = schedule.stride(self.num_timesteps)
        self._next_bin_step = schedule.next_change(self.num_timesteps)
        self.q_net.set_bin_stride(self._bin_stride)
        self.q_net_target.set_bin_stride(self._bin_stride)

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

    def _update_target(self) -> None:
        polyak_update(self.q_net.parameters(), self.q_net_target.parameters(), self.tau)

    def _on_step(self) -> None:
        """
        Update the target network, the bins in use and the exploration rate.
        Called in ``collect_rollouts()`` after each step in the environment.
        """
        self._n_calls += 1
        if self.target_update_interval == "episode":
            if self._finished_episodes > self._target_synced_episodes:
                self._target_synced_episodes = self._finished_episodes
                self._update_target()
        # Each call to step() corresponds to n_envs transitions
        elif self._n_calls % max(self.target_update_interval // self.n_envs, 1) == 0:
            self._update_target()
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

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        # Update learning rate according to schedule
        self._update_learning_rate(self.policy.optimizer)

        losses = []
        for _ in range(gradient_steps):
            # Sample replay buffer
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            # For n-step replay, discount factor is gamma**n_steps (when no early termination)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            with th.no_grad():
                # Double DQN: the online network chooses the next bins, the target network values them
                next_bins = self.q_net.select_bins(self.q_net(replay_data.next_observations))
                next_q_values = action_values(self.q_net_target(replay_data.next_observations), next_bins)
                # 1-step TD target
                target_q_values = replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values

            # Get current Q-values estimates of the taken bins
            taken_bins = replay_data.actions.long().view(batch_size, -1)
            current_q_values = action_values(self.q_net(replay_data.observations), taken_bins)
            # Compute Huber loss (less sensitive to outliers)
            loss = F.smooth_l1_loss(current_q_values, target_q_values)
            losses.append(loss.item())

            # Optimize the policy
            self.policy.optimizer.zero_grad()
            loss.backward()
            # Clip gradient norm
            th.nn.utils.clip_grad_norm_(self.q_net.parameters(), self.max_grad_norm, foreach=True)
            self.policy.optimizer.step()

        # Increase update counter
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
        if deterministic:
            return self.policy.predict(observation, state, episode_start, deterministic=True)
        if self.per_dimension_exploration:
            # DecQN: each dimension takes a random bin with probability epsilon, the others stay greedy
            action, state = self.policy.predict(observation, state, episode_start, deterministic=True)
            explore = np.random.rand(*action.shape) < self.exploration_rate
            if explore.any():
                action = np.where(explore, self._random_bins(action.shape).astype(action.dtype), action)
            return action, state
        if np.random.rand() >= self.exploration_rate:
            return self.policy.predict(observation, state, episode_start, deterministic=True)
        # SB3's DQN: the whole action is random
        if not self.policy.is_vectorized_observation(observation):
            coarse = self._bin_stride > 1
            action = self._random_bins(self.action_space.shape) if coarse else np.array(self.action_space.sample())
        else:
            n_batch = (next(iter(observation.values())) if isinstance(observation, dict) else observation).shape[0]
            if self._bin_stride > 1:  # a coarse stage of bin_schedule: random bins among those in use
                action = self._random_bins((n_batch, *self.action_space.shape))
            else:
                action = np.array([self.action_space.sample() for _ in range(n_batch)])
        return action, state

    def _random_bins(self, shape: tuple[int, ...]) -> np.ndarray:
        """:return: uniform random bins among those in use, of the given shape (``(..., D)``)"""
        # floor(u * n) is uniform over 0..n-1 (and ~4x faster per step than randint with an array of highs)
        in_use = (self._bins_per_dimension - 1) // self._bin_stride + 1
        return (np.random.rand(*shape) * in_use).astype(np.int64) * self._bin_stride

    def _sample_action(
        self, learning_starts: int, action_noise: ActionNoise | None = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        if self._bin_stride > 1 and self.num_timesteps < learning_starts:  # the warm-up's random actions, on bins in use
            action = self._random_bins((n_envs, len(self._bins_per_dimension)))
            return action, action
        return super()._sample_action(learning_starts, action_noise, n_envs)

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

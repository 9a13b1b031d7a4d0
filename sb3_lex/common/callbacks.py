"""
Callbacks that log what the benchmark needs during training:

- :class:`RewardComponentsCallback`: every finished training episode's reward components, objectives, return
  and length (``episode/...``), their 100-episode means (``rollout/ep_..._mean``) and, for LexDQN, each objective's
  mean loss over the episode's gradient steps that back-propagated it (``episode/loss_obj<k>``) and its share of
  them (``episode/update_share_obj<k>``); one TensorBoard value per episode, at the step that ends it;
- :class:`RunRecordCallback`: writes ``run.json`` (label and hyperparameters) and TensorBoard HParams;
- :class:`EpisodeTotals`: the running sums of one episode, which the evaluation and the test phase share.

The evaluation callback (``LexEvalCallback``) lives in :mod:`sb3_lex.evaluation`, checkpoints and resume in
:mod:`sb3_lex.common.checkpoints` (still importable from here, their old place).
"""

import os
from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat
from torch.utils.tensorboard.summary import hparams

# checkpoints and resume, at their old import path (rl_zoo3 YAML names callbacks by their module)
from sb3_lex.common.checkpoints import RESUME_STATE as RESUME_STATE
from sb3_lex.common.checkpoints import Checkpoint as Checkpoint
from sb3_lex.common.checkpoints import ContinuedTensorBoardOutputFormat as ContinuedTensorBoardOutputFormat
from sb3_lex.common.checkpoints import ResumableCheckpointCallback as ResumableCheckpointCallback
from sb3_lex.common.checkpoints import continue_tensorboard_run as continue_tensorboard_run
from sb3_lex.common.checkpoints import env_states as env_states
from sb3_lex.common.checkpoints import latest_checkpoint as latest_checkpoint
from sb3_lex.common.checkpoints import load_checkpoint as load_checkpoint
from sb3_lex.common.checkpoints import load_resume_state as load_resume_state
from sb3_lex.common.checkpoints import restore_env_states as restore_env_states
from sb3_lex.common.checkpoints import resume as resume
from sb3_lex.common.checkpoints import resume_learning as resume_learning
from sb3_lex.common.checkpoints import saved_num_timesteps as saved_num_timesteps
from sb3_lex.common.checkpoints import truncate_monitor_file as truncate_monitor_file
from sb3_lex.common.naming import flat_hparams, write_run_record

__all__ = [
    "EpisodeTotals",
    "RewardComponentsCallback",
    "RunRecordCallback",
    "tensorboard_writer",
]


def tensorboard_writer(logger: Logger) -> Any:
    """
    :param logger: an SB3 logger
    :return: the ``SummaryWriter`` of its TensorBoard output, None when it writes none
    """
    for output in logger.output_formats:
        if isinstance(output, TensorBoardOutputFormat):
            return output.writer
    return None


class EpisodeTotals:
    """
    The running sums of one episode: return, length, every raw component (``info["reward_components"]``) and every
    objective (``info["vector_reward"]``).
    """

    def __init__(self) -> None:
        self.reward = 0.0
        self.length = 0
        self.components: dict[str, float] = {}
        self.objectives: np.ndarray | None = None

    def add(self, reward: float, info: Mapping[str, Any]) -> None:
        """
        :param reward: the step's scalar reward
        :param info: the step's info
        """
        self.reward += float(reward)
        self.length += 1
        for name, value in info.get("reward_components", {}).items():
            self.components[name] = self.components.get(name, 0.0) + float(value)
        vector = info.get("vector_reward")
        if vector is not None:
            vector = np.asarray(vector, dtype=np.float64).reshape(-1)
            self.objectives = vector.copy() if self.objectives is None else self.objectives + vector

    def values(self) -> dict[str, float]:
        """:return: ``{"reward": .., "length": .., <COMPONENT>: .., "obj1": .., ...}`` (objectives numbered from 1)"""
        values = {"reward": self.reward, "length": float(self.length), **self.components}
        if self.objectives is not None:
            values.update({f"obj{k}": float(v) for k, v in enumerate(self.objectives, start=1)})
        return values


def _totals_from(values: dict[str, Any]) -> EpisodeTotals:
    totals = EpisodeTotals()
    vars(totals).update(values)
    return totals


class RewardComponentsCallback(BaseCallback):
    """
    Log every finished training episode of every env of the VecEnv, to TensorBoard at the step that ends it:

    - ``episode/<COMPONENT>``: the episode's sum of each raw component (``info["reward_components"]``);
    - ``episode/obj<k>``: the sum of each objective (``info["vector_reward"]``, k from 1 in priority order);
    - ``episode/reward``: the sum of the scalar reward the agent received (before VecNormalize's scaling);
    - ``episode/length``;
    - ``rollout/ep_<COMPONENT>_mean``, ``rollout/ep_obj<k>_mean``: their means over the last ``window_size`` episodes
      (also recorded for SB3's console output at its dump points);
    - for a model with ``objective_losses`` (LexDQN): ``episode/loss_obj<k>``, the mean loss of objective k over the
      gradient steps made during the episode that back-propagated it (no value when none did), and
      ``episode/update_share_obj<k>``, the share of the episode's gradient steps that did (no value when the
      episode had no gradient step).

    Without a TensorBoard output (``tensorboard_log=None``) only the means reach the logger.
    :attr:`last_episodes` keeps each env's last finished episode's values.

    :param window_size: episodes in the running means (SB3's ``stats_window_size``)
    :param verbose: verbosity level
    """

    def __init__(self, window_size: int = 100, verbose: int = 0) -> None:
        super().__init__(verbose)
        if isinstance(window_size, bool) or not isinstance(window_size, int) or window_size < 1:
            raise ValueError(f"window_size must be an int >= 1, got {window_size!r}")
        self.window_size = window_size
        self.last_episodes: dict[int, dict[str, float]] = {}
        self._windows: dict[str, deque[float]] = {}
        self._resumed: dict[str, Any] | None = None

    def _init_callback(self) -> None:
        n_envs = self.training_env.num_envs
        self._totals = [EpisodeTotals() for _ in range(n_envs)]
        self._writer = tensorboard_writer(self.logger)
        self._n_updates = self.model._n_updates if hasattr(self.model, "_n_updates") else 0
        # per env: the summed loss and the number of back-propagated steps of each objective, and the gradient steps
        self._loss_sums: np.ndarray | None = None
        self._loss_counts: np.ndarray | None = None
        self._gradient_steps = np.zeros(n_envs, dtype=np.int64)
        if self._resumed is not None and len(self._resumed["totals"]) == n_envs:
            state, self._resumed = self._resumed, None
            self._windows = {name: deque(values, maxlen=self.window_size) for name, values in state["windows"].items()}
            if state.get("env_restored", True):  # else the env restarted: the episodes under way at the checkpoint end
                self._totals = [_totals_from(totals) for totals in state["totals"]]
                self._n_updates, self._gradient_steps = state["n_updates"], np.array(state["gradient_steps"], dtype=np.int64)
                self._loss_sums, self._loss_counts = state["loss_sums"], state["loss_counts"]

    def resume_state(self) -> dict[str, Any]:
        """
        :return: what a resumed run needs to go on as if never stopped (saved with each checkpoint by
            :class:`~sb3_lex.common.checkpoints.ResumableCheckpointCallback`): the running means' windows, the
            episodes under way and their losses
        """
        return {
            "windows": {name: list(window) for name, window in self._windows.items()},
            "totals": [vars(totals).copy() for totals in self._totals],
            "n_updates": self._n_updates,
            "gradient_steps": self._gradient_steps.tolist(),
            "loss_sums": None if self._loss_sums is None else self._loss_sums.copy(),
            "loss_counts": None if self._loss_counts is None else self._loss_counts.copy(),
        }

    def load_resume_state(self, state: dict[str, Any]) -> None:
        """
        :param state: a :meth:`resume_state`, applied when training starts; with ``env_restored=False`` (the training
            env could not be carried over and starts new episodes) only the running means' windows are kept
        """
        self._resumed = state

    def _collect_losses(self) -> None:
        """Add the losses of the gradient steps made since the last call to every env's running episode."""
        n_updates = getattr(self.model, "_n_updates", 0)
        new_steps, self._n_updates = n_updates - self._n_updates, n_updates
        losses = getattr(self.model, "objective_losses", None)
        if new_steps <= 0 or losses is None or len(losses) == 0:
            return
        losses = np.asarray(losses, dtype=np.float64)[-new_steps:]
        if self._loss_sums is None:
            self._loss_sums = np.zeros((len(self._totals), losses.shape[1]))
            self._loss_counts = np.zeros((len(self._totals), losses.shape[1]), dtype=np.int64)
        trained = ~np.isnan(losses)
        self._loss_sums += np.where(trained, losses, 0.0).sum(axis=0)
        self._loss_counts += trained.sum(axis=0)
        self._gradient_steps += len(losses)

    def _on_rollout_start(self) -> None:
        # train() runs between two rollouts: its losses belong to the episodes running now
        self._collect_losses()

    def _write(self, key: str, value: float) -> None:
        if self._writer is not None:
            self._writer.add_scalar(key, value, self.num_timesteps)

    def _finish_episode(self, env_index: int) -> None:
        values = self._totals[env_index].values()
        self._totals[env_index] = EpisodeTotals()
        for name, value in values.items():
            self._write(f"episode/{name}", value)
        if self._loss_sums is not None and self._loss_counts is not None and self._gradient_steps[env_index] > 0:
            sums_and_counts = zip(self._loss_sums[env_index], self._loss_counts[env_index], strict=True)
            for k, (total, count) in enumerate(sums_and_counts, start=1):
                if count > 0:
                    self._write(f"episode/loss_obj{k}", total / count)
                    values[f"loss_obj{k}"] = total / count
                self._write(f"episode/update_share_obj{k}", count / self._gradient_steps[env_index])
                values[f"update_share_obj{k}"] = count / self._gradient_steps[env_index]
            self._loss_sums[env_index] = 0.0
            self._loss_counts[env_index] = 0
        self._gradient_steps[env_index] = 0
        self.last_episodes[env_index] = values
        for name, value in values.items():
            if name in ("reward", "length") or name.startswith(("loss_obj", "update_share_obj")):
                continue  # SB3 keeps rollout/ep_rew_mean and ep_len_mean; losses have train/ means
            window = self._windows.setdefault(name, deque(maxlen=self.window_size))
            window.append(value)
            mean = float(np.mean(window))
            self._write(f"rollout/ep_{name}_mean", mean)
            self.logger.record(f"rollout/ep_{name}_mean", mean, exclude="tensorboard")

    def _on_training_end(self) -> None:
        # The writer's thread writes queued events when it gets to them: flush so that the last episodes' values are
        # in the event file when learn() returns (a reader right after it missed the last episode under load)
        if self._writer is not None:
            self._writer.flush()

    def _on_step(self) -> bool:
        vec_normalize = self.model.get_vec_normalize_env()
        rewards = vec_normalize.get_original_reward() if vec_normalize is not None else self.locals["rewards"]
        steps = zip(rewards, self.locals["dones"], self.locals["infos"], strict=True)
        for env_index, (reward, done, info) in enumerate(steps):
            self._totals[env_index].add(float(reward), info)
            if done:
                self._finish_episode(env_index)
        return True


class RunRecordCallback(BaseCallback):
    """
    When training starts: write the run record ``run.json`` (see :func:`sb3_lex.common.naming.make_run_record`)
    at the root of the run folder and, on a fresh run, the hyperparameters as TensorBoard HParams.

    :param run_folder: the run folder
    :param record: the run record
    :param metrics: the scalar keys TensorBoard's HParams view shows beside the hyperparameters
    :param verbose: verbosity level
    """

    def __init__(
        self,
        run_folder: str | os.PathLike,
        record: Mapping[str, Any],
        metrics: tuple[str, ...] = ("eval/mean_reward", "rollout/ep_rew_mean"),
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        self.run_folder = Path(run_folder)
        self.record = dict(record)
        self.metrics = metrics

    def _on_training_start(self) -> None:
        write_run_record(self.run_folder, self.record)
        writer = tensorboard_writer(self.logger)
        if self.model.num_timesteps == 0 and writer is not None:
            hparam_dict = {"label": self.record.get("label", ""), **flat_hparams(self.record.get("hyperparams", {}))}
            # as SB3's TensorBoardOutputFormat writes an HParam, without a logger.dump() of whatever else is pending
            for summary in hparams(hparam_dict, metric_dict={metric: 0.0 for metric in self.metrics}):
                writer.file_writer.add_summary(summary)
            writer.flush()

    def _on_step(self) -> bool:
        return True

"""
Callbacks that log what the benchmark needs, and checkpoints a run can be resumed from.

- :class:`RewardComponentsCallback`: every finished training episode's reward components, objectives, return
  and length (``episode/...``), their 100-episode means (``rollout/ep_..._mean``) and, for LexDQN, each objective's
  mean loss over the episode's gradient steps that back-propagated it (``episode/loss_obj<k>``) and its share of
  them (``episode/update_share_obj<k>``); one TensorBoard value per episode, at the step that ends it;
- :class:`LexEvalCallback`: SB3's ``EvalCallback`` that also logs the components, objectives and inactive
  terminations of its greedy episodes and keeps the best model by a chosen metric;
- :class:`ResumableCheckpointCallback`: SB3's ``CheckpointCallback`` that writes every file atomically, the replay
  buffer and VecNormalize statistics by default, so that a killed run resumes from its last checkpoint;
- :class:`RunRecordCallback`: writes ``run.json`` (label and hyperparameters) and TensorBoard HParams;
- :func:`latest_checkpoint`, :func:`load_checkpoint`, :func:`resume_learning`, :func:`resume`: continue a run
  (timestep count, exploration schedule, episode count, TensorBoard curves) from its last checkpoint.
"""

import json
import os
import re
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize
from torch.utils.tensorboard.summary import hparams

from sb3_lex.common.naming import flat_hparams, write_run_record
from sb3_lex.common.wrappers import INACTIVE_TERMINATION, InactivityTermination

__all__ = [
    "Checkpoint",
    "EpisodeTotals",
    "LexEvalCallback",
    "ResumableCheckpointCallback",
    "RewardComponentsCallback",
    "RunRecordCallback",
    "latest_checkpoint",
    "load_checkpoint",
    "resume",
    "resume_learning",
    "tensorboard_writer",
]

SelfAlgorithm = TypeVar("SelfAlgorithm", bound=BaseAlgorithm)

#: the file beside ``best_model.zip`` that says by which metric it is best, its value and its step
BEST_MODEL_RECORD = "best_model.json"
_OBJECTIVE_METRIC = re.compile(r"obj([1-9][0-9]*)")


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

    def _init_callback(self) -> None:
        n_envs = self.training_env.num_envs
        self._totals = [EpisodeTotals() for _ in range(n_envs)]
        self._writer = tensorboard_writer(self.logger)
        self._n_updates = self.model._n_updates if hasattr(self.model, "_n_updates") else 0
        # per env: the summed loss and the number of back-propagated steps of each objective, and the gradient steps
        self._loss_sums: np.ndarray | None = None
        self._loss_counts: np.ndarray | None = None
        self._gradient_steps = np.zeros(n_envs, dtype=np.int64)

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

    def _on_step(self) -> bool:
        vec_normalize = self.model.get_vec_normalize_env()
        rewards = vec_normalize.get_original_reward() if vec_normalize is not None else self.locals["rewards"]
        steps = zip(rewards, self.locals["dones"], self.locals["infos"], strict=True)
        for env_index, (reward, done, info) in enumerate(steps):
            self._totals[env_index].add(float(reward), info)
            if done:
                self._finish_episode(env_index)
        return True


class LexEvalCallback(EvalCallback):
    """
    SB3's ``EvalCallback`` (greedy episodes every ``eval_freq`` calls, ``eval/mean_reward``, ``eval/mean_ep_length``,
    ``evaluations.npz``) that also logs, over the same episodes:

    - ``eval/mean_<COMPONENT>`` and ``eval/mean_obj<k>``: the mean episode sums of each component and objective;
    - ``eval/inactive_terminations``: the share of episodes cut by
      :class:`~sb3_lex.common.wrappers.InactivityTermination` (logged when ``eval_env`` has that wrapper);

    and keeps ``best_model.zip`` by ``best_metric``, with ``best_model.json`` beside it (metric, value, step).
    Build the evaluation env with the test-phase cut-offs inside ``Monitor`` (see
    :func:`sb3_lex.test_phase.make_test_env`), else SB3 does not count the episodes they cut.
    A resumed run (``model.num_timesteps > 0`` when learning starts) keeps its earlier evaluations in
    ``evaluations.npz`` and the best value of ``best_model.json``.

    :param eval_env: the evaluation env
    :param best_metric: ``"reward"`` (the mean return), ``"length"``, ``"obj<k>"`` (the mean sum of objective k)
        or a component's name (``"FWD"``); None: ``"obj1"`` for a model with several objectives (LexDQN), else
        ``"reward"``
    :param callback_on_new_best: called when the best metric improves
    :param callback_after_eval: called after every evaluation
    :param n_eval_episodes: episodes per evaluation
    :param eval_freq: evaluate every ``eval_freq`` calls (env steps of a single env)
    :param log_path: folder of ``evaluations.npz``
    :param best_model_save_path: folder of ``best_model.zip`` and ``best_model.json``
    :param deterministic: greedy actions
    :param render: render the episodes
    :param verbose: verbosity level
    :param warn: warn when ``eval_env`` has no Monitor
    """

    def __init__(
        self,
        eval_env: Any,
        best_metric: str | None = None,
        callback_on_new_best: BaseCallback | None = None,
        callback_after_eval: BaseCallback | None = None,
        n_eval_episodes: int = 5,
        eval_freq: int = 10000,
        log_path: str | None = None,
        best_model_save_path: str | None = None,
        deterministic: bool = True,
        render: bool = False,
        verbose: int = 1,
        warn: bool = True,
    ) -> None:
        if best_metric is not None and not isinstance(best_metric, str):
            raise ValueError(f"best_metric must be 'reward', 'length', 'obj<k>' or a component's name, got {best_metric!r}")
        # The parent's best model follows the mean return: this class keeps its own, by best_metric
        super().__init__(
            eval_env,
            callback_on_new_best=None,
            callback_after_eval=callback_after_eval,
            n_eval_episodes=n_eval_episodes,
            eval_freq=eval_freq,
            log_path=log_path,
            best_model_save_path=None,
            deterministic=deterministic,
            render=render,
            verbose=verbose,
            warn=warn,
        )
        self.best_metric = best_metric
        self.lex_best_model_save_path = best_model_save_path
        self.callback_on_new_best_metric = callback_on_new_best
        if callback_on_new_best is not None:
            callback_on_new_best.parent = self
        self.best_metric_value = -np.inf
        self.last_metric_value = -np.inf
        #: the values of each episode of the last evaluation (see :class:`EpisodeTotals`), with ``"cutoff"`` flags
        self.last_episodes: list[dict[str, float]] = []
        self._totals: list[EpisodeTotals] = []
        self._counts_inactivity = bool(np.any(self.eval_env.env_is_wrapped(InactivityTermination)))

    def _init_callback(self) -> None:
        super()._init_callback()
        if self.best_metric is None:
            self.best_metric = "obj1" if (getattr(self.model, "n_objectives", None) or 0) >= 1 else "reward"
        if self.lex_best_model_save_path is not None:
            os.makedirs(self.lex_best_model_save_path, exist_ok=True)
        if self.callback_on_new_best_metric is not None:
            self.callback_on_new_best_metric.init_callback(self.model)
        if self.model.num_timesteps > 0:
            self._continue_earlier_evaluations()

    def _continue_earlier_evaluations(self) -> None:
        """A resumed run: keep the evaluations made before its checkpoint, and the best value so far."""
        if self.log_path is not None and os.path.isfile(f"{self.log_path}.npz"):
            with np.load(f"{self.log_path}.npz") as earlier:
                keep = earlier["timesteps"] <= self.model.num_timesteps
                self.evaluations_timesteps = earlier["timesteps"][keep].tolist()
                self.evaluations_results = earlier["results"][keep].tolist()
                self.evaluations_length = earlier["ep_lengths"][keep].tolist()
        if self.lex_best_model_save_path is not None:
            record_path = Path(self.lex_best_model_save_path) / BEST_MODEL_RECORD
            if record_path.is_file():
                record = json.loads(record_path.read_text())
                if record.get("metric") == self.best_metric:
                    self.best_metric_value = float(record["value"])

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        """Called by ``evaluate_policy`` for every env at every step: sum the episodes it counts."""
        super()._log_success_callback(locals_, globals_)
        env_index, info = locals_["i"], locals_["info"]
        while len(self._totals) <= env_index:
            self._totals.append(EpisodeTotals())
        self._totals[env_index].add(float(locals_["reward"]), info)
        if not locals_["done"]:
            return
        values = self._totals[env_index].values()
        self._totals[env_index] = EpisodeTotals()
        if locals_.get("is_monitor_wrapped", False) and "episode" not in info:
            return  # not the episode's real end: evaluate_policy does not count it
        values["inactive"] = float(bool(info.get(INACTIVE_TERMINATION, False)))
        self.last_episodes.append(values)
        # the logger keeps the last value recorded before the parent's dump: the mean over every episode so far
        for name in values:
            if name not in ("reward", "length", "inactive"):
                self.logger.record(f"eval/mean_{name}", float(np.mean([episode[name] for episode in self.last_episodes])))
        if self._counts_inactivity:
            self.logger.record("eval/inactive_terminations", float(np.mean([e["inactive"] for e in self.last_episodes])))

    def _metric_value(self) -> float:
        if self.best_metric == "reward":
            return self.last_mean_reward
        key = self.best_metric
        available = sorted(set().union(*self.last_episodes) - {"inactive"}) if self.last_episodes else []
        if key not in available:
            raise ValueError(f"best_metric={key!r} is not a quantity of these evaluation episodes; available: {available}")
        return float(np.mean([episode[key] for episode in self.last_episodes]))

    def _on_step(self) -> bool:
        evaluates = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
        if evaluates:
            self.last_episodes, self._totals = [], []
        continue_training = super()._on_step()
        if not evaluates:
            return continue_training
        self.last_metric_value = self._metric_value()
        if self.last_metric_value > self.best_metric_value:
            if self.verbose >= 1:
                print(f"New best {self.best_metric}: {self.last_metric_value:.3f}")
            self.best_metric_value = self.last_metric_value
            if self.lex_best_model_save_path is not None:
                self.model.save(os.path.join(self.lex_best_model_save_path, "best_model"))
                record = {"metric": self.best_metric, "value": self.best_metric_value, "num_timesteps": self.num_timesteps}
                _write_text_atomically(Path(self.lex_best_model_save_path) / BEST_MODEL_RECORD, json.dumps(record) + "\n")
            if self.callback_on_new_best_metric is not None:
                continue_training = self.callback_on_new_best_metric.on_step() and continue_training
        return continue_training


def _write_text_atomically(path: Path, text: str) -> None:
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def _save_atomically(save: Callable[[str], None], path: str) -> None:
    """``save(temporary)`` then rename: a killed process leaves a complete file or none."""
    temporary = path + ".tmp"
    save(temporary)
    os.replace(temporary, path)


class ResumableCheckpointCallback(CheckpointCallback):
    """
    SB3's ``CheckpointCallback`` for runs that must survive being killed: the replay buffer and VecNormalize
    statistics are saved by default, every file is written to a temporary name then renamed, and the model's zip is
    renamed last, so a checkpoint whose zip exists is complete. Only the newest ``keep_replay_buffers`` replay buffers
    are kept (each can be large). A checkpoint is also written when training ends.

    A checkpoint falls due every ``save_freq`` calls and is written at the start of the next rollout (after SB3 has
    stored the step, updated the episode count and epsilon, and trained), so that everything in it belongs to the
    same ``num_timesteps``: with ``train_freq=(1, "episode")`` checkpoints fall on episode ends.

    Files: ``<save_path>/<name_prefix>_<steps>_steps.zip``, ``<name_prefix>_replay_buffer_<steps>_steps.pkl``,
    ``<name_prefix>_vecnormalize_<steps>_steps.pkl``; :func:`latest_checkpoint` finds the newest.

    :param save_freq: save every ``save_freq`` calls (env steps of a single env)
    :param save_path: the checkpoint folder
    :param name_prefix: the files' prefix
    :param save_replay_buffer: save the replay buffer too
    :param save_vecnormalize: save the VecNormalize statistics too (when the model has them)
    :param keep_replay_buffers: how many of the newest replay buffers to keep (None: all)
    :param verbose: verbosity level
    """

    def __init__(
        self,
        save_freq: int,
        save_path: str,
        name_prefix: str = "model",
        save_replay_buffer: bool = True,
        save_vecnormalize: bool = True,
        keep_replay_buffers: int | None = 1,
        verbose: int = 0,
    ) -> None:
        if isinstance(save_freq, bool) or not isinstance(save_freq, int) or save_freq < 1:
            raise ValueError(f"save_freq must be an int >= 1, got {save_freq!r}")
        if keep_replay_buffers is not None and (not isinstance(keep_replay_buffers, int) or keep_replay_buffers < 1):
            raise ValueError(f"keep_replay_buffers must be None or an int >= 1, got {keep_replay_buffers!r}")
        super().__init__(save_freq, save_path, name_prefix, save_replay_buffer, save_vecnormalize, verbose)
        self.keep_replay_buffers = keep_replay_buffers
        self._last_saved_step: int | None = None
        self._due = False

    def save_checkpoint(self) -> Path:
        """
        Write a checkpoint of the model now.

        :return: the model's zip
        """
        model_path = self._checkpoint_path(extension="zip")
        if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:
            _save_atomically(self.model.save_replay_buffer, self._checkpoint_path("replay_buffer_", extension="pkl"))
            self._prune_replay_buffers()
        vec_normalize = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and vec_normalize is not None:
            _save_atomically(vec_normalize.save, self._checkpoint_path("vecnormalize_", extension="pkl"))
        _save_atomically(self.model.save, model_path)
        self._last_saved_step = self.num_timesteps
        if self.verbose >= 2:
            print(f"Saved checkpoint {model_path}")
        return Path(model_path)

    def _prune_replay_buffers(self) -> None:
        if self.keep_replay_buffers is None:
            return
        pattern = re.compile(rf"{re.escape(self.name_prefix)}_replay_buffer_(\d+)_steps\.pkl")
        buffers = sorted(
            (int(match[1]), entry.path)
            for entry in os.scandir(self.save_path)
            if (match := pattern.fullmatch(entry.name)) is not None
        )
        for _, path in buffers[: -self.keep_replay_buffers]:
            os.remove(path)

    def _on_step(self) -> bool:
        # SB3 calls back before it stores the step's transition and updates its counters and epsilon: the checkpoint
        # waits for the next rollout's start, when the buffer, the episode count and epsilon all match num_timesteps
        if self.n_calls % self.save_freq == 0:
            self._due = True
        return True

    def _on_rollout_start(self) -> None:
        if self._due:
            self._due = False
            self.save_checkpoint()

    def _on_training_end(self) -> None:
        if self._last_saved_step != self.num_timesteps:
            self.save_checkpoint()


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


@dataclass(frozen=True)
class Checkpoint:
    """
    The files of one checkpoint written by :class:`ResumableCheckpointCallback` (or SB3's ``CheckpointCallback``).

    :param model_path: the model's zip
    :param num_timesteps: the step it was written at
    :param replay_buffer_path: its replay buffer, None when not saved
    :param vecnormalize_path: its VecNormalize statistics, None when not saved
    """

    model_path: Path
    num_timesteps: int
    replay_buffer_path: Path | None = None
    vecnormalize_path: Path | None = None


def latest_checkpoint(folder: str | os.PathLike, name_prefix: str = "model") -> Checkpoint | None:
    """
    The newest complete checkpoint of a folder: the zip with the most steps, with the replay buffer and VecNormalize
    statistics of the same step when they exist. Temporary files of a checkpoint being written are ignored.

    :param folder: a checkpoint folder, or a run folder with a ``checkpoints/`` folder
    :param name_prefix: the files' prefix
    :return: the checkpoint, None when there is none
    """
    folder = Path(folder)
    if not any(folder.glob(f"{glob_escape(name_prefix)}_*_steps.zip")) and (folder / "checkpoints").is_dir():
        folder = folder / "checkpoints"
    pattern = re.compile(rf"{re.escape(name_prefix)}_(\d+)_steps\.zip")
    steps = [int(match[1]) for path in folder.glob("*.zip") if (match := pattern.fullmatch(path.name))]
    if not steps:
        return None
    step = max(steps)

    def existing(kind: str) -> Path | None:
        path = folder / f"{name_prefix}_{kind}{step}_steps.pkl"
        return path if path.is_file() else None

    return Checkpoint(folder / f"{name_prefix}_{step}_steps.zip", step, existing("replay_buffer_"), existing("vecnormalize_"))


def glob_escape(text: str) -> str:
    """:return: ``text`` with the glob pattern characters ``* ? [`` taken literally"""
    return re.sub(r"([*?\[])", r"[\1]", text)


def load_checkpoint(
    checkpoint: Checkpoint | str | os.PathLike,
    algo_class: type[SelfAlgorithm],
    env: VecEnv,
    **load_kwargs: Any,
) -> SelfAlgorithm:
    """
    Load a checkpoint to continue training: the model on ``env``, its replay buffer, and its VecNormalize statistics
    (``env`` is wrapped in ``VecNormalize`` with them; a ``VecNormalize`` env gets them in place of its own).

    :param checkpoint: a :class:`Checkpoint`, or a checkpoint folder / run folder whose newest checkpoint to load
    :param algo_class: the algorithm class (``LexDQN``, ``BinnedDQN``, an SB3 class)
    :param env: the training env, built as the run built it (same wrappers)
    :param load_kwargs: passed to ``algo_class.load`` (``device``, ``custom_objects``, ...)
    :return: the model, with ``num_timesteps``, exploration state and episode counts of the checkpoint
    :raises FileNotFoundError: when there is no checkpoint
    """
    if not isinstance(checkpoint, Checkpoint):
        found = latest_checkpoint(checkpoint)
        if found is None:
            raise FileNotFoundError(f"No checkpoint (model_<steps>_steps.zip) in {checkpoint} or its checkpoints/ folder")
        checkpoint = found
    if checkpoint.vecnormalize_path is not None:
        venv = env.venv if isinstance(env, VecNormalize) else env
        env = VecNormalize.load(str(checkpoint.vecnormalize_path), venv)
    model = algo_class.load(checkpoint.model_path, env=env, **load_kwargs)
    if checkpoint.replay_buffer_path is not None and hasattr(model, "load_replay_buffer"):
        model.load_replay_buffer(checkpoint.replay_buffer_path)
    return model


def resume_learning(
    model: SelfAlgorithm, total_timesteps: int, callback: MaybeCallback = None, **learn_kwargs: Any
) -> SelfAlgorithm:
    """
    Continue ``model.learn`` up to ``total_timesteps`` in all: ``reset_num_timesteps=False`` and the remaining budget,
    so that SB3's ``_total_timesteps`` (``remaining + num_timesteps``) is the run's total and the linear exploration
    schedule, the learning-rate schedule, the episode count and the TensorBoard curves go on where they stopped.

    :param model: a loaded model (see :func:`load_checkpoint`)
    :param total_timesteps: the run's total number of steps (not the steps still to do)
    :param callback: callbacks, as for ``learn``
    :param learn_kwargs: more ``learn`` arguments (``log_interval``, ``tb_log_name``, ``progress_bar``)
    :return: the model
    :raises ValueError: when the model has already made ``total_timesteps`` steps
    """
    if "reset_num_timesteps" in learn_kwargs:
        raise ValueError("resume_learning always continues the count (reset_num_timesteps=False)")
    remaining = int(total_timesteps) - model.num_timesteps
    if remaining < 1:
        raise ValueError(f"total_timesteps={total_timesteps} but the model has already made {model.num_timesteps} steps")
    return model.learn(remaining, callback=callback, reset_num_timesteps=False, **learn_kwargs)


def resume(
    checkpoint: Checkpoint | str | os.PathLike,
    algo_class: type[SelfAlgorithm],
    env: VecEnv,
    total_timesteps: int,
    callback: MaybeCallback = None,
    load_kwargs: dict[str, Any] | None = None,
    **learn_kwargs: Any,
) -> SelfAlgorithm:
    """
    :func:`load_checkpoint` then :func:`resume_learning`: a run killed at any moment loses at most one checkpoint
    interval.

    :param checkpoint: see :func:`load_checkpoint`
    :param algo_class: the algorithm class
    :param env: the training env, built as the run built it
    :param total_timesteps: the run's total number of steps
    :param callback: callbacks, as for ``learn`` (those that keep state, e.g. :class:`LexEvalCallback`, continue it)
    :param load_kwargs: passed to ``algo_class.load``
    :param learn_kwargs: more ``learn`` arguments
    :return: the model, trained to ``total_timesteps``
    """
    model = load_checkpoint(checkpoint, algo_class, env, **(load_kwargs or {}))
    return resume_learning(model, total_timesteps, callback=callback, **learn_kwargs)

"""
Checkpoints a run can be resumed from, and the resume itself:

- :class:`ResumableCheckpointCallback`: SB3's ``CheckpointCallback`` that writes every file atomically, the replay
  buffer and VecNormalize statistics by default, so that a killed run resumes from its last checkpoint;
- :func:`latest_checkpoint`, :func:`load_checkpoint`, :func:`resume_learning`, :func:`resume`: continue a run
  (timestep count, exploration schedule, episode count, TensorBoard curves) from its last checkpoint.
"""

import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

__all__ = [
    "Checkpoint",
    "ResumableCheckpointCallback",
    "latest_checkpoint",
    "load_checkpoint",
    "resume",
    "resume_learning",
]

SelfAlgorithm = TypeVar("SelfAlgorithm", bound=BaseAlgorithm)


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

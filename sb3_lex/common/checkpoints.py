"""
Checkpoints a run can be resumed from, and the resume itself:

- :class:`ResumableCheckpointCallback`: SB3's ``CheckpointCallback`` that writes every file atomically, the replay
  buffer and VecNormalize statistics by default, so that a killed run resumes from its last checkpoint;
- :func:`latest_checkpoint`, :func:`load_checkpoint`, :func:`resume_learning`, :func:`resume`: continue a run
  (timestep count, exploration schedule, episode count, TensorBoard curves) from its last checkpoint.

A run killed after its checkpoint at step S and resumed from it is the run that was never killed:

- the TensorBoard writer is flushed before a checkpoint is written, so everything logged up to S is on disk;
- on resume, the event files of the TensorBoard run it continues are cut at S (what the killed attempt logged after
  S is dropped, see :func:`~sb3_lex.common.event_files.truncate_event_files`) and the new writer has
  ``purge_step=S + 1`` (a TensorBoard that is running drops those values too);
- each checkpoint has a *resume state* (``<prefix>_resume_state_<steps>_steps.pkl``): the random generators
  (Python, numpy, torch, the action space's), the training envs (each sub-env of a ``DummyVecEnv``, pickled, with
  its ``Monitor`` counters) and the model's last observation, the logger's values not yet written, and the state of
  the callbacks that keep one (:class:`~sb3_lex.common.callbacks.RewardComponentsCallback`'s running means,
  :class:`~sb3_lex.evaluation.LexEvalCallback`'s evaluation env). Restored, the resumed run draws the same random
  numbers as the uninterrupted one, so a run on CPU gives the same curves. Envs that do not pickle faithfully
  (gymnasium's MuJoCo envs, whose ``EzPickle`` rebuilds a fresh env; a wrapper holding local functions, such as
  :class:`~sb3_lex.MultiObjectiveReward`) restart at S with a new episode: the curves after S are then another draw
  of the same run, and the episode under way at S is lost (the others are kept);
- callbacks that count calls (checkpoints, evaluations) count from S, so they fall on the same steps.
"""

import inspect
import io
import os
import pickle
import random
import re
import weakref
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EventCallback
from stable_baselines3.common.logger import Logger, TensorBoardOutputFormat, configure
from stable_baselines3.common.monitor import Monitor, ResultsWriter
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.utils import get_latest_run_id
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper, VecNormalize
from torch.utils.tensorboard import SummaryWriter

from sb3_lex.common.event_files import TruncatedEventFile, truncate_event_files

__all__ = [
    "CHECKPOINT_PREFIX",
    "RESUME_STATE",
    "Checkpoint",
    "CheckpointChoice",
    "ContinuedTensorBoardOutputFormat",
    "ResumableCheckpointCallback",
    "checkpoint_problem",
    "choose_checkpoint",
    "continue_tensorboard_run",
    "env_states",
    "latest_checkpoint",
    "load_checkpoint",
    "load_resume_state",
    "restore_env_states",
    "resume",
    "resume_learning",
    "saved_num_timesteps",
    "truncate_monitor_file",
]

#: the kind of a checkpoint's resume state in its file name (``<prefix>_resume_state_<steps>_steps.pkl``)
RESUME_STATE = "resume_state_"
#: the companions of a checkpoint that are pruned with it (the newest ``keep_replay_buffers`` are kept)
_PRUNED_COMPANIONS = ("replay_buffer_", RESUME_STATE)
#: resume states loaded with a model, applied by resume_learning (kept beside the model, never saved with it)
_PENDING: "weakref.WeakKeyDictionary[BaseAlgorithm, dict[str, Any]]" = weakref.WeakKeyDictionary()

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
    ``<name_prefix>_vecnormalize_<steps>_steps.pkl``, ``<name_prefix>_resume_state_<steps>_steps.pkl``;
    :func:`latest_checkpoint` finds the newest.

    :param save_freq: save every ``save_freq`` calls (env steps of a single env)
    :param save_path: the checkpoint folder
    :param name_prefix: the files' prefix
    :param save_replay_buffer: save the replay buffer too
    :param save_vecnormalize: save the VecNormalize statistics too (when the model has them)
    :param keep_replay_buffers: how many of the newest checkpoints keep their replay buffer and resume state (None:
        all); the older ones keep their zip and VecNormalize statistics
    :param save_resume_state: save the resume state too (random generators, envs, logger, callbacks; see the module's
        docstring), so that a resumed run is the run that was never killed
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
        save_resume_state: bool = True,
        verbose: int = 0,
    ) -> None:
        if isinstance(save_freq, bool) or not isinstance(save_freq, int) or save_freq < 1:
            raise ValueError(f"save_freq must be an int >= 1, got {save_freq!r}")
        if keep_replay_buffers is not None and (not isinstance(keep_replay_buffers, int) or keep_replay_buffers < 1):
            raise ValueError(f"keep_replay_buffers must be None or an int >= 1, got {keep_replay_buffers!r}")
        super().__init__(save_freq, save_path, name_prefix, save_replay_buffer, save_vecnormalize, verbose)
        self.keep_replay_buffers = keep_replay_buffers
        self.save_resume_state = save_resume_state
        self._last_saved_step: int | None = None
        self._due = False
        self._stop_requested = self._stopping = False

    def save_checkpoint(self, with_envs: bool = True) -> Path:
        """
        Write a checkpoint of the model now: the TensorBoard writer flushed first (what was logged up to now is on
        disk), then the replay buffer, the VecNormalize statistics, the resume state and, last, the model's zip;
        then the companions of the checkpoints that are no longer kept are removed.

        :param with_envs: save the training envs in the resume state (False: they restart when it is resumed)
        :return: the model's zip
        """
        model_path = self._checkpoint_path(extension="zip")
        for output in self.model.logger.output_formats:
            if isinstance(output, TensorBoardOutputFormat) and not getattr(output, "_is_closed", False):
                output.writer.flush()
        if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:
            _save_atomically(self.model.save_replay_buffer, self._checkpoint_path("replay_buffer_", extension="pkl"))
        vec_normalize = self.model.get_vec_normalize_env()
        if self.save_vecnormalize and vec_normalize is not None:
            _save_atomically(vec_normalize.save, self._checkpoint_path("vecnormalize_", extension="pkl"))
        if self.save_resume_state:
            state = capture_resume_state(self.model, self.locals.get("callback"), with_envs)
            _save_atomically(lambda path: _write_pickle(state, path), self._checkpoint_path(RESUME_STATE, extension="pkl"))
        _save_atomically(self.model.save, model_path)
        self._last_saved_step = self.num_timesteps
        self._prune()
        if self.verbose >= 2:
            print(f"Saved checkpoint {model_path}")
        return Path(model_path)

    def _prune(self) -> None:
        """
        Keep the replay buffers and resume states of the newest ``keep_replay_buffers`` complete checkpoints (zip
        written): a checkpoint is complete before the companions of an older one are removed, so a process killed
        while writing one leaves the newest complete checkpoint whole. Leftover temporary files are removed.
        """
        prefix = re.escape(self.name_prefix)
        zips = re.compile(rf"{prefix}_(\d+)_steps\.zip")
        companions = re.compile(rf"{prefix}_({'|'.join(_PRUNED_COMPANIONS)})(\d+)_steps\.pkl")
        entries = list(os.scandir(self.save_path))
        complete = sorted({int(match[1]) for entry in entries if (match := zips.fullmatch(entry.name))})
        kept = set(complete if self.keep_replay_buffers is None else complete[-self.keep_replay_buffers :])
        for entry in entries:
            match = companions.fullmatch(entry.name)
            stale = entry.name.startswith(self.name_prefix + "_") and entry.name.endswith(".tmp")
            if stale or (match is not None and self.keep_replay_buffers is not None and int(match[2]) not in kept):
                os.remove(entry.path)

    def _init_callback(self) -> None:
        super()._init_callback()
        # count calls from the model's step, as an uninterrupted run would have: checkpoints fall on the same steps
        self.n_calls = self.model.num_timesteps // max(1, self.model.n_envs)
        self._last_saved_step = self.model.num_timesteps if self.model.num_timesteps > 0 else None

    def request_stop(self) -> None:
        """
        End training cleanly (a stop signal): at the next rollout's start a checkpoint is written, everything in it
        belonging to the same step, and training ends at the step after it (that step is not kept, the checkpoint
        is the run's state).
        """
        self._stop_requested = True

    def _on_step(self) -> bool:
        if self._stopping:
            return False  # SB3 ends learn() before it stores this step: the checkpoint written before it stands
        # SB3 calls back before it stores the step's transition and updates its counters and epsilon: the checkpoint
        # waits for the next rollout's start, when the buffer, the episode count and epsilon all match num_timesteps
        if self.n_calls % self.save_freq == 0:
            self._due = True
        return True

    def _on_rollout_start(self) -> None:
        if self._due or self._stop_requested:
            self._due = False
            self.save_checkpoint()
            self._stopping = self._stop_requested

    def _on_training_end(self) -> None:
        if self._stopping or self._last_saved_step == self.num_timesteps:
            return
        # training ended inside a rollout (another callback stopped it): the last step's transition was not stored,
        # so the envs (one step further) are not saved with this checkpoint: they restart when it is resumed
        new_obs = self.locals.get("new_obs")
        self.save_checkpoint(with_envs=new_obs is None or new_obs is getattr(self.model, "_last_obs", None))


@dataclass(frozen=True)
class Checkpoint:
    """
    The files of one checkpoint written by :class:`ResumableCheckpointCallback` (or SB3's ``CheckpointCallback``).

    :param model_path: the model's zip
    :param num_timesteps: the step it was written at
    :param replay_buffer_path: its replay buffer, None when not saved
    :param vecnormalize_path: its VecNormalize statistics, None when not saved
    :param resume_state_path: its resume state, None when not saved
    """

    model_path: Path
    num_timesteps: int
    replay_buffer_path: Path | None = None
    vecnormalize_path: Path | None = None
    resume_state_path: Path | None = None


def latest_checkpoint(folder: str | os.PathLike, name_prefix: str = "model") -> Checkpoint | None:
    """
    The newest complete checkpoint of a folder: the zip with the most steps, with the replay buffer, VecNormalize
    statistics and resume state of the same step when they exist. Temporary files of a checkpoint being written are ignored.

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

    return Checkpoint(
        folder / f"{name_prefix}_{step}_steps.zip",
        step,
        existing("replay_buffer_"),
        existing("vecnormalize_"),
        existing(RESUME_STATE),
    )


#: the prefix of rl_zoo3's ``--save-freq`` checkpoints
CHECKPOINT_PREFIX = "rl_model"
#: the files that belong to a checkpoint besides its zip (``<prefix>_<kind><steps>_steps.pkl``)
COMPANIONS = {"replay_buffer_": "replay buffer", "vecnormalize_": "VecNormalize statistics", "resume_state_": "resume state"}


def _pickle_problem(path: Path) -> str | None:
    """A pickle that a kill or a copy cut short does not end with pickle's STOP opcode."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as file:
            file.seek(max(0, size - 1))
            last = file.read(1)
    except OSError as error:
        return f"cannot be read ({error.strerror})"
    return None if last == b"." else f"is cut short ({size} bytes: not a complete pickle)"


def checkpoint_problem(path: Path, steps: int, need_replay_buffer: bool = True) -> str | None:
    """
    Why a checkpoint cannot be resumed from, None when it can: its zip must be a readable archive (every member's
    CRC checked) holding the model's ``data``, and its replay buffer must be there and complete, as must its
    VecNormalize statistics and resume state when the run saves them (other checkpoints have theirs).

    :param path: the checkpoint's zip (``rl_model_<steps>_steps.zip``)
    :param steps: its step
    :param need_replay_buffer: whether a checkpoint without its replay buffer is refused (the benchmark's resume);
        without one, a resumed run starts with an empty buffer
    :return: the reason, naming the file
    """
    try:
        with zipfile.ZipFile(path) as archive:
            damaged, names = archive.testzip(), set(archive.namelist())
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as error:
        size = path.stat().st_size if path.exists() else 0
        return f"{path.name} is not a readable zip archive ({error}; {size} bytes)"
    if damaged is not None:
        return f"{path.name}: its member {damaged} fails its CRC check"
    if "data" not in names:
        return f"{path.name} holds no saved model (no 'data' member)"
    for kind, what in COMPANIONS.items():
        companion = path.with_name(f"{CHECKPOINT_PREFIX}_{kind}{steps}_steps.pkl")
        if not companion.is_file():
            others_keep_theirs = any(path.parent.glob(f"{CHECKPOINT_PREFIX}_{kind}*_steps.pkl"))
            if (kind == "replay_buffer_" and need_replay_buffer) or others_keep_theirs:
                kept = "was not kept (only the newest checkpoints keep theirs)" if kind != "vecnormalize_" else "is missing"
                return f"{path.name}: its {what} {companion.name} {kept}"
            continue
        problem = _pickle_problem(companion)
        if problem is not None:
            return f"{path.name}: its {what} {companion.name} {problem}"
    return None


@dataclass(frozen=True)
class CheckpointChoice:
    """
    The checkpoint a run resumes from, and the newer ones it could not.

    :param checkpoint: the newest checkpoint that can be resumed from (its zip and step), None when none can
    :param rejected: ``(zip, why)`` of every newer checkpoint, newest first
    """

    checkpoint: tuple[Path, int] | None
    rejected: tuple[tuple[Path, str], ...] = ()


def choose_checkpoint(run_folder: Path, need_replay_buffer: bool = True) -> CheckpointChoice:
    """
    :param run_folder: the run folder
    :param need_replay_buffer: see :func:`checkpoint_problem`
    :return: the newest checkpoint that :func:`checkpoint_problem` accepts, and why each newer one was not
    """
    candidates = []
    for path in run_folder.glob(f"{CHECKPOINT_PREFIX}_*_steps.zip"):
        steps = path.name[len(CHECKPOINT_PREFIX) + 1 : -len("_steps.zip")]
        if steps.isdigit():
            candidates.append((int(steps), path))
    rejected = []
    for steps, path in sorted(candidates, reverse=True):
        problem = checkpoint_problem(path, steps, need_replay_buffer)
        if problem is None:
            return CheckpointChoice((path, steps), tuple(rejected))
        rejected.append((path, problem))
    return CheckpointChoice(None, tuple(rejected))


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
    Load a checkpoint to continue training: the model on ``env``, its replay buffer, its VecNormalize statistics
    (``env`` is wrapped in ``VecNormalize`` with them; a ``VecNormalize`` env gets them in place of its own) and its
    resume state (applied by :func:`resume_learning`).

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
    if checkpoint.resume_state_path is not None:
        load_resume_state(model, checkpoint.resume_state_path)
    return model


def resume_learning(
    model: SelfAlgorithm, total_timesteps: int, callback: MaybeCallback = None, **learn_kwargs: Any
) -> SelfAlgorithm:
    """
    Continue ``model.learn`` up to ``total_timesteps`` in all: ``reset_num_timesteps=False`` and the remaining budget,
    so that SB3's ``_total_timesteps`` (``remaining + num_timesteps``) is the run's total and the linear exploration
    schedule, the learning-rate schedule, the episode count and the TensorBoard curves go on where they stopped.
    The TensorBoard run it continues is cut at ``num_timesteps`` (:func:`continue_tensorboard_run`) and the resume
    state loaded with the model (:func:`load_resume_state`) is restored.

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
    # the learn's own default (SB3's algorithms name their class; BinnedDQN's None stands for its class name)
    tb_log_name = learn_kwargs.get("tb_log_name") or inspect.signature(model.learn).parameters["tb_log_name"].default
    tb_log_name = tb_log_name or type(model).__name__
    configured = continue_tensorboard_run(model, tb_log_name) is not None
    state = _PENDING.pop(model, None)
    if state is not None:
        for note in restore_resume_state(model, state, callback):
            if model.verbose >= 1:
                print(f"Resuming at step {model.num_timesteps}: {note}")
    try:
        return model.learn(remaining, callback=callback, reset_num_timesteps=False, **learn_kwargs)
    finally:
        if configured:
            model._custom_logger = False  # a later learn() configures its own logger, as SB3 does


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


# --- the resume state ------------------------------------------------------------------------------------------------


def _write_pickle(content: Any, path: str) -> None:
    with open(path, "wb") as file:
        pickle.dump(content, file, protocol=pickle.HIGHEST_PROTOCOL)


def _none() -> None:
    return None


class _EnvPickler(pickle.Pickler):
    """pickle, with a ``Monitor``'s open results file left out (the resumed run's Monitor gets its own)."""

    def reducer_override(self, obj: Any) -> Any:
        if isinstance(obj, ResultsWriter):
            return _none, ()
        return NotImplemented


def _dumps_env(env: gym.Env) -> bytes:
    buffer = io.BytesIO()
    _EnvPickler(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(env)
    return buffer.getvalue()


def _dummy_vec_env(venv: Any) -> DummyVecEnv | None:
    while isinstance(venv, VecEnvWrapper):
        venv = venv.venv
    return venv if isinstance(venv, DummyVecEnv) else None


def _monitor(env: gym.Env) -> Monitor | None:
    while isinstance(env, gym.Wrapper):
        if isinstance(env, Monitor):
            return env
        env = env.env
    return None


def env_states(venv: VecEnv | None) -> dict[str, Any]:
    """
    The state of a vectorised env's sub-envs, to carry an env over a restart: each sub-env of a ``DummyVecEnv``
    pickled (a ``Monitor``'s open file left out) with the seeds and options of its next reset.

    :param venv: the env (``VecNormalize`` and other wrappers are looked through)
    :return: ``{"envs": [bytes, ...], "seeds": ..., "options": ...}``, or ``{"why": ...}`` when the envs cannot be
        carried over: not a ``DummyVecEnv`` (sub-processes), an env whose pickle rebuilds a fresh env (gymnasium's
        ``EzPickle``, e.g. the MuJoCo envs) or that does not pickle (a lambda in a wrapper, an open file)
    """
    dummy = _dummy_vec_env(venv)
    if dummy is None:
        return {"why": f"{type(venv).__name__} keeps its envs out of reach (only a DummyVecEnv's are saved)"}
    envs = []
    for env in dummy.envs:
        if isinstance(env.unwrapped, gym.utils.EzPickle):
            return {"why": f"{type(env.unwrapped).__name__} pickles as a fresh env (gymnasium's EzPickle), so it restarts"}
        try:
            envs.append(_dumps_env(env))
        except Exception as error:  # any env attribute may refuse pickling
            return {"why": f"{type(env.unwrapped).__name__} does not pickle ({type(error).__name__}: {error}), so it restarts"}
    return {"envs": envs, "seeds": list(dummy._seeds), "options": list(dummy._options)}


def restore_env_states(venv: VecEnv | None, saved: dict[str, Any]) -> str | None:
    """
    Put the sub-envs saved by :func:`env_states` in place of ``venv``'s: each restored sub-env's ``Monitor`` writes to
    the file of the one it replaces, which is closed without that file.

    :param venv: the freshly built env of the resumed run
    :param saved: what :func:`env_states` returned
    :return: None when restored, else why not
    """
    if "envs" not in saved:
        return saved.get("why", "the envs were not saved")
    dummy = _dummy_vec_env(venv)
    if dummy is None or len(dummy.envs) != len(saved["envs"]):
        return f"the envs were saved from {len(saved['envs'])} DummyVecEnv sub-envs, the run has {type(venv).__name__}"
    restored = [pickle.loads(data) for data in saved["envs"]]
    for index, env in enumerate(restored):
        fresh, fresh_monitor, monitor = dummy.envs[index], _monitor(dummy.envs[index]), _monitor(env)
        if monitor is not None and fresh_monitor is not None:
            monitor.results_writer, fresh_monitor.results_writer = fresh_monitor.results_writer, None
        fresh.close()
        dummy.envs[index] = env
    dummy._seeds, dummy._options = list(saved["seeds"]), list(saved["options"])
    return None


def _walk_callbacks(callback: Any) -> Iterator[BaseCallback]:
    if isinstance(callback, list | tuple):
        for item in callback:
            yield from _walk_callbacks(item)
    elif isinstance(callback, CallbackList):
        yield from _walk_callbacks(callback.callbacks)
    elif isinstance(callback, BaseCallback):
        yield callback
        if isinstance(callback, EventCallback) and callback.callback is not None:
            yield from _walk_callbacks(callback.callback)


def _stateful_callbacks(callback: Any) -> dict[str, Any]:
    """The callbacks that keep a resume state (``resume_state()`` / ``load_resume_state(state)``), by class and rank."""
    found: dict[str, Any] = {}
    for item in _walk_callbacks(callback):
        if callable(getattr(item, "resume_state", None)) and callable(getattr(item, "load_resume_state", None)):
            name = type(item).__qualname__
            rank = sum(key.split(":")[0] == name for key in found)
            found[f"{name}:{rank}"] = item
    return found


def capture_resume_state(model: BaseAlgorithm, callback: Any = None, with_envs: bool = True) -> dict[str, Any]:
    """
    What a checkpoint needs besides the model, its replay buffer and VecNormalize statistics for the resumed run to be
    the run that was never killed (see the module's docstring).

    :param model: the model being trained
    :param callback: its callbacks (a list, ``CallbackList`` or callback): those with ``resume_state()`` are saved
    :param with_envs: save the training envs (False: the model's last step was not stored, its envs are a step ahead)
    :return: the state (plain pickle: built-in types, numpy arrays and bytes)
    """
    logger = model.logger
    scalar = (int, float, str, np.number)
    cuda = th.cuda.is_available() and th.cuda.is_initialized()
    return {
        "format": 1,
        "num_timesteps": int(model.num_timesteps),
        "random": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": th.get_rng_state().numpy(),
        "cuda": [rng.numpy() for rng in th.cuda.get_rng_state_all()] if cuda else None,
        "action_space": model.action_space.np_random.bit_generator.state,
        "last": {
            "obs": getattr(model, "_last_obs", None),
            "episode_starts": getattr(model, "_last_episode_starts", None),
            "original_obs": getattr(model, "_last_original_obs", None),
        },
        "envs": env_states(model.env) if with_envs else {"why": "training ended inside a step that was not stored"},
        "logger": {
            "values": {key: value for key, value in logger.name_to_value.items() if isinstance(value, scalar)},
            "counts": dict(logger.name_to_count),
            "excluded": dict(logger.name_to_excluded),
        },
        "callbacks": {key: item.resume_state() for key, item in _stateful_callbacks(callback).items()},
    }


def load_resume_state(model: BaseAlgorithm, path: str | os.PathLike) -> None:
    """
    Load a checkpoint's resume state for ``model``; :func:`resume_learning` restores it (it is kept beside the model,
    never saved with it).

    :param model: the model loaded from the same checkpoint
    :param path: ``<prefix>_resume_state_<steps>_steps.pkl``
    :raises ValueError: when the state is of another step than the model
    """
    with open(path, "rb") as file:
        state = pickle.load(file)
    if state.get("num_timesteps") != model.num_timesteps:
        raise ValueError(
            f"{path} is the resume state of step {state.get('num_timesteps')}, but the model is at step {model.num_timesteps}"
        )
    _PENDING[model] = state


def restore_resume_state(model: BaseAlgorithm, state: dict[str, Any], callback: Any = None) -> list[str]:
    """
    Restore a state of :func:`capture_resume_state` into a model loaded from the same checkpoint, just before its
    training continues.

    :param model: the model
    :param state: the state
    :param callback: the callbacks the training continues with (those with ``load_resume_state`` get theirs)
    :return: what could not be restored (each a sentence), empty when everything was
    """
    notes = []
    why = restore_env_states(model.env, state["envs"])
    if why is None:
        # the envs go on where they were: no reset when learning starts
        model._last_obs = state["last"]["obs"]
        model._last_episode_starts = state["last"]["episode_starts"]
        model._last_original_obs = state["last"]["original_obs"]
    else:
        notes.append(f"the training env restarts with a new episode ({why})")
    random.setstate(state["random"])
    np.random.set_state(state["numpy"])
    th.set_rng_state(th.from_numpy(state["torch"]))
    if state.get("cuda") is not None and th.cuda.is_available():
        th.cuda.set_rng_state_all([th.from_numpy(s) for s in state["cuda"]])
    model.action_space.np_random.bit_generator.state = state["action_space"]
    logger = model.logger
    logger.name_to_value.update(state["logger"]["values"])
    logger.name_to_count.update(state["logger"]["counts"])
    logger.name_to_excluded.update(state["logger"]["excluded"])
    callbacks = _stateful_callbacks(callback)
    for key, saved in state["callbacks"].items():
        if key in callbacks:
            # a callback that follows the episodes under way drops them when the env restarts
            callbacks[key].load_resume_state({**saved, "env_restored": why is None})
        else:
            notes.append(f"no callback {key.split(':')[0]} to restore its state into")
    return notes


# --- continuing a TensorBoard run ------------------------------------------------------------------------------------


class ContinuedTensorBoardOutputFormat(TensorBoardOutputFormat):
    """
    SB3's TensorBoard output whose ``SummaryWriter`` has a ``purge_step``: TensorBoard drops what the folder's earlier
    event files hold at that step or later (the values an attempt that was killed logged after its checkpoint).

    :param folder: the TensorBoard run folder
    :param purge_step: the first step of the continued run (the checkpoint's step + 1)
    """

    def __init__(self, folder: str, purge_step: int) -> None:
        # SB3's __init__ opens SummaryWriter(folder) without a purge_step: open the writer here instead
        self.writer = SummaryWriter(log_dir=folder, purge_step=purge_step)
        self._is_closed = False


def continue_tensorboard_run(model: BaseAlgorithm, tb_log_name: str) -> list[TruncatedEventFile] | None:
    """
    Prepare the TensorBoard run that ``model.learn(..., reset_num_timesteps=False)`` continues (SB3's newest
    ``<tensorboard_log>/<tb_log_name>_<n>``): cut its event files at ``model.num_timesteps`` and give the model a
    logger whose writer has ``purge_step=num_timesteps + 1`` (the outputs SB3 would configure, otherwise the same).

    :param model: the model about to continue
    :param tb_log_name: the ``tb_log_name`` of its ``learn``
    :return: what was cut, None when the model logs no TensorBoard or has a logger of its own (left as it is)
    """
    if model.tensorboard_log is None or model._custom_logger:
        return None
    folder = os.path.join(model.tensorboard_log, f"{tb_log_name}_{get_latest_run_id(model.tensorboard_log, tb_log_name)}")
    truncated = truncate_event_files(folder, model.num_timesteps)
    logger: Logger = configure(folder, ["stdout"] if model.verbose >= 1 else [])
    logger.output_formats.append(ContinuedTensorBoardOutputFormat(folder, model.num_timesteps + 1))
    model.set_logger(logger)
    if model.verbose >= 1:
        print(f"Logging to {folder} (continued at step {model.num_timesteps})")
        for cut in truncated:
            what = "removed" if cut.removed else f"kept {cut.kept} records"
            damage = f", and what follows the damage ({cut.damage})" if cut.damage else ""
            print(f"  {cut.path.name}: dropped {cut.dropped} records after step {model.num_timesteps}{damage}; {what}")
    return truncated


# --- continuing a Monitor file ---------------------------------------------------------------------------------------


def truncate_monitor_file(path: str | os.PathLike, env_steps: int) -> tuple[int, int, float | None]:
    """
    Cut SB3's ``Monitor`` file (``<rank>.monitor.csv``) of an attempt that was killed at a checkpoint: keep the
    episodes that ended by ``env_steps`` steps of this env (the lengths ``l`` summed), drop the later ones and a line
    the kill cut short, so that the resumed run appends its episodes to the run's own.

    :param path: the Monitor file
    :param env_steps: the checkpoint's steps of this env (``num_timesteps // n_envs``)
    :return: the episodes kept, the lines dropped, and the ``t_start`` of the file's header (None when unreadable)
    """
    import csv
    import json

    path = Path(path)
    lines = path.read_text().splitlines(keepends=True)
    if len(lines) < 2 or not lines[0].startswith("#"):
        return 0, 0, None
    try:
        t_start = float(json.loads(lines[0][1:])["t_start"])
    except (ValueError, KeyError, TypeError):
        t_start = None
    columns = next(csv.reader([lines[1]]))
    if "l" not in columns:
        return 0, 0, t_start
    length_column, kept, total = columns.index("l"), lines[:2], 0
    for line in lines[2:]:
        row = next(csv.reader([line]), [])
        if not line.endswith("\n") or len(row) != len(columns):
            break  # a line the kill cut short
        try:
            total += int(float(row[length_column]))
        except ValueError:
            break
        if total > env_steps:
            break
        kept.append(line)
    dropped = len(lines) - len(kept)
    if dropped:
        _save_atomically(lambda temporary: Path(temporary).write_text("".join(kept)), str(path))
    return len(kept) - 2, dropped, t_start


def saved_num_timesteps(model_path: str | os.PathLike) -> int:
    """
    :param model_path: a model's zip (SB3's ``save``)
    :return: its ``num_timesteps`` (read from the zip's ``data``, without loading the model)
    """
    import json
    import zipfile

    with zipfile.ZipFile(model_path) as archive:
        return int(json.loads(archive.read("data"))["num_timesteps"])

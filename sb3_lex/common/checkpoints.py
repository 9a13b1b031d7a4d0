"""
Checkpoints a run can be resumed from, and the resume itself:

- :class:`ResumableCheckpointCallback`: SB3's ``CheckpointCallback`` that writes every file atomically, the replay
  buffer and VecNormalize statistics by default, so that a killed run resumes from its last checkpoint;
- one naming rule, SB3's (:func:`checkpoint_file`, :func:`parse_checkpoint_file`: ``<prefix>_<steps>_steps.zip`` and
  its companions ``<prefix>_<kind><steps>_steps.pkl``), and one finder, :func:`choose_checkpoint` (the newest
  checkpoint that can be resumed from; :func:`latest_checkpoint`: the newest, unchecked), which ``sb3-lex train
  --resume``, the benchmark's resume and ``-i`` share;
- :func:`load_checkpoint`, :func:`resume_learning`, :func:`resume`: continue a run (timestep count, exploration
  schedule, episode count, TensorBoard curves) from its last checkpoint.

A run killed after its checkpoint at step S and resumed from it is the run that was never killed:

- the TensorBoard writer is flushed before a checkpoint is written, so everything logged up to S is on disk;
- on resume, the event files of the TensorBoard run it continues are cut at S and the new writer has
  ``purge_step=S + 1`` (:mod:`sb3_lex.common.continued_logs`, which also cuts a continued ``Monitor`` file);
- each checkpoint has a *resume state* (``<prefix>_resume_state_<steps>_steps.pkl``, :mod:`sb3_lex.common.resume_state`):
  the random generators, the training envs and the model's last observation, the logger's values not yet written,
  and the state of the callbacks that keep one. Restored, the resumed run draws the same random numbers as the
  uninterrupted one, so a run on CPU gives the same curves. Envs that do not pickle faithfully (gymnasium's MuJoCo
  envs; a wrapper holding local functions, such as :class:`~sb3_lex.MultiObjectiveReward`) restart at S with a new
  episode: the curves after S are then another draw of the same run, and the episode under way at S is lost (the
  others are kept);
- callbacks that count calls (checkpoints, evaluations) count from S, so they fall on the same steps.

The names of :mod:`~sb3_lex.common.resume_state` and :mod:`~sb3_lex.common.continued_logs` that lived here are still
importable from here.
"""

import inspect
import os
import re
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.logger import TensorBoardOutputFormat
from stable_baselines3.common.type_aliases import MaybeCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

# the names that lived here before the resume state and the continued logs had their own modules
from sb3_lex.common.continued_logs import ContinuedTensorBoardOutputFormat as ContinuedTensorBoardOutputFormat
from sb3_lex.common.continued_logs import continue_tensorboard_run
from sb3_lex.common.continued_logs import saved_num_timesteps as saved_num_timesteps
from sb3_lex.common.continued_logs import truncate_monitor_file as truncate_monitor_file
from sb3_lex.common.resume_state import capture_resume_state as capture_resume_state
from sb3_lex.common.resume_state import env_states as env_states
from sb3_lex.common.resume_state import load_resume_state, restore_resume_state, take_resume_state, write_resume_state
from sb3_lex.common.resume_state import restore_env_states as restore_env_states

__all__ = [
    "CHECKPOINT_PREFIX",
    "COMPANIONS",
    "RESUME_STATE",
    "Checkpoint",
    "CheckpointChoice",
    "ResumableCheckpointCallback",
    "checkpoint_file",
    "checkpoint_problem",
    "choose_checkpoint",
    "glob_escape",
    "latest_checkpoint",
    "load_checkpoint",
    "parse_checkpoint_file",
    "resume",
    "resume_learning",
]

#: the prefix of rl_zoo3's ``--save-freq`` checkpoints
CHECKPOINT_PREFIX = "rl_model"
#: the kind of a checkpoint's resume state in its file name (``<prefix>_resume_state_<steps>_steps.pkl``)
RESUME_STATE = "resume_state_"
#: the files that belong to a checkpoint besides its zip (``<prefix>_<kind><steps>_steps.pkl``), by kind
COMPANIONS = {"replay_buffer_": "replay buffer", "vecnormalize_": "VecNormalize statistics", RESUME_STATE: "resume state"}
#: the companions of a checkpoint that are pruned with it (the newest ``keep_replay_buffers`` are kept)
_PRUNED_COMPANIONS = ("replay_buffer_", RESUME_STATE)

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
            _save_atomically(lambda path: write_resume_state(state, path), self._checkpoint_path(RESUME_STATE, "pkl"))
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
        entries = list(os.scandir(self.save_path))
        complete = sorted(step for entry in entries if (step := _checkpoint_step(entry.name, self.name_prefix)) is not None)
        kept = set(complete if self.keep_replay_buffers is None else complete[-self.keep_replay_buffers :])
        for entry in entries:
            stale = entry.name.startswith(self.name_prefix + "_") and entry.name.endswith(".tmp")
            steps = [_checkpoint_step(entry.name, self.name_prefix, kind) for kind in _PRUNED_COMPANIONS]
            pruned = self.keep_replay_buffers is not None and any(step is not None and step not in kept for step in steps)
            if stale or pruned:
                os.remove(entry.path)

    def _checkpoint_path(self, checkpoint_type: str = "", extension: str = "") -> str:
        # SB3's name, made by the package's one rule (the extension follows from the kind: zip or pkl)
        return os.path.join(self.save_path, checkpoint_file(self.name_prefix, self.num_timesteps, checkpoint_type))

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

    @classmethod
    def from_zip(cls, model_path: str | os.PathLike) -> "Checkpoint | None":
        """
        :param model_path: a checkpoint's zip (``<prefix>_<steps>_steps.zip``)
        :return: the checkpoint, with the companions of the same prefix and step that exist; None when the file's name
            is not a checkpoint's
        """
        path = Path(model_path)
        parsed = parse_checkpoint_file(path.name)
        if parsed is None:
            return None
        prefix, steps = parsed

        def existing(kind: str) -> Path | None:
            companion = path.with_name(checkpoint_file(prefix, steps, kind))
            return companion if companion.is_file() else None

        return cls(path, steps, existing("replay_buffer_"), existing("vecnormalize_"), existing(RESUME_STATE))


# --- the one naming rule ---------------------------------------------------------------------------------------------


def checkpoint_file(prefix: str, steps: int | str, kind: str = "") -> str:
    """
    The name of a checkpoint's file, SB3's: ``<prefix>_<steps>_steps.zip`` for the model, ``<prefix>_<kind><steps>_steps.pkl``
    for a companion.

    :param prefix: the checkpoints' prefix (``rl_model`` for rl_zoo3's, ``model`` by default)
    :param steps: the step (or a glob pattern such as ``"*"``)
    :param kind: ``""`` for the model's zip, else a key of :data:`COMPANIONS` (``"replay_buffer_"``, ...)
    :return: the file name
    """
    return f"{prefix}_{kind}{steps}_steps.{'pkl' if kind else 'zip'}"


def parse_checkpoint_file(name: str, prefix: str | None = None, kind: str = "") -> tuple[str, int] | None:
    """
    The inverse of :func:`checkpoint_file`.

    :param name: a file name
    :param prefix: the prefix it must have; None: any (the longest that leaves ``_<steps>_steps``)
    :param kind: see :func:`checkpoint_file`
    :return: its prefix and step, None when it is not the name of a checkpoint's file of that prefix and kind
    """
    prefix_pattern = "(.+)" if prefix is None else f"({re.escape(prefix)})"
    extension = "pkl" if kind else "zip"
    match = re.fullmatch(rf"{prefix_pattern}_{re.escape(kind)}(\d+)_steps\.{extension}", name)
    return None if match is None else (match[1], int(match[2]))


def _checkpoint_step(name: str, prefix: str, kind: str = "") -> int | None:
    """:return: the step of a checkpoint's file named ``name`` (see :func:`parse_checkpoint_file`), None for another file"""
    parsed = parse_checkpoint_file(name, prefix, kind)
    return None if parsed is None else parsed[1]


def glob_escape(text: str) -> str:
    """:return: ``text`` with the glob pattern characters ``* ? [`` taken literally"""
    return re.sub(r"([*?\[])", r"[\1]", text)


# --- finding the checkpoint to resume from ---------------------------------------------------------------------------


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

    :param path: the checkpoint's zip (``<prefix>_<steps>_steps.zip``, e.g. ``rl_model_1000_steps.zip``)
    :param steps: its step
    :param need_replay_buffer: whether a checkpoint without its replay buffer is refused (the benchmark's resume);
        without one, a resumed run starts with an empty buffer
    :return: the reason, naming the file
    """
    path = Path(path)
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
    parsed = parse_checkpoint_file(path.name)
    prefix = CHECKPOINT_PREFIX if parsed is None else parsed[0]
    for kind, what in COMPANIONS.items():
        companion = path.with_name(checkpoint_file(prefix, steps, kind))
        if not companion.is_file():
            others_keep_theirs = any(path.parent.glob(checkpoint_file(glob_escape(prefix), "*", kind)))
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


def choose_checkpoint(
    folder: str | os.PathLike,
    need_replay_buffer: bool = True,
    *,
    name_prefix: str = CHECKPOINT_PREFIX,
    check: bool = True,
) -> CheckpointChoice:
    """
    The package's one finder of checkpoints (``--resume``, the benchmark's resume, :func:`latest_checkpoint`): the
    zips ``<name_prefix>_<steps>_steps.zip`` of a folder, newest first, and the first that can be resumed from.
    Temporary files of a checkpoint being written (``.tmp``) are not checkpoints.

    :param folder: a checkpoint folder, or a run folder with a ``checkpoints/`` folder (looked in when the folder
        itself has no checkpoint)
    :param need_replay_buffer: see :func:`checkpoint_problem`
    :param name_prefix: the files' prefix (rl_zoo3's ``rl_model`` by default)
    :param check: refuse a checkpoint that :func:`checkpoint_problem` finds fault with; False: the newest zip, unchecked
    :return: the checkpoint, and why each newer one was not taken
    """
    folder = Path(folder)

    def candidates(where: Path) -> list[tuple[int, Path]]:
        steps = ((_checkpoint_step(path.name, name_prefix), path) for path in where.glob("*.zip"))
        return sorted(((step, path) for step, path in steps if step is not None), reverse=True)

    found = candidates(folder)
    if not found and (folder / "checkpoints").is_dir():
        found = candidates(folder / "checkpoints")
    rejected = []
    for steps, path in found:
        problem = checkpoint_problem(path, steps, need_replay_buffer) if check else None
        if problem is None:
            return CheckpointChoice((path, steps), tuple(rejected))
        rejected.append((path, problem))
    return CheckpointChoice(None, tuple(rejected))


def latest_checkpoint(folder: str | os.PathLike, name_prefix: str = "model") -> Checkpoint | None:
    """
    The newest checkpoint of a folder (:func:`choose_checkpoint` unchecked): the zip with the most steps, with the
    replay buffer, VecNormalize statistics and resume state of the same step when they exist.

    :param folder: a checkpoint folder, or a run folder with a ``checkpoints/`` folder
    :param name_prefix: the files' prefix (the callback's ``model`` by default; rl_zoo3's runs: ``rl_model``)
    :return: the checkpoint, None when there is none
    """
    choice = choose_checkpoint(folder, name_prefix=name_prefix, check=False)
    return None if choice.checkpoint is None else Checkpoint.from_zip(choice.checkpoint[0])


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
    state = take_resume_state(model)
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

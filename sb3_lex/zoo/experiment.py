"""
The experiment manager of ``sb3-lex train``: rl_zoo3's ``ExperimentManager`` with

- hyperparameters checked before anything is written (unknown key, wrapper or callback: an error naming the key
  and the file), and a run folder removed again when setting the run up fails, so nothing half-written is left;
- ``-i MODEL -n N`` that *continues* a run for N more steps, as rl_zoo3's ``-i`` and SB3's
  ``learn(N, reset_num_timesteps=False)``: the timestep count, the exploration and learning-rate schedules (in env
  steps of the run's original plan), the episode count and the TensorBoard curve go on; the replay buffer and
  VecNormalize statistics of a checkpoint are restored when they were saved (``--save-replay-buffer``);
- ``--resume RUN`` (``resume=True``, in the run's own folder) that finishes an interrupted run's planned budget
  from its newest checkpoint: the command is the one recorded in ``run.json``, and ``-n`` is the run's total;
- TensorBoard events inside the run folder by default, and the run record ``run.json`` at its root;
- ``n_bins`` in the Optuna search (a setting of the ``MultiDiscreteToBox`` env wrapper).

The hyperparameter checks are :mod:`sb3_lex.zoo.hyperparams_checks`.
"""

import copy
import os
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import optuna
from rl_zoo3.callbacks import SaveVecNormalizeCallback
from rl_zoo3.exp_manager import ExperimentManager
from rl_zoo3.utils import ALGOS
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import ProgressBarCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from sb3_lex.common.callbacks import RunRecordCallback
from sb3_lex.common.checkpoints import (
    CHECKPOINT_PREFIX,
    Checkpoint,
    ResumableCheckpointCallback,
    checkpoint_file,
    glob_escape,
    load_resume_state,
    parse_checkpoint_file,
    resume_learning,
    saved_num_timesteps,
    truncate_monitor_file,
)
from sb3_lex.common.errors import CommandError
from sb3_lex.common.naming import make_run_record, write_run_record
from sb3_lex.common.vec_normalize import FastVecNormalize
from sb3_lex.evaluation.callbacks import LexEvalCallback
from sb3_lex.zoo.hyperparams_checks import EVAL_NAMESPACE, ZOO_KEYS, check_hyperparams, check_params_types, wrapper_entries
from sb3_lex.zoo.hyperparams_files import HyperparameterError
from sb3_lex.zoo.samplers import N_BINS_APPLIES

BOX_WRAPPER = "MultiDiscreteToBox"
OBJECTIVES_WRAPPER = "MultiObjectiveReward"


def with_n_bins(env_wrapper: Any, n_bins: int) -> list[Any]:
    """
    :param env_wrapper: an ``env_wrapper`` value with a ``MultiDiscreteToBox`` entry
    :param n_bins: the bins per dimension to give it
    :return: a copy with that entry's ``n_bins`` replaced
    """
    entries = []
    for name, kwargs in wrapper_entries(env_wrapper, "env_wrapper", "env_wrapper"):
        if name.rsplit(".", 1)[-1] == BOX_WRAPPER:
            kwargs = {**kwargs, "n_bins": n_bins}
        entries.append({name: kwargs} if kwargs else name)
    return entries


def wrapper_kwargs(env_wrapper: Any, class_name: str) -> dict[str, Any] | None:
    """:return: the kwargs of the ``env_wrapper`` entry whose class is ``class_name``, None when there is none"""
    if env_wrapper is None:
        return None
    for name, kwargs in wrapper_entries(env_wrapper, "env_wrapper", "env_wrapper"):
        if name.rsplit(".", 1)[-1] == class_name:
            return kwargs
    return None


class ContinuedSchedule:
    """
    A schedule of a run's original plan, evaluated at the absolute env step, for a continued run: SB3 evaluates
    schedules at ``progress_remaining = 1 - num_timesteps / total_timesteps`` of the *current* ``learn`` call, so
    after ``learn(..., reset_num_timesteps=False)`` a plain schedule would stretch over the new total.

    :param schedule: the original schedule (a function of the progress remaining)
    :param planned_timesteps: the original plan's total timesteps
    :param total_timesteps: the total timesteps of the continued ``learn`` call
    """

    def __init__(self, schedule: Callable[[float], float], planned_timesteps: int, total_timesteps: int) -> None:
        self.schedule = schedule
        self.planned_timesteps = planned_timesteps
        self.total_timesteps = total_timesteps

    def __call__(self, progress_remaining: float) -> float:
        step = (1.0 - progress_remaining) * self.total_timesteps
        return self.schedule(max(0.0, 1.0 - step / self.planned_timesteps))

    def __repr__(self) -> str:
        return f"ContinuedSchedule({self.schedule!r}, planned_timesteps={self.planned_timesteps})"


def continue_schedules(model: BaseAlgorithm, total_timesteps: int) -> None:
    """
    Make a loaded model's exploration and learning-rate schedules continue in env steps of its original plan
    (kept as ``model.planned_timesteps`` across continuations).

    :param model: a model loaded from a checkpoint or a finished run
    :param total_timesteps: the run's new total budget (``num_timesteps`` included)
    """
    planned = getattr(model, "planned_timesteps", None) or model._total_timesteps or total_timesteps
    model.planned_timesteps = int(planned)
    for name in ("exploration_schedule", "lr_schedule"):
        schedule = getattr(model, name, None)
        if callable(schedule):
            setattr(model, name, ContinuedSchedule(schedule, model.planned_timesteps, total_timesteps))


class LexExperimentManager(ExperimentManager):
    """
    rl_zoo3's ``ExperimentManager`` for ``sb3-lex train`` (see the module's docstring).

    :param args: the parsed command line (as rl_zoo3's)
    :param grid_point: hyperparameters to use instead of the config file's entry (a grid point), with its name
    :param run_folder: train in this folder instead of rl_zoo3's ``<log folder>/<algo>/<env>_<n>`` (a run resumed
        in place)
    :param resume: ``-n`` is the run's total budget, steps already done included (``--resume``), instead of the
        steps to train now (``-i``)
    :param command: the arguments of ``sb3-lex train`` that plan this run (recorded in ``run.json`` for ``--resume``)
    :param kwargs: every argument of rl_zoo3's ``ExperimentManager``
    """

    def __init__(
        self,
        *args: Any,
        grid_point: tuple[str, dict[str, Any]] | None = None,
        run_folder: str | os.PathLike | None = None,
        resume: bool = False,
        command: list[str] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, **kwargs)
        if run_folder is not None:
            zoo_save_path = self.save_path
            self.save_path = str(run_folder)
            self.params_path = f"{self.save_path}/{self.env_name}"
            if self.tensorboard_log == zoo_save_path:
                self.tensorboard_log = self.save_path
        self.resume = resume
        self.command = command
        self.grid_point = grid_point
        self.source = f"{grid_point[0]!r} of {self.config}" if grid_point else f"{self.config} [{self.env_name.gym_id}]"
        self.env_wrapper_spec: Any = None
        self._trial: optuna.Trial | None = None
        self._run_extra: dict[str, Any] = {}
        if self.tensorboard_log is None and not self.optimize_hyperparameters:
            # The contract of the package's runs: TensorBoard events inside the run folder
            self.tensorboard_log = self.save_path

    # --- reading and checking ------------------------------------------------------------------------------------
    @property
    def _params_source(self) -> str:
        return f"-params of sb3-lex train --algo {self.algo}"

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        if self.grid_point is not None:
            if self.custom_hyperparams:
                check_params_types(self.algo, self.custom_hyperparams, self._params_source)
            hyperparams = copy.deepcopy(self.grid_point[1])
            hyperparams.update(self.custom_hyperparams or {})
            if self.env_kwargs:
                hyperparams["env_kwargs"] = self.env_kwargs
            saved = dict(sorted(hyperparams.items()))
        else:
            if self.custom_hyperparams:
                # -params keys are checked with the file's, but name their own source
                check_hyperparams(self.algo, {"n_timesteps": 0, **self.custom_hyperparams}, self._params_source)
                check_params_types(self.algo, self.custom_hyperparams, self._params_source)
            if not Path(self.config).is_file() and self.config.endswith((".yml", ".yaml")):
                raise HyperparameterError(f"The hyperparameter file {self.config} does not exist")
            hyperparams, saved = super().read_hyperparameters()
        if self.storage and self.study_name and self.trial_id:  # the condition under which rl_zoo3 loads the trial
            n_bins = self.load_trial(self.storage, self.study_name, self.trial_id, convert=False).get("n_bins")
            if n_bins is not None and wrapper_kwargs(hyperparams.get("env_wrapper"), BOX_WRAPPER) is not None:
                hyperparams["env_wrapper"] = saved["env_wrapper"] = with_n_bins(hyperparams["env_wrapper"], n_bins)
        check_hyperparams(self.algo, hyperparams, self.source)
        return hyperparams, saved

    def _preprocess_hyperparams(self, hyperparams: dict[str, Any]) -> tuple[dict[str, Any], Any, Any, Any]:
        self.env_wrapper_spec = copy.deepcopy(hyperparams.get("env_wrapper"))
        self._run_extra = {"n_timesteps": self.n_timesteps if self.n_timesteps > 0 else hyperparams["n_timesteps"]}
        return super()._preprocess_hyperparams(hyperparams)

    # --- setting up, with nothing half-written left on failure ---------------------------------------------------
    def setup_experiment(self) -> tuple[BaseAlgorithm, dict[str, Any]] | None:
        created = [Path(path) for path in (self.log_path, self.save_path) if not Path(path).exists()]
        try:
            results = super().setup_experiment()
            if results is None:  # -optimize: the trials write no run folder
                shutil.rmtree(self.save_path, ignore_errors=True)
            else:
                record = self.run_record(results[0], results[1])
                write_run_record(self.save_path, record)  # already at setup: the folder is never without it
                self.callbacks.append(RunRecordCallback(self.save_path, record))  # rewritten at start, with HParams
            return results
        except BaseException as error:
            for path in reversed(created):
                if path == Path(self.save_path):
                    shutil.rmtree(path, ignore_errors=True)
                elif path.is_dir() and not any(path.iterdir()):
                    path.rmdir()
            if isinstance(error, HyperparameterError | CommandError) or not isinstance(error, Exception):
                raise
            given = ""
            if self.custom_hyperparams:
                values = ", ".join(f"{key}={value!r}" for key, value in self.custom_hyperparams.items())
                text = str(error)
                suspects = [key for key, value in self.custom_hyperparams.items() if key in text or repr(value) in text]
                given = f" and the -params values {values}"
                if suspects:
                    given += f" (the error names -params {', '.join(suspects)})"
            raise HyperparameterError(
                f"Could not set up {self.algo} on {self.env_name.gym_id} with the hyperparameters of {self.source}"
                f"{given}: {type(error).__name__}: {error}"
            ) from error

    def create_callbacks(self) -> None:
        """
        rl_zoo3's callbacks, built from the package's: :class:`~sb3_lex.common.checkpoints.ResumableCheckpointCallback`
        (``--save-freq``; atomic files, with the VecNormalize statistics and, with ``--save-replay-buffer``, the
        replay buffer, so that ``-i`` continues from a checkpoint) and :class:`~sb3_lex.evaluation.callbacks.LexEvalCallback`
        (``--eval-freq``; also the components and objectives; the best model lexicographically for LexDQN, by the
        scalar reward it learns from otherwise).
        """
        if self.show_progress:
            self.callbacks.append(ProgressBarCallback())
        if self.save_freq > 0:
            self.save_freq = max(self.save_freq // self.n_envs, 1)
            self.callbacks.append(
                ResumableCheckpointCallback(
                    save_freq=self.save_freq,
                    save_path=self.save_path,
                    name_prefix=CHECKPOINT_PREFIX,
                    save_replay_buffer=self.save_replay_buffer,
                    save_vecnormalize=True,
                    keep_replay_buffers=1,
                    verbose=1,
                )
            )
        if self.eval_freq > 0 and not self.optimize_hyperparameters:
            self.eval_freq = max(self.eval_freq // self.n_envs, 1)
            if self.verbose > 0:
                print("Creating test environment")
            self.callbacks.append(
                LexEvalCallback(
                    self.create_envs(self.n_eval_envs, eval_env=True),
                    callback_on_new_best=SaveVecNormalizeCallback(save_freq=1, save_path=self.params_path),
                    best_model_save_path=self.save_path,
                    n_eval_episodes=self.n_eval_episodes,
                    log_path=self.save_path,
                    eval_freq=self.eval_freq,
                    deterministic=self.deterministic_eval,
                )
            )

    # --- continuing a run ----------------------------------------------------------------------------------------
    @property
    def _checkpoint(self) -> Checkpoint | None:
        """The checkpoint ``-i`` names (its companions that exist), None when ``-i`` is not a checkpoint's zip."""
        return Checkpoint.from_zip(self.trained_agent) if self.continue_training else None

    def _maybe_normalize(self, env: VecEnv, eval_env: bool) -> VecEnv:
        checkpoint = self._checkpoint
        stats = None if checkpoint is None else checkpoint.vecnormalize_path
        if stats is None:
            saved_stats = os.path.join(os.path.dirname(self.trained_agent), self.env_name, "vecnormalize.pkl")
            if not self.normalize or os.path.exists(saved_stats):
                return super()._maybe_normalize(env, eval_env)
            # rl_zoo3's new VecNormalize, as FastVecNormalize (the same statistics, less work per step)
            kwargs = dict(self.normalize_kwargs)
            if eval_env:
                kwargs.update(norm_reward=False, training=False)
            if self.verbose > 0:
                print(f"Normalization activated: {kwargs}")
            return FastVecNormalize(env, **kwargs)
        print(f"Loading the checkpoint's VecNormalize stats {stats}")
        env = VecNormalize.load(str(stats), env)
        if eval_env:
            env.training = False
            env.norm_reward = False
        return env

    def _continued_in_place(self) -> list[Path]:
        """The Monitor files of the run folder that a continued run (``-i``) goes on writing (the benchmark's resume)."""
        if not self.continue_training:
            return []
        return [Path(self.save_path) / f"{rank}.monitor.csv" for rank in range(self.n_envs)]

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        """
        rl_zoo3's envs; a continued run whose Monitor files are already in the run folder (a run resumed in place)
        appends to them, after dropping the episodes the killed attempt logged after its checkpoint, and goes on
        with their ``t_start``. With ``-optimize``, a trial's ``n_bins`` is set on its ``MultiDiscreteToBox``.
        """
        files = [] if eval_env or no_log else [path for path in self._continued_in_place() if path.is_file()]
        if not files:
            return self._create_envs(n_envs, eval_env, no_log)
        steps = saved_num_timesteps(self.trained_agent) // max(1, n_envs)
        starts = []
        for path in files:
            kept, dropped, t_start = truncate_monitor_file(path, steps)
            starts.append(t_start)
            after = f", {dropped} lines after it dropped" if dropped else ""
            print(f"Continuing {path.name}: {kept} episodes up to its step {steps}{after}")
        original = self.monitor_kwargs
        self.monitor_kwargs = {**original, "override_existing": False}
        try:
            env = self._create_envs(n_envs, eval_env, no_log)
        finally:
            self.monitor_kwargs = original
        dummy = env
        while hasattr(dummy, "venv"):
            dummy = dummy.venv
        for sub_env, t_start in zip(getattr(dummy, "envs", []), starts, strict=False):
            while sub_env is not None and t_start is not None:
                if isinstance(sub_env, Monitor):
                    sub_env.t_start = t_start  # the 't' column goes on from the run's start
                    break
                sub_env = getattr(sub_env, "env", None)
        return env

    def _load_pretrained_agent(self, hyperparams: dict[str, Any], env: VecEnv) -> BaseAlgorithm:
        """
        rl_zoo3's loading of ``-i``, with the replay buffer that belongs to the model: a checkpoint's own
        (``rl_model_replay_buffer_<steps>_steps.pkl``), never the run's final ``replay_buffer.pkl`` beside it.
        """
        print("Loading pretrained agent")
        hyperparams = {key: value for key, value in hyperparams.items() if key not in ("policy", "policy_kwargs")}
        model = ALGOS[self.algo].load(
            self.trained_agent,
            env=env,
            seed=self.seed,
            tensorboard_log=self.tensorboard_log,
            verbose=self.verbose,
            device=self.device,
            **hyperparams,
        )
        if not self.resume:  # -i: -n more steps, as rl_zoo3's -i and SB3's learn(n, reset_num_timesteps=False)
            self.n_timesteps += model.num_timesteps
            self._run_extra["n_timesteps"] = self.n_timesteps
        elif self.n_timesteps <= model.num_timesteps:
            raise CommandError(
                f"{self.trained_agent} has trained {model.num_timesteps} steps, the run's whole plan of "
                f"{self.n_timesteps}: nothing is left to resume (train more with -i {self.trained_agent} -n N)"
            )
        checkpoint = self._checkpoint
        buffer = Path(self.trained_agent).parent / "replay_buffer.pkl" if checkpoint is None else checkpoint.replay_buffer_path
        if buffer is not None and buffer.is_file() and hasattr(model, "load_replay_buffer"):
            print(f"Loading the replay buffer {buffer}")
            model.load_replay_buffer(buffer, truncate_last_traj=self.truncate_last_trajectory)
        elif hasattr(model, "replay_buffer"):
            print(f"{self._why_no_replay_buffer()}: continuing with an empty one")
        resume_state = None if checkpoint is None else checkpoint.resume_state_path
        if resume_state is not None:
            print(f"Loading the resume state {resume_state} (random generators, envs, callbacks)")
            load_resume_state(model, resume_state)
        continue_schedules(model, self.n_timesteps)
        self._run_extra.update(continued_from=os.path.abspath(self.trained_agent), continued_at=model.num_timesteps)
        return model

    def _why_no_replay_buffer(self) -> str:
        """:return: why ``-i``'s model comes without a replay buffer, naming the file that would hold it"""
        parsed = parse_checkpoint_file(Path(self.trained_agent).name)
        if parsed is None:
            return f"{self.trained_agent} has no replay_buffer.pkl beside it (train with --save-replay-buffer to keep one)"
        prefix, steps = parsed
        kept = sorted(Path(self.trained_agent).parent.glob(checkpoint_file(glob_escape(prefix), "*", "replay_buffer_")))
        expected = checkpoint_file(prefix, steps, "replay_buffer_")
        if kept:
            return (
                f"{self.trained_agent}: its replay buffer {expected} was not kept (only the newest checkpoints keep "
                f"theirs: {', '.join(path.name for path in kept)})"
            )
        return f"{self.trained_agent}: no {expected} (checkpoints keep their replay buffer with --save-replay-buffer)"

    def learn(self, model: BaseAlgorithm) -> None:
        """
        rl_zoo3's ``learn``, except that a continued run (``-i``) keeps its timestep count, schedules and
        TensorBoard curve: ``learn(n_timesteps - num_timesteps, reset_num_timesteps=False)``.

        :param model: the model of :meth:`setup_experiment`
        """
        if not self.continue_training:
            super().learn(model)
            return
        kwargs: dict[str, Any] = {}
        if self.log_interval > -1:
            kwargs["log_interval"] = self.log_interval
        elif self.log_interval < -1:
            kwargs["log_interval"] = None
        if self.callbacks:
            kwargs["callback"] = self.callbacks
        try:
            resume_learning(model, self.n_timesteps, **kwargs)
        except KeyboardInterrupt:
            pass  # the model is saved, as rl_zoo3 does
        finally:
            if self.callbacks:
                self.callbacks[0].on_training_end()
            try:
                assert model.env is not None
                model.env.close()
            except EOFError:
                pass

    # --- the run record ------------------------------------------------------------------------------------------
    def run_record(self, model: BaseAlgorithm, saved_hyperparams: dict[str, Any]) -> dict[str, Any]:
        """
        The run record ``run.json``: label, tags, constructor arguments, budget, where a continued run came from.

        :param model: the run's model
        :param saved_hyperparams: the entry as read (before rl_zoo3 turns values into schedules and classes)
        :return: the record (see :func:`sb3_lex.common.naming.make_run_record`)
        """
        constructor = {key: value for key, value in saved_hyperparams.items() if key not in ZOO_KEYS}
        if isinstance(constructor.get("policy_kwargs"), str):  # rl_zoo3's own files write "dict(net_arch=[64, 64])"
            constructor["policy_kwargs"] = eval(constructor["policy_kwargs"], EVAL_NAMESPACE)
        bins = wrapper_kwargs(self.env_wrapper_spec, BOX_WRAPPER)
        if bins is not None and "n_bins" in bins:
            constructor["n_bins"] = bins["n_bins"]
        reward = wrapper_kwargs(self.env_wrapper_spec, OBJECTIVES_WRAPPER) or {}
        objectives = None if reward.get("scalar_reward", "sum") == "env" else reward.get("objectives")
        if objectives is None and getattr(model, "n_objectives", None):
            # An env with its own reward vector (e.g. LexChoice-v0): its entries R0, R1, ...
            objectives = "[" + ",".join(f"R{k}" for k in range(model.n_objectives)) + "]"
        return make_run_record(
            self.algo,
            self.env_name.gym_id,
            constructor,
            objectives,
            seed=self.seed,
            **self._run_extra,
            env_wrapper=self.env_wrapper_spec,
            grid_point=self.grid_point[0] if self.grid_point else None,
            config=None if self.grid_point else self.config,
            **({} if self.command is None else {"command": [*self.command, "-n", str(self._run_extra["n_timesteps"])]}),
        )

    # --- Optuna: n_bins is a setting of the env wrapper ----------------------------------------------------------
    def objective(self, trial: optuna.Trial) -> float:
        trial.set_user_attr(N_BINS_APPLIES, wrapper_kwargs(self.env_wrapper_spec, BOX_WRAPPER) is not None)
        self._trial = trial
        try:
            return super().objective(trial)
        finally:
            self._trial = None

    def _create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> VecEnv:
        n_bins = None if self._trial is None else self._trial.params.get("n_bins")
        if n_bins is None:
            return super().create_envs(n_envs, eval_env, no_log)
        with self._env_wrapper(with_n_bins(self.env_wrapper_spec, n_bins)):
            return super().create_envs(n_envs, eval_env, no_log)

    @contextmanager
    def _env_wrapper(self, spec: Any) -> Iterator[None]:
        from rl_zoo3.utils import get_wrapper_class

        original = self.env_wrapper
        self.env_wrapper = get_wrapper_class({"env_wrapper": spec})
        try:
            yield
        finally:
            self.env_wrapper = original

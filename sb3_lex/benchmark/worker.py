"""
The process that trains one benchmark run: ``sb3-lex train`` (:func:`sb3_lex.zoo.commands.train_main`, every flag)
with three differences that make a run resumable in place:

- the run folder is fixed (``--run-folder``) instead of rl_zoo3's ``<log folder>/<algo>/<env>_<n>``, so that a
  resumed attempt continues the same folder, TensorBoard curve included;
- the checkpoints (:class:`~sb3_lex.common.checkpoints.ResumableCheckpointCallback`: atomic, with their resume
  state) always carry the replay buffer, the two newest keep theirs (a damaged newest one falls back on the other),
  and one is written when the process is stopped (SIGINT, SIGTERM, or the death of the benchmark that started it),
  so that a stop loses nothing and a SIGKILL at most one interval;
- a continued run keeps its episode budget (``StopTrainingOnMaxEpisodes`` counts the episodes already done).

After training it writes ``benchmark/trained.json`` and runs the test phase
(:func:`sb3_lex.evaluation.test_phase.run_test_phase`).

    python -m sb3_lex.benchmark.worker --run-folder runs/NAME --test-episodes 200 -- train --algo lex_dqn ...
"""

import argparse
import ctypes
import json
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

#: exit status of a run stopped by a signal (a training one wrote a checkpoint first)
INTERRUPTED = 130
#: the newest checkpoints that keep their replay buffer and resume state (a damaged newest one falls back on the other)
KEPT_CHECKPOINTS = 2


class _Stop:
    """The signal that stopped the run, if one did, and whether training is under way."""

    signal: int | None = None
    training = False


def _on_signal(signum: int, frame: Any) -> None:
    first = _Stop.signal is None
    _Stop.signal = signum
    if first and not _Stop.training:
        raise KeyboardInterrupt  # setting up or testing: stop now
    # training: StopOnSignal ends it at the end of this step, so that the checkpoint is consistent


def stop_on_signal_callback(checkpoints: Any = None) -> Any:
    """
    :param checkpoints: the run's :class:`~sb3_lex.common.checkpoints.ResumableCheckpointCallback`
    :return: a callback that ends training cleanly when a stop signal arrives: at the next rollout's start, after
        the checkpoint written there (without a checkpoint callback: at the end of the step)
    """
    from stable_baselines3.common.callbacks import BaseCallback

    class StopOnSignal(BaseCallback):
        def _on_training_start(self) -> None:
            _Stop.training = True

        def _on_step(self) -> bool:
            if _Stop.signal is None:
                return True
            if checkpoints is None:
                return False  # SB3 ends learn(), callbacks' on_training_end write the checkpoint
            checkpoints.request_stop()
            return True

        def _on_training_end(self) -> None:
            _Stop.training = False

    return StopOnSignal()


def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux for SIGTERM when the benchmark that started us dies (a SIGKILL of it included)."""
    if sys.platform.startswith("linux"):
        with_errno = ctypes.CDLL(None, use_errno=True)
        with_errno.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    if os.getppid() != parent_pid:  # it died before prctl
        os.kill(os.getpid(), signal.SIGTERM)


def _continue_episode_budget(callbacks: list[Any], model: Any) -> bool:
    """
    ``StopTrainingOnMaxEpisodes`` counts from zero in every ``learn`` call; a continued run has made
    ``model._episode_num`` episodes already. :return: whether episodes are left
    """
    from stable_baselines3.common.callbacks import StopTrainingOnMaxEpisodes

    for callback in callbacks:
        if isinstance(callback, StopTrainingOnMaxEpisodes):
            callback.max_episodes = max(callback.max_episodes - model._episode_num // max(1, model.n_envs), 0)
            if callback.max_episodes == 0:
                return False
    return True


def benchmark_manager(run_folder: Path) -> type:
    """
    :param run_folder: the run folder
    :return: a :class:`~sb3_lex.zoo.experiment.LexExperimentManager` subclass that trains in ``run_folder`` (see the
        module's docstring)
    """
    from stable_baselines3.common.callbacks import CheckpointCallback

    from sb3_lex.common.checkpoints import ResumableCheckpointCallback
    from sb3_lex.zoo.experiment import LexExperimentManager

    class BenchmarkExperimentManager(LexExperimentManager):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **{**kwargs, "run_folder": run_folder})

        def create_callbacks(self) -> None:
            super().create_callbacks()
            checkpoints = None
            for callback in self.callbacks:
                if isinstance(callback, ResumableCheckpointCallback):
                    checkpoints = callback
                    # a checkpoint to resume from needs the buffer (without --save-replay-buffer's extra final copy),
                    # and the checkpoint before it keeps its own, for when the newest one is found damaged
                    callback.save_replay_buffer = True
                    callback.keep_replay_buffers = KEPT_CHECKPOINTS
                elif isinstance(callback, CheckpointCallback):
                    raise TypeError(f"{type(callback).__name__} checkpoints cannot be resumed in place")
            self.callbacks.append(stop_on_signal_callback(checkpoints))

        def learn(self, model: Any) -> None:
            if self.continue_training and not _continue_episode_budget(self.callbacks, model):
                print("The run has made its episodes already")
                return
            super().learn(model)

    return BenchmarkExperimentManager


def train(run_folder: Path, train_argv: list[str]) -> None:
    """
    ``sb3-lex train`` into ``run_folder`` (see the module's docstring).

    :param run_folder: the run folder
    :param train_argv: the arguments of ``sb3-lex train`` (without the word ``train``)
    """
    import sb3_lex.zoo.experiment as experiment
    from sb3_lex.zoo.commands import train_main

    original = experiment.LexExperimentManager
    experiment.LexExperimentManager = benchmark_manager(run_folder)  # train_main looks the class up when it runs
    try:
        train_main(train_argv)
    finally:
        experiment.LexExperimentManager = original


def _patience(value: str) -> int | None:
    if value == "none":
        return None
    if not value.isdigit() or int(value) < 1:
        raise argparse.ArgumentTypeError(f"an integer >= 1 or 'none', got {value!r}")
    return int(value)


def main(argv: list[str] | None = None) -> int:
    """
    :param argv: ``--run-folder DIR [--test-episodes N] [--test-patience N|none] [--test-only] [--parent-pid PID]
        -- train ARGS...``
    :return: 0 when the run is trained (and tested), :data:`INTERRUPTED` when a signal stopped it
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--" not in argv:
        raise SystemExit("usage: python -m sb3_lex.benchmark.worker --run-folder DIR [options] -- train ARGS...")
    split = argv.index("--")
    parser = argparse.ArgumentParser(prog="python -m sb3_lex.benchmark.worker")
    parser.add_argument("--run-folder", type=Path, required=True)
    parser.add_argument("--test-episodes", type=int, default=0)
    parser.add_argument("--test-patience", type=_patience, default=2, help="the test phase's inactivity cut-off; none: no cut")
    parser.add_argument("--test-only", action="store_true", help="the run is trained: only run its test phase")
    parser.add_argument("--parent-pid", type=int, default=None)
    args = parser.parse_args(argv[:split])
    train_argv = argv[split + 1 :]
    if train_argv[:1] != ["train"]:
        raise SystemExit(f"the command after -- must be 'train ...', got {train_argv[:1]}")
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, _on_signal)
    if args.parent_pid is not None:
        _die_with_parent(args.parent_pid)
    import torch as th

    from sb3_lex.common.errors import CommandError
    from sb3_lex.zoo.hyperparams_files import HyperparameterError

    th.set_num_threads(1)  # N workers use N cores
    run_folder = args.run_folder.resolve()
    trained_path = run_folder / "benchmark" / "trained.json"
    try:
        if not args.test_only:
            start = time.time()
            train(run_folder, train_argv[1:])
            if _Stop.signal is not None:
                return INTERRUPTED
            trained_path.write_text(json.dumps({"seconds": time.time() - start, "finished": time.time()}) + "\n")
        if args.test_episodes > 0:
            from sb3_lex.evaluation.test_phase import run_test_phase

            summary = run_test_phase(run_folder, n_episodes=args.test_episodes, patience=args.test_patience)
            print(f"Test phase: {summary.get('n_episodes')} episodes, return {summary.get('mean_reward')}")
    except KeyboardInterrupt:
        return INTERRUPTED
    except (HyperparameterError, CommandError) as error:
        print(f"sb3-lex train: error: {error}", file=sys.stderr)
        return 2
    except FileNotFoundError as error:  # the test phase's NoModelError among them
        print(f"{'test phase' if trained_path.is_file() else 'sb3-lex train'}: error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

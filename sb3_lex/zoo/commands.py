"""
``sb3-lex train``, ``sb3-lex enjoy`` and ``sb3-lex record-video``: rl_zoo3's commands, with every one of their
flags, after :func:`~sb3_lex.zoo.registration.register` has made ``binned_dqn`` and ``lex_dqn`` rl_zoo3 algorithms.

- ``train`` reads ``zoo_hyperparams/<algo>.yml`` for the package's algorithms unless ``-conf`` names a file, runs
  with :class:`~sb3_lex.zoo.experiment.LexExperimentManager` (checked hyperparameters, ``-i`` that continues),
  and also takes ``--grid-point NAME`` (a point of ``zoo_hyperparams/grid_original.yml`` or of ``--grid FILE``)
  with ``--budget episodes|timesteps``.
- ``enjoy`` and ``record-video`` load off-policy models with a one-transition replay buffer (nothing is trained).
  ``record-video`` renders with ``render_mode="rgb_array"``; MuJoCo envs need an offscreen GL:
  ``MUJOCO_GL=egl`` (GPU) or ``MUJOCO_GL=osmesa`` (CPU).
"""

import argparse
import difflib
import functools
import importlib
import itertools
import runpy
import sys
import traceback
import types
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rl_zoo3.utils import ALGOS
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_lex.common.errors import CommandError
from sb3_lex.zoo.hyperparams_files import HYPERPARAMS_DIR, HyperparameterError
from sb3_lex.zoo.registration import SB3_LEX_ALGOS, register


@contextmanager
def _patched(target: Any, name: str, value: Any) -> Iterator[None]:
    original = getattr(target, name)
    setattr(target, name, value)
    try:
        yield
    finally:
        setattr(target, name, original)


@contextmanager
def _argv(program: str, argv: Sequence[str]) -> Iterator[None]:
    # rl_zoo3's commands parse sys.argv themselves
    with _patched(sys, "argv", [program, *argv]):
        yield


def _option(argv: Sequence[str], *names: str) -> str | None:
    """:return: the value of the last of ``names`` in ``argv`` (``--algo x`` or ``--algo=x``), None when absent"""
    value = None
    for i, arg in enumerate(argv):
        for name in names:
            if arg == name and i + 1 < len(argv):
                value = argv[i + 1]
            elif arg.startswith(name + "="):
                value = arg.split("=", 1)[1]
    return value


def check_params_values(argv: Sequence[str]) -> None:
    """
    Evaluate the ``key:value`` items of ``-params`` / ``--hyperparams`` / ``--env-kwargs`` as rl_zoo3 will, so that
    a malformed one is a clear error rather than a traceback from inside argparse.

    :param argv: the command line
    :raises HyperparameterError: naming the item and the flag
    """
    flag = None
    for arg in argv:
        if arg in ("-params", "--hyperparams", "--env-kwargs", "--eval-env-kwargs"):
            flag = arg
            continue
        if arg.startswith("-") and not arg[1:2].isdigit():
            flag = None
        if flag is None:
            continue
        key, sep, value = arg.partition(":")
        if not sep or not key:
            raise HyperparameterError(f"{flag} item {arg!r} must be key:value, e.g. learning_rate:0.001")
        try:
            eval(value)  # rl_zoo3's StoreDict evaluates the value as Python
        except Exception as error:
            raise HyperparameterError(
                f"{flag} {key}: the value {value!r} is not a Python expression ({type(error).__name__}: {error}); "
                "quote strings, e.g. selection:\"'intersection'\""
            ) from None


def _values(argv: Sequence[str], name: str) -> list[str]:
    """:return: the values after ``name`` (an ``nargs="+"`` option) up to the next option"""
    values: list[str] = []
    for i, arg in enumerate(argv):
        if arg == name:
            values = list(itertools.takewhile(lambda value: not value.startswith("-"), argv[i + 1 :]))
    return values


def check_env(argv: Sequence[str]) -> None:
    """
    Check that ``--env`` names a registered env (after importing ``--gym-packages``, as rl_zoo3 does, and registering
    the package's envs), so that a typo is a message with the close matches rather than rl_zoo3's traceback.

    :param argv: the command line
    :raises CommandError: naming the env, its closest registered ids, and the packages imported
    """
    import gymnasium as gym

    from sb3_lex.zoo import register_envs

    register_envs()
    packages = _values(argv, "--gym-packages")
    for package in packages:
        try:
            importlib.import_module(package)
        except ImportError as error:
            raise CommandError(f"--gym-packages {package}: {error}") from None
    env_id = _option(argv, "--env")
    if env_id is None or env_id in gym.registry:
        return
    close = difflib.get_close_matches(env_id, list(gym.registry), n=3, cutoff=0.6)
    matches = f"close matches: {', '.join(close)}" if close else "no registered env id is close to it"
    imported = f" (with --gym-packages {' '.join(packages)})" if packages else " (--gym-packages imports more)"
    raise CommandError(f"unknown env {env_id!r}: not in gymnasium's registry{imported}; {matches}")


@contextmanager
def _model_lookup_errors(command: str) -> Iterator[None]:
    """rl_zoo3's ``get_model_path`` raises AssertionError / ValueError for a missing run or model: a message, then."""
    try:
        yield
    except (AssertionError, ValueError) as error:
        frames = traceback.extract_tb(error.__traceback__)
        if not frames or frames[-1].name != "get_model_path":
            raise
        raise CommandError(
            f"{error}. Give the folder of the runs with -f (rl_zoo3's <folder>/<algo>/<env>_<n>/), the run with "
            f"--exp-id, and --load-best or --load-checkpoint N for a model other than <env>.zip ({command} --help)"
        ) from None


def _package_options(with_resume: bool = False) -> argparse.ArgumentParser:
    """
    The options that ``sb3-lex train`` adds to rl_zoo3's, as a parent parser.

    :param with_resume: with ``--resume`` too (for the help: ``--resume`` itself is read before, by its exact name)
    :return: the parser (no ``-h``)
    """
    parser = argparse.ArgumentParser(add_help=False)
    group = parser.add_argument_group("sb3-lex train's own options")
    if with_resume:
        group.add_argument(
            "--resume", metavar="RUN_FOLDER", default=None,
            help="finish an interrupted run's planned budget in its own folder, from its newest checkpoint (or the "
            "rl_model_<steps>_steps.zip given), with the command recorded in its run.json; takes no other option "
            "(default: none, a new run)",
        )
    group.add_argument("--grid-point", metavar="NAME", default=None,
                       help="train this point of the grid (list them with: sb3-lex grid) (default: none)")
    group.add_argument("--grid", metavar="FILE", default=str(HYPERPARAMS_DIR / "grid_original.yml"),
                       help="the grid file of --grid-point (default: the original study's, grid_original.yml)")
    group.add_argument("--budget", metavar="BUDGET", default="episodes",
                       help="the grid's budget for --grid-point: episodes or timesteps (default: episodes)")
    return parser  # fmt: skip


TRAIN_HELP = """sb3-lex train: rl_zoo3's train with the package's algorithms (binned_dqn, lex_dqn) and SB3's.
  Hyperparameters: zoo_hyperparams/<algo>.yml (or -conf FILE), overridden by -params key:value ...
  -i PATH.zip -n N trains N more steps from that model (rl_zoo3's -i): timestep count, schedules, episode count
    and TensorBoard curve go on, in a new run folder.
  --resume RUN_FOLDER (or a checkpoint zip in it) finishes an interrupted run's planned budget in its own folder,
    from its newest checkpoint (--save-freq), with the command recorded in its run.json.
  --grid-point NAME [--grid FILE] [--budget episodes|timesteps]: train one point of the original grid
    (list them with: sb3-lex grid).
rl_zoo3's options are listed under "options", the package's own under "sb3-lex train's own options"."""


class _TrainHelpParser(argparse.ArgumentParser):
    """rl_zoo3's train parser, for ``--help``: named ``sb3-lex train``, with the package's options and preamble."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("prog", "sb3-lex train")
        kwargs.setdefault("description", TRAIN_HELP)
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        kwargs["parents"] = [*kwargs.get("parents", []), _package_options(with_resume=True)]
        super().__init__(*args, **kwargs)


@contextmanager
def _train_help() -> Iterator[None]:
    """rl_zoo3's ``train()`` builds its parser with ``argparse.ArgumentParser()``: for the help, this one's subclass."""
    from rl_zoo3 import train as zoo_train

    module = types.ModuleType("argparse")
    module.__dict__.update(vars(argparse))
    module.ArgumentParser = _TrainHelpParser  # type: ignore[attr-defined]
    with _patched(zoo_train, "argparse", module):
        yield


def train_main(argv: list[str] | None = None) -> int:
    """
    ``sb3-lex train``: every flag of rl_zoo3's ``train`` (``--algo``, ``--env``, ``-n``, ``-conf``, ``-params``,
    ``-i``, ``-optimize``, ...) plus ``--grid-point``/``--grid``/``--budget``.

    :param argv: the arguments after ``train`` (None: ``sys.argv[1:]``)
    :return: 0 on success
    :raises HyperparameterError: for a bad hyperparameter file, entry or value, before anything is written
    :raises CommandError: for an unknown env (with its close matches), before anything is written
    """
    from rl_zoo3 import train as zoo_train

    from sb3_lex.zoo.experiment import LexExperimentManager

    argv = list(sys.argv[1:] if argv is None else argv)
    wants_help = any(arg in ("-h", "--help") for arg in argv)
    register()
    run_folder = None
    if _option(argv, "--resume") is not None or "--resume" in argv:
        run_folder, argv = _resume_command(argv)
    command = _planned_command(argv)
    grid_args, argv = _package_options().parse_known_args(argv)
    check_params_values(argv)
    if "-h" not in argv and "--help" not in argv:
        check_env(argv)
    grid_point = None
    if grid_args.grid_point is not None:
        from sb3_lex.zoo.grid import load_grid

        points = {point.name: point for point in load_grid(grid_args.grid, budget=grid_args.budget)}
        if grid_args.grid_point not in points:
            raise HyperparameterError(
                f"{grid_args.grid} has no point {grid_args.grid_point!r}; its points are listed by: "
                f"sb3-lex grid {grid_args.grid}"
            )
        point = points[grid_args.grid_point]
        for flag, value in (("--algo", point.algo), ("--env", point.env)):
            given = _option(argv, flag)
            if given is not None and given != value:
                raise HyperparameterError(f"Grid point {point.name!r} is {flag} {value}, but the command gives {given}")
            if given is None:
                argv += [flag, value]
        grid_point = (point.name, point.hyperparams)
    algo = _option(argv, "--algo")
    if algo in SB3_LEX_ALGOS and _option(argv, "-conf", "--conf-file") is None:
        argv += ["-conf", str(HYPERPARAMS_DIR / f"{algo}.yml")]
    manager = functools.partial(
        LexExperimentManager, grid_point=grid_point, command=command, run_folder=run_folder, resume=run_folder is not None
    )
    with _argv("sb3-lex train", argv), _patched(zoo_train, "ExperimentManager", manager):
        if wants_help:
            with _train_help():
                zoo_train.train()
        else:
            zoo_train.train()
    return 0


_BUDGET_OPTIONS = ("-n", "--n-timesteps")
_MODEL_OPTIONS = ("-i", "--trained-agent")


def _without_options(argv: Sequence[str], names: Sequence[str]) -> list[str]:
    """:return: ``argv`` without the options ``names`` and their values (``-n 5`` and ``-n=5`` alike)"""
    kept, skip = [], False
    for arg in argv:
        if skip:
            skip = False
        elif arg in names:
            skip = True
        elif not any(arg.startswith(name + "=") for name in names):
            kept.append(arg)
    return kept


def _planned_command(argv: Sequence[str]) -> list[str]:
    """
    :return: the arguments that plan this run, for ``--resume``: ``argv`` without ``-i`` (the model to start from),
        ``-n`` written in again by the run record with the run's total budget
    """
    return _without_options(argv, [*_MODEL_OPTIONS, *_BUDGET_OPTIONS])


def _resume_command(argv: Sequence[str]) -> tuple[Path, list[str]]:
    """
    ``--resume RUN_FOLDER`` or ``--resume RUN_FOLDER/rl_model_<steps>_steps.zip``: the run's recorded command, with
    ``-i`` its newest usable checkpoint (or the one given).

    :return: the run folder and the arguments to train with
    :raises CommandError: for another option beside ``--resume``, a path that is no run folder or checkpoint, a run
        without recorded command or without a checkpoint that can be resumed from
    """
    from sb3_lex.common.checkpoints import CHECKPOINT_PREFIX, checkpoint_problem, choose_checkpoint, parse_checkpoint_file
    from sb3_lex.common.naming import RUN_RECORD_FILE, read_run_record

    target = _option(argv, "--resume")
    others = _without_options(argv, ["--resume"])
    if target is None or others:
        raise CommandError(
            f"--resume RUN_FOLDER takes the run's whole command from its run.json: give it alone (got {list(argv)}); "
            "to train more steps with other options, use -i MODEL.zip -n N"
        )
    path = Path(target)
    if path.is_file() and path.suffix == ".zip":
        folder = path.parent
        parsed = parse_checkpoint_file(path.name, CHECKPOINT_PREFIX)
        if parsed is None:
            raise CommandError(f"--resume {target}: not a checkpoint ({CHECKPOINT_PREFIX}_<steps>_steps.zip) nor a run folder")
        problem = checkpoint_problem(path, parsed[1], need_replay_buffer=False)
        if problem is not None:
            raise CommandError(f"--resume {target}: {problem}")
        checkpoint = path
    elif path.is_dir():
        folder = path
        choice = choose_checkpoint(folder, need_replay_buffer=False)
        if choice.checkpoint is None:
            why = "; ".join(f"{p.name}: {reason}" for p, reason in choice.rejected) or (
                f"no {CHECKPOINT_PREFIX}_<steps>_steps.zip in it (runs write checkpoints with --save-freq N)"
            )
            raise CommandError(f"--resume {target}: no checkpoint to resume from ({why})")
        checkpoint = choice.checkpoint[0]
        for rejected, reason in choice.rejected:
            print(f"Not resuming from {rejected.name}: {reason}")
    else:
        raise CommandError(f"--resume {target}: no such run folder or checkpoint")
    record_path = folder / RUN_RECORD_FILE
    try:
        record = read_run_record(folder)
    except (OSError, ValueError) as error:
        raise CommandError(f"--resume {target}: cannot read the run's record {record_path} ({error})") from None
    command = record.get("command") if isinstance(record, dict) else None
    if not isinstance(command, list):
        raise CommandError(
            f"--resume {target}: {record_path} records no command (a run of an older sb3-lex); continue it with "
            f"sb3-lex train ... -i {checkpoint} -n STEPS_LEFT"
        )
    print(f"Resuming {folder} from {checkpoint.name}: sb3-lex train {' '.join(command)}")
    return folder, [*command, "-i", str(checkpoint)]


class _ReplayLoader:
    """
    Stands for an off-policy algorithm class in ``ALGOS`` while a model is only replayed: ``load`` gives it a
    one-transition replay buffer instead of allocating the run's ``buffer_size``.

    :param algo_class: the algorithm class
    """

    def __init__(self, algo_class: type[OffPolicyAlgorithm]) -> None:
        self.algo_class = algo_class
        self.__name__ = algo_class.__name__

    def load(self, path: str, **kwargs: Any) -> BaseAlgorithm:
        """:return: ``algo_class.load(path, buffer_size=1, optimize_memory_usage=False, **kwargs)``"""
        kwargs.setdefault("buffer_size", 1)
        kwargs["optimize_memory_usage"] = False  # it needs a buffer of more than one transition
        return self.algo_class.load(path, **kwargs)


@contextmanager
def _replay_algos() -> Iterator[None]:
    register()
    originals = dict(ALGOS)
    for name, algo_class in originals.items():
        if isinstance(algo_class, type) and issubclass(algo_class, OffPolicyAlgorithm):
            ALGOS[name] = _ReplayLoader(algo_class)  # type: ignore[assignment]
    try:
        yield
    finally:
        ALGOS.update(originals)


def enjoy_main(argv: list[str] | None = None) -> int:
    """
    ``sb3-lex enjoy``: rl_zoo3's ``enjoy`` (every flag: ``--algo``, ``--env``, ``-f``, ``--exp-id``, ``--no-render``,
    ``--load-best``, ``--load-checkpoint``, ``-n``, ...), loading off-policy models without their replay buffer.

    :param argv: the arguments after ``enjoy`` (None: ``sys.argv[1:]``)
    :return: 0 on success
    """
    from rl_zoo3 import enjoy as zoo_enjoy

    argv = list(sys.argv[1:] if argv is None else argv)
    check_params_values(argv)
    if "-h" not in argv and "--help" not in argv:
        check_env(argv)
    with _replay_algos(), _argv("sb3-lex enjoy", argv), _model_lookup_errors("sb3-lex enjoy"):
        zoo_enjoy.enjoy()
    return 0


def record_video_main(argv: list[str] | None = None) -> int:
    """
    ``sb3-lex record-video``: rl_zoo3's ``record_video`` (``--algo``, ``--env``, ``-f``, ``-o``, ``-n``,
    ``--exp-id``, ``--load-best``, ...): an MP4 of the greedy agent in ``<run>/videos/`` (or ``-o``).
    MuJoCo envs render offscreen with ``MUJOCO_GL=egl`` (GPU) or ``MUJOCO_GL=osmesa`` (CPU).

    :param argv: the arguments after ``record-video`` (None: ``sys.argv[1:]``)
    :return: 0 on success
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    check_params_values(argv)
    if "-h" not in argv and "--help" not in argv:
        check_env(argv)
    with _replay_algos(), _argv("sb3-lex record-video", argv), _model_lookup_errors("sb3-lex record-video"):
        # rl_zoo3's record_video is a script (its code runs under ``if __name__ == "__main__"``)
        runpy.run_module("rl_zoo3.record_video", run_name="__main__", alter_sys=False)
    return 0

"""
The runs of a benchmark: the points of a grid (see :mod:`sb3_lex.zoo.grid`) times the seeds, each with a
deterministic, filesystem-safe folder name and the exact ``sb3-lex train`` arguments that train it.
"""

import hashlib
import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_lex.zoo.grid import DEFAULT_TEST_PATIENCE, GridPoint, load_grid
from sb3_lex.zoo.hyperparams_files import HyperparameterError

#: the callback that ends training after a number of episodes (the study's budget)
MAX_EPISODES_CALLBACK = "stable_baselines3.common.callbacks.StopTrainingOnMaxEpisodes"
#: the longest folder name (file systems allow 255 bytes; leave room for suffixes)
MAX_NAME = 120
#: default checkpoint interval in env steps: what a killed run can lose at most
DEFAULT_CHECKPOINT_EVERY = 10_000


class BenchmarkError(ValueError):
    """A benchmark that cannot run as asked (bad grid, seeds, budget or output folder); nothing was started."""


def parse_seeds(text: str) -> list[int]:
    """
    :param text: seeds as ``"0-4"``, ``"0,2,7"`` or a mix (``"0-2,10"``); ranges include both ends
    :return: the seeds, in the given order, without repeats
    :raises BenchmarkError: for a malformed item, a reversed range, a negative seed or no seed at all
    """
    seeds: list[int] = []
    for item in text.split(","):
        item = item.strip()
        match = re.fullmatch(r"(\d+)(?:-(\d+))?", item)
        if match is None:
            raise BenchmarkError(f"--seeds item {item!r} must be a seed (3) or an inclusive range (0-4); got {text!r}")
        first, last = int(match[1]), int(match[2] if match[2] is not None else match[1])
        if last < first:
            raise BenchmarkError(f"--seeds range {item!r} goes down; write it as {last}-{first}")
        seeds.extend(seed for seed in range(first, last + 1) if seed not in seeds)
    if not seeds:
        raise BenchmarkError(f"--seeds {text!r} gives no seed")
    return seeds


def safe_name(text: str) -> str:
    """
    A filesystem-safe form of a grid point's name: brackets, spaces and commas become single separators, only
    ``A-Z a-z 0-9 . _ + = -`` remain, e.g. ``"lex_original [HLT,5FWD,CST] LT-5 [512,128]"`` ->
    ``"lex_original_HLT-5FWD-CST_LT-5_512-128"``. A name longer than :data:`MAX_NAME` is cut and ends in a hash of
    the text, so that different texts keep different names.

    :param text: the name to make safe
    :return: the safe name
    :raises BenchmarkError: when nothing of the text can be kept
    """
    parts = []
    for token in re.split(r"[\s\[\]|/\\:]+", text):
        token = "-".join(part for part in token.split(",") if part)  # "[5FWD,HLT,CST]" stays one part
        token = re.sub(r"[^A-Za-z0-9._+=-]", "", token)
        if token:
            parts.append(token)
    name = "_".join(parts)
    if not name.strip("._-"):
        raise BenchmarkError(f"the name {text!r} has no character a folder name can keep")
    if name[0] in ".-":  # no hidden folders, no names read as options
        name = "_" + name
    if len(name) > MAX_NAME:
        name = f"{name[: MAX_NAME - 11]}_{hashlib.sha1(text.encode()).hexdigest()[:10]}"
    return name


@dataclass(frozen=True)
class BenchmarkRun:
    """
    One run of a benchmark: a grid point trained with one seed, in ``<output>/<name>/``.

    :param name: the run's folder name (``<point>__s<seed>``, filesystem-safe, stable across invocations)
    :param point: the grid point
    :param seed: the seed
    :param n_timesteps: the training budget in env steps (``-n``; an upper bound when ``max_episodes`` is set)
    :param max_episodes: the training budget in episodes (None: steps only)
    :param test_episodes: greedy episodes of the test phase after training (0: no test phase)
    :param checkpoint_every: env steps between checkpoints
    :param train_args: more ``sb3-lex train`` arguments, the same for every run (e.g. ``--eval-freq 10000``)
    :param test_patience: the test phase's inactivity cut-off (None: none); not part of the run's identity, since
        it does not change the training
    """

    name: str
    point: GridPoint
    seed: int
    n_timesteps: int
    max_episodes: int | None
    test_episodes: int
    checkpoint_every: int = DEFAULT_CHECKPOINT_EVERY
    train_args: tuple[str, ...] = field(default=())
    test_patience: int | None = DEFAULT_TEST_PATIENCE

    def callbacks(self) -> list[Any] | None:
        """:return: the point's ``callback`` list with this run's episode budget (None when it has none)"""
        callbacks = [
            entry for entry in (self.point.hyperparams.get("callback") or []) if _class_of(entry) != MAX_EPISODES_CALLBACK
        ]
        if self.max_episodes is not None:
            callbacks.append({MAX_EPISODES_CALLBACK: {"max_episodes": self.max_episodes}})
        return callbacks or None

    def train_argv(self, resume_from: str | Path | None = None) -> list[str]:
        """
        :param resume_from: a checkpoint of the run to finish it from (``train --resume CHECKPOINT``: the command
            recorded in the run's ``run.json``), None for a fresh start
        :return: the arguments of ``sb3-lex`` that train this run (``["train", "--algo", ...]``)
        """
        if resume_from is not None:
            return ["train", "--resume", str(resume_from)]
        argv = [*self.point.train_argv(), "--seed", str(self.seed), "-n", str(self.n_timesteps)]
        argv += ["--save-freq", str(self.checkpoint_every), "--num-threads", "1"]
        callbacks = self.callbacks()
        if callbacks != (self.point.hyperparams.get("callback") or None):
            # -params replaces the whole list, so give all of it (rl_zoo3 evaluates the value as a Python literal)
            argv += ["-params", f"callback:{callbacks!r}"]
        argv += list(self.train_args)
        return argv

    def identity(self) -> dict[str, Any]:
        """
        :return: what makes this run this run (JSON-safe): a run folder trained with another identity is not
            this run's, whatever its name
        """
        return json.loads(
            json.dumps(
                {
                    "point": self.point.name,
                    "algo": self.point.algo,
                    "env": self.point.env,
                    "hyperparams": {**self.point.hyperparams, "callback": self.callbacks()},
                    "seed": self.seed,
                    "n_timesteps": self.n_timesteps,
                    "max_episodes": self.max_episodes,
                    "train_args": list(self.train_args),
                },
                sort_keys=True,
                default=str,
            )
        )


def _class_of(entry: Any) -> str | None:
    if isinstance(entry, str):
        return entry
    if isinstance(entry, dict) and len(entry) == 1:
        return next(iter(entry))
    return None


def _max_episodes(point: GridPoint) -> int | None:
    for entry in point.hyperparams.get("callback") or []:
        if _class_of(entry) == MAX_EPISODES_CALLBACK and isinstance(entry, dict):
            return int((entry[MAX_EPISODES_CALLBACK] or {}).get("max_episodes", 0)) or None
    return None


def _positive(value: int | None, flag: str) -> int | None:
    if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
        raise BenchmarkError(f"{flag} must be an integer >= 1, got {value!r}")
    return value


def expand(
    grid: str | Path,
    seeds: Sequence[int],
    budget: str | None = None,
    timesteps: int | None = None,
    episodes: int | None = None,
    test_episodes: int | None = None,
    points: str | None = None,
    checkpoint_every: int = DEFAULT_CHECKPOINT_EVERY,
    train_args: Iterable[str] = (),
) -> list[BenchmarkRun]:
    """
    Expand a grid into its runs: every point (in file order) times every seed.

    :param grid: the grid file (format: ``zoo_hyperparams/grid_original.yml``)
    :param seeds: the seeds
    :param budget: a key of the grid's ``budgets`` (None: ``"episodes"`` when the grid has it, else its first)
    :param timesteps: train every run this many env steps (replaces the budget's; drops an episode budget)
    :param episodes: train every run this many episodes (the budget's ``n_timesteps`` stays an upper bound)
    :param test_episodes: greedy test episodes after training (None: the budget's ``test_episodes``, else 0)
    :param points: a regular expression; only the points whose name, or its folder-name form, it matches (``re.search``)
    :param checkpoint_every: env steps between checkpoints (what a killed run loses at most)
    :param train_args: more ``sb3-lex train`` arguments for every run
    :return: the runs, with unique folder names
    :raises BenchmarkError: for bad arguments, a grid that cannot be read (unknown key, ...) or an empty expansion
    """
    if timesteps is not None and episodes is not None:
        raise BenchmarkError("give --timesteps or --episodes, not both")
    _positive(timesteps, "--timesteps")
    _positive(episodes, "--episodes")
    _positive(checkpoint_every, "--checkpoint-every")
    if test_episodes is not None and (not isinstance(test_episodes, int) or test_episodes < 0):
        raise BenchmarkError(f"--test-episodes must be an integer >= 0, got {test_episodes!r}")
    if not seeds:
        raise BenchmarkError("no seed: give --seeds, e.g. --seeds 0-4")
    if any(isinstance(seed, bool) or not isinstance(seed, int) or seed < 0 for seed in seeds):
        raise BenchmarkError(f"seeds must be integers >= 0, got {list(seeds)}")
    grid = Path(grid).resolve()  # the runs' commands work from any folder (and on every machine of a cluster)
    if budget is None:
        budget = _default_budget(grid)
    try:
        grid_points = load_grid(grid, budget)
    except HyperparameterError as error:
        raise BenchmarkError(str(error)) from None
    if points is not None:
        try:
            pattern = re.compile(points)
        except re.error as error:
            raise BenchmarkError(f"--points {points!r} is not a regular expression: {error}") from None
        grid_points = [point for point in grid_points if pattern.search(point.name) or pattern.search(safe_name(point.name))]
    if not grid_points:
        raise BenchmarkError(f"the grid {grid} gives no run" + (f" whose point matches --points {points!r}" if points else ""))
    runs = []
    for point in grid_points:
        point_steps = point.hyperparams.get("n_timesteps")
        n_timesteps = timesteps if timesteps is not None else int(float(point_steps)) if point_steps is not None else None
        if n_timesteps is None or n_timesteps < 1:
            raise BenchmarkError(f"grid point {point.name!r} of {grid} has no n_timesteps: give --timesteps")
        max_episodes = episodes if episodes is not None else None if timesteps is not None else _max_episodes(point)
        n_test = test_episodes if test_episodes is not None else int(point.test_episodes or 0)
        for seed in seeds:
            name = f"{safe_name(point.name)}__s{seed}"
            run = BenchmarkRun(
                name, point, seed, n_timesteps, max_episodes, n_test, checkpoint_every, tuple(train_args), point.test_patience
            )
            runs.append(run)
    names: dict[str, str] = {}
    for run in runs:
        other = names.setdefault(run.name, run.point.name)
        if other != run.point.name:
            raise BenchmarkError(f"the grid points {other!r} and {run.point.name!r} have the same folder name {run.name!r}")
    return runs


def _default_budget(grid: str | Path) -> str:
    from sb3_lex.zoo.hyperparams_files import read_yaml

    try:
        budgets = read_yaml(grid).get("budgets") or {}
    except HyperparameterError as error:
        raise BenchmarkError(str(error)) from None
    if not isinstance(budgets, dict) or not budgets:
        raise BenchmarkError(f"the grid {grid} has no budgets")
    return "episodes" if "episodes" in budgets else next(iter(budgets))

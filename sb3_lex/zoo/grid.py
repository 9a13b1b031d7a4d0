"""
A benchmark grid as data (``zoo_hyperparams/grid_original.yml``: the original study's) and its expansion into points,
each one ``sb3-lex train --grid-point NAME`` run. The file's comments describe the format and the merge rules.

An algorithm's ``base`` is a mapping of hyperparameters, or ``zoo:<env id>``: that env's entry of the package's
``zoo_hyperparams/<algo>.yml``, read when the grid is expanded, so that a grid on the zoo's recipe holds no copy of it.

    sb3-lex grid                              # the original grid's points and their commands
    sb3-lex grid my_grid.yml --budget timesteps
"""

import argparse
import copy
import itertools
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sb3_lex.zoo.hyperparams_files import HYPERPARAMS_DIR, HyperparameterError, hyperparams_path, load_hyperparams, read_yaml

ORIGINAL_GRID = HYPERPARAMS_DIR / "grid_original.yml"
GRID_KEYS = frozenset({"env", "budgets", "base", "groups", "definitions"})
GROUP_KEYS = frozenset({"algo", "hyperparams", "axes", "env"})
BUDGET_KEYS = frozenset({"hyperparams", "test_episodes", "test_patience"})
#: the test phase's inactivity cut-off when a budget does not set ``test_patience`` (the original study's rule)
DEFAULT_TEST_PATIENCE = 2
#: a ``base`` that names a zoo entry: ``zoo:<env id>``
ZOO_BASE = "zoo:"
#: list-valued keys whose entries (``module.Class`` or ``{module.Class: kwargs}``) merge by class
_CLASS_LISTS = ("env_wrapper", "callback")


@dataclass(frozen=True)
class GridPoint:
    """
    One run of a grid.

    :param name: ``<group> <tag> <tag> ...``, unique in the grid
    :param group: the group's name
    :param algo: the algorithm (``binned_dqn``, ``lex_dqn``, ...)
    :param env: the env id
    :param tags: axis name -> the tag of this point's value
    :param hyperparams: the complete rl_zoo3 entry (``n_timesteps`` included)
    :param budget: the budget's name
    :param test_episodes: the test phase's episodes after training
    :param grid: the grid file
    :param test_patience: the test phase's inactivity cut-off (identical consecutive actions that end an episode;
        None: no inactivity cut)
    """

    name: str
    group: str
    algo: str
    env: str
    tags: dict[str, str]
    hyperparams: dict[str, Any] = field(repr=False)
    budget: str
    test_episodes: int | None
    grid: Path
    test_patience: int | None = DEFAULT_TEST_PATIENCE

    def train_argv(self) -> list[str]:
        """:return: the arguments of ``sb3-lex`` that train this point (``["train", "--algo", ...]``)"""
        argv = ["train", "--algo", self.algo, "--env", self.env, "--grid-point", self.name, "--budget", self.budget]
        return argv if self.grid == ORIGINAL_GRID else [*argv, "--grid", str(self.grid)]

    def command(self) -> str:
        """:return: the shell command that trains this point"""
        return shlex.join(["sb3-lex", *self.train_argv()])


def _entries(value: Any) -> list[tuple[str, Any]]:
    items = value if isinstance(value, list) else [value]
    entries = []
    for item in items:
        if isinstance(item, dict) and len(item) == 1:
            entries.append(next(iter(item.items())))
        elif isinstance(item, str):
            entries.append((item, None))
        else:
            raise HyperparameterError(
                f"A wrapper or callback entry must be 'module.Class' or {{module.Class: kwargs}}, got {item!r}"
            )
    return entries


def merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """
    Merge rl_zoo3 hyperparameters: mappings key by key, ``env_wrapper``/``callback`` lists entry by entry (same
    class: kwargs merged; a new class appended), anything else replaced.

    :param base: the earlier hyperparameters
    :param override: the later ones
    :return: a new mapping (neither argument is changed)
    """
    merged = copy.deepcopy(base)
    for key, value in override.items():
        value = copy.deepcopy(value)
        if key in _CLASS_LISTS and merged.get(key) is not None and value is not None:
            entries = dict(_entries(merged[key]))
            for name, kwargs in _entries(value):
                entries[name] = merge(entries.get(name) or {}, kwargs or {}) if (kwargs or entries.get(name)) else None
            merged[key] = [name if kwargs is None else {name: kwargs} for name, kwargs in entries.items()]
        elif isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _check_keys(mapping: Any, allowed: frozenset[str], where: str) -> dict[str, Any]:
    if not isinstance(mapping, dict):
        raise HyperparameterError(f"{where} must be a mapping, got {mapping!r}")
    unknown = sorted(set(mapping) - allowed)
    if unknown:
        raise HyperparameterError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    return mapping


def resolve_base(algo: str, base: Any, where: str) -> dict[str, Any]:
    """
    :param algo: the algorithm whose base it is
    :param base: a mapping of hyperparameters, or ``"zoo:<env id>"``
    :param where: the grid file and key, for error messages
    :return: the hyperparameters (``zoo:<env id>``: a copy of that entry of ``zoo_hyperparams/<algo>.yml``)
    :raises HyperparameterError: naming ``where``, for another value, an algorithm without a zoo file or an env
        without an entry in it
    """
    if isinstance(base, dict):
        return base
    if not isinstance(base, str) or not base.startswith(ZOO_BASE) or not base[len(ZOO_BASE) :].strip():
        raise HyperparameterError(
            f"{where} must be a mapping of hyperparameters or '{ZOO_BASE}<env id>' (an entry of "
            f"zoo_hyperparams/{algo}.yml), got {base!r}"
        )
    env_id = base[len(ZOO_BASE) :].strip()
    try:
        path = hyperparams_path(algo)
    except HyperparameterError as error:
        raise HyperparameterError(f"{where}: {error}") from None
    entries = read_yaml(path)
    if env_id not in entries:
        raise HyperparameterError(f"{where}: {base!r}: {path} has no entry {env_id!r}; its entries are {sorted(entries)}")
    return load_hyperparams(algo, env_id, path)


def load_grid(path: str | Path = ORIGINAL_GRID, budget: str = "episodes") -> list[GridPoint]:
    """
    Expand a grid file into its points, in file order (groups, then the axes' product).

    :param path: the grid file (default: the original study's grid)
    :param budget: a key of the file's ``budgets`` (the original grid: ``"episodes"`` or ``"timesteps"``)
    :return: the points
    :raises HyperparameterError: naming the file and the key, for an unknown key, budget or algorithm base, a zoo base
        that names no entry, an empty axis, or two points with the same name
    """
    path = Path(path)
    grid = _check_keys(read_yaml(path), GRID_KEYS, str(path))
    budgets = grid.get("budgets") or {}
    if budget not in budgets:
        raise HyperparameterError(f"{path}: unknown budget {budget!r}; its budgets are {sorted(budgets)}")
    budget_entry = _check_keys(budgets[budget], BUDGET_KEYS, f"{path}: budgets.{budget}")
    test_patience = budget_entry.get("test_patience", DEFAULT_TEST_PATIENCE)
    valid_patience = isinstance(test_patience, int) and not isinstance(test_patience, bool) and test_patience >= 1
    if test_patience is not None and not valid_patience:
        raise HyperparameterError(
            f"{path}: budgets.{budget}.test_patience must be an integer >= 1 or null (no inactivity cut), "
            f"got {test_patience!r}"
        )
    groups = grid.get("groups")
    if not groups:
        raise HyperparameterError(f"{path}: 'groups' is missing or empty")
    points: list[GridPoint] = []
    bases: dict[str, dict[str, Any]] = {}
    for group_name, group in groups.items():
        where = f"{path}: groups.{group_name}"
        group = _check_keys(group, GROUP_KEYS, where)
        algo = group.get("algo")
        if algo not in (grid.get("base") or {}):
            raise HyperparameterError(f"{where}: algo {algo!r} has no entry in 'base' ({sorted(grid.get('base') or {})})")
        env = group.get("env", grid.get("env"))
        if not isinstance(env, str):
            raise HyperparameterError(f"{where}: no env (give 'env' in the group or at the top level)")
        axes = group.get("axes") or {}
        for axis, values in axes.items():
            if not isinstance(values, dict) or not values:
                raise HyperparameterError(f"{where}: axis {axis!r} must map tags to hyperparameters, got {values!r}")
        if algo not in bases:
            bases[algo] = resolve_base(algo, grid["base"][algo], f"{path}: base.{algo}")
        start = merge(bases[algo], group.get("hyperparams") or {})
        for combination in itertools.product(*(values.items() for values in axes.values())):
            hyperparams = start
            for _, override in combination:
                hyperparams = merge(hyperparams, override or {})
            hyperparams = merge(hyperparams, budget_entry.get("hyperparams") or {})
            tags = {axis: tag for axis, (tag, _) in zip(axes, combination, strict=True)}
            name = " ".join([group_name, *tags.values()])
            test_episodes = budget_entry.get("test_episodes")
            point = GridPoint(name, group_name, algo, env, tags, hyperparams, budget, test_episodes, path, test_patience)
            points.append(point)
    names = [point.name for point in points]
    duplicates = sorted({name for name in names if names.count(name) > 1})
    if duplicates:
        raise HyperparameterError(f"{path}: points with the same name: {duplicates}")
    return points


def main(argv: list[str] | None = None) -> int:
    """
    ``sb3-lex grid [FILE] [--budget NAME]``: list a grid's points and the command that trains each.

    :param argv: the arguments after ``grid``
    :return: 0
    """
    parser = argparse.ArgumentParser(
        prog="sb3-lex grid", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("grid", nargs="?", default=str(ORIGINAL_GRID), help="the grid file (default: the original grid)")
    parser.add_argument("--budget", default="episodes", help="a key of the grid's budgets (default: episodes)")
    args = parser.parse_args(argv)
    points = load_grid(args.grid, args.budget)
    for point in points:
        print(point.command())
    print(f"# {len(points)} points, budget {args.budget!r}, test phase of {points[0].test_episodes} episodes")
    return 0

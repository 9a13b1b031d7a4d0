"""
The YAML hyperparameters (RL Zoo's format) shipped with the package, and a light loader for them.

The files live in ``sb3_lex/zoo/hyperparams/`` (package data, so that a non-editable install has them);
the repository's top-level ``zoo_hyperparams/`` points at that folder. Reading an entry imports neither rl_zoo3 nor
torch, so benchmarks and scripts can use :func:`load_hyperparams` freely.
"""

import copy
from pathlib import Path
from typing import Any

import yaml

#: the folder of ``binned_dqn.yml``, ``lex_dqn.yml`` and ``grid_original.yml``
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"


class HyperparameterError(ValueError):
    """A hyperparameter file, entry or value that cannot be used; the message names the file and the key."""


def hyperparams_path(algo: str) -> Path:
    """
    :param algo: an algorithm name such as ``"lex_dqn"``
    :return: the path of the package's YAML file for it (``<HYPERPARAMS_DIR>/<algo>.yml``)
    :raises HyperparameterError: when the package has no file for ``algo``
    """
    path = HYPERPARAMS_DIR / f"{algo}.yml"
    if not path.is_file():
        known = sorted(p.stem for p in HYPERPARAMS_DIR.glob("*.yml") if not p.stem.startswith("grid"))
        raise HyperparameterError(f"The package has no hyperparameter file for algo {algo!r} ({path}); it has {known}")
    return path


def read_yaml(path: str | Path) -> dict[str, Any]:
    """
    :param path: a YAML file whose top level is a mapping
    :return: its content
    :raises HyperparameterError: naming the file, when it is missing, is not valid YAML or is not a mapping
    """
    path = Path(path)
    try:
        content = yaml.safe_load(path.read_text())
    except OSError as error:
        raise HyperparameterError(f"Cannot read the hyperparameter file {path}: {error}") from error
    except yaml.YAMLError as error:
        raise HyperparameterError(f"{path} is not valid YAML: {error}") from error
    if not isinstance(content, dict):
        raise HyperparameterError(f"{path} must hold a mapping at its top level, got {type(content).__name__}")
    return content


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """
    One entry of a hyperparameter file, as rl_zoo3 reads it: ``n_timesteps``, ``policy``, ``env_wrapper``,
    ``callback``, ``normalize``, ``policy_kwargs``, ... and the algorithm's constructor arguments.

    >>> load_hyperparams("lex_dqn", "Ant-v4")["env_wrapper"][0]
    {'sb3_lex.MultiObjectiveReward': {'objectives': '[5FWD,HLT,CST]'}}

    :param algo: ``"binned_dqn"`` or ``"lex_dqn"`` (or any algo with a file in ``path``'s place)
    :param env_id: the env id, a top-level key of the file (``"default"`` is used when present and the id is not)
    :param path: the YAML file; None: the package's file for ``algo``
    :return: a deep copy of the entry (changing it changes nothing else)
    :raises HyperparameterError: naming the file and the envs it has, when ``env_id`` is not among them
    """
    path = hyperparams_path(algo) if path is None else Path(path)
    content = read_yaml(path)
    key = env_id if env_id in content else "default" if "default" in content else None
    if key is None:
        raise HyperparameterError(f"{path} has no entry for {env_id!r}; its entries are {sorted(content)}")
    entry = content[key]
    if not isinstance(entry, dict):
        raise HyperparameterError(f"{path}: the entry {key!r} must be a mapping of hyperparameters, got {entry!r}")
    return copy.deepcopy(entry)

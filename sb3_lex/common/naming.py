"""
The run record: a label made from the hyperparameters in the original study's style, filesystem-safe folder names,
and ``run.json``, the file that keeps the label and every hyperparameter with the run.

A label reads ``<env> <model tags> | <reward tags> <size tag>``, e.g.
``Ant-v4 [LEX] [20S] [LT-5] [SL-01] [INT] | [HLT,5FWD,CST] [512,128]``:

- model tags: ``[BIN]`` (BinnedDQN) or ``[LEX]`` (LexDQN) (another algorithm: its name in capitals), ``[EP]``
  (target network copied at episode end), ``[EPS]`` (episodic epsilon decay), ``[<N>S]`` (N bins per dimension,
  when ``n_bins`` is given), ``[NOB]`` (no bias), and for LexDQN ``[LT-5]`` (threshold update rule, loss threshold
  0.5), ``[SL-01]`` (slack 0.01, always shown), ``[INT]`` (intersection
  selection), or ``[LAG]`` for the return-level rule (``selection="lagrangian"``, no slack tags), with
  ``[LB-2,1,1]`` for base weights that are not all 1 (``lagrangian_kwargs``). A number below 1 is written
  as the study did, ``-`` for ``0.`` (0.5: ``-5``, 0.01: ``-01``); 1 or more as it is (``LT1.5``); a per-objective
  slack lists its values (``[SL-01,-1]``); LexDQN's other tolerances are tagged when not 0: ``[AS<x>]``
  (``absolute_slack``) and ``[TS<x>]`` (``td_error_slack``, 1 by default: ``[TS1]``);
- reward tags: the objectives in priority order for LexDQN (``[HLT,5FWD,CST]``), one tag per term for a weighted
  sum (``[5FWD] [HLT] [CST]``), ``[ENV]`` for the env's own reward;
- size tag: ``[<hidden>,<batch size>]``. Two equal hidden layers are written as the study did (``[512,128]``:
  layers of 512, batches of 128); other layouts as ``512-128`` (one number per layer) or ``256x3`` (3 equal layers).
"""

import hashlib
import inspect
import json
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sb3_lex.common.rewards import ObjectivesSpec, format_objectives, parse_objectives

__all__ = [
    "RUN_RECORD_FILE",
    "constructor_defaults",
    "flat_hparams",
    "folder_name",
    "json_safe",
    "make_run_record",
    "model_tags",
    "read_run_record",
    "register_label_defaults",
    "reward_tags",
    "run_label",
    "size_tag",
    "write_run_record",
]

RUN_RECORD_FILE = "run.json"
#: algorithm name -> model tag
ALGO_TAGS = {"binned_dqn": "BIN", "lex_dqn": "LEX", "lex_sac": "LEXSAC"}
#: the algorithms whose objectives are in priority order (the others learn a weighted sum)
LEXICOGRAPHIC_ALGOS = ("lex_dqn", "lex_sac")
#: the longest folder name :func:`folder_name` returns (longer ones are cut and end in a hash of the label)
MAX_FOLDER_NAME = 150
_ALGO_NAME = re.compile(r"[a-z][a-z0-9_]*")


#: algorithm name -> the class whose constructor defaults a label reads, handed over by the algorithms
#: (:mod:`sb3_lex.algos` registers BinnedDQN and LexDQN), so that this module imports none of them
_LABEL_CLASSES: dict[str, type] = {}


def register_label_defaults(algo: str, algo_class: type) -> None:
    """
    Make a left-out constructor argument of ``algo`` label as ``algo_class``'s default (see :func:`run_label`).

    :param algo: the algorithm's name (``"lex_dqn"``)
    :param algo_class: its class; the defaults are those of its ``__init__`` and of its base classes' (a subclass's
        own default wins)
    """
    _check_algo(algo)
    if not inspect.isclass(algo_class):
        raise ValueError(f"algo_class must be a class, got {algo_class!r}")
    _LABEL_CLASSES[algo] = algo_class


def constructor_defaults(algo_class: type) -> dict[str, Any]:
    """
    :param algo_class: a class
    :return: the default of every constructor argument that has one, over the class and its bases (LexDQN: its own
        and BinnedDQN's, whose ``__init__`` its ``**kwargs`` passes on to)
    """
    defaults: dict[str, Any] = {}
    for cls in reversed(algo_class.__mro__):
        if "__init__" in vars(cls) and cls is not object:
            for name, parameter in inspect.signature(cls.__init__).parameters.items():
                if parameter.default is not inspect.Parameter.empty:
                    defaults[name] = parameter.default
    return defaults


def _defaults(algo: str) -> dict[str, Any]:
    """The constructor defaults of a registered algorithm, so that a left-out argument labels as its default."""
    defaults: dict[str, Any] = {"batch_size": 32, "policy_kwargs": None}
    if algo in _LABEL_CLASSES:
        defaults.update(constructor_defaults(_LABEL_CLASSES[algo]))
    return defaults


def _check_algo(algo: str) -> None:
    if not isinstance(algo, str) or _ALGO_NAME.fullmatch(algo) is None:
        raise ValueError(f"algo must be an algorithm name in lower case such as 'lex_dqn' or 'binned_dqn', got {algo!r}")


def _number_tag(value: float) -> str:
    """0.5 -> '-5', 0.01 -> '-01' (the study's form), 0 -> '0', 1.5 -> '1.5'."""
    value = float(value)
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"A tagged number must be finite and >= 0, got {value!r}")
    if 0 < value < 1:
        return "-" + f"{value:.12f}"[2:].rstrip("0")
    return format(value, "g") if float(format(value, "g")) == value else repr(value)


def _numbers_tag(value: Any) -> str:
    """One number, or one per objective joined by ``,`` (``[SL-01,-1]``)."""
    if isinstance(value, list | tuple | np.ndarray):
        return ",".join(_number_tag(item) for item in value)
    return _number_tag(value)


def _any_nonzero(value: Any) -> bool:
    return bool(np.any(np.asarray(value, dtype=np.float64) != 0.0))


def _resolved(algo: str, hyperparams: Mapping[str, Any]) -> dict[str, Any]:
    if not isinstance(hyperparams, Mapping):
        raise ValueError(f"hyperparams must be a mapping of constructor arguments, got {hyperparams!r}")
    return {**_defaults(algo), **hyperparams}


def model_tags(algo: str, hyperparams: Mapping[str, Any]) -> list[str]:
    """
    The model tags of a run, e.g. ``["LEX", "20S", "LT-5", "SL-01", "INT"]``.

    :param algo: ``"binned_dqn"``, ``"lex_dqn"`` or another algorithm's name (its tag is the name in capitals)
    :param hyperparams: the constructor arguments (left-out ones count as the algorithm's defaults)
    :return: the tags without brackets, in label order
    """
    _check_algo(algo)
    params = _resolved(algo, hyperparams)
    tags = [ALGO_TAGS.get(algo, algo.upper())]
    if params.get("target_update_interval") == "episode":
        tags.append("EP")
    if params.get("exploration_schedule") == "episodic":
        tags.append("EPS")
    n_bins = params.get("n_bins")
    if n_bins is not None:
        tags.append(f"{int(n_bins)}S")
    if (params.get("policy_kwargs") or {}).get("bias", True) is False:
        tags.append("NOB")
    if algo == "lex_dqn":
        if params["lex_update"] == "threshold":
            tags.append("LT" + _number_tag(params["loss_threshold"]))
        if params["selection"] == "lagrangian":
            # the return-level rule: no per-step slack; its base weights when they are not all 1
            tags.append("LAG")
            base = (params.get("lagrangian_kwargs") or {}).get("base_weights", 1.0)
            if any(float(b) != 1.0 for b in (base if isinstance(base, list | tuple) else [base])):
                tags.append("LB" + _numbers_tag(base))
            return tags
        tags.append("SL" + _numbers_tag(params["slack"]))
        # the other two tolerances of the preferred sets, tagged when they are used
        if _any_nonzero(params.get("absolute_slack", 0.0)):
            tags.append("AS" + _numbers_tag(params["absolute_slack"]))
        if _any_nonzero(params.get("td_error_slack", 0.0)):
            tags.append("TS" + _numbers_tag(params["td_error_slack"]))
        if params["selection"] == "intersection":
            tags.append("INT")
    return tags


def reward_tags(algo: str, objectives: ObjectivesSpec | None) -> str:
    """
    :param algo: the algorithm's name; those of :data:`LEXICOGRAPHIC_ALGOS` are lexicographic, any other learns a
        weighted sum
    :param objectives: the objective spec (see :func:`~sb3_lex.parse_objectives`), None for the env's own reward
    :return: ``"[HLT,5FWD,CST]"`` (lexicographic), ``"[5FWD] [HLT] [CST]"`` (weighted sum) or ``"[ENV]"``
    """
    _check_algo(algo)
    if objectives is None:
        if algo in LEXICOGRAPHIC_ALGOS:
            raise ValueError(f"A {algo} run needs objectives, e.g. '[5FWD,HLT,CST]'")
        return "[ENV]"
    if algo in LEXICOGRAPHIC_ALGOS:
        return format_objectives(objectives)
    return " ".join(f"[{objective.tag}]" for objective in parse_objectives(objectives))


def _layers_tag(net_arch: Any) -> str:
    if isinstance(net_arch, Mapping):  # actor-critic layouts: dict(pi=[...], qf=[...])
        return ",".join(f"{key}={_layers_tag(value)}" for key, value in net_arch.items())
    layers = [int(size) for size in net_arch]
    if not layers:
        return "0"
    if len(set(layers)) == 1:
        return str(layers[0]) if len(layers) == 2 else f"{layers[0]}x{len(layers)}"
    return "-".join(map(str, layers))


#: the hidden layers of an algorithm's policy when ``net_arch`` is not given (SB3's defaults; the others: [64, 64])
DEFAULT_NET_ARCH: dict[str, tuple[int, ...]] = {"sac": (256, 256), "lex_sac": (256, 256), "td3": (400, 300)}


def size_tag(hyperparams: Mapping[str, Any], default_net_arch: Any = (64, 64)) -> str:
    """
    :param hyperparams: the constructor arguments (``policy_kwargs["net_arch"]``, ``batch_size``)
    :param default_net_arch: the policy's layers when ``net_arch`` is not given (the package's policies: [64, 64])
    :return: e.g. ``"[512,128]"``, ``"[512-128,128]"``
    """
    net_arch = (hyperparams.get("policy_kwargs") or {}).get("net_arch") or default_net_arch
    return f"[{_layers_tag(net_arch)},{int(hyperparams.get('batch_size', 32))}]"


def _algo_size_tag(algo: str, hyperparams: Mapping[str, Any]) -> str:
    """:return: :func:`size_tag` of ``algo``'s run, its left-out arguments at the algorithm's defaults"""
    return size_tag(_resolved(algo, hyperparams), DEFAULT_NET_ARCH.get(algo, (64, 64)))


def run_label(algo: str, env_id: str, hyperparams: Mapping[str, Any], objectives: ObjectivesSpec | None = None) -> str:
    """
    The label of a run, a pure function of its settings, e.g.
    ``"Ant-v4 [LEX] [20S] [LT-5] [SL-01] [INT] | [HLT,5FWD,CST] [512,128]"``.

    :param algo: the algorithm's name (``"binned_dqn"``, ``"lex_dqn"``, or an SB3 algorithm's)
    :param env_id: the env id
    :param hyperparams: the constructor arguments (left-out ones count as the algorithm's defaults)
    :param objectives: the objective spec; None for the env's own reward
    :return: the label
    """
    if not isinstance(env_id, str) or not env_id.strip():
        raise ValueError(f"env_id must be a non-empty string, got {env_id!r}")
    tags = " ".join(f"[{tag}]" for tag in model_tags(algo, hyperparams))
    return f"{env_id} {tags} | {reward_tags(algo, objectives)} {_algo_size_tag(algo, hyperparams)}"


def folder_name(label: str) -> str:
    """
    A filesystem-safe folder name for a label: no brackets (they are glob patterns), spaces or ``|``; ``_`` between
    tags and ``__`` where the label has ``|``, e.g. ``Ant-v4_LEX_20S_LT-5_SL-01__HLT,5FWD,CST_512,128``.
    Only ``A-Z a-z 0-9 . , + = - _`` remain; a name longer than :data:`MAX_FOLDER_NAME` is cut and ends in a hash of
    the label, so that different labels keep different names.

    :param label: a run label (see :func:`run_label`)
    :return: the folder name
    """
    if not isinstance(label, str):
        raise ValueError(f"label must be a string, got {label!r}")
    halves = []
    for half in label.split("|"):
        tokens = [re.sub(r"[^A-Za-z0-9.,+=-]", "", token) for token in re.split(r"[\s\[\]]+", half)]
        halves.append("_".join(token for token in tokens if token))
    name = "__".join(half for half in halves if half)
    if not name.strip("._-"):
        raise ValueError(f"label {label!r} has no character a folder name can keep")
    if name[0] in ".-":  # no hidden folders, no names read as options
        name = "_" + name
    if len(name) > MAX_FOLDER_NAME:
        digest = hashlib.sha1(label.encode()).hexdigest()[:10]
        name = f"{name[: MAX_FOLDER_NAME - 11]}_{digest}"
    return name


def json_safe(value: Any) -> Any:
    """
    A JSON-safe copy of a hyperparameter value: mappings and sequences recursively, numpy scalars and arrays as
    Python values, classes and functions by their qualified name, anything else by its ``repr``.

    :param value: the value
    :return: made of dict, list, str, int, float, bool and None
    """
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, np.generic | np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, Mapping):
        return {str(key): json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [json_safe(item) for item in value]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if inspect.isclass(value) or inspect.isfunction(value) or inspect.isbuiltin(value):
        return f"{value.__module__}.{value.__qualname__}"
    return repr(value)


def flat_hparams(hyperparams: Mapping[str, Any]) -> dict[str, bool | int | float | str]:
    """
    Hyperparameters flattened for TensorBoard's HParams: nested keys joined by ``.``, lists written as strings.

    :param hyperparams: the constructor arguments
    :return: a flat mapping of scalar values (None becomes ``"None"``)
    """
    flat: dict[str, bool | int | float | str] = {}

    def add(prefix: str, value: Any) -> None:
        if isinstance(value, Mapping) and value:
            for key, item in value.items():
                add(f"{prefix}.{key}" if prefix else str(key), item)
        elif isinstance(value, bool | int | float | str):
            flat[prefix] = value
        else:
            safe = json_safe(value)
            flat[prefix] = safe if isinstance(safe, bool | int | float | str) else json.dumps(safe)

    add("", json_safe(dict(hyperparams)))
    return flat


def make_run_record(
    algo: str,
    env_id: str,
    hyperparams: Mapping[str, Any],
    objectives: ObjectivesSpec | None = None,
    seed: int | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """
    The run record (the content of ``run.json``): label, algo, env, seed, objectives, tags and hyperparameters.

    :param algo: the algorithm's name
    :param env_id: the env id
    :param hyperparams: the constructor arguments
    :param objectives: the objective spec; None for the env's own reward
    :param seed: the run's seed
    :param extra: more JSON-safe entries (e.g. ``n_timesteps``)
    :return: the record
    """
    if objectives is None:
        objectives_text = None
    elif algo in LEXICOGRAPHIC_ALGOS:
        objectives_text = format_objectives(objectives)
    else:
        objectives_text = "+".join(objective.tag for objective in parse_objectives(objectives))
    return {
        "label": run_label(algo, env_id, hyperparams, objectives),
        "algo": algo,
        "env": env_id,
        "seed": seed,
        "objectives": objectives_text,
        "tags": {
            "model": model_tags(algo, hyperparams),
            "reward": reward_tags(algo, objectives),
            "size": _algo_size_tag(algo, hyperparams),
        },
        "hyperparams": json_safe(dict(hyperparams)),
        **{key: json_safe(value) for key, value in extra.items()},
    }


def write_run_record(run_folder: str | os.PathLike, record: Mapping[str, Any]) -> Path:
    """
    Write ``run.json`` at the root of a run folder (atomically: a reader never sees half a file).

    :param run_folder: the run folder (created if needed)
    :param record: the record, see :func:`make_run_record`
    :return: the path of ``run.json``
    """
    folder = Path(run_folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / RUN_RECORD_FILE
    temporary = path.with_suffix(".json.tmp")
    temporary.write_text(json.dumps(json_safe(dict(record)), indent=2) + "\n", encoding="utf-8")
    os.replace(temporary, path)
    return path


def read_run_record(run_folder: str | os.PathLike) -> dict[str, Any]:
    """
    :param run_folder: a run folder
    :return: its ``run.json``
    :raises FileNotFoundError: naming the folder, when it has no ``run.json``
    """
    path = Path(run_folder) / RUN_RECORD_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{run_folder} has no {RUN_RECORD_FILE} (the run record written when training starts)")
    return json.loads(path.read_text(encoding="utf-8"))

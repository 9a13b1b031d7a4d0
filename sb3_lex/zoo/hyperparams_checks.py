"""
The checks of an rl_zoo3 hyperparameter entry and of the ``-params`` values, made before anything is built: every
key is an rl_zoo3 key or a constructor argument of the algorithm (:func:`check_hyperparams`), every wrapper and
callback imports and takes its keyword arguments, and each ``-params`` value can be of the type the constructor
takes (:func:`check_params_types`). A failed check is a :class:`~sb3_lex.zoo.hyperparams_files.HyperparameterError`
naming the key and where it comes from.
"""

import collections.abc
import inspect
import types
import typing
from typing import Any

import rl_zoo3.exp_manager
from rl_zoo3.utils import ALGOS, get_class_by_name
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv

from sb3_lex.zoo.hyperparams_files import HyperparameterError

__all__ = [
    "COMMAND_KEYS",
    "EVAL_NAMESPACE",
    "ZOO_KEYS",
    "check_hyperparams",
    "check_params_types",
    "constructor_annotations",
    "constructor_parameters",
    "value_matches",
    "wrapper_entries",
]

#: keys of an rl_zoo3 entry that are not constructor arguments (read by ExperimentManager itself)
ZOO_KEYS = frozenset(
    {
        "n_timesteps",
        "n_envs",
        "normalize",
        "normalize_kwargs",
        "env_wrapper",
        "vec_env_wrapper",
        "callback",
        "frame_stack",
        "env_kwargs",
        "monitor_kwargs",
        "noise_type",
        "noise_std",
    }
)
#: constructor arguments the command sets itself
COMMAND_KEYS = {"env": "--env", "seed": "--seed", "verbose": "--verbose", "device": "--device", "tensorboard_log": "-tb"}
# rl_zoo3 evaluates string values (policy_kwargs: "dict(activation_fn=nn.ReLU)") in its exp_manager's namespace
EVAL_NAMESPACE = vars(rl_zoo3.exp_manager)


def constructor_parameters(algo_class: type) -> set[str]:
    """
    :param algo_class: an algorithm class
    :return: the names its constructor accepts, following ``**kwargs`` to the base classes (LexDQN -> BinnedDQN)
    """
    names: set[str] = set()
    for cls in algo_class.__mro__:
        if "__init__" not in vars(cls):
            continue
        parameters = inspect.signature(cls.__init__).parameters.values()
        names.update(p.name for p in parameters if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) and p.name != "self")
        if not any(p.kind == p.VAR_KEYWORD for p in parameters):
            break
    return names


def wrapper_entries(spec: Any, key: str, source: str) -> list[tuple[str, dict[str, Any]]]:
    """
    :param spec: an ``env_wrapper`` / ``callback`` value: a name, ``{name: kwargs}``, or a list of them
    :param key: the YAML key, for messages
    :param source: where the value comes from, for messages
    :return: ``(name, kwargs)`` per entry
    """
    entries = []
    for item in spec if isinstance(spec, list) else [spec]:
        if isinstance(item, str):
            entries.append((item, {}))
        elif isinstance(item, dict) and len(item) == 1:
            name, kwargs = next(iter(item.items()))
            if not isinstance(name, str) or not isinstance(kwargs, dict | None):
                raise HyperparameterError(f"{source}: {key} entry {item!r} must be 'module.Class: {{kwarg: value}}'")
            entries.append((name, kwargs or {}))
        else:
            raise HyperparameterError(
                f"{source}: {key} entry {item!r} must be a class name or a one-key mapping 'module.Class: {{kwargs}}'"
                " (check the indentation)"
            )
    return entries


def _check_class(name: str, kwargs: dict[str, Any], key: str, source: str, first_argument: bool) -> type:
    if "." not in name:
        raise HyperparameterError(f"{source}: {key} {name!r} must be a full name such as 'sb3_lex.MultiDiscreteToBox'")
    try:
        cls = get_class_by_name(name)
    except (ImportError, AttributeError) as error:
        raise HyperparameterError(f"{source}: {key} {name!r} cannot be imported: {error}") from None
    try:
        signature = inspect.signature(cls)
        signature.bind(None, **kwargs) if first_argument else signature.bind(**kwargs)
    except TypeError as error:
        raise HyperparameterError(f"{source}: {key} {name}{kwargs}: {error}") from None
    except ValueError:  # no signature to check (a builtin)
        pass
    return cls


def check_hyperparams(algo: str, hyperparams: dict[str, Any], source: str) -> None:
    """
    Check an rl_zoo3 entry before anything is built: every key is an rl_zoo3 key or a constructor argument of the
    algorithm, every wrapper and callback imports and takes its keyword arguments, ``policy_kwargs`` is a mapping.

    :param algo: a key of rl_zoo3's ``ALGOS``
    :param hyperparams: the entry (with the ``-params`` overrides)
    :param source: where the entry comes from (file and env), for messages
    :raises HyperparameterError: naming the offending key, what is allowed, and ``source``
    """
    allowed = constructor_parameters(ALGOS[algo]) - set(COMMAND_KEYS)
    for key in hyperparams:
        if key in COMMAND_KEYS:
            raise HyperparameterError(f"{source}: {key!r} is set by the command ({COMMAND_KEYS[key]}), not by the YAML")
        if key not in ZOO_KEYS and key not in allowed:
            raise HyperparameterError(
                f"{source}: unknown hyperparameter {key!r} for {algo} ({ALGOS[algo].__name__}); allowed: rl_zoo3's "
                f"{sorted(ZOO_KEYS)} and the constructor's {sorted(allowed)}"
            )
    if "n_timesteps" not in hyperparams:
        raise HyperparameterError(f"{source}: 'n_timesteps' is missing (the training budget in env steps)")
    for key in ("env_wrapper", "vec_env_wrapper"):
        if hyperparams.get(key) is not None:
            for name, kwargs in wrapper_entries(hyperparams[key], key, source):
                _check_class(name, kwargs, key, source, first_argument=True)
    if hyperparams.get("callback") is not None:
        for name, kwargs in wrapper_entries(hyperparams["callback"], "callback", source):
            cls = _check_class(name, kwargs, "callback", source, first_argument=False)
            if not (isinstance(cls, type) and issubclass(cls, BaseCallback)):
                raise HyperparameterError(f"{source}: callback {name!r} is not an SB3 BaseCallback")
    policy_kwargs = hyperparams.get("policy_kwargs")
    if isinstance(policy_kwargs, str):
        try:
            policy_kwargs = eval(policy_kwargs, EVAL_NAMESPACE)  # rl_zoo3 evaluates this string the same way
        except Exception as error:
            raise HyperparameterError(f"{source}: policy_kwargs {hyperparams['policy_kwargs']!r}: {error!r}") from None
    if policy_kwargs is not None and not isinstance(policy_kwargs, dict):
        raise HyperparameterError(f"{source}: policy_kwargs must be a mapping, got {policy_kwargs!r}")


def constructor_annotations(algo_class: type) -> dict[str, Any]:
    """
    :param algo_class: an algorithm class
    :return: the type hints of its constructor's arguments, following ``**kwargs`` to the base classes (the most
        derived class's hint wins)
    """
    hints: dict[str, Any] = {}
    for cls in algo_class.__mro__:
        if "__init__" not in vars(cls) or cls is object:
            continue
        try:
            # SB3's GymEnv names VecEnv as a forward reference, which the class's module need not import
            found = typing.get_type_hints(cls.__init__, localns={"VecEnv": VecEnv})
        except Exception:  # hints that do not resolve: nothing is checked for that class
            found = {}
        hints.update({key: value for key, value in found.items() if key not in hints and key != "return"})
        if not any(p.kind == p.VAR_KEYWORD for p in inspect.signature(cls.__init__).parameters.values()):
            break
    return hints


def value_matches(value: Any, annotation: Any) -> bool:
    """
    Whether a hyperparameter value can be what a constructor's type hint asks for, as rl_zoo3 hands it over: a
    string may stand for a schedule (``"lin_0.001"``), a class or ``policy_kwargs`` (rl_zoo3 converts them), a list
    for a tuple or sequence; the elements of containers are not checked.

    :param value: the value
    :param annotation: the type hint
    :return: False only when the value cannot be of that type
    """
    origin, arguments = typing.get_origin(annotation), typing.get_args(annotation)
    if annotation is Any or annotation is inspect.Parameter.empty:
        return True
    if origin in (typing.Union, types.UnionType):
        return any(value_matches(value, argument) for argument in arguments)
    if annotation is type(None):
        return value is None
    if origin is typing.Literal:
        return value in arguments
    if annotation is bool:
        return isinstance(value, bool)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if annotation is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if annotation is str:
        return isinstance(value, str)
    if annotation is type or origin is type or origin is collections.abc.Callable or annotation is collections.abc.Callable:
        return callable(value) or isinstance(value, str)
    if origin in (dict, collections.abc.Mapping):
        return isinstance(value, dict | str)
    if origin in (tuple, list, collections.abc.Sequence):
        return isinstance(value, list | tuple)
    if isinstance(annotation, type):
        return isinstance(value, (annotation, str))
    return True


def _hint_text(annotation: Any) -> str:
    text = getattr(annotation, "__name__", None) if isinstance(annotation, type) else None
    return text or str(annotation).replace("typing.", "").replace("collections.abc.", "")


def check_params_types(algo: str, custom: dict[str, Any], source: str) -> None:
    """
    Check the ``-params`` values against the algorithm's constructor before anything is built, so that a value the
    model would reject is named with its key and its origin.

    :param algo: a key of rl_zoo3's ``ALGOS``
    :param custom: the ``-params`` values (already evaluated by rl_zoo3)
    :param source: where they come from, for messages
    :raises HyperparameterError: naming the key, the value, its type and the type the constructor takes
    """
    algo_class = ALGOS[algo]
    hints = constructor_annotations(algo_class)
    for key, value in custom.items():
        if key in hints and not value_matches(value, hints[key]):
            hint = ""
            if hints[key] is int and isinstance(value, float) and value.is_integer():
                hint = f" (write {int(value)})"
            elif isinstance(value, str):
                hint = " (a string: drop the quotes for a number or a boolean)"
            raise HyperparameterError(
                f"{source}: {key}={value!r} is a {type(value).__name__}, but {algo_class.__name__} takes {key} as "
                f"{_hint_text(hints[key])}{hint}"
            )

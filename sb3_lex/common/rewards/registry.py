"""
The reward-component registry: :class:`RewardComponent`, :func:`register_reward_component` and the read-only
:data:`REWARD_COMPONENTS`. The built-in components register themselves in :mod:`.components`.

A *reward component* is a small named function ``fn(prev_info, action, info, env) -> float`` of the previous
step's info, the action, the new info and the wrapper (``env``; ``env.unwrapped`` is the MuJoCo env).
"""

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, SupportsFloat

if TYPE_CHECKING:
    from sb3_lex.common.rewards.wrapper import MultiObjectiveReward

__all__ = [
    "REWARD_COMPONENTS",
    "BindFn",
    "CheckFn",
    "ComponentUnavailableError",
    "RewardComponent",
    "RewardFn",
    "register_reward_component",
]

#: ``fn(prev_info, action, info, env) -> float``: the per-step function of a reward component
RewardFn = Callable[[dict[str, Any], Any, dict[str, Any], "MultiObjectiveReward"], SupportsFloat]
#: ``bind(env, info) -> RewardFn``: chooses the per-step function once, at the first step, from the first info
BindFn = Callable[["MultiObjectiveReward", dict[str, Any]], RewardFn]
#: ``check(env) -> None``: called at construction, raises ``ComponentUnavailableError`` if the env cannot provide it
CheckFn = Callable[["MultiObjectiveReward"], None]

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
# R0, R1, ...: the entries of the wrapped env's own reward vector (mo-gymnasium envs); reserved names
_VECTOR_ENTRY = re.compile(r"R(0|[1-9][0-9]*)")


class ComponentUnavailableError(ValueError):
    """The wrapped env cannot provide a reward component (missing info key, attribute or action space)."""


@dataclass(frozen=True)
class RewardComponent:
    """
    A registered reward component.

    :param name: the name used in objective specs (case-sensitive)
    :param fn: the per-step function ``fn(prev_info, action, info, env) -> float`` (or None when ``bind`` is given)
    :param bind: ``bind(env, info) -> fn``, called once at the first step with the first step's info,
        for components whose function depends on what the env reports; raises ``ComponentUnavailableError``
    :param check: ``check(env)``, called when the wrapper is built; raises ``ComponentUnavailableError``
    :param description: one line for documentation and error messages
    """

    name: str
    fn: RewardFn | None = None
    bind: BindFn | None = None
    check: CheckFn | None = None
    description: str = ""

    def make_fn(self, env: "MultiObjectiveReward", info: dict[str, Any]) -> RewardFn:
        """
        :param env: the wrapper
        :param info: the info of the first step
        :return: the per-step function for this env
        """
        if self.bind is not None:
            return self.bind(env, info)
        assert self.fn is not None
        return self.fn


_REGISTRY: dict[str, RewardComponent] = {}
#: Read-only view of the registered components, name -> ``RewardComponent`` (``R0``, ``R1``, ... are not listed:
#: they exist on vector-reward envs only)
REWARD_COMPONENTS: Mapping[str, RewardComponent] = MappingProxyType(_REGISTRY)


def register_reward_component(
    name: str,
    fn: RewardFn | None = None,
    *,
    bind: BindFn | None = None,
    check: CheckFn | None = None,
    description: str = "",
    overwrite: bool = False,
) -> RewardComponent:
    """
    Register a reward component so that objective specs can name it.

    A ``KeyError`` raised by ``fn`` (a missing info key) becomes a ``ComponentUnavailableError`` naming the env
    and its info keys. Registration is per process: register in a module that the env's process imports
    (e.g. the one defining ``fn``) when using ``SubprocVecEnv`` with the ``spawn`` start method.

    :param name: a name such as ``"SPD"``: letters, digits and ``_``, not starting with a digit,
        case-sensitive; ``R0``, ``R1``, ... are reserved for the entries of a vector reward
    :param fn: ``fn(prev_info, action, info, env) -> float``; ``env`` is the ``MultiObjectiveReward`` wrapper
        (``env.unwrapped``, ``env.spawn_xy``, ``env.env_reward`` are available)
    :param bind: instead of ``fn``: ``bind(env, info) -> fn``, called once at the first step, so that the
        choice of info keys or attributes is made once, not at every step
    :param check: optional ``check(env)`` run when the wrapper is built, raising ``ComponentUnavailableError``
    :param description: one line describing the component
    :param overwrite: allow replacing an already registered component
    :return: the registered component
    """
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        raise ValueError(f"A reward component name must be letters, digits and '_', not starting with a digit, got {name!r}")
    if _VECTOR_ENTRY.fullmatch(name):
        raise ValueError(f"{name!r} is reserved for entry {name[1:]} of a vector reward (R0, R1, ...)")
    if (fn is None) == (bind is None):
        raise ValueError(f"Give exactly one of fn and bind for reward component {name!r}")
    for label, value in (("fn", fn), ("bind", bind), ("check", check)):
        if value is not None and not callable(value):
            raise ValueError(f"{label} of reward component {name!r} must be callable, got {value!r}")
    if name in _REGISTRY and not overwrite:
        raise ValueError(f"Reward component {name!r} is already registered; pass overwrite=True to replace it")
    component = RewardComponent(name=name, fn=fn, bind=bind, check=check, description=description)
    _REGISTRY[name] = component
    return component


def _known_components() -> str:
    return ", ".join(sorted(_REGISTRY)) + ", and R0, R1, ... (the entries of a vector reward)"


def _check_name(name: str, where: str) -> None:
    if name in _REGISTRY or _VECTOR_ENTRY.fullmatch(name):
        return
    hint = ""
    matches = [known for known in _REGISTRY if known.lower() == name.lower()]
    if matches:
        hint = f" (names are case-sensitive: did you mean {matches[0]!r}?)"
    raise ValueError(f"Unknown reward component {name!r} in {where}{hint}; known components: {_known_components()}")

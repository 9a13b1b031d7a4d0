"""
Objectives and their spec syntax: an *objective* is a weighted reward component, and a spec such as
``"[5FWD,HLT,CST]"`` lists objectives in priority order (:func:`parse_objectives`, :func:`format_objectives`).
"""

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Real
from typing import Any, Union

from sb3_lex.common.rewards.registry import _NAME, _check_name, _known_components

__all__ = ["Objective", "ObjectivesSpec", "format_objectives", "parse_objectives"]

#: What ``parse_objectives`` accepts
ObjectivesSpec = Union[str, "Objective", Sequence[Union[str, "Objective", tuple[float, str]]]]

# one term of a spec string: an optional weight (optionally followed by '*'), then a component name
_TERM = re.compile(
    r"\s*(?:(?P<weight>[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)\s*\*?\s*)?(?P<name>[A-Za-z_][A-Za-z0-9_]*)\s*"
)
# a name that would be read as the exponent of the weight before it ("2E5X" is 2e5 * X): tags write "2*E5X"
_EXPONENT_LIKE = re.compile(r"[eE][0-9]")


def _format_weight(weight: float) -> str:
    text = format(weight, "g")
    if float(text) != weight:  # "g" keeps 6 significant digits: fall back to the shortest exact form
        text = repr(weight)
        if text.endswith(".0"):
            text = text[:-2]
    return text


@dataclass(frozen=True)
class Objective:
    """
    A weighted reward component: the objective ``weight * component``.

    :param component: the component's name, e.g. ``"FWD"`` (checked against the registry by ``parse_objectives``)
    :param weight: a finite, non-zero real number
    """

    component: str
    weight: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.component, str) or _NAME.fullmatch(self.component) is None:
            raise ValueError(f"An objective's component must be a name such as 'FWD', got {self.component!r}")
        weight = self.weight
        if isinstance(weight, bool) or not isinstance(weight, Real):
            raise ValueError(f"The weight of objective {self.component!r} must be a real number, got {weight!r}")
        weight = float(weight)
        if not math.isfinite(weight) or weight == 0.0:
            raise ValueError(f"The weight of objective {self.component!r} must be finite and non-zero, got {weight!r}")
        object.__setattr__(self, "weight", weight)

    @property
    def tag(self) -> str:
        """The canonical short form: ``"5FWD"``, ``"HLT"`` (weight 1), ``"0.5CST"``, ``"-1DST"``."""
        if self.weight == 1.0:
            return self.component
        separator = "*" if _EXPONENT_LIKE.match(self.component) else ""
        return f"{_format_weight(self.weight)}{separator}{self.component}"


def _parse_string(spec: str) -> list[Objective]:
    text = spec.strip()
    if text.startswith("[") and text.endswith("]"):
        text = text[1:-1]
    if "[" in text or "]" in text:
        raise ValueError(f"Unbalanced brackets in objective spec {spec!r}: expected e.g. '[5FWD,HLT,CST]'")
    if not text.strip():
        raise ValueError(
            f"Empty objective spec {spec!r}: expected e.g. '[5FWD,HLT,CST]'; known components: {_known_components()}"
        )
    objectives = []
    position = 0
    while True:
        match = _TERM.match(text, position)
        if match is None:
            raise ValueError(
                f"Cannot read an objective at {text[position:]!r} in spec {spec!r}: expected [weight]NAME "
                f"such as '5FWD' or 'HLT', separated by ',' or '+'"
            )
        weight = 1.0 if match["weight"] is None else float(match["weight"])
        try:
            objectives.append(Objective(match["name"], weight))
        except ValueError as error:
            raise ValueError(f"{error} (term {match.group().strip()!r} of spec {spec!r})") from None
        position = match.end()
        if position == len(text):
            return objectives
        if text[position] not in ",+":
            raise ValueError(
                f"Expected ',' or '+' after {match.group().strip()!r} in objective spec {spec!r}, got {text[position:]!r}"
            )
        position += 1


def _parse_item(item: Any, spec: Any) -> Objective:
    if isinstance(item, Objective):
        return item
    if isinstance(item, str):
        parsed = _parse_string(item)
        if len(parsed) != 1:
            raise ValueError(f"Each item of objective list {spec!r} must be one objective, got {item!r}")
        return parsed[0]
    if isinstance(item, tuple | list) and len(item) == 2 and isinstance(item[1], str):
        return Objective(item[1], item[0])
    raise ValueError(f"Cannot read objective {item!r} in {spec!r}: expected 'NAME', '5NAME', (weight, 'NAME') or an Objective")


def parse_objectives(spec: ObjectivesSpec) -> tuple[Objective, ...]:
    """
    Parse an objective spec: weighted reward components in priority order.

    Accepted forms: ``"[5FWD,HLT,CST]"``, ``"5FWD+HLT+CST"``, ``"[2.5*FWD, -1e-2CST]"``,
    ``[(5, "FWD"), "HLT", "CST"]``, an ``Objective`` or a sequence of them (returned as a tuple).
    A weight is a decimal number before the name (optionally followed by ``*``); no weight means 1.
    Names are case-sensitive. ``R0``, ``R1``, ... name the entries of a vector reward (mo-gymnasium envs):
    whether the env has them is checked by ``MultiObjectiveReward``.

    :param spec: the spec
    :return: the objectives, in priority order
    :raises ValueError: on an empty spec, an unknown or duplicated component, or a zero or non-finite weight
    """
    if isinstance(spec, str):
        objectives = _parse_string(spec)
    elif isinstance(spec, Objective):
        objectives = [spec]
    elif isinstance(spec, Sequence):
        objectives = [_parse_item(item, spec) for item in spec]
    else:
        raise ValueError(f"An objective spec must be a string such as '[5FWD,HLT,CST]' or a sequence, got {spec!r}")
    if not objectives:
        raise ValueError(f"Empty objective spec {spec!r}; known components: {_known_components()}")
    seen = set()
    for objective in objectives:
        _check_name(objective.component, f"objective spec {spec!r}")
        if objective.component in seen:
            raise ValueError(f"Reward component {objective.component!r} appears more than once in objective spec {spec!r}")
        seen.add(objective.component)
    return tuple(objectives)


def format_objectives(objectives: ObjectivesSpec) -> str:
    """
    The canonical tag string of a spec, e.g. ``"[5FWD,HLT,CST]"``: ``parse_objectives`` reads it back exactly.

    :param objectives: anything ``parse_objectives`` accepts
    :return: the tag string
    """
    return "[" + ",".join(objective.tag for objective in parse_objectives(objectives)) + "]"

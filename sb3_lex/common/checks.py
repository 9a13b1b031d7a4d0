"""
Argument checks shared by the algorithms' constructors: each raises a ``ValueError`` that names the argument, the
value it got and what is allowed, so a constructor states its rules in one line each.
"""

import math
from collections.abc import Sequence
from typing import Any

import numpy as np


def is_number(value: Any) -> bool:
    """:return: whether ``value`` is a finite real number (``True``/``False`` are not numbers here)"""
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool) and math.isfinite(value)


def check_choice(name: str, value: Any, allowed: Sequence[Any]) -> None:
    """:raises ValueError: unless ``value`` is one of ``allowed``"""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {tuple(allowed)}, got {value!r}")


def check_bool(name: str, value: Any) -> None:
    """:raises ValueError: unless ``value`` is True or False"""
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be True or False, got {value!r}")


def check_int(name: str, value: Any, minimum: int = 0) -> None:
    """:raises ValueError: unless ``value`` is an int >= ``minimum``"""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")


def check_number(
    name: str, value: Any, low: float = -math.inf, high: float = math.inf, *, low_open: bool = False, high_open: bool = False
) -> None:
    """
    :raises ValueError: unless ``value`` is a finite number in the interval from ``low`` to ``high`` (each end
        closed unless ``low_open`` / ``high_open``)
    """
    if not is_number(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    above = value > low if low_open else value >= low
    inside = is_number(value) and above and (value < high if high_open else value <= high)
    if not inside:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        raise ValueError(f"{name} must be a finite number in {interval}, got {value!r}")


def check_numbers(name: str, value: Any, low: float = 0.0, high: float = math.inf, *, high_open: bool = False) -> None:
    """:raises ValueError: unless ``value`` is one number in ``[low, high]`` or a non-empty list of them"""
    values = list(value) if isinstance(value, list | tuple) else [value]
    if not values or not all(is_number(v) and low <= v and (v < high if high_open else v <= high) for v in values):
        interval = f"[{low:g}, {high:g}{')' if high_open else ']'}"
        raise ValueError(f"{name} must be a finite number in {interval} or a list of them, got {value!r}")

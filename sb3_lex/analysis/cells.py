"""
How the report writes a value in a table that a person reads (the HTML page, the Markdown tables).

A missing value (None, NaN, ``pd.NA``, NaT, a text that only says so, ``"None"``, ``"nan"``, or an empty text) is an
em dash, :data:`MISSING`, in every such table; a number has four significant digits, a whole number all its digits; a
column that only repeats another column (a run's group named like the run) is left out. The CSV tables and
``summary.json`` keep every column and write missing values as empty cells / ``null``, for programs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["MISSING", "cell_text", "drop_repeated_columns", "is_missing", "readable_table"]

#: What a table a person reads shows for a missing value
MISSING = "\u2014"
_MISSING_TEXTS = frozenset({"None", "none", "nan", "NaN", "NAN", "<NA>", "NaT"})


def is_missing(value: Any) -> bool:
    """:return: True for None, NaN, ``pd.NA``, NaT and the texts ``"None"``, ``"nan"``, ``"NaN"``, ``"<NA>"``, ``"NaT"``"""
    if value is None or value is pd.NA or value is pd.NaT:
        return True
    if isinstance(value, (float, np.floating)):
        return math.isnan(value)
    if isinstance(value, str):
        return value.strip() in _MISSING_TEXTS
    return False


def cell_text(value: Any) -> str:
    """
    One value as a table cell.

    :param value: any value of a report table
    :return: :data:`MISSING` for a missing value or an empty text (every cell without a value looks the same); a
        whole number (int, or a float without fraction below 1e15) with all its digits; another float with four
        significant digits; anything else as ``str``
    """
    if is_missing(value) or (isinstance(value, str) and not value.strip()):
        return MISSING
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        if float(value).is_integer() and abs(value) < 1e15:
            return str(int(value))
        return f"{value:.4g}"
    return str(value)


def drop_repeated_columns(frame: pd.DataFrame, columns: Sequence[str]) -> pd.DataFrame:
    """
    Leave out each of ``columns`` whose values equal another column's in every row (compared as cell text).

    :param frame: a table
    :param columns: the columns that may go (the others always stay), e.g. ``["group"]`` of the runs table, whose
        values are the run names when each run is its own group
    :return: the table without the repeated columns (the same table when none repeats, or when it has no rows)
    :raises KeyError: naming a column of ``columns`` that the table lacks
    """
    unknown = [column for column in columns if column not in frame.columns]
    if unknown:
        raise KeyError(f"drop_repeated_columns: the table has no column {unknown[0]!r}; its columns: {list(frame.columns)}")
    if frame.empty:
        return frame
    texts = {column: [cell_text(value) for value in frame[column]] for column in frame.columns}
    dropped: list[str] = []
    for column in columns:
        if any(other != column and other not in dropped and texts[other] == texts[column] for other in frame.columns):
            dropped.append(column)
    return frame.drop(columns=dropped)


def readable_table(frame: pd.DataFrame, repeated: Sequence[str] = ()) -> pd.DataFrame:
    """
    A table as a person reads it: every cell as text (:func:`cell_text`), ``repeated`` columns that only repeat
    another left out (:func:`drop_repeated_columns`).

    :param frame: a report table
    :param repeated: the columns that may be left out when they repeat another
    :return: a new table of strings, same row order
    """
    present = [column for column in repeated if column in frame.columns]
    kept = drop_repeated_columns(frame, present)
    return pd.DataFrame(
        {column: [cell_text(value) for value in kept[column]] for column in kept.columns}, index=kept.index, dtype=object
    )

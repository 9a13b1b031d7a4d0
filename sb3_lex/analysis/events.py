"""
Reading one TensorBoard event file for the report: its scalars, its HParams, its ``SessionLog.START`` steps.

The package has one reader, :func:`read_event_file`: the TFRecord framing is walked and every record's CRC-32C
checked with numpy over all records at once (:mod:`sb3_lex.common.event_files`), then each record is parsed with
TensorBoard's own ``Event`` protobuf. tbparse gives the same scalars about 10x slower (its CRC check is pure Python;
"Report speed" in ``benchmarks/RESULTS.md``); ``tests/test_analysis.py`` checks the two agree. An empty, truncated or
corrupt file is a :class:`LoadProblem`, never an exception: the records before the damage are kept.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np

from sb3_lex.common.event_files import first_bad_record, frame_records

__all__ = ["Curve", "EventFileContents", "LoadProblem", "read_event_file"]

Severity = Literal["skipped", "trimmed", "note"]
#: tag -> (steps, values) while the records are read
_Scalars = dict[str, tuple[list[int], list[float]]]


class Curve(NamedTuple):
    """One scalar tag of a run: its steps (env timesteps) and values, in file order (stable-sorted by step)."""

    steps: np.ndarray
    values: np.ndarray


@dataclass
class LoadProblem:
    """
    Something wrong or missing in the input, reported in the output.

    :param path: the file or folder concerned
    :param kind: a short name (``empty event file``, ``truncated event file``, ``corrupt event file``, ``no params``,
        ``unsafe params``, ``bad run record``, ``no scalars``, ``unequal length``, ``not grouped``, ...)
    :param message: what happened and what was done about it
    :param severity: ``skipped`` (the file or run is left out), ``trimmed`` (part of it is used), ``note``
    """

    path: str
    kind: str
    message: str
    severity: Severity = "note"


@dataclass
class EventFileContents:
    """
    What one event file holds for the report.

    :param scalars: tag -> (steps, values)
    :param hparams: the TensorBoard HParams (session start info), empty when none
    :param n_records: records read (the file-version record included)
    :param problem: what was wrong with the file, if anything
    :param session_starts: the steps of its ``SessionLog.START`` records (``SummaryWriter(purge_step=...)``, a
        resumed run): TensorBoard drops what the earlier files of the folder hold at those steps or later
    """

    scalars: dict[str, Curve]
    hparams: dict[str, Any]
    n_records: int
    problem: LoadProblem | None = None
    session_starts: list[int] = field(default_factory=list)


def _scalar_from_value(value: Any) -> float | None:
    kind = value.WhichOneof("value")
    if kind == "simple_value":
        return float(value.simple_value)
    if kind == "tensor" and not value.tensor.tensor_shape.dim:
        tensor = value.tensor
        if tensor.float_val:
            return float(tensor.float_val[0])
        if tensor.double_val:
            return float(tensor.double_val[0])
        if tensor.tensor_content and tensor.dtype in (1, 2):  # DT_FLOAT, DT_DOUBLE
            return float(np.frombuffer(tensor.tensor_content, dtype=np.float32 if tensor.dtype == 1 else np.float64)[0])
    return None


def _hparams_from_value(value: Any) -> dict[str, Any]:
    from tensorboard.plugins.hparams.plugin_data_pb2 import HParamsPluginData

    data = HParamsPluginData.FromString(value.metadata.plugin_data.content)
    if not data.HasField("session_start_info"):
        return {}
    result: dict[str, Any] = {}
    for name, hparam in data.session_start_info.hparams.items():
        kind = hparam.WhichOneof("kind")
        result[name] = getattr(hparam, kind) if kind else None
    return result


def _collect(scalars: _Scalars) -> dict[str, Curve]:
    curves = {}
    for tag, (steps, values) in scalars.items():
        step_array = np.asarray(steps, dtype=np.int64)
        value_array = np.asarray(values, dtype=np.float64)
        order = np.argsort(step_array, kind="stable")
        curves[tag] = Curve(step_array[order], value_array[order])
    return curves


def _purge(scalars: _Scalars, step: int) -> None:
    """TensorBoard's purge at a ``SessionLog.START``: drop every value at ``step`` or later."""
    for tag, (steps, values) in scalars.items():
        kept = [(s, v) for s, v in zip(steps, values, strict=True) if s < step]
        scalars[tag] = ([s for s, _ in kept], [v for _, v in kept])


def _damage(path: Path, kind: str, message: str, kept: int) -> LoadProblem:
    """A damaged file is ``trimmed`` when a record besides the file version is kept, else ``skipped``."""
    return LoadProblem(str(path), kind, message, "trimmed" if kept > 1 else "skipped")


def _framing(path: Path, data: bytes) -> tuple[np.ndarray, np.ndarray, int, LoadProblem | None]:
    """:return: payload offsets and lengths, how many records pass the CRC check, and the damage found, if any"""
    headers, offsets, lengths, tail = frame_records(data)
    first_bad, where = first_bad_record(data, headers, offsets, lengths)
    usable = min(first_bad, int(np.sum(offsets >= 0)))
    if first_bad < len(headers):
        message = (
            f"CRC check of the record {where} failed at byte {int(headers[first_bad])} (record {first_bad});"
            f" kept the {usable} records before it"
        )
        return offsets, lengths, usable, _damage(path, "corrupt event file", message, usable)
    if tail:
        message = f"the last record is cut at byte {len(data)}; kept the {usable} complete records"
        return offsets, lengths, usable, _damage(path, "truncated event file", message, usable)
    return offsets, lengths, usable, None


def _read(path: Path) -> EventFileContents:
    from google.protobuf.message import DecodeError
    from tensorboard.compat.proto.event_pb2 import Event, SessionLog

    data = path.read_bytes()
    if not data:
        return EventFileContents({}, {}, 0, LoadProblem(str(path), "empty event file", "no records; file skipped", "skipped"))
    offsets, lengths, usable, problem = _framing(path, data)
    scalars: _Scalars = {}
    hparams: dict[str, Any] = {}
    session_starts: list[int] = []
    for index in range(usable):
        start = int(offsets[index])
        try:
            event = Event.FromString(data[start : start + int(lengths[index])])
        except DecodeError:
            message = f"record {index} does not parse; kept the {index} records before it"
            problem = _damage(path, "corrupt event file", message, index)
            break
        if event.HasField("session_log") and event.session_log.status == SessionLog.START:
            session_starts.append(int(event.step))
            _purge(scalars, int(event.step))
            continue
        for value in event.summary.value if event.HasField("summary") else ():
            if value.metadata.plugin_data.plugin_name == "hparams":
                hparams.update(_hparams_from_value(value))
            elif (scalar := _scalar_from_value(value)) is not None:
                steps, values = scalars.setdefault(value.tag, ([], []))
                steps.append(event.step)
                values.append(scalar)
    return EventFileContents(_collect(scalars), hparams, usable, problem, session_starts)


def read_event_file(path: str | os.PathLike[str]) -> EventFileContents:
    """
    Read the scalars and HParams of one TensorBoard event file, never raising on a bad file.

    The framing is read here and every record's CRC-32C checked with numpy over all records at once; the records are
    parsed with TensorBoard's ``Event`` protobuf. A truncated or corrupt file gives the records before the damage.

    :param path: the event file
    :return: the contents, with ``problem`` set when the file was empty, truncated, corrupt or unreadable
    """
    file_path = Path(path)
    try:
        return _read(file_path)
    except OSError as error:
        return EventFileContents(
            {}, {}, 0, LoadProblem(str(file_path), "unreadable event file", f"{error}; file skipped", "skipped")
        )

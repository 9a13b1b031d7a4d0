"""
TensorBoard event files (TFRecord framing: an 8-byte length, its masked CRC-32C, the payload, the payload's masked
CRC-32C), read and cut without TensorBoard's pure-Python CRC:

- :func:`frame_records` and :func:`first_bad_record`: the records of a file and the first damaged one, every CRC
  checked with numpy over all records at once (the report's reader, :mod:`sb3_lex.analysis.load`, is built on them);
- :func:`truncate_event_files`: what a resumed run does to the event files of the attempt that was killed: keep the
  records up to the checkpoint's step, drop those after it (and a record the kill cut short), so that every reader
  (TensorBoard, tbparse, the report) sees the run that was never killed;
- :func:`session_start_steps`: the steps of the ``SessionLog.START`` records that ``SummaryWriter(purge_step=...)``
  writes, from which TensorBoard drops what came before with a larger step.
"""

import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "EVENT_FILE_MARK",
    "TruncatedEventFile",
    "first_bad_record",
    "frame_records",
    "session_start_steps",
    "truncate_event_files",
]

#: the part of an event file's name that marks it (``events.out.tfevents.<time>.<host>...``)
EVENT_FILE_MARK = "tfevents"
# Records above this size (images, graphs, histograms) are parsed without a CRC check: checking them costs more
# than the scalars the report reads, and a corrupt one still fails to parse
CRC_MAX_RECORD = 4096


def _crc_table() -> np.ndarray:
    table = np.arange(256, dtype=np.uint32)
    for _ in range(8):
        table = np.where(table & 1, (table >> 1) ^ np.uint32(0x82F63B78), table >> 1).astype(np.uint32)
    return table


_CRC_TABLE = _crc_table()


def _crc32c_many(buffer: np.ndarray, offsets: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """CRC-32C of ``buffer[offsets[i] : offsets[i] + lengths[i]]`` for every i, one byte position at a time."""
    count = len(offsets)
    if count == 0:
        return np.zeros(0, dtype=np.uint32)
    order = np.argsort(-lengths, kind="stable")
    sorted_offsets, sorted_lengths = offsets[order], lengths[order]
    negated = -sorted_lengths  # ascending, for searchsorted
    crc = np.full(count, 0xFFFFFFFF, dtype=np.uint32)
    for position in range(int(sorted_lengths[0])):
        active = int(np.searchsorted(negated, -position, side="left"))  # records longer than `position`
        current = crc[:active]
        byte = buffer[sorted_offsets[:active] + position]
        crc[:active] = _CRC_TABLE[(current ^ byte) & 0xFF] ^ (current >> 8)
    crc ^= np.uint32(0xFFFFFFFF)
    result = np.empty_like(crc)
    result[order] = crc
    return result


def _masked(crc: np.ndarray) -> np.ndarray:
    crc = crc.astype(np.uint64)
    return ((((crc >> 15) | (crc << 17)) & 0xFFFFFFFF) + 0xA282EAD8) & 0xFFFFFFFF


def frame_records(data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray, str | None]:
    """
    Walk the TFRecord framing (8-byte length, 4-byte masked CRC of it, payload, 4-byte masked CRC of it).

    :return: record header offsets, payload offsets, payload lengths, and None or ``"truncated"`` when the last
        record runs past the end of the file
    """
    headers, offsets, lengths = [], [], []
    position, size = 0, len(data)
    tail = None
    while position < size:
        if position + 12 > size:
            tail = "truncated"
            break
        (length,) = struct.unpack_from("<Q", data, position)
        end = position + 12 + length + 4
        if end > size:
            tail = "truncated"
            headers.append(position)  # its header CRC tells a garbage length (corrupt) from a cut file (truncated)
            offsets.append(-1)
            lengths.append(0)
            break
        headers.append(position)
        offsets.append(position + 12)
        lengths.append(length)
        position = end
    return np.array(headers, dtype=np.int64), np.array(offsets, dtype=np.int64), np.array(lengths, dtype=np.int64), tail


def first_bad_record(data: bytes, headers: np.ndarray, offsets: np.ndarray, lengths: np.ndarray) -> tuple[int, str]:
    """Index of the first record whose header or payload CRC fails (len(headers) when none), and which failed."""
    buffer = np.frombuffer(data, dtype=np.uint8)
    stored_header = np.array([struct.unpack_from("<I", data, h + 8)[0] for h in headers], dtype=np.uint64)
    header_ok = _masked(_crc32c_many(buffer, headers, np.full(len(headers), 8, dtype=np.int64))) == stored_header
    complete = offsets >= 0
    checked = complete & (lengths <= CRC_MAX_RECORD)
    payload_ok = np.ones(len(headers), dtype=bool)
    if checked.any():
        idx = np.flatnonzero(checked)
        stored = np.array([struct.unpack_from("<I", data, offsets[i] + lengths[i])[0] for i in idx], dtype=np.uint64)
        payload_ok[idx] = _masked(_crc32c_many(buffer, offsets[idx], lengths[idx])) == stored
    bad_header = np.flatnonzero(~header_ok)
    bad_payload = np.flatnonzero(~payload_ok)
    first_header = int(bad_header[0]) if len(bad_header) else len(headers)
    first_payload = int(bad_payload[0]) if len(bad_payload) else len(headers)
    if first_header <= first_payload:
        return first_header, "length"
    return first_payload, "data"


def _usable_records(data: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, str | None]:
    """:return: headers, payload offsets and lengths, how many records are usable, and what damaged the rest"""
    headers, offsets, lengths, tail = frame_records(data)
    first_bad, where = first_bad_record(data, headers, offsets, lengths)
    usable = min(first_bad, int(np.sum(offsets >= 0)))
    damage = None
    if first_bad < len(headers):
        damage = f"the CRC of record {first_bad}'s {where} failed at byte {int(headers[first_bad])}"
    elif tail:
        damage = f"the last record is cut at byte {len(data)}"
    return headers, offsets, lengths, usable, damage


@dataclass(frozen=True)
class TruncatedEventFile:
    """
    What :func:`truncate_event_files` did to one file.

    :param path: the event file
    :param kept: the records kept (the file-version record included)
    :param dropped: the records dropped because their step is after the cut
    :param damage: the damage after which nothing was kept (a record cut by the kill, a failed CRC), None when none
    :param removed: the file held nothing up to the cut and was removed
    """

    path: Path
    kept: int
    dropped: int
    damage: str | None = None
    removed: bool = False


def truncate_event_files(folder: str | os.PathLike, step: int) -> list[TruncatedEventFile]:
    """
    Cut the event files of ``folder`` (not its sub-folders: one TensorBoard run) at ``step``: keep every record with
    a step up to ``step``, in file order, drop the others and whatever follows a damaged record; a file left with
    nothing but its file-version record is removed. Files are rewritten atomically (a temporary file, then a
    rename), and only when something changes.

    :param folder: a TensorBoard run folder (e.g. ``<run>/LexDQN_1``)
    :param step: the last step to keep (the checkpoint's ``num_timesteps``)
    :return: what was done to each file that changed
    """
    from tensorboard.compat.proto.event_pb2 import Event

    changed = []
    folder = Path(folder)
    if not folder.is_dir():
        return changed
    files = (p for p in folder.iterdir() if p.is_file() and EVENT_FILE_MARK in p.name and not p.name.endswith(".tmp"))
    for path in sorted(files):
        data = path.read_bytes()
        headers, offsets, lengths, usable, damage = _usable_records(data)
        kept, dropped, content = [], 0, 0
        for index in range(usable):
            start, length = int(offsets[index]), int(lengths[index])
            try:
                event = Event.FromString(data[start : start + length])
            except Exception:  # a record that does not parse: nothing after it is trusted
                damage = f"record {index} does not parse"
                break
            if event.step > step:
                dropped += 1
                continue
            kept.append((int(headers[index]), start + length + 4))
            content += not event.HasField("file_version")
        if dropped == 0 and damage is None:
            continue
        if content == 0:
            path.unlink()
            changed.append(TruncatedEventFile(path, 0, dropped, damage, removed=True))
            continue
        temporary = path.with_name(path.name + ".tmp")
        with open(temporary, "wb") as file:
            for begin, end in kept:
                file.write(data[begin:end])
        os.replace(temporary, path)
        changed.append(TruncatedEventFile(path, len(kept), dropped, damage))
    return changed


def session_start_steps(path: str | os.PathLike) -> list[int]:
    """
    :param path: an event file
    :return: the steps of its ``SessionLog.START`` records (what ``SummaryWriter(purge_step=S)`` writes, at ``S``),
        in file order, up to the first damaged record
    """
    from tensorboard.compat.proto.event_pb2 import Event, SessionLog

    data = Path(path).read_bytes()
    _, offsets, lengths, usable, _ = _usable_records(data)
    steps = []
    for index in range(usable):
        start = int(offsets[index])
        try:
            event = Event.FromString(data[start : start + int(lengths[index])])
        except Exception:
            break
        if event.HasField("session_log") and event.session_log.status == SessionLog.START:
            steps.append(int(event.step))
    return steps

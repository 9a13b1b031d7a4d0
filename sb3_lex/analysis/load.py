"""
Finding and loading runs: TensorBoard scalars, the run record, the test phase.

Two layouts are recognised. The package's own (rl_zoo3's ``logs/<algo>/<env>_<n>/``, or any folder) has a
``run.json`` at the run's root and event files anywhere below it. The original study's is
``<Env> [MT...] | [RT...]/<timestamp>/`` with a ``.params`` file and event files, possibly in a sub-folder; its
tags come from the session folder's name. A folder with event files and neither is a run too, tagged from its
name and its TensorBoard HParams.

Event files are read by :func:`read_event_file`: either the fast reader (the TFRecord framing read here, every
record's CRC-32C checked with numpy over all records at once, each record parsed with TensorBoard's own ``Event``
protobuf) or tbparse's ``SummaryReader`` (``reader="tbparse"``, the reference, ~10x slower: its CRC check is
pure Python). Both give the same scalars. Problems (an empty, truncated or corrupt file, a run without a params
file, an unsafe params file) are collected as :class:`LoadProblem` and reported, never raised.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import pandas as pd

from sb3_lex.analysis.tags import RunTags, UnsafeFileError, load_params_file, parse_label, tags_from_record
from sb3_lex.common.event_files import EVENT_FILE_MARK, session_start_steps
from sb3_lex.common.event_files import first_bad_record as _first_bad_record
from sb3_lex.common.event_files import frame_records as _frame_records

__all__ = [
    "VIDEO_SUFFIXES",
    "Curve",
    "EventFileContents",
    "LoadProblem",
    "LoadResult",
    "Run",
    "find_runs",
    "find_videos",
    "load_run",
    "load_runs",
    "read_event_file",
]

RUN_RECORD = "run.json"
TEST_PHASE = "test_phase"
#: Names of params files: the study's ``.params`` (or ``<name>.params``) and the package's params.{json,yml,yaml}
PARAMS_NAMES = ("params.json", "params.yml", "params.yaml", ".params")
READERS = ("fast", "tbparse")
#: Files the report shows as videos (``sb3-lex gif``'s GIF, ``sb3-lex record-video``'s MP4)
VIDEO_SUFFIXES = (".gif", ".mp4", ".webm")

Severity = Literal["skipped", "trimmed", "note"]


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


@dataclass
class Run:
    """
    One training run: its tags, its scalars and its test phase.

    :param path: the run's root folder
    :param name: a short unique name (the root relative to the folder given to the loader)
    :param tags: what the run is (label, env, algo, seed, objectives, model/reward/size tags, hyperparameters)
    :param scalars: tag -> :class:`Curve`, all event files of the run merged
    :param test_episodes: the test phase's ``episodes.csv``, None when absent
    :param test_summary: the test phase's ``summary.json``, None when absent
    :param trajectories_path: the test phase's ``trajectories.npz``, None when absent (read when plotted)
    :param problems: what was wrong with this run's files
    :param videos: the GIF / MP4 / WebM files below the run's root (``videos/`` of ``sb3-lex record-video``, a GIF
        of ``sb3-lex gif``), in path order
    """

    path: Path
    name: str
    tags: RunTags
    scalars: dict[str, Curve] = field(default_factory=dict)
    test_episodes: pd.DataFrame | None = None
    test_summary: dict[str, Any] | None = None
    trajectories_path: Path | None = None
    problems: list[LoadProblem] = field(default_factory=list)
    videos: list[Path] = field(default_factory=list)

    def scalar(self, tag: str) -> pd.Series:
        """
        One scalar as a pandas Series indexed by step.

        :param tag: the TensorBoard tag (``episode/reward``)
        :return: the values, named ``tag``
        :raises KeyError: naming the tag and the tags the run has
        """
        if tag not in self.scalars:
            raise KeyError(f"run {self.name!r} has no scalar {tag!r}; it has {sorted(self.scalars)}")
        curve = self.scalars[tag]
        return pd.Series(curve.values, index=pd.Index(curve.steps, name="step"), name=tag)

    def scalars_frame(self) -> pd.DataFrame:
        """All scalars in tbparse's long format: columns ``tag``, ``step``, ``value``."""
        frames = [pd.DataFrame({"tag": tag, "step": c.steps, "value": c.values}) for tag, c in self.scalars.items()]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["tag", "step", "value"])


@dataclass
class LoadResult:
    """
    The runs loaded and the problems met.

    :param runs: the runs that have something to analyse, in name order
    :param problems: every problem, of skipped runs too
    """

    runs: list[Run]
    problems: list[LoadProblem]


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


def _collect(scalars: dict[str, tuple[list[int], list[float]]]) -> dict[str, Curve]:
    curves = {}
    for tag, (steps, values) in scalars.items():
        step_array = np.asarray(steps, dtype=np.int64)
        value_array = np.asarray(values, dtype=np.float64)
        order = np.argsort(step_array, kind="stable")
        curves[tag] = Curve(step_array[order], value_array[order])
    return curves


def _purge(scalars: dict[str, tuple[list[int], list[float]]], step: int) -> None:
    """TensorBoard's purge at a ``SessionLog.START``: drop every value at ``step`` or later."""
    for tag, (steps, values) in scalars.items():
        kept = [(s, v) for s, v in zip(steps, values, strict=True) if s < step]
        scalars[tag] = ([s for s, _ in kept], [v for _, v in kept])


def _read_fast(path: Path) -> EventFileContents:
    from google.protobuf.message import DecodeError
    from tensorboard.compat.proto.event_pb2 import Event, SessionLog

    data = path.read_bytes()
    if not data:
        return EventFileContents({}, {}, 0, LoadProblem(str(path), "empty event file", "no records; file skipped", "skipped"))
    headers, offsets, lengths, tail = _frame_records(data)
    first_bad, where = _first_bad_record(data, headers, offsets, lengths)
    usable = min(first_bad, int(np.sum(offsets >= 0)))
    problem = None
    if first_bad < len(headers):
        problem = LoadProblem(
            str(path),
            "corrupt event file",
            f"CRC check of the record {where} failed at byte {int(headers[first_bad])} (record {first_bad});"
            f" kept the {usable} records before it",
            "trimmed" if usable > 1 else "skipped",
        )
    elif tail:
        problem = LoadProblem(
            str(path),
            "truncated event file",
            f"the last record is cut at byte {len(data)}; kept the {usable} complete records",
            "trimmed" if usable > 1 else "skipped",
        )
    scalars: dict[str, tuple[list[int], list[float]]] = {}
    hparams: dict[str, Any] = {}
    session_starts: list[int] = []
    for index in range(usable):
        start = int(offsets[index])
        try:
            event = Event.FromString(data[start : start + int(lengths[index])])
        except DecodeError:
            problem = LoadProblem(
                str(path),
                "corrupt event file",
                f"record {index} does not parse; kept the {index} records before it",
                "trimmed" if index > 1 else "skipped",
            )
            break
        if event.HasField("session_log") and event.session_log.status == SessionLog.START:
            session_starts.append(int(event.step))
            _purge(scalars, int(event.step))
            continue
        if not event.HasField("summary"):
            continue
        for value in event.summary.value:
            if value.metadata.plugin_data.plugin_name == "hparams":
                hparams.update(_hparams_from_value(value))
                continue
            scalar = _scalar_from_value(value)
            if scalar is not None:
                steps, values = scalars.setdefault(value.tag, ([], []))
                steps.append(event.step)
                values.append(scalar)
    return EventFileContents(_collect(scalars), hparams, usable, problem, session_starts)


def _read_tbparse(path: Path) -> EventFileContents:
    from tbparse import SummaryReader

    if path.stat().st_size == 0:
        return EventFileContents({}, {}, 0, LoadProblem(str(path), "empty event file", "no records; file skipped", "skipped"))
    try:
        reader = SummaryReader(str(path), pivot=False, event_types={"scalars", "hparams"})
        frame = reader.scalars
        hparams_frame = reader.hparams
    except Exception as error:  # tbparse / TensorBoard raise DataLossError and others on a broken file
        return EventFileContents(
            {}, {}, 0, LoadProblem(str(path), "corrupt event file", f"tbparse: {error}; file skipped", "skipped")
        )
    scalars = {
        str(tag): ([int(s) for s in group["step"]], [float(v) for v in group["value"]])
        for tag, group in frame.groupby("tag", sort=False)
    }
    hparams = dict(zip(hparams_frame["tag"], hparams_frame["value"], strict=True)) if len(hparams_frame) else {}
    # TensorBoard's EventAccumulator purges within the file; the purge of the folder's earlier files is load_run's
    return EventFileContents(_collect(scalars), hparams, len(frame), session_starts=session_start_steps(path))


def read_event_file(path: str | os.PathLike[str], reader: str = "fast") -> EventFileContents:
    """
    Read the scalars and HParams of one TensorBoard event file, never raising on a bad file.

    :param path: the event file
    :param reader: ``"fast"`` (framing read here, CRC-32C checked over all records at once with numpy, records parsed
        with TensorBoard's ``Event`` protobuf; a truncated or corrupt file gives the records before the damage) or
        ``"tbparse"`` (tbparse's ``SummaryReader``; a damaged file is skipped whole)
    :return: the contents, with ``problem`` set when the file was empty, truncated or corrupt
    :raises ValueError: for an unknown reader
    """
    if reader not in READERS:
        raise ValueError(f"unknown reader {reader!r}; expected one of {READERS}")
    file_path = Path(path)
    try:
        return _read_fast(file_path) if reader == "fast" else _read_tbparse(file_path)
    except OSError as error:
        return EventFileContents(
            {}, {}, 0, LoadProblem(str(file_path), "unreadable event file", f"{error}; file skipped", "skipped")
        )


# --- finding runs ---------------------------------------------------------------------------------------------------


def _is_event_file(path: Path) -> bool:
    return path.is_file() and EVENT_FILE_MARK in path.name


def _params_file(folder: Path) -> Path | None:
    for name in PARAMS_NAMES:
        if (folder / name).is_file():
            return folder / name
    candidates = sorted(p for p in folder.glob("*.params") if p.is_file())
    return candidates[0] if candidates else None


def _zoo_config(folder: Path) -> Path | None:
    """rl_zoo3 keeps a run's hyperparameters in ``<run>/<env>/config.yml`` (with an OrderedDict tag)."""
    return next((p for p in sorted(folder.glob("*/config.yml")) if p.is_file()), None)


def _looks_like_label(name: str) -> bool:
    return "[" in name and "]" in name


def _run_root(event_dir: Path, top: Path) -> Path:
    """The run an event file belongs to: the nearest folder with a run.json, else with a params file (or rl_zoo3's
    ``<env>/config.yml``), else the folder just below a study-label folder (its timestamp folder), else the event
    file's own folder."""
    chain = [event_dir, *event_dir.parents]
    chain = chain[: chain.index(top) + 1] if top in chain else [event_dir]
    for folder in chain:
        if (folder / RUN_RECORD).is_file():
            return folder
    for folder in chain:
        if _params_file(folder) is not None or _zoo_config(folder) is not None:
            return folder
    for folder in chain:
        if _looks_like_label(folder.name):
            return folder
        if folder != top and _looks_like_label(folder.parent.name) and "|" in folder.parent.name:
            return folder
    return event_dir


def find_runs(paths: Iterable[str | os.PathLike[str]]) -> tuple[dict[Path, list[Path]], list[LoadProblem]]:
    """
    Find the runs below the given folders (or event files).

    :param paths: folders holding runs (any depth), run folders, or event files
    :return: run root -> its event files (sorted by name, i.e. by creation time), and the paths that hold no run
    """
    runs: dict[Path, list[Path]] = {}
    problems = []
    for given in paths:
        top = Path(given).resolve()
        if not top.exists():
            problems.append(LoadProblem(str(given), "missing path", "does not exist; skipped", "skipped"))
            continue
        if top.is_file():
            if _is_event_file(top):
                runs.setdefault(_run_root(top.parent, top.parent), []).append(top)
            else:
                problems.append(
                    LoadProblem(str(given), "not an event file", "a file whose name has no 'tfevents'; skipped", "skipped")
                )
            continue
        found = False
        for event_file in sorted(p for p in top.rglob(f"*{EVENT_FILE_MARK}*") if p.is_file()):
            runs.setdefault(_run_root(event_file.parent, top), []).append(event_file)
            found = True
        for record in top.rglob(RUN_RECORD):
            if record.parent not in runs:
                runs[record.parent] = []
                found = True
        if not found:
            problems.append(LoadProblem(str(given), "no runs", "no event file and no run.json below it", "skipped"))
    return {root: sorted(set(files), key=lambda p: (p.name, str(p))) for root, files in runs.items()}, problems


def find_videos(paths: Iterable[str | os.PathLike[str]]) -> list[Path]:
    """
    The videos below some folders.

    :param paths: folders (any depth) or files; a file counts when its suffix is one of :data:`VIDEO_SUFFIXES`
    :return: the video files (resolved, each once), in path order; missing paths give none
    """
    found: set[Path] = set()
    for given in paths:
        path = Path(given).resolve()
        if path.is_file():
            if path.suffix.lower() in VIDEO_SUFFIXES:
                found.add(path)
        elif path.is_dir():
            found.update(p.resolve() for p in path.rglob("*") if p.suffix.lower() in VIDEO_SUFFIXES and p.is_file())
    return sorted(found)


# --- loading one run ------------------------------------------------------------------------------------------------


def _label_folder(root: Path) -> str:
    """The study names the session folder, the run folder below it is a timestamp."""
    if not _looks_like_label(root.name) and _looks_like_label(root.parent.name):
        return root.parent.name
    return root.name


def _tags_for(root: Path, hparams: dict[str, Any], problems: list[LoadProblem]) -> RunTags:
    record_path = root / RUN_RECORD
    if record_path.is_file():
        try:
            return tags_from_record(json.loads(record_path.read_text(encoding="utf-8")), _label_folder(root))
        except (ValueError, UnicodeDecodeError) as error:
            problems.append(LoadProblem(str(record_path), "bad run record", f"{error}; tags taken from the folder name"))
    label_source = _label_folder(root)
    if isinstance(hparams.get("label"), str):
        label_source = hparams["label"]
    tags = parse_label(label_source)
    params_path = _params_file(root) or _zoo_config(root)
    params: dict[str, Any] = {}
    if params_path is not None:
        try:
            params = load_params_file(params_path)
            tags.source = "params + folder name"
        except UnsafeFileError as error:
            problems.append(LoadProblem(str(params_path), "unsafe params", f"{error}; tags from the folder name only"))
        except (ValueError, OSError) as error:
            problems.append(LoadProblem(str(params_path), "bad params", f"{error}; tags from the folder name only"))
    elif not record_path.is_file():
        problems.append(
            LoadProblem(
                str(root),
                "no params",
                "no run.json and no params file: tags from the folder name" + (" and TensorBoard HParams" if hparams else ""),
            )
        )
    if hparams:
        tags.source += " + hparams"
    merged = {**tags.hyperparams, **{k: v for k, v in hparams.items() if k != "label"}, **params}
    tags.hyperparams = merged
    if tags.seed is None:
        seed = merged.get("seed")
        if isinstance(seed, (int, float)) and not isinstance(seed, bool) and float(seed).is_integer():
            tags.seed = int(seed)
    for key in ("env", "algo", "objectives"):
        value = merged.get(key) or merged.get({"env": "env_id"}.get(key, key))
        if getattr(tags, key) is None and isinstance(value, str):
            setattr(tags, key, value)
    return tags


def _merge(curves: Sequence[dict[str, Curve]]) -> dict[str, Curve]:
    if len(curves) == 1:
        return curves[0]
    merged: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    for file_curves in curves:
        for tag, curve in file_curves.items():
            steps, values = merged.setdefault(tag, ([], []))
            steps.append(curve.steps)
            values.append(curve.values)
    result = {}
    for tag, (steps, values) in merged.items():
        step_array, value_array = np.concatenate(steps), np.concatenate(values)
        order = np.argsort(step_array, kind="stable")
        result[tag] = Curve(step_array[order], value_array[order])
    return result


def _purge_earlier_files(files: Sequence[Path], contents: Sequence[EventFileContents]) -> list[LoadProblem]:
    """
    TensorBoard's purge across the files of one folder (one TensorBoard run): a file that starts with a
    ``SessionLog.START`` at step S (a resumed run's ``purge_step``) replaces what the folder's earlier files hold at S
    or later, which the attempt that was killed logged after its checkpoint.
    """
    problems = []
    earlier: dict[Path, list[int]] = {}
    for index, (path, content) in enumerate(zip(files, contents, strict=True)):
        folder_files = earlier.setdefault(path.parent, [])
        if content.session_starts:
            step = min(content.session_starts)
            for other in folder_files:
                dropped = 0
                for tag, curve in list(contents[other].scalars.items()):
                    keep = curve.steps < step
                    dropped += int(np.sum(~keep))
                    contents[other].scalars[tag] = Curve(curve.steps[keep], curve.values[keep])
                if dropped:
                    problems.append(
                        LoadProblem(
                            str(files[other]),
                            "purged values",
                            f"{dropped} values at step {step} or later, replaced by those of {path.name} (a resumed run's"
                            " purge_step, as TensorBoard does)",
                        )
                    )
        folder_files.append(index)
    return problems


def _load_benchmark_problems(root: Path, run: Run) -> None:
    """The problems a benchmark recorded in the run's ``benchmark/state.json`` (a damaged checkpoint, what was done)."""
    path = root / "benchmark" / "state.json"
    if not path.is_file():
        return
    try:
        recorded = json.loads(path.read_text(encoding="utf-8")).get("problems") or []
    except (ValueError, OSError, AttributeError) as error:
        run.problems.append(LoadProblem(str(path), "bad benchmark state", f"{error}; its problems are not listed"))
        return
    for entry in recorded:
        if isinstance(entry, dict):
            message = "; ".join(str(entry[key]) for key in ("why", "action") if entry.get(key))
            run.problems.append(LoadProblem(str(entry.get("file", path)), str(entry.get("kind", "benchmark")), message))


def _load_test_phase(root: Path, run: Run) -> None:
    folder = root / TEST_PHASE
    if not folder.is_dir():
        return
    episodes = folder / "episodes.csv"
    if episodes.is_file():
        try:
            run.test_episodes = pd.read_csv(episodes)
        except (ValueError, OSError, pd.errors.ParserError) as error:
            run.problems.append(LoadProblem(str(episodes), "bad test phase", f"{error}; test episodes not used", "skipped"))
    summary = folder / "summary.json"
    if summary.is_file():
        try:
            run.test_summary = json.loads(summary.read_text(encoding="utf-8"))
        except (ValueError, OSError) as error:
            run.problems.append(LoadProblem(str(summary), "bad test phase", f"{error}; summary not used", "skipped"))
    trajectories = folder / "trajectories.npz"
    if trajectories.is_file():
        run.trajectories_path = trajectories


def load_run(
    root: str | os.PathLike[str],
    event_files: Sequence[str | os.PathLike[str]] | None = None,
    name: str | None = None,
    reader: str = "fast",
) -> Run:
    """
    Load one run: tags, every event file's scalars merged, the test phase.

    :param root: the run's root folder
    :param event_files: its event files (default: every event file below ``root``)
    :param name: the run's name (default: the folder name)
    :param reader: ``"fast"`` or ``"tbparse"`` (see :func:`read_event_file`)
    :return: the run, with ``problems`` listing what was wrong with its files
    """
    root_path = Path(root)
    files = (
        [Path(p) for p in event_files]
        if event_files is not None
        else sorted(p for p in root_path.rglob(f"*{EVENT_FILE_MARK}*") if p.is_file())
    )
    contents = [read_event_file(p, reader) for p in files]
    problems: list[LoadProblem] = _purge_earlier_files(files, contents)
    hparams: dict[str, Any] = {}
    for content in contents:
        hparams.update(content.hparams)
        if content.problem is not None:
            problems.append(content.problem)
    tags = _tags_for(root_path, hparams, problems)
    run = Run(path=root_path, name=name or root_path.name, tags=tags, problems=problems)
    run.scalars = _merge([c.scalars for c in contents if c.scalars]) if any(c.scalars for c in contents) else {}
    _load_test_phase(root_path, run)
    _load_benchmark_problems(root_path, run)
    run.videos = find_videos([root_path])
    if not files:
        run.problems.append(LoadProblem(str(root_path), "no event files", "a run.json but no event file below it", "note"))
    return run


def _load_run_job(args: tuple[Path, list[Path], str, str]) -> Run:
    root, files, name, reader = args
    return load_run(root, files, name, reader)


def _names(roots: Sequence[Path]) -> dict[Path, str]:
    """Shortest unique names: each root relative to the roots' common folder."""
    if len(roots) <= 1:
        return {root: root.name for root in roots}
    common = Path(os.path.commonpath([str(r) for r in roots]))
    return {root: str(root.relative_to(common)) if root != common else root.name for root in roots}


def load_runs(
    paths: Iterable[str | os.PathLike[str]], reader: str = "fast", jobs: int | None = None, progress: bool = True
) -> LoadResult:
    """
    Find and load every run below ``paths``, in parallel processes, with a progress bar.

    :param paths: folders holding runs (any depth), run folders, or event files
    :param reader: ``"fast"`` or ``"tbparse"`` (see :func:`read_event_file`)
    :param jobs: worker processes (default: the number of CPUs); 1 loads in this process
    :param progress: show a tqdm progress bar on stderr
    :return: the runs with scalars or a test phase (others are reported and skipped), and every problem
    :raises ValueError: for an unknown reader or ``jobs < 1``
    """
    if reader not in READERS:
        raise ValueError(f"unknown reader {reader!r}; expected one of {READERS}")
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    from tqdm.auto import tqdm

    found, problems = find_runs(paths)
    roots = sorted(found)
    names = _names(roots)
    tasks = [(root, found[root], names[root], reader) for root in roots]
    workers = min(jobs or os.cpu_count() or 1, len(tasks)) if tasks else 1
    runs: list[Run] = []
    with tqdm(total=len(tasks), desc="loading runs", unit="run", disable=not progress) as bar:
        if workers <= 1:
            for task in tasks:
                runs.append(_load_run_job(task))
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = [pool.submit(_load_run_job, task) for task in tasks]
                for future in as_completed(futures):
                    runs.append(future.result())
                    bar.update()
    kept = []
    for run in sorted(runs, key=lambda r: _natural_key(r.name)):
        problems.extend(run.problems)
        if run.scalars or run.test_episodes is not None:
            kept.append(run)
        else:
            problems.append(
                LoadProblem(str(run.path), "no scalars", f"run {run.name!r} has no readable scalars; skipped", "skipped")
            )
    return LoadResult(kept, problems)


def _natural_key(text: str) -> list[Any]:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", text)]

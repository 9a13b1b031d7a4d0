"""
Loading runs: every event file's scalars merged, the tags (run record, params file, folder name, HParams), the test
phase, the problems a benchmark recorded.

The runs are found by :func:`sb3_lex.analysis.find.find_runs` and their event files read by
:func:`sb3_lex.analysis.events.read_event_file`, the package's one reader (both importable from here too).
Problems (an empty, truncated or corrupt file, a run without a params file, an unsafe params file) are collected as
:class:`LoadProblem` and reported, never raised.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sb3_lex.analysis.events import Curve, EventFileContents, LoadProblem, read_event_file
from sb3_lex.analysis.find import RUN_RECORD, VIDEO_SUFFIXES, find_runs, find_videos, label_folder, params_file
from sb3_lex.analysis.tags import RunTags, UnsafeFileError, load_params_file, parse_label, tags_from_record
from sb3_lex.common.event_files import EVENT_FILE_MARK
from sb3_lex.common.naming import read_run_record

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

TEST_PHASE = "test_phase"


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


# --- loading one run ------------------------------------------------------------------------------------------------


def _read_params(root: Path, problems: list[LoadProblem]) -> dict[str, Any] | None:
    """:return: the run's params file (parsed, never executed), None when it has none or it cannot be read"""
    path = params_file(root)
    if path is None:
        return None
    try:
        return load_params_file(path)
    except UnsafeFileError as error:
        problems.append(LoadProblem(str(path), "unsafe params", f"{error}; tags from the folder name only"))
    except (ValueError, OSError) as error:
        problems.append(LoadProblem(str(path), "bad params", f"{error}; tags from the folder name only"))
    return None


def _fill_from_hyperparams(tags: RunTags) -> None:
    """The seed, env, algo and objectives that the label lacks, from the hyperparameters."""
    merged = tags.hyperparams
    seed = merged.get("seed")
    if tags.seed is None and isinstance(seed, (int, float)) and not isinstance(seed, bool) and float(seed).is_integer():
        tags.seed = int(seed)
    for key in ("env", "algo", "objectives"):
        value = merged.get(key) or merged.get({"env": "env_id"}.get(key, key))
        if getattr(tags, key) is None and isinstance(value, str):
            setattr(tags, key, value)


def _tags_for(root: Path, hparams: dict[str, Any], problems: list[LoadProblem]) -> RunTags:
    """The run record's tags; without one, the folder name's (or the HParams' label), the params file and HParams."""
    record_path = root / RUN_RECORD
    if record_path.is_file():
        try:
            return tags_from_record(read_run_record(root), label_folder(root))
        except (ValueError, UnicodeDecodeError) as error:
            problems.append(LoadProblem(str(record_path), "bad run record", f"{error}; tags taken from the folder name"))
    label = hparams["label"] if isinstance(hparams.get("label"), str) else label_folder(root)
    tags = parse_label(label)
    params = _read_params(root, problems)
    if params is not None:
        tags.source = "params + folder name"
    elif params_file(root) is None and not record_path.is_file():
        message = "no run.json and no params file: tags from the folder name" + (" and TensorBoard HParams" if hparams else "")
        problems.append(LoadProblem(str(root), "no params", message))
    if hparams:
        tags.source += " + hparams"
    tags.hyperparams = {**tags.hyperparams, **{k: v for k, v in hparams.items() if k != "label"}, **(params or {})}
    _fill_from_hyperparams(tags)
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
) -> Run:
    """
    Load one run: tags, every event file's scalars merged, the test phase.

    :param root: the run's root folder
    :param event_files: its event files (default: every event file below ``root``)
    :param name: the run's name (default: the folder name)
    :return: the run, with ``problems`` listing what was wrong with its files
    """
    root_path = Path(root)
    files = (
        [Path(p) for p in event_files]
        if event_files is not None
        else sorted(p for p in root_path.rglob(f"*{EVENT_FILE_MARK}*") if p.is_file())
    )
    contents = [read_event_file(p) for p in files]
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


def _load_run_job(args: tuple[Path, list[Path], str]) -> Run:
    root, files, name = args
    return load_run(root, files, name)


def _names(roots: Sequence[Path]) -> dict[Path, str]:
    """Shortest unique names: each root relative to the roots' common folder."""
    if len(roots) <= 1:
        return {root: root.name for root in roots}
    common = Path(os.path.commonpath([str(r) for r in roots]))
    return {root: str(root.relative_to(common)) if root != common else root.name for root in roots}


def _load_all(tasks: list[tuple[Path, list[Path], str]], jobs: int | None, progress: bool) -> list[Run]:
    """Load the runs, in worker processes when there are several CPUs and runs, in completion order."""
    from tqdm.auto import tqdm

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
    return runs


def load_runs(paths: Iterable[str | os.PathLike[str]], jobs: int | None = None, progress: bool = True) -> LoadResult:
    """
    Find and load every run below ``paths``, in parallel processes, with a progress bar.

    :param paths: folders holding runs (any depth), run folders, or event files
    :param jobs: worker processes (default: the number of CPUs); 1 loads in this process
    :param progress: show a tqdm progress bar on stderr
    :return: the runs with scalars or a test phase (others are reported and skipped), and every problem
    :raises ValueError: for ``jobs < 1``
    """
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    found, problems = find_runs(paths)
    roots = sorted(found)
    names = _names(roots)
    runs = _load_all([(root, found[root], names[root]) for root in roots], jobs, progress)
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

"""
Finding runs and videos below the report's input folders.

Two layouts are recognised. The package's own (rl_zoo3's ``logs/<algo>/<env>_<n>/``, or any folder) has a
``run.json`` at the run's root and event files anywhere below it. The original study's is
``<Env> [MT...] | [RT...]/<timestamp>/`` with a ``.params`` file and event files, possibly in a sub-folder; its
tags come from the session folder's name. A folder with event files and neither is a run too, tagged from its
name and its TensorBoard HParams.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from sb3_lex.analysis.events import LoadProblem
from sb3_lex.common.event_files import EVENT_FILE_MARK

__all__ = ["PARAMS_NAMES", "RUN_RECORD", "VIDEO_SUFFIXES", "find_runs", "find_videos", "label_folder", "params_file"]

RUN_RECORD = "run.json"
#: Names of params files: the study's ``.params`` (or ``<name>.params``) and the package's params.{json,yml,yaml}
PARAMS_NAMES = ("params.json", "params.yml", "params.yaml", ".params")
#: Files the report shows as videos (``sb3-lex gif``'s GIF, ``sb3-lex record-video``'s MP4)
VIDEO_SUFFIXES = (".gif", ".mp4", ".webm")


def _is_event_file(path: Path) -> bool:
    return path.is_file() and EVENT_FILE_MARK in path.name


def params_file(folder: Path) -> Path | None:
    """
    A run's params file, or rl_zoo3's ``<run>/<env>/config.yml`` (with an OrderedDict tag) where it has none.

    :param folder: the run's root
    :return: the file, None when the run has neither
    """
    for name in PARAMS_NAMES:
        if (folder / name).is_file():
            return folder / name
    candidates = sorted(p for p in folder.glob("*.params") if p.is_file())
    if candidates:
        return candidates[0]
    return next((p for p in sorted(folder.glob("*/config.yml")) if p.is_file()), None)


def _looks_like_label(name: str) -> bool:
    return "[" in name and "]" in name


def label_folder(root: Path) -> str:
    """
    The folder name a run's label is read from: the study names the session folder, and the run folder below it is a
    timestamp.

    :param root: the run's root
    :return: the name of the root, or of its parent when only the parent looks like a label
    """
    if not _looks_like_label(root.name) and _looks_like_label(root.parent.name):
        return root.parent.name
    return root.name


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
        if params_file(folder) is not None:
            return folder
    for folder in chain:
        if _looks_like_label(folder.name):
            return folder
        if folder != top and _looks_like_label(folder.parent.name) and "|" in folder.parent.name:
            return folder
    return event_dir


def _runs_below(top: Path, runs: dict[Path, list[Path]]) -> bool:
    """Add the runs below the folder ``top`` to ``runs``; :return: whether there was any"""
    found = False
    for event_file in sorted(p for p in top.rglob(f"*{EVENT_FILE_MARK}*") if p.is_file()):
        runs.setdefault(_run_root(event_file.parent, top), []).append(event_file)
        found = True
    for record in top.rglob(RUN_RECORD):
        if record.parent not in runs:
            runs[record.parent] = []
            found = True
    return found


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
        elif top.is_file() and _is_event_file(top):
            runs.setdefault(_run_root(top.parent, top.parent), []).append(top)
        elif top.is_file():
            message = "a file whose name has no 'tfevents'; skipped"
            problems.append(LoadProblem(str(given), "not an event file", message, "skipped"))
        elif not _runs_below(top, runs):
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

"""
The report's videos: the GIF / MP4 / WebM files below each run's folder and below the report's input folders
(``sb3-lex gif`` writes a GIF of agents side by side, ``sb3-lex record-video`` an MP4), never those below the output
folder. A small one goes inline in the page, a larger one is copied to the output's ``videos/`` and linked.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from sb3_lex.analysis.find import find_videos
from sb3_lex.analysis.html import VideoItem
from sb3_lex.analysis.plot import slug

if TYPE_CHECKING:
    from sb3_lex.analysis.report import Report

__all__ = ["FoundVideo", "collect_videos", "video_items"]


@dataclass(frozen=True)
class FoundVideo:
    """
    A video the report shows.

    :param path: the file
    :param run: the run whose folder holds it (None: a video of the report's input, outside every run)
    :param caption: what the page writes under it
    """

    path: Path
    run: str | None
    caption: str


def _is_below(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def _run_videos(report: Report, skip: set[Path], out_folder: Path | None) -> list[FoundVideo]:
    """The videos in each run's folder, in the order of the groups; adds what it takes to ``skip``."""
    found = []
    group_of = {run.name: group.name for group in report.groups for run in group.runs}
    for run in report.runs:
        for video in run.videos:
            path = video.resolve()
            if path in skip or (out_folder is not None and _is_below(path, out_folder)):
                continue
            skip.add(path)
            where = path.relative_to(run.path.resolve()) if _is_below(path, run.path.resolve()) else path
            group = group_of.get(run.name)
            in_group = f" (group {group})" if group is not None and group != run.name else ""
            found.append(FoundVideo(path, run.name, f"run {run.name}{in_group}: {where}"))
    return found


def collect_videos(
    report: Report, sources: Sequence[str | os.PathLike[str]] = (), out: Path | None = None
) -> list[FoundVideo]:
    """
    The videos of the report: those in each run's folder (in the order of the groups), then those of the input folders
    outside every run, never one below the output folder (an earlier report's copies).

    :param report: the analysed report (its runs' ``videos``)
    :param sources: the report's input folders (none: only the runs' videos)
    :param out: the report's output folder
    :return: the videos, each once
    """
    out_folder = out.resolve() if out is not None else None
    seen: set[Path] = set()
    found = _run_videos(report, seen, out_folder)
    run_folders = [run.path.resolve() for run in report.runs]
    for source in sources:
        top = Path(source).resolve()
        for path in find_videos([top]):
            if path in seen or (out_folder is not None and _is_below(path, out_folder)):
                continue
            if any(_is_below(path, folder) for folder in run_folders):
                continue
            seen.add(path)
            where = path.relative_to(top) if _is_below(path, top) and path != top else path.name
            found.append(FoundVideo(path, None, str(where)))
    return found


def video_items(videos: Sequence[FoundVideo], out: Path, inline_mb: float) -> list[VideoItem]:
    """
    The page's videos: those up to ``inline_mb`` MB inline, larger ones copied to ``out/videos/`` and linked.

    :param videos: the videos (see :func:`collect_videos`)
    :param out: the report's output folder
    :param inline_mb: the largest inline video, in MB (0: link every video)
    :return: one item per video, in the same order
    """
    items = []
    used: set[str] = set()
    for video in videos:
        if video.path.stat().st_size <= inline_mb * 1e6 and inline_mb > 0:
            items.append(VideoItem(video.path, video.caption))
            continue
        name = slug(f"{video.run}__{video.path.stem}" if video.run else video.path.stem)
        while name in used:
            name += "_"
        used.add(name)
        target = out / "videos" / f"{name}{video.path.suffix.lower()}"
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(video.path, target)
        items.append(VideoItem(None, video.caption, href=target.relative_to(out).as_posix()))
    return items

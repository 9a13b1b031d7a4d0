"""
The benchmark: check every run against what is on disk, skip the finished ones, hand the others to an executor,
show the progress, then write the summary (``summary.json``, ``summary.md``) and the report
(``sb3-lex report``, in ``<output>/report/``).
"""

import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

from sb3_lex.benchmark.execute import BUSY, RunResult
from sb3_lex.benchmark.runs import BenchmarkError, BenchmarkRun
from sb3_lex.benchmark.state import DONE, FAILED, PENDING, RUNNING, STATE_FOLDER, RunFolder, write_json_atomically
from sb3_lex.common.errors import check_writable

#: what the benchmark writes at the top of its output folder
GRID_COPY, SUMMARY_JSON, SUMMARY_MD = "grid.yml", "summary.json", "summary.md"
REPORT_FOLDER, REPORT_LOG = "report", "report.log"
REPORT_RETRY_TEXT = "The runs are kept; write their report with"


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return "unknown"
    seconds = round(seconds)
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Progress:
    """
    The progress display: runs done / running / left (and failed), and an estimate of the time left from the wall
    time of the finished runs, read from the runs' states (so that it also counts runs trained on other machines).

    :param runs: every run of the benchmark
    :param output: the output folder
    :param parallelism: how many runs train at once
    :param stream: where to write
    """

    def __init__(self, runs: Sequence[BenchmarkRun], output: Path, parallelism: int, stream: TextIO | None = None) -> None:
        self.runs, self.output, self.parallelism = list(runs), output, max(1, parallelism)
        self.stream = stream or sys.stdout
        self.start = time.monotonic()

    def counts(self) -> dict[str, Any]:
        """:return: ``done``, ``running``, ``failed``, ``left`` (not started or to be resumed), ``eta_seconds``"""
        states = [RunFolder(self.output / run.name).read_state() for run in self.runs]
        counts = {status: sum(state.status == status for state in states) for status in (DONE, RUNNING, FAILED, PENDING)}
        durations = [state.seconds for state in states if state.status == DONE and state.seconds > 0]
        eta = None
        if durations:
            mean = sum(durations) / len(durations)
            now = time.time()
            running_left = sum(
                max(0.1 * mean, mean - (state.seconds + now - (state.started or now)))
                for state in states
                if state.status == RUNNING
            )
            work = counts[PENDING] * mean + running_left
            eta = work / min(self.parallelism, max(1, counts[PENDING] + counts[RUNNING]))
        return {"done": counts[DONE], "running": counts[RUNNING], "failed": counts[FAILED], "left": counts[PENDING],
                "eta_seconds": eta}  # fmt: skip

    def line(self) -> str:
        """:return: one line of progress"""
        counts = self.counts()
        eta = "ETA " + _duration(counts["eta_seconds"]) if counts["eta_seconds"] is not None else "ETA after the first run"
        if counts["running"] == counts["left"] == 0:
            eta = "finished"
        return (
            f"[benchmark {_duration(time.monotonic() - self.start)}] {counts['done']}/{len(self.runs)} done, "
            f"{counts['running']} running, {counts['left']} left, {counts['failed']} failed; {eta}"
        )

    def show(self, message: str | None = None) -> None:
        """:param message: a line to show before the progress line"""
        if message:
            print(message, file=self.stream)
        print(self.line(), file=self.stream, flush=True)


#: expands a grid file into the runs of every point for the given seeds, with the benchmark's budget options
GridExpansion = Callable[[Path, Sequence[int]], list[BenchmarkRun]]


def _without_seed(identity: dict[str, Any]) -> dict[str, Any]:
    return {key: value for key, value in identity.items() if key != "seed"}


def _differences(recorded: dict[str, Any], expected: dict[str, Any]) -> str:
    keys = sorted(key for key in set(recorded) | set(expected) if recorded.get(key) != expected.get(key))
    return f"differs in {', '.join(keys)}"


def _recorded_runs(output: Path) -> dict[str, dict[str, Any]]:
    """The identity of every benchmark run folder in ``output`` (the folders with ``benchmark/identity.json``)."""
    recorded = {}
    if output.is_dir():
        for path in sorted(output.glob(f"*/{STATE_FOLDER}/identity.json")):
            identity = RunFolder(path.parents[1]).read_identity()
            if identity is not None:
                recorded[path.parents[1].name] = identity
    return recorded


def _check_grid_content(runs: Sequence[BenchmarkRun], output: Path, expand_grid: GridExpansion) -> None:
    """The folder's copy of its grid must define every one of its points as the given grid does."""
    copy, grids = output / GRID_COPY, {run.point.grid for run in runs}
    if not copy.is_file() or len(grids) != 1:
        return
    (grid,) = grids
    if grid.resolve() == copy.resolve():
        return
    try:
        before = {run.point.name: _without_seed(run.identity()) for run in expand_grid(copy, [0])}
    except BenchmarkError as error:
        raise BenchmarkError(
            f"{output} was made with the grid in {copy}, which does not expand with these options ({error}); nothing "
            "was written. Give another output folder (-o), or the grid and options it was made with."
        ) from None
    now = {run.point.name: _without_seed(run.identity()) for run in expand_grid(grid, [0])}
    missing = [name for name in before if name not in now]
    changed = [f"{name!r} ({_differences(now[name], old)})" for name, old in before.items() if now.get(name, old) != old]
    if missing or changed:
        what = []
        if missing:
            points = f"point {missing[0]!r} is" if len(missing) == 1 else f"points {', '.join(map(repr, missing))} are"
            what.append(f"its {points} not in {grid}")
        if changed:
            what.append(f"{grid} defines {', '.join(changed)} otherwise")
        raise BenchmarkError(
            f"{output} was made with another grid ({copy}): {'; '.join(what)}. Nothing was written. Give another output "
            "folder (-o), or the grid it was made with (a grid may add points to it, not rename, drop or change them)."
        )


def check_identities(runs: Sequence[BenchmarkRun], output: Path, expand_grid: GridExpansion | None = None) -> None:
    """
    Refuse an output folder that is not this benchmark's, before anything is written: by the content of the grid it
    was made with (its ``grid.yml``: every point it defines must be in the given grid, defined the same way; the grid
    may add points) and by the identity files of its runs (each must be the run the grid gives for its point and
    seed, whether or not this invocation trains it).

    :param runs: the runs
    :param output: the output folder
    :param expand_grid: expands a grid file into the runs of all its points for some seeds, with this invocation's
        budget options (None: only the folders of ``runs`` and the points of ``runs`` are checked)
    :raises BenchmarkError: when the folder was made with another grid, holds runs of other settings (another grid,
        budget, seed...) or run folders with files that no benchmark wrote (a fresh start would remove them)
    """
    clashes, foreign = [], []
    wanted = {run.name: run for run in runs}
    for run in runs:
        folder = RunFolder(output / run.name)
        recorded = folder.read_identity()
        if recorded is None and folder.path.is_dir() and any(folder.path.iterdir()):
            foreign.append(str(folder.path))
        if recorded is not None and recorded != run.identity():
            clashes.append(f"{run.name} ({_differences(recorded, run.identity())})")
    if foreign:
        raise BenchmarkError(
            f"{', '.join(foreign[:3])}{' ...' if len(foreign) > 3 else ''}: not the folder of a benchmark run (no "
            "benchmark/identity.json), and training would replace what is in it. Give another output folder (-o)."
        )
    if expand_grid is not None:
        _check_grid_content(runs, output, expand_grid)
        others = {name: identity for name, identity in _recorded_runs(output).items() if name not in wanted}
        grids = {run.point.grid for run in runs}
        if others and len(grids) == 1:
            seeds = sorted({identity["seed"] for identity in others.values() if isinstance(identity.get("seed"), int)})
            expected = {run.name: run for run in expand_grid(next(iter(grids)), seeds)}
            for name, identity in others.items():
                if name not in expected:
                    clashes.append(f"{name} (its point {identity.get('point')!r} is not in the grid)")
                elif expected[name].identity() != identity:
                    clashes.append(f"{name} ({_differences(identity, expected[name].identity())})")
    if clashes:
        raise BenchmarkError(
            f"{output} holds runs of other settings: {'; '.join(clashes[:5])}{' ...' if len(clashes) > 5 else ''}. "
            "Nothing was written. Give another output folder (-o), or remove those run folders to train them again."
        )


def _release_if_abandoned(folder: RunFolder) -> None:
    """A run left ``running`` by a benchmark that was killed (its lock is free) is pending again."""
    state = folder.read_state()
    if state.status != RUNNING:
        return
    with folder.lock() as fd:
        if fd is not None:
            state.status, state.error = PENDING, "interrupted: the benchmark that ran it was killed"
            folder.write_state(state)
            folder.log("the attempt was interrupted (the benchmark was killed); it resumes from its newest checkpoint")


def _copy_grid(runs: list[BenchmarkRun], output: Path) -> list[BenchmarkRun]:
    """Train from a copy of the grid in the output folder: editing the grid later cannot change unfinished runs."""
    grids = {run.point.grid for run in runs}
    if len(grids) != 1:
        return runs
    copy = (output / GRID_COPY).resolve()
    (source,) = grids
    if source.resolve() != copy:
        # a copy, then a rename: a benchmark started beside this one on the same folder never reads half a grid
        partial = copy.with_name(f".{copy.name}.{os.getpid()}.tmp")
        shutil.copyfile(source, partial)
        os.replace(partial, copy)
    return [replace(run, point=replace(run.point, grid=copy)) for run in runs]


def dry_run(runs: Sequence[BenchmarkRun], output: Path, stream: TextIO | None = None) -> None:
    """
    List the runs, their state on disk and the ``sb3-lex train`` command of each.

    :param runs: the runs
    :param output: the output folder
    :param stream: where to write (default: standard output)
    """
    stream = stream or sys.stdout
    for run in runs:
        state = RunFolder(output / run.name).read_state()
        test = f", then a test phase of {run.test_episodes} episodes" if run.test_episodes else ""
        print(f"{run.name}  [{state.status}]  -> {output / run.name}{test}", file=stream)
        print(f"    {shlex.join(['sb3-lex', *run.train_argv()])}", file=stream)
    statuses = [RunFolder(output / run.name).read_state().status for run in runs]
    to_do = sum(status != DONE for status in statuses)
    print(f"# {len(runs)} runs: {len(runs) - to_do} done, {to_do} to run (resumed from a checkpoint where one exists)",
          file=stream)  # fmt: skip


def _test_summary(folder: Path) -> dict[str, Any] | None:
    path = folder / "test_phase" / "summary.json"
    try:
        return json.loads(path.read_text()) if path.is_file() else None
    except (OSError, ValueError):
        return None


def write_summary(runs: Sequence[BenchmarkRun], output: Path, extra: dict[str, Any]) -> dict[str, Any]:
    """
    Write ``summary.json`` and ``summary.md``: every run's status, attempts, wall time and test-phase return, the
    failed runs with their error and log, and the problems the runs met (a damaged checkpoint, what was done).

    :param runs: the runs
    :param output: the output folder
    :param extra: more top-level entries (executor, report, ...)
    :return: the summary
    """
    rows = []
    for run in runs:
        folder = RunFolder(output / run.name)
        state = folder.read_state()
        test = _test_summary(folder.path) or {}
        rows.append({
            "name": run.name, "point": run.point.name, "algo": run.point.algo, "seed": run.seed, "status": state.status,
            "attempts": state.attempts, "seconds": round(state.seconds, 1), "test_mean_reward": test.get("mean_reward"),
            "test_episodes": test.get("n_episodes"), "error": state.error, "log": str(folder.log_path),
            "problems": state.problems,
        })  # fmt: skip
    failed = [row for row in rows if row["status"] == FAILED]
    counts = {status: sum(row["status"] == status for row in rows) for status in (DONE, RUNNING, FAILED, PENDING)}
    summary = {**extra, "runs": rows, "failed": [row["name"] for row in failed], "counts": counts}
    write_json_atomically(output / SUMMARY_JSON, summary)
    lines = ["# Benchmark summary", "", f"{len(rows)} runs: " + ", ".join(f"{n} {s}" for s, n in counts.items() if n), ""]
    lines += ["| run | status | attempts | wall time | test return |", "|---|---|---|---|---|"]
    for row in rows:
        test = "" if row["test_mean_reward"] is None else f"{row['test_mean_reward']:.2f} ({row['test_episodes']} episodes)"
        lines.append(f"| {row['name']} | {row['status']} | {row['attempts']} | {_duration(row['seconds'])} | {test} |")
    if failed:
        lines += ["", "## Failed runs", ""]
        for row in failed:
            first_line = (row["error"] or "").splitlines()[0] if row["error"] else "unknown"
            lines.append(f"- **{row['name']}**: {first_line} (log: `{row['log']}`)")
    with_problems = [row for row in rows if row["problems"]]
    if with_problems:
        lines += ["", "## Problems", ""]
        for row in with_problems:
            for problem in row["problems"]:
                lines.append(f"- **{row['name']}**: {problem.get('why')}; {problem.get('action')}")
    report = extra.get("report") or {}
    if report:
        lines += ["", f"Report: {report.get('status')} - {report.get('path') or report.get('error')}"]
        if report.get("retry"):
            lines += ["", f"{REPORT_RETRY_TEXT}: `{report['retry']}`"]
    (output / SUMMARY_MD).write_text("\n".join(lines) + "\n")
    return summary


def write_report(folders: Sequence[Path], output: Path, report_args: Sequence[str] = ()) -> dict[str, Any]:
    """
    The report of the finished runs: ``sb3-lex report RUN... -o <output>/report`` (in its own process; its output in
    ``<output>/report.log``).

    :param folders: the finished run folders
    :param output: the benchmark's output folder
    :param report_args: more ``sb3-lex report`` arguments (``--group-by``, ``--metrics``, ...)
    :return: ``{"status": "written"|"failed"|"skipped", "path" or "error": ...}``
    """
    if not folders:
        return {"status": "skipped", "error": "no finished run"}
    target = output / REPORT_FOLDER
    arguments = ["report", *map(str, folders), "-o", str(target), *report_args]
    command = [sys.executable, "-m", "sb3_lex", *arguments]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    with open(output / REPORT_LOG, "w") as log:
        log.write(shlex.join(command) + "\n")
        log.flush()
        code = subprocess.call(command, stdout=log, stderr=subprocess.STDOUT, env=env)
    if code != 0:
        # The runs are finished and kept: say how to write their report once the cause is fixed
        return {"status": "failed", "error": f"sb3-lex report exited with {code}; see {output / REPORT_LOG}",
                "retry": shlex.join(["sb3-lex", *arguments])}  # fmt: skip
    return {"status": "written", "path": str(target)}


def run_benchmark(
    runs: Sequence[BenchmarkRun],
    output: str | os.PathLike,
    executor: Any,
    report: bool = True,
    report_args: Sequence[str] = (),
    tick_seconds: float = 30.0,
    stream: TextIO | None = None,
    command_line: Sequence[str] | None = None,
    expand_grid: GridExpansion | None = None,
) -> int:
    """
    Run a benchmark to the end: skip the finished runs, train (or resume) and test the others with ``executor``,
    then write the summary and the report.

    :param runs: the runs (see :func:`sb3_lex.benchmark.runs.expand`)
    :param output: the output folder (created; on a cluster: shared storage)
    :param executor: a :class:`~sb3_lex.benchmark.executors.LocalExecutor` or
        :class:`~sb3_lex.benchmark.executors.RayExecutor`
    :param report: write the report at the end
    :param report_args: more ``sb3-lex report`` arguments
    :param tick_seconds: seconds between two progress lines while nothing changes
    :param stream: where the progress goes
    :param command_line: the command, for the summary
    :param expand_grid: expands a grid file for some seeds with the budget options of ``runs`` (all points): with it,
        an output folder made with another grid, or holding runs this grid does not give, is refused (see
        :func:`check_identities`)
    :return: 0 when every run is done and the report written; 1 when a run failed or the report could not be
        written; 130 when the benchmark was stopped (run it again to go on)
    :raises BenchmarkError: before anything runs, when the output folder holds runs of other settings
    :raises CommandError: before anything runs, when the output folder cannot be written (read-only, full)
    """
    stream = stream or sys.stdout
    output = Path(output).resolve()
    if output.exists() and not output.is_dir():
        raise BenchmarkError(f"the output {output} is a file, not a folder")
    check_identities(runs, output, expand_grid)
    check_writable(output)
    output.mkdir(parents=True, exist_ok=True)
    runs = _copy_grid(list(runs), output)
    for run in runs:
        folder = RunFolder(output / run.name)
        folder.write_identity(run.identity())
        _release_if_abandoned(folder)
    to_do = [run for run in runs if RunFolder(output / run.name).read_state().status != DONE]
    if to_do and hasattr(executor, "start"):
        executor.start()  # a Ray cluster knows its CPUs once joined: the estimate of the time left needs them
    progress = Progress(runs, output, executor.parallelism, stream)
    progress.show(f"{len(runs)} runs in {output}: {len(runs) - len(to_do)} done already (skipped), {len(to_do)} to run "
                  f"on the {executor.name} executor")  # fmt: skip
    results: list[RunResult] = []

    def on_result(result: RunResult) -> None:
        results.append(result)
        for note in result.notes:
            print(f"{result.name}: {note}", file=stream)
        how = f" ({result.error.splitlines()[0]})" if result.error else ""
        progress.show(f"{result.name}: {result.status} after {_duration(result.seconds)}{how}")

    interrupted = False
    try:
        if to_do:
            executor.run(to_do, str(output), on_result, progress.show, tick_seconds)
    except KeyboardInterrupt:
        interrupted = True
    finished = [output / run.name for run in runs if RunFolder(output / run.name).read_state().status == DONE]
    if interrupted or not report:
        report_result = {"status": "skipped", "error": "stopped" if interrupted else "--no-report"}
    else:
        report_result = write_report(finished, output, report_args)
    extra = {"command": list(command_line or []), "executor": executor.name, "output": str(output), "report": report_result,
             "busy": [result.name for result in results if result.status == BUSY]}  # fmt: skip
    summary = write_summary(runs, output, extra)
    counts = summary["counts"]
    print(f"Summary: {counts[DONE]}/{len(runs)} done, {counts[FAILED]} failed ({', '.join(summary['failed']) or 'none'}), "
          f"{counts[PENDING] + counts[RUNNING]} unfinished; {output / SUMMARY_MD}", file=stream)  # fmt: skip
    if report_result["status"] == "written":
        print(f"Report: {report_result['path']}", file=stream)
    elif report and not interrupted:
        print(f"Report not written: {report_result.get('error')}", file=stream)
        if report_result.get("retry"):
            print(f"{REPORT_RETRY_TEXT}: {report_result['retry']}", file=stream)
    if interrupted:
        print("Stopped: run the same command again to resume (finished runs are skipped).", file=stream)
        return 130
    ok = counts[DONE] == len(runs) and (report_result["status"] == "written" or not report)
    return 0 if ok else 1

"""
One attempt at one run, the same in every executor (a thread of the local pool, a Ray task): take the run's lock,
decide between a fresh start, a resume from the newest checkpoint and the test phase alone, run the training process
(:mod:`sb3_lex.benchmark.worker`) with its output appended to ``benchmark/log.txt``, and record the outcome in
``benchmark/state.json``.
"""

import json
import os
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from sb3_lex.benchmark.runs import BenchmarkRun
from sb3_lex.benchmark.state import DONE, FAILED, PENDING, RUNNING, STATE_FOLDER, RunFolder
from sb3_lex.benchmark.worker import INTERRUPTED
from sb3_lex.common.checkpoints import (  # noqa: F401 (the checkpoint choice, also importable from here)
    CHECKPOINT_PREFIX,
    COMPANIONS,
    CheckpointChoice,
    checkpoint_problem,
    choose_checkpoint,
)
from sb3_lex.common.naming import RUN_RECORD_FILE, read_run_record

#: seconds to wait for the lock of a run whose training process is still finishing (writing its last checkpoint)
LOCK_TIMEOUT = 120.0
#: the result status of a run another process is training
BUSY = "busy"


@dataclass
class RunResult:
    """
    The outcome of one :func:`execute_run`.

    :param name: the run's name
    :param status: ``done``, ``failed``, ``pending`` (interrupted by a stop of the benchmark) or ``busy``
    :param seconds: wall time of this attempt
    :param attempts: the run's attempts so far
    :param error: why it failed or did not run
    :param host: where it ran
    :param notes: what this attempt met and did about it (a damaged checkpoint and the one it resumed from instead)
    """

    name: str
    status: str
    seconds: float = 0.0
    attempts: int = 0
    error: str | None = None
    host: str | None = None
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """:return: the result as a JSON-safe dict"""
        return asdict(self)


def resume_checkpoint(run_folder: Path) -> tuple[Path, int] | None:
    """
    The newest checkpoint a run can resume from (see :func:`choose_checkpoint`). Checkpoints are written atomically
    (the zip last), so a zip means a complete checkpoint unless something damaged it afterwards.

    :param run_folder: the run folder
    :return: the checkpoint's zip and its step, None when there is none
    """
    return choose_checkpoint(run_folder).checkpoint


def _fresh_start(folder: RunFolder) -> None:
    """Remove what an earlier attempt without a checkpoint left (its events would show as a second curve)."""
    for entry in folder.path.iterdir():
        if entry.name == STATE_FOLDER:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def _finished_without_record(folder: RunFolder, run: BenchmarkRun, checkpoint: tuple[Path, int]) -> bool:
    """
    A run whose last checkpoint is at its budget but whose training process was killed before it recorded the end:
    make the final model from the checkpoint, as training would have.
    """
    path, steps = checkpoint
    if steps < run.n_timesteps:
        return False
    env_id = read_run_record(folder.path).get("env") if (folder.path / RUN_RECORD_FILE).is_file() else run.point.env
    final_model = folder.path / f"{env_id}.zip"
    if not final_model.is_file():
        shutil.copyfile(path, final_model)
    folder.trained_path.write_text(json.dumps({"from_checkpoint": str(path), "finished": time.time()}) + "\n")
    return True


def _wait(process: subprocess.Popen, stop: threading.Event | None) -> int:
    """Wait for the training process; on a stop of the benchmark, ask it to stop (it writes a checkpoint first)."""
    asked = False
    while True:
        try:
            return process.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            if stop is not None and stop.is_set() and not asked:
                process.send_signal(signal.SIGINT)
                asked = True
        except KeyboardInterrupt:  # a Ray task cancelled, or Ctrl-C in a single-threaded caller
            process.send_signal(signal.SIGINT)
            if stop is not None:
                stop.set()
            asked = True


def execute_run(run: BenchmarkRun, output: str | os.PathLike, stop: threading.Event | None = None) -> RunResult:
    """
    Bring one run as far as it goes: skip it when done, else train (fresh, or resumed from its newest checkpoint)
    and test it, recording the outcome in its state.

    :param run: the run
    :param output: the benchmark's output folder (on a cluster: storage that every machine shares)
    :param stop: set to stop the benchmark: the training process is asked to stop (SIGINT) and writes a checkpoint
    :return: the outcome
    """
    folder = RunFolder(Path(output) / run.name)
    host = socket.gethostname()
    with folder.lock(timeout=LOCK_TIMEOUT) as lock_fd:
        if lock_fd is None:
            return RunResult(run.name, BUSY, error="another process holds the run's lock (it is training it)", host=host)
        state = folder.read_state()
        if state.status == DONE:
            return RunResult(run.name, DONE, attempts=state.attempts, host=host)
        if stop is not None and stop.is_set():
            return RunResult(run.name, PENDING, attempts=state.attempts, error="the benchmark was stopped", host=host)
        checkpoint, notes = None, []
        test_only = folder.trained_path.is_file()
        if not test_only:
            choice = choose_checkpoint(folder.path)
            checkpoint = choice.checkpoint
            if checkpoint is not None:
                action = f"resumed from {checkpoint[0].name} (step {checkpoint[1]}) with its replay buffer"
            else:
                action = "no checkpoint can be resumed from: the run restarts cleanly from step 0"
            for path, why in choice.rejected:
                notes.append(f"{why}; {action}")
                state.problems = [p for p in state.problems if (p.get("file"), p.get("why")) != (str(path), why)]
                state.problems.append({"kind": "damaged checkpoint", "file": str(path), "why": why, "action": action,
                                       "attempt": state.attempts + 1})  # fmt: skip
            if checkpoint is not None and _finished_without_record(folder, run, checkpoint):
                test_only, checkpoint = True, None
            elif checkpoint is None:
                _fresh_start(folder)
        state.status, state.attempts, state.host = RUNNING, state.attempts + 1, host
        state.started, state.finished, state.error, state.exit_code = time.time(), None, None, None
        state.resumed_from = None if checkpoint is None else str(checkpoint[0])
        folder.write_state(state)
        command = [
            sys.executable, "-m", "sb3_lex.benchmark.worker", "--run-folder", str(folder.path),
            "--test-episodes", str(run.test_episodes), "--test-patience", str(run.test_patience).lower(),
            "--parent-pid", str(os.getpid()),
            *(["--test-only"] if test_only else []), "--", *run.train_argv(None if checkpoint is None else checkpoint[0]),
        ]  # fmt: skip
        what = "test phase" if test_only else "fresh start" if checkpoint is None else f"resume from step {checkpoint[1]}"
        for note in notes:
            folder.log(f"checkpoint problem: {note}")
        folder.log(f"attempt {state.attempts} ({what}): {shlex.join(command)}")
        env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
        start = time.monotonic()
        with open(folder.log_path, "ab") as log:
            # the training process inherits the locked descriptor: the run stays locked while it lives
            process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env, pass_fds=(lock_fd,))
            code = _wait(process, stop)
        seconds = time.monotonic() - start
        state.finished, state.exit_code, state.seconds = time.time(), code, state.seconds + seconds
        if code == 0:
            state.status, state.trained = DONE, True
        elif code == INTERRUPTED or (stop is not None and stop.is_set()):
            state.status, state.error = PENDING, "stopped by a signal; it continues from its checkpoint"
        else:
            how = f"killed by signal {-code}" if code < 0 else f"exit status {code}"
            state.status, state.error = FAILED, f"{how}; log {folder.log_path}:\n{folder.log_tail(12)}"
        state.trained = state.trained or folder.trained_path.is_file()
        state.history.append(
            {"attempt": state.attempts, "what": what, "exit_code": code, "seconds": round(seconds, 1), "host": host}
        )
        folder.write_state(state)
        folder.log(f"attempt {state.attempts}: {state.status} ({'exit status' if code >= 0 else 'signal'} {abs(code)}) "
                   f"after {seconds:.1f} s")  # fmt: skip
        return RunResult(run.name, state.status, seconds, state.attempts, state.error, host, notes)


def mark_failed(run: BenchmarkRun, output: str | os.PathLike, error: str) -> RunResult:
    """
    Record a run as failed from outside its attempt (a Ray task that could not run, after its retries).

    :param run: the run
    :param output: the output folder
    :param error: why
    :return: the failed result
    """
    folder = RunFolder(Path(output) / run.name)
    state = folder.read_state()
    if state.status != DONE:
        state.status, state.error, state.finished = FAILED, error, time.time()
        folder.write_state(state)
        folder.log(f"failed: {error}")
    return RunResult(run.name, state.status, attempts=state.attempts, error=error)


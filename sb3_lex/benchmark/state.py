"""
The state of each run on disk, in ``<output>/<run>/benchmark/``: ``state.json`` (status, attempts, times, the error
of a failed attempt), ``identity.json`` (what the run is), ``log.txt`` (the output of every attempt) and ``lock``
(held by the process that trains the run, so that two benchmarks never train the same run at once).

Everything else in the run folder is the training's own (rl_zoo3 layout: ``run.json``, TensorBoard events,
checkpoints, the model, ``test_phase/``), so that the run folder is a run of the report.
"""

import contextlib
import fcntl
import json
import os
import socket
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

#: the folder of the benchmark's own files inside a run folder
STATE_FOLDER = "benchmark"
PENDING, RUNNING, DONE, FAILED = "pending", "running", "done", "failed"
STATUSES = (PENDING, RUNNING, DONE, FAILED)


def write_json_atomically(path: Path, content: Any) -> None:
    """
    Write JSON to a temporary file, then rename it: a process killed at any moment leaves the old file or the new.

    :param path: the file
    :param content: JSON-safe content
    """
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(json.dumps(content, indent=2, sort_keys=True) + "\n")
    os.replace(temporary, path)


@dataclass
class RunState:
    """
    A run's status on disk.

    :param status: ``pending`` (never started, or interrupted by the benchmark's own stop), ``running`` (an attempt
        is running, or was when the benchmark was killed), ``done`` (trained and tested) or ``failed``
    :param attempts: the attempts started so far
    :param trained: training finished (the test phase may still be missing)
    :param started: when the last attempt started (Unix time)
    :param finished: when the last attempt ended (Unix time)
    :param seconds: wall time of the attempts, summed
    :param resumed_from: the checkpoint the last attempt continued from
    :param error: why the last attempt failed (None when it did not)
    :param host: the machine of the last attempt
    :param exit_code: the last attempt's exit status
    :param history: one entry per attempt (what it did, its exit status, wall time, host)
    :param problems: what the attempts met in the run folder and what they did about it, e.g. ``{"kind": "damaged
        checkpoint", "file": ..., "why": ..., "action": "resumed from rl_model_1000_steps.zip ..."}``; the summary
        and the report list them
    """

    status: str = PENDING
    attempts: int = 0
    trained: bool = False
    started: float | None = None
    finished: float | None = None
    seconds: float = 0.0
    resumed_from: str | None = None
    error: str | None = None
    host: str | None = None
    exit_code: int | None = None
    history: list[dict[str, Any]] = field(default_factory=list)
    problems: list[dict[str, Any]] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"run status {self.status!r} is not one of {STATUSES}")


class RunFolder:
    """
    The files of one run.

    :param path: the run folder (``<output>/<run name>``)
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.state_folder = self.path / STATE_FOLDER

    @property
    def state_path(self) -> Path:
        """:return: ``state.json``"""
        return self.state_folder / "state.json"

    @property
    def log_path(self) -> Path:
        """:return: ``log.txt``, the output of every attempt"""
        return self.state_folder / "log.txt"

    @property
    def identity_path(self) -> Path:
        """:return: ``identity.json``"""
        return self.state_folder / "identity.json"

    @property
    def trained_path(self) -> Path:
        """:return: ``trained.json``, written by the training process when training has ended (not interrupted)"""
        return self.state_folder / "trained.json"

    def read_state(self) -> RunState:
        """:return: the state (a pending one when the run has none yet)"""
        if not self.state_path.is_file():
            return RunState()
        content = json.loads(self.state_path.read_text())
        known = set(RunState.__dataclass_fields__)
        return RunState(**{key: value for key, value in content.items() if key in known})

    def write_state(self, state: RunState) -> None:
        """:param state: the new state (written atomically)"""
        self.state_folder.mkdir(parents=True, exist_ok=True)
        write_json_atomically(self.state_path, asdict(state))

    def read_identity(self) -> dict[str, Any] | None:
        """:return: the identity recorded when the run was first started, None when none was"""
        return json.loads(self.identity_path.read_text()) if self.identity_path.is_file() else None

    def write_identity(self, identity: dict[str, Any]) -> None:
        """:param identity: see :meth:`sb3_lex.benchmark.runs.BenchmarkRun.identity`"""
        self.state_folder.mkdir(parents=True, exist_ok=True)
        write_json_atomically(self.identity_path, identity)

    def log(self, message: str) -> None:
        """:param message: a line for ``log.txt`` (time-stamped)"""
        self.state_folder.mkdir(parents=True, exist_ok=True)
        with open(self.log_path, "a") as file:
            file.write(f"[{time.strftime('%Y-%m-%d %H:%M:%S')} {socket.gethostname()}] {message}\n")

    def log_tail(self, lines: int = 20) -> str:
        """:return: the last ``lines`` lines of ``log.txt``"""
        if not self.log_path.is_file():
            return ""
        with open(self.log_path, "rb") as file:
            file.seek(0, os.SEEK_END)
            file.seek(max(0, file.tell() - 64_000))
            text = file.read().decode(errors="replace")
        return "\n".join(text.splitlines()[-lines:])

    @contextlib.contextmanager
    def lock(self, timeout: float = 0.0) -> Iterator[int | None]:
        """
        Hold the run's lock (``flock`` on ``benchmark/lock``) while the block runs. A training process started inside
        inherits the descriptor, so the lock stays held until it exits even when the benchmark itself is killed.

        :param timeout: seconds to wait for a lock another process holds
        :return: (as the context value) the locked file descriptor, or None when another process holds the lock
        """
        self.state_folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.state_folder / "lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            deadline = time.monotonic() + timeout
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() >= deadline:
                        yield None
                        return
                    time.sleep(0.5)
            yield fd
        finally:
            os.close(fd)

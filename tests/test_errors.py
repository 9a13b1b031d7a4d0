"""
Every command ends in a message and an exit status, never a traceback: an unknown env, an empty or missing report
input, a read-only or full output folder, a missing model, a ``-params`` value the model rejects. Each case runs
``sb3_lex.cli.main`` as the console script does (an exception escaping it is the traceback a user would see). A
read-only or full folder is simulated by failing the writes below it with ``EROFS`` / ``ENOSPC`` (tests may run as
root, whom permissions do not stop).
"""

import builtins
import contextlib
import errno
import io
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from sb3_lex.common.errors import CommandError, check_writable, write_error_message


@contextlib.contextmanager
def faulty_output(out: Path, kind: str) -> Iterator[None]:
    """
    Every write below ``out`` fails: ``kind`` ``"ro"`` (read-only: the command's write check fails too) or ``"full"``
    (the write check passes, the writing itself fails: a disk that fills up).
    """
    out, code = os.path.abspath(out), errno.EROFS if kind == "ro" else errno.ENOSPC
    real_open, real_os_open, real_mkdir = io.open, os.open, os.mkdir

    def blocked(path: Any) -> bool:
        try:
            path = os.path.abspath(os.fsdecode(path))
        except TypeError:  # a file descriptor
            return False
        inside = path == out or path.startswith(out + os.sep)
        return inside and (kind == "ro" or ".sb3-lex-write-check-" not in path)

    def fail(path: Any) -> None:
        raise OSError(code, os.strerror(code), os.fsdecode(path))

    def fake_open(file: Any, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        # (an opener, as tempfile's, opens through os.open: checked there, by the file's own name)
        if "opener" not in kwargs and any(c in mode for c in "wax+") and blocked(file):
            fail(file)
        return real_open(file, mode, *args, **kwargs)

    def fake_os_open(path: Any, flags: int, *args: Any, **kwargs: Any) -> int:
        if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT) and blocked(path):
            fail(path)
        return real_os_open(path, flags, *args, **kwargs)

    def fake_mkdir(path: Any, *args: Any, **kwargs: Any) -> None:
        if blocked(path):
            fail(path)
        real_mkdir(path, *args, **kwargs)

    with pytest.MonkeyPatch.context() as patch:
        for target, name, value in ((builtins, "open", fake_open), (io, "open", fake_open), (os, "open", fake_os_open),
                                    (os, "mkdir", fake_mkdir)):  # fmt: skip
            patch.setattr(target, name, value)
        yield


def _run(*args: str, faulty: tuple[Path, str] | None = None) -> tuple[int, str]:
    """``sb3-lex ARGS...`` as the console script runs it (``sb3_lex.cli.main``): its exit status and its stderr."""
    from sb3_lex.cli import main

    error = io.StringIO()
    faults = faulty_output(*faulty) if faulty is not None else contextlib.nullcontext()
    with contextlib.redirect_stderr(error), contextlib.redirect_stdout(io.StringIO()), faults:
        try:
            code = main(list(args))  # an exception here is the traceback a user would see
        except SystemExit as exit_:  # argparse's parser.error: its message, no traceback
            code = exit_.code if isinstance(exit_.code, int) else 1
    return code, error.getvalue()


@pytest.fixture(scope="module")
def lex_choice_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run folder of LexChoice-v0 (an untrained model, its run record, a few episodes), as sb3-lex train leaves one."""
    from torch.utils.tensorboard import SummaryWriter

    from sb3_lex import LexDQN
    from sb3_lex.common.envs import LexChoiceEnv
    from sb3_lex.common.naming import make_run_record, write_run_record

    folder = tmp_path_factory.mktemp("runs") / "lex_choice"
    LexDQN("MlpPolicy", LexChoiceEnv(), seed=0, policy_kwargs=dict(net_arch=[8])).save(folder / "LexChoice-v0")
    write_run_record(folder, make_run_record("lex_dqn", "LexChoice-v0", {}, "[R0,R1]", seed=0))
    with SummaryWriter(str(folder / "LexDQN_1")) as writer:  # a few training episodes, for the report
        for episode in range(1, 6):
            writer.add_scalar("episode/reward", float(episode), 5 * episode)
    return folder


def _case(name: str, tmp: Path, run: Path) -> tuple[tuple[int, str], int, list[str]]:
    """Set up and run one case: its exit status and stderr, the expected status and the texts its message holds."""
    out = tmp / "out"
    if name == "unknown env":
        return _run("train", "--algo", "lex_dqn", "--env", "LexChoise-v0"), 2, [
            "unknown env 'LexChoise-v0'", "close matches: LexChoice-v0"]  # fmt: skip
    if name == "empty report input":
        (tmp / "empty").mkdir()
        return _run("report", str(tmp / "empty"), "-o", str(out)), 2, [f"no runs found under {tmp / 'empty'}"]
    if name == "missing report input":
        return _run("report", str(tmp / "nowhere"), "-o", str(out)), 2, ["no runs found under", "does not exist"]
    if name in ("read-only report output", "full report output"):
        out.mkdir()
        kind = "ro" if name.startswith("read-only") else "full"
        message = "Read-only file system" if kind == "ro" else "No space left on device"
        process = _run("report", str(run.parent), "-o", str(out), "--no-progress", "--jobs", "1", faulty=(out, kind))
        return process, 2 if kind == "ro" else 1, [f"cannot write the report's output folder {out}", message]
    if name in ("read-only benchmark output", "full benchmark output"):
        out.mkdir()
        kind = "ro" if name.startswith("read-only") else "full"
        message = "Read-only file system" if kind == "ro" else "No space left on device"
        process = _run("benchmark", "smoke", "--points", "^scalar", "-o", str(out), faulty=(out, kind))
        return process, 2 if kind == "ro" else 1, [f"cannot write the output folder {out}", message]
    if name == "missing model (test phase)":
        run_folder = tmp / "untrained"
        run_folder.mkdir()
        (run_folder / "run.json").write_bytes((run / "run.json").read_bytes())
        return _run("test-phase", str(run_folder), "--episodes", "1"), 2, [
            "has neither best_model.zip nor LexChoice-v0.zip", "--model"]  # fmt: skip
    if name == "missing model (enjoy)":
        (tmp / "logs" / "lex_dqn" / "LexChoice-v0_1").mkdir(parents=True)
        return _run("enjoy", "--algo", "lex_dqn", "--env", "LexChoice-v0", "-f", str(tmp / "logs"), "--no-render"), 2, [
            "No model found for lex_dqn on LexChoice-v0", "-f"]  # fmt: skip
    if name == "-params value of the wrong type":
        process = _run("train", "--algo", "lex_dqn", "--env", "LexChoice-v0", "-n", "50", "-f", str(tmp / "logs"),
                       "-params", "batch_size:'big'")  # fmt: skip
        return process, 2, ["-params of sb3-lex train --algo lex_dqn: batch_size='big' is a str", "takes batch_size as int"]
    if name == "-params value the model rejects":
        process = _run("train", "--algo", "lex_dqn", "--env", "LexChoice-v0", "-n", "50", "-f", str(tmp / "logs"),
                       "-params", "slack:-1")  # fmt: skip
        return process, 2, ["the -params values slack=-1 (the error names -params slack)", "slack must be"]
    raise AssertionError(name)


CASES = [
    "unknown env",
    "empty report input",
    "missing report input",
    "read-only report output",
    "full report output",
    "read-only benchmark output",
    "full benchmark output",
    "missing model (test phase)",
    "missing model (enjoy)",
    "-params value of the wrong type",
    "-params value the model rejects",
]


@pytest.mark.parametrize("name", CASES)
def test_every_command_ends_in_a_message(name: str, tmp_path: Path, lex_choice_run: Path) -> None:
    (code, stderr), expected_code, texts = _case(name, tmp_path, lex_choice_run)
    assert "Traceback" not in stderr, stderr
    assert code == expected_code, stderr
    message = stderr.strip().splitlines()[-1]
    assert message.startswith("sb3-lex "), stderr
    for text in texts:
        assert text in message, message
    if name.startswith(("read-only", "empty", "missing report")):
        assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())  # nothing was written
    if name.startswith("-params"):
        assert not (tmp_path / "logs").exists() or not any((tmp_path / "logs").rglob("*.zip"))


def test_the_old_test_phase_path_registers_the_package_envs(lex_choice_run: Path) -> None:
    # python -m sb3_lex.test_phase imports neither sb3_lex.zoo nor rl_zoo3, yet LexChoice-v0 must be found
    command = [sys.executable, "-m", "sb3_lex.test_phase", str(lex_choice_run), "--episodes", "2"]
    completed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert "2 episodes" in completed.stdout


def test_write_errors_are_told_apart(tmp_path: Path) -> None:
    assert write_error_message(OSError(errno.ENOSPC, "No space left on device", "x")) == (
        "cannot write the output (x): No space left on device"
    )
    assert write_error_message(OSError(errno.ENOENT, "No such file or directory")) is None  # not a write problem
    check_writable(tmp_path / "new" / "folder")  # created later by the command; its nearest folder takes files
    assert not (tmp_path / "new").exists() and list(tmp_path.iterdir()) == []
    (tmp_path / "file").write_text("")
    with pytest.raises(CommandError, match="is a file, not a folder"):
        check_writable(tmp_path / "file" / "out")


@pytest.mark.parametrize("option", ["-i ck.zip", "--resume runs/x", "--trained-agent=ck.zip"])
def test_benchmark_train_args_cannot_hold_a_resume(option: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from sb3_lex.cli import main

    code = main(["benchmark", "smoke", f"--train-args={option}", "-o", str(tmp_path / "out")])
    message = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 2 and f"--train-args cannot hold {option.split()[0].split('=')[0]}" in message, message
    assert not (tmp_path / "out").exists()  # nothing was written

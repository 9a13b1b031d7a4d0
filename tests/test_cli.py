"""The sb3-lex dispatcher: lazy subcommands, clear errors, the console script."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sb3_lex import cli


def test_every_subcommand_names_a_module_function() -> None:
    for name, (target, description) in cli.SUBCOMMANDS.items():
        module, _, function = target.partition(":")
        assert module.startswith("sb3_lex.") and function and description, name
    assert {"train", "enjoy", "record-video", "test-phase", "report", "grid"} <= set(cli.SUBCOMMANDS)


def test_dispatch_passes_the_arguments_and_the_status(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []

    def fake(argv: list[str] | None = None) -> int:
        calls.append(argv)
        return 3

    monkeypatch.setitem(cli.SUBCOMMANDS, "fake", ("tests.fake:main", "a fake"))
    monkeypatch.setattr(cli, "resolve", lambda name: fake if name == "fake" else None)
    assert cli.main(["fake", "--x", "1"]) == 3
    assert calls == [["--x", "1"]]


def test_unknown_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["trian"]) == 2
    error = capsys.readouterr().err
    assert "unknown command 'trian'" in error and "train" in error


def test_missing_module_is_a_clear_error(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(cli.SUBCOMMANDS, "later", ("sb3_lex.not_written_yet:main", "not yet"))
    assert cli.main(["later"]) == 2
    assert "sb3-lex later is not available in this installation: its module sb3_lex.not_written_yet is missing" in (
        capsys.readouterr().err
    )
    monkeypatch.setitem(cli.SUBCOMMANDS, "nofunction", ("sb3_lex.cli:no_such_function", "no function"))
    with pytest.raises(cli.SubcommandUnavailable, match=r"sb3_lex\.cli has no function no_such_function"):
        cli.resolve("nofunction")


def test_an_import_error_inside_a_module_is_not_hidden(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    # A module that exists but imports something missing: the real ModuleNotFoundError, not "unavailable"
    (tmp_path / "broken_subcommand.py").write_text("import no_such_dependency_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(cli.SUBCOMMANDS, "broken", ("broken_subcommand:main", "broken"))
    with pytest.raises(ModuleNotFoundError, match="no_such_dependency_xyz"):
        cli.resolve("broken")


def test_bad_input_of_a_subcommand_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["grid", "--budget", "weeks"]) == 2
    assert "unknown budget 'weeks'" in capsys.readouterr().err


def test_help_lists_the_commands(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in cli.SUBCOMMANDS)
    assert cli.main([]) == 2


def test_console_script() -> None:
    """The ``sb3-lex`` script that ``pip install`` puts beside the interpreter reaches the dispatcher."""
    script = shutil.which("sb3-lex", path=str(Path(sys.executable).parent)) or shutil.which("sb3-lex")
    assert script is not None, "no sb3-lex script: install the package (pip install -c constraints.txt -e .)"
    result = subprocess.run([script, "grid"], capture_output=True, text=True, check=True)
    lines = result.stdout.splitlines()
    assert len(lines) == 43 and lines[0].startswith("sb3-lex train --algo binned_dqn --env Ant-v4 --grid-point")

"""The sb3-lex dispatcher: lazy subcommands, clear errors, the console script, the commands' help texts."""

import argparse
import re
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


# --- the help texts -----------------------------------------------------------------------------------------------

#: reST markup that a help text must not show: ``code``, `text` and :role:`target`
RAW_REST = re.compile(r"``|:\w+:`|(?<![`\w])`[^`\s][^`]*`")


def help_problems(parser: argparse.ArgumentParser) -> list[str]:
    """:return: each option without a help text, without its default (or, when required, without saying so)"""
    problems = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = "/".join(action.option_strings) or action.dest
        if not action.help:
            problems.append(f"{name}: no help text")
        elif action.option_strings and ("required" if action.required else "default") not in action.help:
            problems.append(f"{name}: the help does not say {'that it is required' if action.required else 'its default'}")
    return problems


def _train_help(capsys: pytest.CaptureFixture[str]) -> str:
    from sb3_lex.zoo.commands import train_main

    with pytest.raises(SystemExit) as exit_info:
        train_main(["--help"])
    assert exit_info.value.code == 0
    return capsys.readouterr().out


def test_the_help_checks_find_what_is_missing() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--steps", type=int, default=3, help="steps (default: 3)")
    parser.add_argument("--rate", type=float, default=0.1, help="the rate")
    parser.add_argument("-o", required=True, help="the output")
    assert help_problems(parser) == [
        "--quiet: no help text", "--rate: the help does not say its default", "-o: the help does not say that it is required",
    ]  # fmt: skip
    for text in ("``best_model.zip``", ":class:`LexDQN`", ":func:`~sb3_lex.resume`", "`sb3-lex train`"):
        assert RAW_REST.search(f"the model ({text})"), text
    assert not RAW_REST.search("the run's best_model.zip (default: $MUJOCO_GL, else egl)")


def test_every_option_says_what_it_does_and_its_default() -> None:
    from sb3_lex.benchmark.cli import build_parser as benchmark_parser
    from sb3_lex.evaluation.test_phase import build_parser as test_phase_parser
    from sb3_lex.zoo.commands import _package_options
    from sb3_lex.zoo.gif import build_parser as gif_parser

    for parser in (benchmark_parser(), test_phase_parser(), gif_parser(), _package_options(with_resume=True)):
        assert help_problems(parser) == [], parser.prog
        text = parser.format_help()
        assert RAW_REST.search(text) is None, f"{parser.prog}: raw reST {RAW_REST.search(text)[0]!r} in its help"


def test_train_help_lists_the_package_options_with_rl_zoo3s(capsys: pytest.CaptureFixture[str]) -> None:
    text = _train_help(capsys)
    usage, _, rest = text.partition("\n\n")
    assert usage.startswith("usage: sb3-lex train ")
    for usage_item in ("[--resume RUN_FOLDER]", "[--grid-point NAME]", "[--grid FILE]", "[--budget BUDGET]", "[--algo "):
        assert usage_item in " ".join(usage.split()), usage_item
    # each entry of the options list: "  --name VALUE  help...", its help wrapped over the next lines
    entries = re.split(r"\n(?=  -)", rest.partition("sb3-lex train's own options:")[2])
    for option in ("--resume RUN_FOLDER", "--grid-point NAME", "--grid FILE", "--budget BUDGET"):
        entry = next((" ".join(entry.split()) for entry in entries if entry.startswith(f"  {option} ")), "")
        assert "(default" in entry, option
    assert "-i TRAINED_AGENT, --trained-agent TRAINED_AGENT" in rest  # rl_zoo3's options are all there
    assert RAW_REST.search(text) is None

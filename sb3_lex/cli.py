"""
``sb3-lex`` (also ``python -m sb3_lex``): one command whose subcommands live in their own modules, imported only
when run, so that ``sb3-lex --help`` is instant and a subcommand whose module is missing is a clear error.

Each subcommand is a ``"module:function"`` string; the function has the signature
``main(argv: list[str] | None = None) -> int | None``.
"""

import importlib
import sys
from collections.abc import Callable

from sb3_lex import __version__

#: subcommand -> ("module:function", one-line description)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "train": ("sb3_lex.zoo.commands:train_main", "train an agent (rl_zoo3's train; -i continues a run)"),
    "enjoy": ("sb3_lex.zoo.commands:enjoy_main", "replay a trained agent (rl_zoo3's enjoy)"),
    "record-video": ("sb3_lex.zoo.commands:record_video_main", "write an MP4 of a trained agent (rl_zoo3's record_video)"),
    "gif": ("sb3_lex.zoo.gif:main", "a GIF (or MP4) of trained agents side by side, e.g. scalar and lexicographic"),
    "grid": ("sb3_lex.zoo.grid:main", "list the points of a benchmark grid and their train commands"),
    "test-phase": ("sb3_lex.evaluation.test_phase:main", "run the test phase of a trained agent (greedy episodes, cut-offs)"),
    "report": ("sb3_lex.analysis.cli:main", "the report: tables and figures from runs' TensorBoard logs"),
    "benchmark": ("sb3_lex.benchmark.cli:main", "train a grid x seeds (local pool or Ray), resumable, then the report"),
}


class SubcommandUnavailable(RuntimeError):
    """A subcommand whose module or function cannot be loaded."""


def resolve(name: str) -> Callable[[list[str] | None], int | None]:
    """
    :param name: a key of :data:`SUBCOMMANDS`
    :return: the subcommand's function
    :raises KeyError: for an unknown subcommand
    :raises SubcommandUnavailable: when its module or function cannot be imported
    """
    target, _ = SUBCOMMANDS[name]
    module_name, function_name = target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        if error.name is not None and (module_name == error.name or module_name.startswith(error.name + ".")):
            raise SubcommandUnavailable(
                f"sb3-lex {name} is not available in this installation: its module {module_name} is missing"
            ) from error
        raise  # the module exists but one of its imports is missing: show the real error
    try:
        return getattr(module, function_name)
    except AttributeError:
        raise SubcommandUnavailable(f"sb3-lex {name}: {module_name} has no function {function_name}") from None


def usage() -> str:
    """:return: the top-level help"""
    width = max(map(len, SUBCOMMANDS))
    lines = [f"usage: sb3-lex <command> [options]   (sb3_lex {__version__})", "", "commands:"]
    lines += [f"  {name:<{width}}  {description}" for name, (_, description) in SUBCOMMANDS.items()]
    lines += ["", "sb3-lex <command> --help shows a command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """
    :param argv: ``[command, *arguments]`` (None: ``sys.argv[1:]``)
    :return: the exit status: the subcommand's (0 when it returns None), 2 for an unknown or unavailable command
        or a bad-input error it raises (``HyperparameterError``), a ``CommandError``'s own status
    """
    from sb3_lex.common.errors import CommandError
    from sb3_lex.zoo.hyperparams_files import HyperparameterError

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    if argv[0] == "--version":
        print(__version__)
        return 0
    name, arguments = argv[0], argv[1:]
    if name not in SUBCOMMANDS:
        print(f"sb3-lex: unknown command {name!r}; the commands are: {', '.join(SUBCOMMANDS)}", file=sys.stderr)
        return 2
    try:
        function = resolve(name)
    except SubcommandUnavailable as error:
        print(f"sb3-lex: {error}", file=sys.stderr)
        return 2
    try:
        status = function(arguments)
    except HyperparameterError as error:
        print(f"sb3-lex {name}: error: {error}", file=sys.stderr)
        return 2
    except CommandError as error:
        print(f"sb3-lex {name}: error: {error}", file=sys.stderr)
        return error.exit_code
    return 0 if status is None else int(status)

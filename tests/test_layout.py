"""
The package's layout, read from its source (AST, nothing imported): no import cycle in ``sb3_lex/``, and
``sb3_lex/common/`` imports no algorithm, command, analysis or benchmark module (the arrows run one way:
common -> algorithms -> evaluation, zoo -> benchmark, analysis).

Every import counts, the ones inside functions included: a cycle hidden in a function is still a circle for the
reader. Only the cycle check leaves out the imports under ``if TYPE_CHECKING:``, which never run (a module may
name, in its annotations, the class of a module that imports it).
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "sb3_lex"
#: what sb3_lex/common/ must not import
ABOVE_COMMON = ("sb3_lex.binned_dqn", "sb3_lex.lex_dqn", "sb3_lex.zoo", "sb3_lex.analysis", "sb3_lex.benchmark")


def module_names(package: Path) -> dict[str, Path]:
    """:return: dotted module name -> file, for every ``.py`` file of ``package`` (a package is its ``__init__``)"""
    names = {}
    for path in sorted(package.rglob("*.py")):
        parts = path.relative_to(package.parent).with_suffix("").parts
        names[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return names


def _known(name: str, known: dict[str, Path]) -> str | None:
    """:return: ``name`` or its nearest ancestor that is a module of the package, None outside it"""
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def _typing_only(tree: ast.Module) -> set[int]:
    """:return: the ids of the nodes inside ``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``) blocks"""
    inside = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
            for statement in node.body:
                inside.update(id(child) for child in ast.walk(statement))
    return inside


def imports_of(name: str, path: Path, known: dict[str, Path], runtime_only: bool = False) -> set[str]:
    """
    :param runtime_only: leave out the imports under ``if TYPE_CHECKING:``
    :return: the package's modules that module ``name`` imports, anywhere in its file
    """
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets = set()
    tree = ast.parse(path.read_text(), filename=str(path))
    typing_only = _typing_only(tree) if runtime_only else set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            candidates = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from package, one level up per extra dot
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                module = f"{base}.{node.module}" if node.module else base
            else:
                module = node.module or ""
            # ``from a import b`` imports module a.b when b is one, else a name of a
            candidates = [f"{module}.{alias.name}" if f"{module}.{alias.name}" in known else module for alias in node.names]
        else:
            continue
        targets.update(target for candidate in candidates if (target := _known(candidate, known)) is not None)
    targets.discard(name)
    return targets


def import_graph(package: Path = PACKAGE, runtime_only: bool = False) -> dict[str, set[str]]:
    """
    :param runtime_only: leave out the imports under ``if TYPE_CHECKING:``
    :return: module -> the package's modules it imports
    """
    known = module_names(package)
    return {name: imports_of(name, path, known, runtime_only) for name, path in known.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """:return: one import cycle (``[a, b, ..., a]``), None when there is none"""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                return [*path[path.index(target) :], target]
            if target not in state and (cycle := visit(target)) is not None:
                return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)) is not None:
            return cycle
    return None


def upward_imports(graph: dict[str, set[str]], low: str = "sb3_lex.common", high: tuple[str, ...] = ABOVE_COMMON) -> list[str]:
    """:return: ``"module -> imported"`` for every import from ``low`` (and below) of a module of ``high``"""
    return sorted(
        f"{module} -> {target}"
        for module, targets in graph.items()
        if module == low or module.startswith(low + ".")
        for target in targets
        if any(target == prefix or target.startswith(prefix + ".") for prefix in high)
    )


def test_there_is_no_import_cycle_in_the_package() -> None:
    graph = import_graph(runtime_only=True)
    assert len(graph) > 40 and "sb3_lex.common.naming" in graph
    assert find_cycle(graph) is None


def test_common_imports_no_algorithm_command_analysis_or_benchmark() -> None:
    assert upward_imports(import_graph()) == []


def test_the_checks_find_a_cycle_and_an_upward_import_inside_a_function(tmp_path: Path) -> None:
    package = tmp_path / "sb3_lex"
    for folder in ("common", "binned_dqn", "analysis"):
        (package / folder).mkdir(parents=True)
        (package / folder / "__init__.py").write_text("")
    (package / "__init__.py").write_text("from sb3_lex.binned_dqn import agent\n")
    (package / "binned_dqn" / "agent.py").write_text("from sb3_lex.common import naming\n")
    (package / "common" / "naming.py").write_text("def defaults():\n    from sb3_lex.binned_dqn.agent import Agent\n")
    (package / "analysis" / "report.py").write_text("from . import html\n")
    (package / "analysis" / "html.py").write_text("def render():\n    from .report import Report\n")
    graph = import_graph(package)
    assert graph["sb3_lex"] == {"sb3_lex.binned_dqn.agent"} and graph["sb3_lex.analysis.report"] == {"sb3_lex.analysis.html"}
    assert upward_imports(graph) == ["sb3_lex.common.naming -> sb3_lex.binned_dqn.agent"]
    assert find_cycle(graph) == ["sb3_lex.binned_dqn.agent", "sb3_lex.common.naming", "sb3_lex.binned_dqn.agent"]
    (package / "common" / "naming.py").write_text("")
    assert find_cycle(import_graph(package)) == ["sb3_lex.analysis.html", "sb3_lex.analysis.report", "sb3_lex.analysis.html"]
    typing_only = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .report import Report\n"
    (package / "analysis" / "html.py").write_text(typing_only)
    assert find_cycle(import_graph(package, runtime_only=True)) is None
    assert find_cycle(import_graph(package)) is not None


#: sb3_lex.__all__ before the package's rooms were rearranged (issue 20): user code keeps importing every one
PUBLIC_NAMES = (
    "REWARD_COMPONENTS", "BinnedDQN", "InactivityTermination", "LexDQN", "LexEvalCallback", "MultiDiscreteToBox",
    "MultiObjectiveReward", "Objective", "ResumableCheckpointCallback", "RewardCeiling", "RewardComponentsCallback",
    "RunRecordCallback", "StepCap", "__version__", "folder_name", "format_objectives", "latest_checkpoint",
    "load_checkpoint", "make_run_record", "make_test_env", "parse_objectives", "register_reward_component", "resume",
    "resume_learning", "run_label", "run_test_phase",
)  # fmt: skip


#: the names that sb3_lex.common.callbacks held before checkpoints.py (still importable from both)
OLD_CHECKPOINT_NAMES = (
    "RESUME_STATE", "Checkpoint", "ContinuedTensorBoardOutputFormat", "ResumableCheckpointCallback",
    "continue_tensorboard_run", "env_states", "latest_checkpoint", "load_checkpoint", "load_resume_state",
    "restore_env_states", "resume", "resume_learning", "saved_num_timesteps", "truncate_monitor_file",
)  # fmt: skip


def test_the_public_names_and_the_old_module_paths_still_import() -> None:
    import sb3_lex
    import sb3_lex.evaluation
    import sb3_lex.test_phase
    from sb3_lex.common import callbacks, checkpoints

    assert set(PUBLIC_NAMES) <= set(sb3_lex.__all__)
    assert all(hasattr(sb3_lex, name) for name in sb3_lex.__all__)
    # the checkpoint names at their old modules (YAML callback lists name classes by module): sb3_lex.common.callbacks
    # before checkpoints.py, sb3_lex.common.checkpoints before resume_state.py and continued_logs.py
    for name in OLD_CHECKPOINT_NAMES:
        assert getattr(callbacks, name) is getattr(checkpoints, name), name
    assert set(checkpoints.__all__) <= set(dir(checkpoints))
    assert sb3_lex.test_phase.main is sb3_lex.evaluation.test_phase.main
    assert sb3_lex.test_phase.run_test_phase is sb3_lex.run_test_phase is sb3_lex.evaluation.run_test_phase

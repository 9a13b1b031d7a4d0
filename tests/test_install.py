"""
What the package imports is what it declares: every third-party module that ``sb3_lex`` imports outside an
ImportError guard belongs to a distribution of ``install_requires`` (pinned in constraints.txt), and every guarded
one to an extra. A fresh ``pip install -e .`` then runs the main job (the check that CI runs in a fresh venv:
``make check-install``).
"""

import ast
import configparser
import re
import sys
from collections.abc import Iterable, Iterator
from importlib.metadata import packages_distributions
from pathlib import Path
from typing import NamedTuple

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "sb3_lex"


class ImportSite(NamedTuple):
    module: str  # the top-level module name
    path: Path
    line: int
    guarded: bool  # inside a try whose handlers catch ImportError


def _normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_names(lines: str) -> set[str]:
    names = set()
    for line in lines.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            names.add(_normalise(re.split(r"[\s<>=!~;\[]", line, maxsplit=1)[0]))
    return names


def declared_requirements() -> tuple[set[str], dict[str, set[str]]]:
    """:return: the distributions of install_requires, and those of each extra (setup.cfg)"""
    config = configparser.ConfigParser()
    config.read(ROOT / "setup.cfg")
    extras = {extra: _requirement_names(value) for extra, value in config["options.extras_require"].items()}
    return _requirement_names(config["options"]["install_requires"]), extras


def _catches_import_error(handler: ast.ExceptHandler) -> bool:
    names = {"ImportError", "ModuleNotFoundError"}
    if handler.type is None:
        return True
    types = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
    return any(isinstance(t, ast.Name) and t.id in names for t in types)


def import_sites(root: Path = PACKAGE) -> Iterator[ImportSite]:
    """Every absolute import under ``root``, with whether an ImportError guard surrounds it."""
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        guarded_nodes: set[int] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Try) and any(_catches_import_error(h) for h in node.handlers):
                for statement in node.body:
                    guarded_nodes.update(id(child) for child in ast.walk(statement))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules = [node.module]
            else:
                continue
            for module in modules:
                yield ImportSite(module.split(".")[0], path, node.lineno, id(node) in guarded_nodes)


def undeclared_imports(
    sites: Iterable[ImportSite], install_requires: set[str], extras: dict[str, set[str]]
) -> list[str]:
    """
    :return: one line per third-party import that no requirement covers: unguarded and not in install_requires,
        or guarded and in no extra (or in no distribution that is installed here)
    """
    distributions = packages_distributions()
    optional = set().union(*extras.values())
    problems = []
    for site in sites:
        if site.module in sys.stdlib_module_names or site.module in ("sb3_lex", "__future__"):
            continue
        where = f"{site.path.relative_to(ROOT) if site.path.is_relative_to(ROOT) else site.path}:{site.line}"
        names = {_normalise(name) for name in distributions.get(site.module, [])}
        if not names:
            problems.append(f"{where}: import {site.module}: no installed distribution provides it")
        elif not site.guarded and not names & install_requires:
            problems.append(f"{where}: import {site.module} ({', '.join(sorted(names))}) is not in install_requires")
        elif site.guarded and not names & (install_requires | optional):
            problems.append(f"{where}: import {site.module} ({', '.join(sorted(names))}) is guarded but in no extra")
    return problems


def test_every_import_of_the_package_is_declared() -> None:
    install_requires, extras = declared_requirements()
    assert undeclared_imports(import_sites(), install_requires, extras) == []


def test_the_check_finds_an_undeclared_import() -> None:
    # scipy (the report's statistics) was once imported unguarded without being declared
    install_requires, extras = declared_requirements()
    assert "scipy" in install_requires
    problems = undeclared_imports(import_sites(), install_requires - {"scipy"}, extras)
    assert problems and all("import scipy" in line and "not in install_requires" in line for line in problems)
    assert any("aggregate.py" in line for line in problems)


def test_a_guarded_import_counts_as_optional(tmp_path: Path) -> None:
    module = tmp_path / "optional.py"
    module.write_text("try:\n    import yaml\nexcept ImportError:\n    yaml = None\nimport numpy\n")
    sites = {site.module: site.guarded for site in import_sites(tmp_path)}
    assert sites == {"yaml": True, "numpy": False}
    problems = undeclared_imports(import_sites(tmp_path), {"numpy"}, {"extra": set()})
    assert len(problems) == 1 and "import yaml" in problems[0] and "guarded but in no extra" in problems[0]
    assert undeclared_imports(import_sites(tmp_path), {"numpy"}, {"extra": {"pyyaml"}}) == []


def test_every_requirement_is_pinned_in_the_constraints() -> None:
    install_requires, extras = declared_requirements()
    pinned = {
        _normalise(line.split("==")[0]) for line in (ROOT / "constraints.txt").read_text().splitlines() if "==" in line
    }
    unpinned = sorted((install_requires | set().union(*extras.values())) - pinned)
    assert unpinned == [], f"add these to constraints.txt with their tested version: {unpinned}"


@pytest.mark.parametrize("extra, module", [("ray", "ray")])
def test_an_optional_dependency_names_its_extra(extra: str, module: str, monkeypatch: pytest.MonkeyPatch) -> None:
    from sb3_lex.benchmark import BenchmarkError
    from sb3_lex.benchmark.executors import RayExecutor

    monkeypatch.setitem(sys.modules, module, None)  # import ray now raises ImportError
    with pytest.raises(BenchmarkError, match=re.escape(f'pip install "sb3_lex[{extra}]"')):
        RayExecutor()

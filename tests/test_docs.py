"""
The documentation site (``docs/``, ``make docs``) builds with warnings as errors, so that a broken reference (a
renamed function, a module left out of the API reference, a docstring that is not valid reST) fails CI; and the
pages and the API objects a reader looks for are in it.
"""

import html
import importlib
import importlib.util
import inspect
import os
import pkgutil
import re
import subprocess
import sys
import zlib
from pathlib import Path

import pytest

import sb3_lex

pytest.importorskip("sphinx", reason="the docs extra: pip install -c constraints.txt -e '.[docs]'")
pytest.importorskip("sphinx_rtd_theme")
pytest.importorskip("myst_parser")

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"

PAGES = [
    "index",
    "guide/install",
    "guide/quickstart",
    "guide/study",
    "guide/main_job",
    "guide/actor_critic",
    "guide/rewards",
    "guide/callbacks",
    "guide/rl_zoo",
    "guide/benchmark",
    "guide/report",
    "guide/results",
    "guide/development",
    "modules/binned_dqn",
    "modules/lex_dqn",
    "modules/lex_sac",
    "api/index",
    "api/common",
    "api/evaluation",
    "api/zoo",
    "api/benchmark",
    "api/analysis",
    "api/cli",
]


def read_inventory(path: Path) -> dict[str, set[str]]:
    """:return: Sphinx's ``objects.inv`` as ``{"py:class": {names}, ...}`` (format version 2: 4 header lines, zlib)"""
    header_and_body = path.read_bytes().split(b"\n", 4)
    assert header_and_body[0] == b"# Sphinx inventory version 2", header_and_body[0]
    entries: dict[str, set[str]] = {}
    for line in zlib.decompress(header_and_body[4]).decode().splitlines():
        match = re.match(r"(.+?)\s+(\S+:\S+)\s+-?\d+\s", line)
        if match:
            entries.setdefault(match[2], set()).add(match[1])
    return entries


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site, built as ``make docs`` builds it (``-W --keep-going``), into a temporary folder."""
    out = tmp_path_factory.mktemp("docs")
    command = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
               "-d", str(out / "doctrees"), str(DOCS), str(out / "html")]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert result.returncode == 0, (
        f"the documentation does not build without warnings ({' '.join(command)}); fix each of these:\n"
        f"{result.stderr}{result.stdout[-2000:]}"
    )
    return out / "html"


def test_site_builds_without_warnings_and_has_its_pages(site: Path) -> None:
    missing = [page for page in PAGES if not (site / f"{page}.html").is_file()]
    assert missing == []
    index = (site / "index.html").read_text()
    for page in PAGES[1:]:
        assert f'href="{page}.html' in index, f"{page} is not in the index's table of contents"


def test_pages_hold_their_content(site: Path) -> None:
    def text(page: str) -> str:
        """:return: the page's text, without its tags (code blocks are cut into highlighted tokens)"""
        return html.unescape(re.sub(r"<[^>]+>", "", (site / f"{page}.html").read_text()))

    # the README's commands, exactly
    install = text("guide/install")
    assert "make main" in install and "make test" in install and "constraints.txt" in install
    # -i trains N more steps; --resume finishes the planned budget
    zoo = text("guide/rl_zoo")
    assert "reset_num_timesteps=False" in zoo and "--resume RUN_FOLDER" in zoo
    assert "total budget" not in zoo
    # the selection rules, and the return-level rule
    lex = text("modules/lex_dqn")
    for rule in ("sequential", "intersection", "lagrangian"):
        assert f'selection="{rule}"' in lex, rule
    # benchmarks/RESULTS.md is included, with its images
    results = text("guide/results")
    assert "Throughput: env steps per second" in results
    assert (site / "_images" / "ant_curves.png").is_file()
    # the README's figures
    assert "main_job_eval_fwd.png" in (site / "guide" / "main_job.html").read_text()
    assert (site / "_images" / "main_job_eval_fwd.png").is_file()


def _documented_name(obj: object, name: str, inventory: dict[str, set[str]]) -> str | None:
    """:return: the inventory entry that documents ``obj`` (public as ``name``) at the module that defines it"""
    documented = set().union(*inventory.values())
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if isinstance(module, str) and isinstance(qualname, str) and f"{module}.{qualname}" in documented:
        return f"{module}.{qualname}"
    # a constant (no __module__): the entry with the same last name that is the same object
    for entry in sorted(documented):
        if entry.rsplit(".", 1)[-1] == name:
            module_name, _, attribute = entry.rpartition(".")
            try:
                if getattr(importlib.import_module(module_name), attribute, None) is obj:
                    return entry
            except ImportError:
                continue
    return None


def test_api_reference_documents_every_public_name(site: Path) -> None:
    inventory = read_inventory(site / "objects.inv")
    public = [name for name in sb3_lex.__all__ if name != "__version__"]
    undocumented = [name for name in public if _documented_name(getattr(sb3_lex, name), name, inventory) is None]
    assert undocumented == [], "add these to the API reference (docs/api/, docs/modules/)"
    classes = inventory["py:class"]
    for name in ("sb3_lex.binned_dqn.binned_dqn.BinnedDQN", "sb3_lex.lex_dqn.lex_dqn.LexDQN",
                 "sb3_lex.common.wrappers.MultiDiscreteToBox", "sb3_lex.common.rewards.wrapper.MultiObjectiveReward",
                 "sb3_lex.evaluation.callbacks.LexEvalCallback", "sb3_lex.benchmark.executors.RayExecutor"):  # fmt: skip
        assert name in classes, name
    for method in ("learn", "predict", "save", "load", "train", "objective_weights"):  # SB3's, with the inherited ones
        assert f"sb3_lex.lex_dqn.lex_dqn.LexDQN.{method}" in inventory["py:method"], method
    functions = inventory["py:function"]
    for name in ("sb3_lex.benchmark.runner.run_benchmark", "sb3_lex.analysis.report.write_report",
                 "sb3_lex.common.checkpoints.resume", "sb3_lex.evaluation.test_phase.run_test_phase"):  # fmt: skip
        assert name in functions, name


def test_api_reference_documents_every_module(site: Path) -> None:
    """Every module of the package (not the ``__main__`` entry points) has its section in the API reference."""
    modules = read_inventory(site / "objects.inv")["py:module"]
    package_modules = [
        info.name
        for info in pkgutil.walk_packages(sb3_lex.__path__, "sb3_lex.")
        if not info.ispkg and not info.name.endswith(".__main__")
    ]
    assert len(package_modules) > 40
    missing = [name for name in package_modules if name not in modules]
    assert missing == [], "add an automodule for these to docs/api/*.rst (or docs/modules/ for an algorithm)"


def test_reexport_resolver() -> None:
    """docs/conf.py's resolver of re-exported names finds the module that defines each object."""
    spec = importlib.util.spec_from_file_location("sb3_lex_docs_conf", DOCS / "conf.py")
    assert spec is not None and spec.loader is not None
    conf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conf)
    assert inspect.isfunction(conf.resolve_reexports)
    assert conf._canonical_name(conf._import_target("sb3_lex.LexDQN")) == "sb3_lex.lex_dqn.lex_dqn.LexDQN"
    assert conf._canonical_name(conf._import_target("sb3_lex.evaluation")) == "sb3_lex.evaluation"
    assert conf._import_target("sb3_lex.no_such_name") is None

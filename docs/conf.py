"""
Sphinx configuration of the sb3_lex documentation, in Stable-Baselines3's style (RTD theme, autodoc, reST
``:param x:`` docstrings).

Build: ``make docs`` (``python -m sphinx -W --keep-going -b html docs docs/_build/html``), warnings are errors.
Nothing here reaches the network: no intersphinx inventories are fetched, so references to other projects
(SB3, gymnasium, torch, numpy, the standard library) are written as plain text and skipped by ``nitpick_ignore_regex``;
every reference into ``sb3_lex`` must resolve.
"""

import importlib
import inspect
import os
import pkgutil
import re
import sys
from pathlib import Path
from typing import Any

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.parsers.rst.directives.images import Figure
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))
os.environ.setdefault("OMP_NUM_THREADS", "1")

import sb3_lex  # noqa: E402

project = "sb3_lex"
author = "sb3_lex contributors"
copyright = "sb3_lex contributors, MIT license"
version = release = sb3_lex.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.viewcode",
    "myst_parser",  # the results page includes benchmarks/RESULTS.md
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
master_doc = "index"
exclude_patterns = ["_build"]
templates_path: list[str] = []

html_theme = "sphinx_rtd_theme"
html_static_path = ["_static"]
html_css_files = ["css/custom.css"]
html_title = f"sb3_lex {release}"
html_show_sourcelink = False
pygments_style = "sphinx"
toc_object_entries = False  # the tables of contents list sections; each page lists its objects

# Docstrings are reST with ``:param x:`` fields, as in SB3 (no napoleon); signatures keep their annotations.
autodoc_member_order = "bysource"
autodoc_inherit_docstrings = False  # the envs' and SB3's inherited docstrings are in other styles
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True}
autodoc_typehints = "signature"
autoclass_content = "class"

# MyST: the pages included from Markdown (benchmarks/RESULTS.md) use GitHub's heading anchors
# RESULTS.md's summary links to its sections, which the results page includes three levels down
myst_heading_anchors = 6
myst_enable_extensions = ["colon_fence"]

# Every cross-reference must resolve ...
nitpicky = True
# ... except those into other projects, which have no inventory offline: a dotted name outside sb3_lex, or one of
# the bare names that annotations and docstrings use for other projects' types
_EXTERNAL_BARE = (
    "Any|Callable|Iterable|Iterator|Mapping|Sequence|Generator|Path|PathLike|TypeVar|Optional|Union|Literal|Protocol"
    "|BaseCallback|BaseAlgorithm|VecEnv|VecNormalize|GymEnv|Schedule|ReplayBuffer|DQN|EvalCallback"
)
nitpick_ignore_regex = [
    (r"py:.*", r"(?!sb3_lex\.)\w+\..*"),
    (r"py:.*", rf"({_EXTERNAL_BARE})"),
    # type variables (SB3's SelfDQN pattern) and generic-type fragments of signatures
    (r"py:.*", r"(.*\.)?Self\w+"),
    (r"py:.*", r".*[\[\]].*"),
]


def _import_target(name: str) -> Any:
    """:return: the object that the dotted ``name`` names (a module, or an attribute chain below one), or None"""
    parts = name.split(".")
    for split in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:split]))
        except ImportError:
            continue
        try:
            for attribute in parts[split:]:
                obj = getattr(obj, attribute)
        except AttributeError:
            return None
        return obj
    return None


def _canonical_name(obj: Any) -> str | None:
    """:return: where ``obj`` is defined (``module.qualname``), None for what has no such place (a constant)"""
    if inspect.ismodule(obj):
        return obj.__name__
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if not (isinstance(module, str) and isinstance(qualname, str)) or not module.startswith("sb3_lex"):
        return None
    return f"{module}.{qualname}"


_NAMES_BY_LAST_PART: dict[str, list[str]] = {}


def _names_by_last_part(env: Any) -> dict[str, list[str]]:
    """:return: the documented Python objects by the last part of their names (remade when objects were added)"""
    objects = env.get_domain("py").objects
    if sum(map(len, _NAMES_BY_LAST_PART.values())) != len(objects):
        _NAMES_BY_LAST_PART.clear()
        for name in objects:
            _NAMES_BY_LAST_PART.setdefault(name.rsplit(".", 1)[-1], []).append(name)
    return _NAMES_BY_LAST_PART


def resolve_reexports(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """
    ``missing-reference`` handler: a reference to a re-exported name (``sb3_lex.LexDQN``,
    ``sb3_lex.evaluation.LexEvalCallback``), or a short name in a docstring (``LexEvalCallback``,
    ``RunTags.fields``) that one documented object ends with, resolves to that object's documentation at the module
    that defines it, where the API reference documents it. A constant or attribute that exists but has no entry of
    its own is shown unlinked. Anything else stays a missing reference: a warning, an error under ``-W``.
    """
    target = node["reftarget"].lstrip("~.")
    external = re.fullmatch(_EXTERNAL_BARE, target) or ("." in target and not target.startswith("sb3_lex"))
    if node.get("refdomain") != "py" or external:
        return None  # another project's name: nitpick_ignore_regex decides
    module, cls = node.get("py:module"), node.get("py:class")
    candidates = [f"{module}.{cls}.{target}" if module and cls else "", f"{module}.{target}" if module else "", target]
    domain = env.get_domain("py")
    names: list[str | None] = []
    for candidate in candidates:
        obj = _import_target(candidate) if candidate.startswith("sb3_lex") else None
        if obj is None:
            continue
        names.append(_canonical_name(obj))
        # a constant has no __module__: the documented name with the same last part that is the same object
        same_last_part = _names_by_last_part(env).get(candidate.rsplit(".", 1)[-1], [])
        names += [name for name in same_last_part if _import_target(name) is obj]
    same_last_part = _names_by_last_part(env).get(target.rsplit(".", 1)[-1], [])
    endings = [name for name in same_last_part if name.endswith("." + target)]
    if len(endings) == 1:
        names += endings
    for name in dict.fromkeys(names):
        if name is None or name == node["reftarget"]:
            continue
        for reftype in (node["reftype"], "obj"):
            resolved = domain.resolve_xref(env, node["refdoc"], app.builder, reftype, name, node, contnode)
            if resolved is not None:
                return resolved
    if names and node["reftype"] in ("data", "attr", "const"):
        return contnode  # a constant or attribute that exists, with no entry of its own: its name, unlinked
    return None


class OptionalFigure(Figure):
    """
    ``.. optional-figure:: path``: a figure whose image a separate command makes (the GIF of the walking ant, by
    ``sb3-lex record-video``): shown once its file exists, left out (with its caption) until then, instead of a
    missing-image warning.
    """

    def run(self) -> list[nodes.Node]:
        env = self.state.document.settings.env
        relative, path = env.relfn2path(directives.uri(self.arguments[0]))
        env.note_dependency(relative)  # a missing dependency marks the page outdated, so it appears once made
        return super().run() if Path(path).is_file() else []


class OtherModules(SphinxDirective):
    """
    ``.. other-modules:: PACKAGE``: the API reference of each module of PACKAGE (its own modules, not those of its
    subpackages) that no ``.. automodule::`` (or ``autoclass``, ...) of the page names, so that a module added to
    the package is documented at once; the page's own sections give the others their place and title.
    """

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        package = importlib.import_module(self.arguments[0])
        self.env.note_dependency(str(Path(package.__file__).parent))  # a module added or removed: read the page again
        page = Path(self.env.doc2path(self.env.docname)).read_text()
        listed = re.findall(r"^\.\. auto\w+:: (\S+)", page, re.MULTILINE)  # automodule, autoclass, ... of the page
        content = StringList()
        for info in pkgutil.iter_modules(package.__path__):
            name = f"{package.__name__}.{info.name}"
            if info.ispkg or info.name == "__main__" or any(t == name or t.startswith(name + ".") for t in listed):
                continue
            for line in (f".. rubric:: {name}", "", f".. automodule:: {name}", ""):
                content.append(line, "<other-modules>")
        node = nodes.container()
        self.state.nested_parse(content, self.content_offset, node)
        return node.children


def setup(app: Any) -> dict[str, Any]:
    app.connect("missing-reference", resolve_reexports)
    app.add_directive("optional-figure", OptionalFigure)
    app.add_directive("other-modules", OtherModules)
    return {"parallel_read_safe": True}

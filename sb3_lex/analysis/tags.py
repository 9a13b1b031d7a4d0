"""Run tags: from a run record (``run.json``), a params file, TensorBoard HParams or an original-study folder name.

The original study named every training folder ``<Env> [MT1] [MT2] ... | [RT1] [RT2] ... [<size>,<batch>]``: model
tags before the bar, reward tags after it, and the hidden-layer size with the batch size last, e.g.
``Ant [EP] [EPS] [20S] [NOB] | [ORG] [HLT] [256,64]`` (a weighted sum of ORG and HLT) or
``Ant [LEX] [20S] [LT-5] [SL-01] | [HLT,5FWD,CST] [512,128]`` (LexDQN, objectives HLT, 5 FWD, CST in that order).
The run record of the package's own runs uses the same label format.

Nothing read here is executed: JSON with :func:`json.loads`, YAML with a safe loader that knows one extra tag
(``collections.OrderedDict``, which rl_zoo3 writes in ``config.yml``), a dataclass rendered to text with
:func:`ast.literal_eval` (literals only: no names, no calls).
"""

from __future__ import annotations

import ast
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sb3_lex.common.naming import LEXICOGRAPHIC_ALGOS

__all__ = [
    "RunTags",
    "UnsafeFileError",
    "load_params_file",
    "parse_label",
    "parse_objective_names",
    "tags_from_record",
]

_BRACKET = re.compile(r"\[([^\[\]]*)\]")
# "[256,64]", "[512,128]", "[400x300,256]", "[64-64,32]": layer sizes (digits joined by x or -) and a batch size
_SIZE = re.compile(r"^\d+(?:[x\-]\d+)*(?:,\d+)?$")
# One objective term: an optional weight, an optional "*", a component name ("5FWD", "2.5*FWD", "-1e-2CST", "R0")
_TERM = re.compile(r"^\s*(?P<weight>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)?\s*\*?\s*(?P<name>[A-Za-z_][A-Za-z0-9_]*)\s*$")
_NUMBERED = re.compile(r"^(?P<name>LT|SL)-(?P<digits>\d+)$")
_BINS = re.compile(r"^(?P<n>\d+)S$")
# Components the reward tags may name when a label has no "|" to separate model tags from reward tags
_KNOWN_COMPONENTS = ("FWD", "HLT", "CST", "ORG", "DST", "CNT")
_ORDERED_DICT_TAG = "tag:yaml.org,2002:python/object/apply:collections.OrderedDict"


class UnsafeFileError(ValueError):
    """A params or YAML file that only an unsafe loader could read (it is reported, never loaded)."""


@dataclass
class RunTags:
    """
    What a run is, for selection and grouping.

    :param label: the run's label (``Ant [LEX] [20S] | [HLT,5FWD,CST] [512,128]``), or its folder name
    :param env: environment id or name (``Ant``, ``Ant-v4``), None when unknown
    :param algo: ``binned_dqn``, ``lex_dqn`` or an SB3 algorithm name, None when unknown
    :param seed: the run's seed, None when unknown
    :param objectives: the objectives spec (``[HLT,5FWD,CST]`` lexicographic, ``[ORG] [HLT]`` weighted sum)
    :param model: model tags without brackets (``("LEX", "20S", "LT-5", "SL-01")``)
    :param reward: reward tags as written (``"[HLT,5FWD,CST]"``)
    :param size: size tag without brackets (``"512,128"``: hidden-layer size and batch size)
    :param hyperparams: the run's hyperparameters (flat or nested, JSON-like values)
    :param source: where the tags came from: ``run.json``, ``params``, ``hparams``, ``folder name``
    """

    label: str
    env: str | None = None
    algo: str | None = None
    seed: int | None = None
    objectives: str | None = None
    model: tuple[str, ...] = ()
    reward: str | None = None
    size: str | None = None
    hyperparams: dict[str, Any] = field(default_factory=dict)
    source: str = "folder name"

    @property
    def is_lexicographic(self) -> bool:
        """True for a lexicographic agent (algo ``lex_dqn`` or ``lex_sac``, or the ``LEX`` / ``LEXSAC`` model tag)."""
        return self.algo in LEXICOGRAPHIC_ALGOS or "LEX" in self.model or "LEXSAC" in self.model

    @property
    def tag_set(self) -> frozenset[str]:
        """Every tag of the run without brackets: model tags, reward tags (each bracket) and the size tag."""
        tags = set(self.model)
        if self.reward:
            tags.update(_BRACKET.findall(self.reward) or [self.reward])
        if self.size:
            tags.add(self.size)
        return frozenset(tags)

    def fields(self) -> dict[str, Any]:
        """
        The run's selectable keys, for ``--where`` and ``--group-by``: label, env, algo, seed, objectives, model,
        reward, size, and every hyperparameter (nested ones as ``a.b``; also as ``hp.<name>`` when a
        hyperparameter's name collides with a tag key).
        """
        base: dict[str, Any] = {
            "label": self.label,
            "env": self.env,
            "algo": self.algo,
            "seed": self.seed,
            "objectives": self.objectives,
            "model": " ".join(f"[{tag}]" for tag in self.model) if self.model else None,
            "reward": self.reward,
            "size": f"[{self.size}]" if self.size else None,
        }
        for key, value in _flatten(self.hyperparams).items():
            base[f"hp.{key}"] = value
            base.setdefault(key, value)
        return base


def _flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(_flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def parse_objective_names(objectives: str | None) -> list[tuple[float, str]]:
    """
    The (weight, component) terms of an objectives spec, highest priority first.

    :param objectives: ``"[HLT,5FWD,CST]"``, ``"5FWD+HLT+CST"``, ``"[5FWD] [HLT] [CST]"``
    :return: e.g. ``[(1.0, "HLT"), (5.0, "FWD"), (1.0, "CST")]``; terms that do not parse are left out
    """
    if not objectives:
        return []
    terms = re.split(r"[\[\],+\s]+", objectives.strip())
    parsed = []
    for term in terms:
        match = _TERM.match(term) if term else None
        if match:
            weight = float(match["weight"]) if match["weight"] else 1.0
            parsed.append((weight, match["name"]))
    return parsed


def _is_reward_tag(content: str) -> bool:
    names = [name for _, name in parse_objective_names(content)]
    return bool(names) and all(name in _KNOWN_COMPONENTS or re.fullmatch(r"R\d+", name) for name in names)


def _model_tag_values(model: tuple[str, ...]) -> dict[str, Any]:
    """Hyperparameters the study's model tags encode: [20S] bins, [NOB] no bias, [LT-5] threshold 0.5, [SL-01] slack."""
    values: dict[str, Any] = {}
    for tag in model:
        if match := _BINS.match(tag):
            values["n_bins"] = int(match["n"])
        elif tag == "NOB":
            values["bias"] = False
        elif tag == "INT":
            values["selection"] = "intersection"
        elif tag == "LAG":
            values["selection"] = "lagrangian"
        elif match := _NUMBERED.match(tag):
            # LT-5 = 0.5, LT-3 = 0.3, SL-01 = 0.01: the digits are the decimals
            key = "loss_threshold" if match["name"] == "LT" else "slack"
            values[key] = float(f"0.{match['digits']}")
    return values


def parse_label(label: str) -> RunTags:
    """
    Tags from a label or an original-study folder name.

    ``Ant [EP] [EPS] [20S] [NOB] | [ORG] [HLT] [256,64]`` gives env ``Ant``, model tags ``EP EPS 20S NOB``, reward
    ``[ORG] [HLT]`` (a weighted sum), size ``256,64``, and the hyperparameters the tags encode (``n_bins=20``,
    ``bias=False``, ``loss_threshold``, ``slack``, ``hidden_size`` and ``batch_size`` from the size tag). The
    algorithm is ``lex_dqn`` with the ``LEX`` tag, ``binned_dqn`` with ``BIN`` or a bin-count tag (the study's
    continuous DQN), otherwise unknown. Without a ``|``, a bracket counts as a reward tag when it names only known
    reward components. A filesystem-safe folder name (``Ant-v4_LEX_20S__HLT,5FWD,CST_512,128``, tags joined by ``_``,
    ``__`` for the bar) is read as the label it was made from.

    :param label: the label or folder name
    :return: the parsed tags (``source="folder name"``)
    """
    text = label.strip()
    if "[" not in text and "__" in text:
        # a folder name made by sb3_lex.common.naming.folder_name: "Ant-v4_LEX_20S__HLT,5FWD,CST_512,128"
        left, right = text.split("__", 1)
        env_name, *model_tokens = left.split("_")
        text = " ".join([env_name, *(f"[{t}]" for t in model_tokens), "|", *(f"[{t}]" for t in right.split("_") if t)])
    if "|" in text:
        left, right = text.split("|", 1)
        first_bracket = left.find("[")
        env = (left[:first_bracket] if first_bracket >= 0 else left).strip() or None
        model = tuple(tag.strip() for tag in _BRACKET.findall(left))
        right_tags = [tag.strip() for tag in _BRACKET.findall(right)]
    else:
        first_bracket = text.find("[")
        env = (text[:first_bracket] if first_bracket >= 0 else text).strip() or None
        model_list, right_tags = [], []
        for tag in (tag.strip() for tag in _BRACKET.findall(text)):
            (right_tags if _is_reward_tag(tag) or _SIZE.match(tag) else model_list).append(tag)
        model = tuple(model_list)
    size = None
    reward_parts = []
    for tag in right_tags:
        if _SIZE.match(tag) and size is None:
            size = tag
        else:
            reward_parts.append(f"[{tag}]")
    reward = " ".join(reward_parts) or None
    hyperparams = _model_tag_values(model)
    if size:
        layers, _, batch = size.partition(",")
        hyperparams["hidden_size"] = int(layers) if layers.isdigit() else layers
        if batch:
            hyperparams["batch_size"] = int(batch)
    if "LEX" in model:
        algo = "lex_dqn"
    elif "BIN" in model or "n_bins" in hyperparams:
        algo = "binned_dqn"
    else:
        algo = None
    return RunTags(
        label=text,
        env=env,
        algo=algo,
        objectives=reward,
        model=model,
        reward=reward,
        size=size,
        hyperparams=hyperparams,
        source="folder name",
    )


def tags_from_record(record: Mapping[str, Any], fallback_label: str) -> RunTags:
    """
    Tags from a run record (the ``run.json`` contract: label, algo, env, seed, objectives, tags{model, reward,
    size}, hyperparams). Missing tags are taken from the label.

    :param record: the parsed ``run.json``
    :param fallback_label: the label to use when the record has none (the folder name)
    :return: the tags (``source="run.json"``)
    :raises ValueError: when the record is not a mapping or a field has the wrong type
    """
    if not isinstance(record, Mapping):
        raise ValueError(f"run record must be a JSON object, got {type(record).__name__}")
    label = record.get("label") or fallback_label
    if not isinstance(label, str):
        raise ValueError(f"run record 'label' must be a string, got {label!r}")
    from_label = parse_label(label)
    tags = record.get("tags") or {}
    if not isinstance(tags, Mapping):
        raise ValueError(f"run record 'tags' must be an object, got {tags!r}")
    hyperparams = record.get("hyperparams") or {}
    if not isinstance(hyperparams, Mapping):
        raise ValueError(f"run record 'hyperparams' must be an object, got {hyperparams!r}")
    seed = record.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise ValueError(f"run record 'seed' must be an integer or null, got {seed!r}")
    model = tags.get("model")
    model_tags = tuple(str(tag).strip("[]") for tag in model) if model is not None else from_label.model
    size = tags.get("size")
    size = str(size).strip("[]") if size is not None else from_label.size
    return RunTags(
        label=label,
        env=record.get("env") or from_label.env,
        algo=record.get("algo") or from_label.algo,
        seed=seed,
        objectives=record.get("objectives") or from_label.objectives,
        model=model_tags,
        reward=tags.get("reward") or from_label.reward,
        size=size,
        hyperparams={**from_label.hyperparams, **dict(hyperparams)},
        source="run.json",
    )


class _RestrictedLoader(yaml.SafeLoader):
    """yaml's SafeLoader plus exactly one tag, ``collections.OrderedDict`` (rl_zoo3's ``config.yml``), read as a dict."""


def _construct_ordered_dict(loader: _RestrictedLoader, node: yaml.Node) -> dict[Any, Any]:
    if not isinstance(node, yaml.SequenceNode):
        raise yaml.constructor.ConstructorError(
            None, None, "OrderedDict expects a list of [key, value] pairs", node.start_mark
        )
    items = loader.construct_sequence(node, deep=True)
    # rl_zoo3 writes OrderedDict([[k, v], ...]) as a one-element argument list holding the pairs
    pairs = items[0] if len(items) == 1 and isinstance(items[0], list) else items
    result: dict[Any, Any] = {}
    for pair in pairs:
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise yaml.constructor.ConstructorError(None, None, f"OrderedDict item {pair!r} is not a pair", node.start_mark)
        result[pair[0]] = pair[1]
    return result


_RestrictedLoader.add_constructor(_ORDERED_DICT_TAG, _construct_ordered_dict)


def _safe_yaml(text: str, path: Path) -> Any:
    try:
        return yaml.load(text, Loader=_RestrictedLoader)
    except yaml.constructor.ConstructorError as error:
        raise UnsafeFileError(f"{path}: needs an unsafe YAML loader ({error.problem}); not loaded") from error


def _literal(text: str) -> Any:
    text = text.strip()
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return text


def _split_top_level(text: str) -> list[str]:
    """Split ``a=1, b=[1, 2], c='x,y'`` at the commas outside brackets and quotes."""
    parts, depth, quote, start = [], 0, "", 0
    for index, char in enumerate(text):
        if quote:
            if char == quote and text[index - 1] != "\\":
                quote = ""
        elif char in "'\"":
            quote = char
        elif char in "([{":
            depth += 1
        elif char in ")]}":
            depth -= 1
        elif char == "," and depth == 0:
            parts.append(text[start:index])
            start = index + 1
    parts.append(text[start:])
    return [part for part in parts if part.strip()]


def _parse_dataclass_text(text: str) -> dict[str, Any]:
    """``Params(lr=0.01, layers=[512, 128])`` (one or several, possibly nested) or ``key = value`` / ``key: value`` lines."""
    values: dict[str, Any] = {}
    stripped = text.strip()
    match = re.match(r"^[A-Za-z_][A-Za-z0-9_.]*\((?P<body>.*)\)$", stripped, re.DOTALL)
    if match:
        for part in _split_top_level(match["body"]):
            key, sep, value = part.partition("=")
            if sep and re.fullmatch(r"\s*[A-Za-z_][A-Za-z0-9_]*\s*", key):
                inner = value.strip()
                nested = re.match(r"^[A-Za-z_][A-Za-z0-9_.]*\(.*\)$", inner, re.DOTALL)
                parsed = _parse_dataclass_text(inner) if nested else None
                values[key.strip()] = parsed if parsed else _literal(inner)
        return values
    for line in stripped.splitlines():
        line_match = re.match(r"^\s*(?P<key>[A-Za-z_][A-Za-z0-9_.]*)\s*[:=]\s*(?P<value>.*?)\s*$", line)
        if line_match:
            values[line_match["key"]] = _literal(line_match["value"])
    return values


def load_params_file(path: Path) -> dict[str, Any]:
    """
    Read a params file without executing it: JSON, YAML (safe, plus rl_zoo3's OrderedDict tag), or a dataclass
    rendered to text (the original study's ``.params``), or ``key = value`` lines.

    :param path: the file
    :return: its parameters as a dict
    :raises UnsafeFileError: when the file needs an unsafe YAML loader (python object tags)
    :raises ValueError: when nothing in it parses as parameters
    """
    text = path.read_text(encoding="utf-8", errors="replace")
    stripped = text.strip()
    if not stripped:
        raise ValueError(f"{path}: empty params file")
    if stripped[0] == "{":
        try:
            loaded = json.loads(stripped)
        except json.JSONDecodeError:
            loaded = None
        if isinstance(loaded, dict):
            return loaded
    if path.suffix in (".yml", ".yaml") or "!!" in stripped or re.match(r"^[A-Za-z_][\w.]*:\s", stripped):
        loaded = _safe_yaml(text, path)
        if isinstance(loaded, dict):
            return loaded
    values = _parse_dataclass_text(stripped)
    if not values:
        raise ValueError(f"{path}: no parameters found (expected JSON, YAML, 'Name(key=value, ...)' or 'key = value' lines)")
    return values

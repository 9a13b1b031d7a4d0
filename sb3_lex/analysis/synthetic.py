"""
Synthetic runs for the report's tests and speed benchmark: event files written with SB3's own logger (one
``dump(step)`` per episode, the keys of the run-folder contract), a run record or an original-study params file,
and a test phase (``episodes.csv``, ``summary.json``, ``trajectories.npz``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from sb3_lex.analysis.tags import parse_objective_names

__all__ = ["write_synthetic_run"]

LAYOUTS = ("zoo", "study", "session")


def write_synthetic_run(
    folder: str | os.PathLike[str],
    label: str,
    *,
    layout: str = "zoo",
    algo: str = "binned_dqn",
    env: str = "Ant-v4",
    seed: int = 0,
    objectives: str = "[5FWD] [HLT] [CST]",
    model_tags: Sequence[str] = ("BIN", "20S"),
    size: str = "256,64",
    n_episodes: int = 100,
    episode_length: int = 50,
    level: float = 1.0,
    noise: float = 0.1,
    eval_every: int = 10,
    test_episodes: int = 5,
    test_level: float | None = None,
    run_name: str | None = None,
    per_episode: bool = True,
) -> Path:
    """
    Write one synthetic run.

    Per episode: ``episode/<C>`` for each component named in ``objectives``, ``episode/obj<k>``, ``episode/reward``,
    ``episode/length``, their ``rollout/ep_*_mean``, and for ``lex_dqn`` ``episode/loss_obj<k>``; every
    ``eval_every`` episodes ``eval/mean_reward``, ``eval/mean_<C>``, ``eval/inactive_terminations``. Values rise
    linearly from 0 to ``level`` (times the objective's weight) plus Gaussian noise.

    :param folder: where to put the run: the zoo layout writes ``folder/<run_name>/``, the study layout
        ``folder/<label>/<run_name>/`` with a ``.params`` file and the events in a ``tb/`` sub-folder, the session
        layout ``folder/<label>/`` with the ``.params`` file and the events in it (the run is named by its label)
    :param label: the run's label (``Ant [LEX] [20S] | [HLT,5FWD,CST] [512,128]``)
    :param layout: ``"zoo"`` (``run.json``), ``"study"`` or ``"session"`` (``.params``, tags from the folder name)
    :param algo: algorithm name for the run record
    :param env: env id
    :param seed: the seed (also seeds the noise)
    :param objectives: objectives spec; its component names are the logged components
    :param model_tags: model tags for the run record
    :param size: size tag for the run record
    :param n_episodes: training episodes
    :param episode_length: env steps per episode (the step axis advances by this much per episode)
    :param level: final value of the objectives' curves (before their weights)
    :param noise: standard deviation of the noise
    :param eval_every: episodes between evaluations (0: none)
    :param test_episodes: test-phase episodes (0: no test phase)
    :param test_level: mean test return level (default: ``level``)
    :param run_name: the run folder's name (default ``<env>_<seed+1>`` or a timestamp for the study layout; unused
        by the session layout)
    :param per_episode: log the per-episode keys (``episode/*``); False logs only ``rollout/*`` and ``eval/*``, as
        a run without the reward-components callback
    :return: the run's root folder
    :raises ValueError: for an unknown layout or non-positive counts
    """
    from stable_baselines3.common.logger import configure

    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}; expected one of {LAYOUTS}")
    if n_episodes < 1 or episode_length < 1:
        raise ValueError(f"n_episodes and episode_length must be >= 1, got {n_episodes} and {episode_length}")
    rng = np.random.default_rng(seed)
    terms = parse_objective_names(objectives)
    components = [name for _, name in terms]
    weights = np.array([weight for weight, _ in terms])
    if layout == "zoo":
        root = Path(folder) / (run_name or f"{env}_{seed + 1}")
        event_folder = root / "tb" / "run_1"
    elif layout == "study":
        root = Path(folder) / label / (run_name or f"2024-01-{seed + 1:02d}_12-00-00")
        event_folder = root / "tb"
    else:
        root = event_folder = Path(folder) / label
    root.mkdir(parents=True, exist_ok=True)
    logger = configure(str(event_folder), ["tensorboard"])
    lexicographic = algo == "lex_dqn"
    history: list[np.ndarray] = []
    step = 0
    for episode in range(n_episodes):
        step += episode_length
        progress = (episode + 1) / n_episodes
        raw = level * progress + noise * rng.standard_normal(len(components))
        history.append(raw)
        recent = np.mean(history[-100:], axis=0)
        weighted = weights * raw
        _record_episode(logger, components, weights, raw, recent, per_episode, lexicographic, episode, episode_length, rng)
        if eval_every and (episode + 1) % eval_every == 0:
            logger.record("eval/mean_reward", float(weighted.sum() + noise * rng.standard_normal()))
            for name, value in zip(components, raw, strict=True):
                logger.record(f"eval/mean_{name}", float(value))
            logger.record("eval/inactive_terminations", float(rng.uniform(0, 0.2)))
        logger.dump(step)
    logger.close()
    record = {
        "label": label,
        "algo": algo,
        "env": env,
        "seed": seed,
        "objectives": objectives,
        "tags": {"model": list(model_tags), "reward": objectives, "size": size},
        "hyperparams": {"seed": seed, "n_bins": 20, "batch_size": int(size.split(",")[-1])},
    }
    if layout == "zoo":
        (root / "run.json").write_text(json.dumps(record, indent=2), encoding="utf-8")
    else:
        # the study's params file: its dataclass rendered to text
        (root / ".params").write_text(
            f"Params(seed={seed}, lr=0.01, gamma=0.99, batch_size={record['hyperparams']['batch_size']})\n"
        )
    if test_episodes:
        _write_test_phase(
            root / "test_phase",
            components,
            weights,
            test_episodes,
            episode_length,
            level if test_level is None else test_level,
            noise,
            rng,
        )
    return root


def _record_episode(
    logger: Any,
    components: list[str],
    weights: np.ndarray,
    raw: np.ndarray,
    recent: np.ndarray,
    per_episode: bool,
    lexicographic: bool,
    episode: int,
    episode_length: int,
    rng: np.random.Generator,
) -> None:
    """One episode's keys: ``episode/*`` when ``per_episode``, ``rollout/*`` always."""
    weighted = weights * raw
    for name, value, mean in zip(components, raw, recent, strict=True):
        if per_episode:
            logger.record(f"episode/{name}", float(value))
        logger.record(f"rollout/ep_{name}_mean", float(mean))
    for k, value in enumerate(weighted, start=1):
        if per_episode:
            logger.record(f"episode/obj{k}", float(value))
        logger.record(f"rollout/ep_obj{k}_mean", float(weights[k - 1] * recent[k - 1]))
        if lexicographic:
            loss = float(abs(rng.standard_normal()) / (1 + episode))  # drawn either way: the same noise after it
            if per_episode:
                logger.record(f"episode/loss_obj{k}", loss)
                logger.record(f"episode/update_share_obj{k}", 1.0 / len(components))
    if per_episode:
        logger.record("episode/reward", float(weighted.sum()))
        logger.record("episode/length", episode_length)


def _write_test_phase(
    folder: Path,
    components: list[str],
    weights: np.ndarray,
    n_episodes: int,
    length: int,
    level: float,
    noise: float,
    rng: np.random.Generator,
) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    rows, paths = [], {}
    for episode in range(n_episodes):
        raw = level + noise * rng.standard_normal(len(components))
        heading = rng.uniform(-0.5, 0.5)
        distance = np.cumsum(np.full(length, max(level, 0.0) * 0.05))
        xy = np.stack([distance * np.cos(heading), distance * np.sin(heading)], axis=1) + 0.01 * rng.standard_normal(
            (length, 2)
        )
        paths[f"episode_{episode}"] = xy
        row = {"episode": episode, "length": length, "return": float((weights * raw).sum())}
        row.update({name: float(value) for name, value in zip(components, raw, strict=True)})
        row.update({f"obj{k}": float(w * v) for k, (w, v) in enumerate(zip(weights, raw, strict=True), start=1)})
        row.update({"x": float(xy[-1, 0]), "y": float(xy[-1, 1]), "cutoff": "inactive" if episode % 4 == 3 else "time_limit"})
        rows.append(row)
    frame = pd.DataFrame(rows)
    frame.to_csv(folder / "episodes.csv", index=False)
    summary = {"n_episodes": n_episodes, "mean_return": float(frame["return"].mean())}
    (folder / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    np.savez(folder / "trajectories.npz", **paths)

"""
The test phase: greedy episodes of a saved model with the test-phase cut-offs, as in the original study.

    sb3-lex test-phase logs/lex_dqn/Ant-v4_1                 # 200 episodes of best_model.zip
    sb3-lex test-phase logs/lex_dqn/Ant-v4_1 --episodes 50 --patience 2 --reward-ceiling 5000

It writes ``<run>/test_phase/episodes.csv`` (one row per episode: episode, length, return, every reward component,
obj1..objK, the final x and y, and the cut-off that ended it: terminated, inactive, ceiling, step_cap or
time_limit), ``summary.json`` (means, cut-off counts, settings), ``trajectories.npz`` (``episode_<i>``: the xy
position after every step, NaN where the env reports none) and TensorBoard scalars ``test/...`` (the names of
``eval/...``) at the model's ``num_timesteps``. The run's ``run.json`` says which env, objectives and algorithm.
"""

import argparse
import csv
import json
import math
import os
import pickle
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecNormalize
from torch.utils.tensorboard import SummaryWriter

from sb3_lex.algos import ALGOS
from sb3_lex.common.callbacks import EpisodeTotals
from sb3_lex.common.event_files import EVENT_FILE_MARK
from sb3_lex.common.naming import RUN_RECORD_FILE, read_run_record
from sb3_lex.common.rewards import MultiObjectiveReward, ObjectivesSpec
from sb3_lex.common.wrappers import MultiDiscreteToBox
from sb3_lex.evaluation.cutoffs import CUTOFFS, InactivityTermination, episode_cutoff, wrap_cutoffs

__all__ = [
    "BEST_MODEL",
    "DEFAULT_TEST_EPISODES",
    "RUN_MODELS",
    "TEST_PHASE_FOLDER",
    "NoModelError",
    "build_parser",
    "find_model",
    "main",
    "make_test_env",
    "play_test_episodes",
    "run_test_phase",
]

#: episodes of the test phase, as in the original study
DEFAULT_TEST_EPISODES = 200
TEST_PHASE_FOLDER = "test_phase"
#: the best model of a run folder, by evaluation (:class:`~sb3_lex.evaluation.LexEvalCallback`)
BEST_MODEL = "best_model.zip"
#: the models of a run folder by name: its best one and its final one (``<env>.zip``)
RUN_MODELS = ("best", "final")


def make_test_env(
    env_id: str | gym.Env,
    objectives: ObjectivesSpec | None = None,
    n_bins: int | None = None,
    patience: int | None = 2,
    reward_ceiling: float | None = None,
    max_episode_steps: int | None = None,
    monitor: bool = True,
) -> gym.Env:
    """
    An evaluation env: ``env -> MultiObjectiveReward -> MultiDiscreteToBox -> cut-offs -> Monitor``.

    The cut-offs sit inside ``Monitor`` so that SB3's ``evaluate_policy`` counts the episodes they end, and outside
    the binning so that inactivity compares bin indices.

    :param env_id: a gymnasium env id, or an env
    :param objectives: objective spec for :class:`~sb3_lex.MultiObjectiveReward`; None: the env's own reward
    :param n_bins: bins per dimension of a Box action space; None: no binning (the env must already speak bins)
    :param patience: see :class:`~sb3_lex.evaluation.cutoffs.InactivityTermination`; None: no inactivity cut
    :param reward_ceiling: see :class:`~sb3_lex.evaluation.cutoffs.RewardCeiling`; None: none
    :param max_episode_steps: see :class:`~sb3_lex.evaluation.cutoffs.StepCap`; None: the env's own limit only
    :param monitor: put SB3's ``Monitor`` outermost
    :return: the env
    """
    env = gym.make(env_id) if isinstance(env_id, str) else env_id
    if objectives is not None:
        env = MultiObjectiveReward(env, objectives)
    if n_bins is not None:
        env = MultiDiscreteToBox(env, n_bins)
    env = wrap_cutoffs(env, patience, reward_ceiling, max_episode_steps)
    return Monitor(env) if monitor else env


def _xy(info: dict[str, Any]) -> tuple[float, float]:
    return float(info.get("x_position", math.nan)), float(info.get("y_position", math.nan))


def _summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``test/`` quantities, named as ``eval/`` names them."""
    numeric = [key for key in rows[0] if key not in ("episode", "cutoff", "x", "y", "length", "return")]
    summary: dict[str, Any] = {
        "n_episodes": len(rows),
        "mean_reward": float(np.mean([row["return"] for row in rows])),
        "std_reward": float(np.std([row["return"] for row in rows])),
        "mean_ep_length": float(np.mean([row["length"] for row in rows])),
        **{f"mean_{key}": float(np.mean([row[key] for row in rows])) for key in numeric},
        "inactive_terminations": float(np.mean([row["cutoff"] == "inactive" for row in rows])),
    }
    counts = Counter(row["cutoff"] for row in rows)
    summary["cutoffs"] = {cutoff: counts.get(cutoff, 0) for cutoff in CUTOFFS}
    return summary


def play_test_episodes(
    model: Any,
    env: gym.Env,
    n_episodes: int = DEFAULT_TEST_EPISODES,
    output_dir: str | os.PathLike | None = None,
    seed: int | None = None,
    deterministic: bool = True,
    vec_normalize: VecNormalize | None = None,
    tensorboard_step: int | None = None,
    settings: dict[str, Any] | None = None,
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """
    Run ``n_episodes`` episodes of ``model`` on ``env`` and, with ``output_dir``, write ``episodes.csv``,
    ``summary.json``, ``trajectories.npz`` and TensorBoard ``test/`` scalars there.

    :param model: anything with SB3's ``predict``
    :param env: a single (not vectorised) env, with the cut-offs (see :func:`make_test_env`)
    :param n_episodes: the number of episodes (>= 1)
    :param output_dir: where to write the files; None: write nothing
    :param seed: seed of the first reset (the next episodes continue its random stream)
    :param deterministic: greedy actions (the test phase); False: the model's exploration
    :param vec_normalize: VecNormalize statistics the model was trained with (observations are normalised by them)
    :param tensorboard_step: the step of the ``test/`` scalars (default: ``model.num_timesteps``, else 0)
    :param settings: more entries for ``summary.json`` (the cut-offs, the model's path)
    :return: the rows (one dict per episode) and the summary
    """
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, int) or n_episodes < 1:
        raise ValueError(f"n_episodes must be an int >= 1, got {n_episodes!r}")
    rows: list[dict[str, Any]] = []
    trajectories: dict[str, np.ndarray] = {}
    observation, _ = env.reset(seed=seed)
    for episode in range(n_episodes):
        if episode > 0:
            observation, _ = env.reset()
        totals, path = EpisodeTotals(), []
        while True:
            if vec_normalize is not None:
                observation = vec_normalize.normalize_obs(observation)
            action, _ = model.predict(observation, deterministic=deterministic)
            observation, reward, terminated, truncated, info = env.step(action)
            totals.add(float(reward), info)
            path.append(_xy(info))
            if terminated or truncated:
                break
        values = totals.values()
        x, y = path[-1]
        row: dict[str, Any] = {"episode": episode, "length": totals.length, "return": totals.reward}
        row.update({key: value for key, value in values.items() if key not in ("reward", "length")})
        row.update(x=x, y=y, cutoff=episode_cutoff(terminated, truncated, info))
        rows.append(row)
        trajectories[f"episode_{episode}"] = np.asarray(path, dtype=np.float64)
    summary = _summary(rows)
    summary["counts_inactivity"] = _has_inactivity_cut(env)
    summary.update(settings or {})
    if output_dir is not None:
        _write(Path(output_dir), rows, summary, trajectories, model, tensorboard_step)
    return rows, summary


def _has_inactivity_cut(env: gym.Env) -> bool:
    current: Any = env
    while isinstance(current, gym.Wrapper):
        if isinstance(current, InactivityTermination):
            return True
        current = current.env
    return False


def _write(
    folder: Path,
    rows: list[dict[str, Any]],
    summary: dict[str, Any],
    trajectories: dict[str, np.ndarray],
    model: Any,
    tensorboard_step: int | None,
) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for earlier in folder.glob(f"*{EVENT_FILE_MARK}*"):
        earlier.unlink()  # a test phase written again replaces the earlier one's test/ scalars, as its other files
    with open(folder / "episodes.csv", "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (folder / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    np.savez(folder / "trajectories.npz", **trajectories)
    step = tensorboard_step if tensorboard_step is not None else int(getattr(model, "num_timesteps", 0))
    with SummaryWriter(log_dir=str(folder)) as tensorboard:
        for key, value in summary.items():
            if isinstance(value, float) and key != "std_reward":
                if key == "inactive_terminations" and not summary["counts_inactivity"]:
                    continue
                tensorboard.add_scalar(f"test/{key}", value, step)


class NoModelError(FileNotFoundError):
    """A run folder without the model its test phase plays (``best_model.zip``, ``<env>.zip``)."""


def find_model(run_folder: str | os.PathLike, env_id: str | None, which: str = "best") -> Path:
    """
    The model of a run folder that the test phase plays (and ``sb3-lex gif`` shows).

    :param run_folder: the run folder
    :param env_id: the run's env (its final model is ``<env>.zip``)
    :param which: ``"best"``: :data:`BEST_MODEL`, else (a run without evaluations) the final model; ``"final"``: the
        final model; or the file name of a model of the folder (``rl_model_<steps>_steps.zip``)
    :return: the model's zip
    :raises NoModelError: when the run has no such model
    :raises ValueError: for a ``which`` that is neither one of :data:`RUN_MODELS` nor the file name of a ``.zip``
    """
    folder, final = Path(run_folder), f"{env_id}.zip"
    if which not in RUN_MODELS and not (which.endswith(".zip") and Path(which).name == which):
        raise ValueError(f"expected {' or '.join(RUN_MODELS)}, or the file name of a model .zip; got {which!r}")
    names = {"best": [BEST_MODEL, final], "final": [final]}.get(which, [which])
    for name in names:
        if (folder / name).is_file():
            return folder / name
    missing = f"neither {BEST_MODEL} nor {final}" if which == "best" else f"no {names[0]}"
    raise NoModelError(f"{folder} has {missing} (has its training finished?)")


def _find_vec_normalize(run_folder: Path, record: dict[str, Any]) -> Path | None:
    for candidate in (run_folder / "vecnormalize.pkl", run_folder / str(record.get("env")) / "vecnormalize.pkl"):
        if candidate.is_file():
            return candidate
    return None


def run_test_phase(
    run_folder: str | os.PathLike,
    model_path: str | os.PathLike | None = None,
    n_episodes: int = DEFAULT_TEST_EPISODES,
    patience: int | None = 2,
    reward_ceiling: float | None = None,
    max_episode_steps: int | None = None,
    seed: int | None = None,
    device: str = "auto",
) -> dict[str, Any]:
    """
    The test phase of a run: load its model (``best_model.zip`` by default, else ``<env>.zip``: :func:`find_model`),
    rebuild its env from ``run.json`` (env, objectives; the bins from the model's action space), run ``n_episodes``
    greedy episodes with the cut-offs and write ``<run_folder>/test_phase/``.

    :param run_folder: the run folder (with ``run.json``)
    :param model_path: the model to test; None: the run's best model
    :param n_episodes: the number of episodes
    :param patience: the inactivity cut-off's patience (None: no inactivity cut)
    :param reward_ceiling: the return at which an episode is cut (None: none)
    :param max_episode_steps: the step cap (None: the env's own time limit only)
    :param seed: seed of the first episode (None: the run's seed + 2000)
    :param device: the torch device of the model
    :return: the summary (also in ``summary.json``)
    :raises NoModelError: when the run has no model to test (or ``model_path`` does not exist)
    """
    from sb3_lex.zoo import register_envs

    register_envs()  # the package's envs (LexChoice-v0), as the other entry points do
    folder = Path(run_folder)
    record = read_run_record(folder)
    algo = record.get("algo")
    from rl_zoo3.utils import ALGOS as ZOO_ALGOS  # SB3's and sb3-contrib's (a grid's scalar SAC, say)

    algos = {**ZOO_ALGOS, **ALGOS}
    if algo not in algos:
        raise ValueError(f"{folder / RUN_RECORD_FILE} names algo {algo!r}; the test phase loads {sorted(algos)}")
    try:
        path = Path(model_path) if model_path is not None else find_model(folder, record.get("env"))
    except NoModelError as error:
        raise NoModelError(f"{error}: give the model with --model PATH.zip") from None
    if not path.is_file():
        raise NoModelError(f"the model {path} does not exist")
    model = algos[algo].load(path, device=device)
    base = gym.make(record["env"])
    n_bins = None
    if isinstance(base.action_space, spaces.Box) and not isinstance(model.action_space, spaces.Box):  # Box models: no bins
        if not isinstance(model.action_space, spaces.MultiDiscrete):
            raise ValueError(f"{path} acts in {model.action_space}; a Box env needs a binned (MultiDiscrete) model")
        n_bins = int(model.action_space.nvec[0])
    env = make_test_env(base, record.get("objectives"), n_bins, patience, reward_ceiling, max_episode_steps, monitor=False)
    vec_normalize_path = _find_vec_normalize(folder, record)
    vec_normalize = None
    if vec_normalize_path is not None:
        with open(vec_normalize_path, "rb") as file:
            vec_normalize = pickle.load(file)
        vec_normalize.training = False
    if seed is None:
        seed = (record.get("seed") or 0) + 2000
    settings = {
        "label": record.get("label"),
        "model": str(path),
        "num_timesteps": int(model.num_timesteps),
        "patience": patience,
        "reward_ceiling": reward_ceiling,
        "max_episode_steps": max_episode_steps,
        "seed": seed,
        "vecnormalize": None if vec_normalize_path is None else str(vec_normalize_path),
    }
    try:
        _, summary = play_test_episodes(
            model, env, n_episodes, folder / TEST_PHASE_FOLDER, seed=seed, vec_normalize=vec_normalize, settings=settings
        )
    finally:
        env.close()
    return summary


def _plain(text: str) -> str:
    """:return: reST text as plain text (````code````, ``:role:`target``` and ```text```, their marks dropped)"""
    text = re.sub(r":\w+:`~?([^`<]*?)\s*(?:<[^>]*>)?`", r"\1", text)
    return re.sub(r"``(.+?)``|`([^`]+)`", lambda match: match[1] or match[2], text)


def build_parser() -> argparse.ArgumentParser:
    """:return: the parser of ``sb3-lex test-phase``"""
    parser = argparse.ArgumentParser(
        prog="sb3-lex test-phase", description=_plain(__doc__ or ""), formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("run_folder", type=Path, help="the run folder (with run.json)")
    parser.add_argument("--model", type=Path, default=None,
                        help=f"the model's zip (default: the run's {BEST_MODEL}, else its <env>.zip)")
    parser.add_argument("--episodes", type=int, default=DEFAULT_TEST_EPISODES,
                        help=f"the number of greedy episodes (default: {DEFAULT_TEST_EPISODES}, as the original study)")
    parser.add_argument("--patience", type=int, default=2,
                        help="identical consecutive actions that end an episode (default: 2)")
    parser.add_argument("--no-inactivity", action="store_true",
                        help="do not cut inactive episodes (default: off, inactive episodes are cut)")
    parser.add_argument("--reward-ceiling", type=float, default=None,
                        help="the return that ends an episode (default: none)")
    parser.add_argument("--max-episode-steps", type=int, default=None,
                        help="the test phase's step cap (default: none, the env's own time limit only)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the first episode (default: run seed + 2000)")
    parser.add_argument("--device", default="auto", help="the torch device of the model (default: auto)")
    return parser  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    """
    The ``test-phase`` command.

    :param argv: the arguments (default: ``sys.argv[1:]``)
    :return: the exit status
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    if not (args.run_folder / RUN_RECORD_FILE).is_file():
        parser.error(f"{args.run_folder} has no {RUN_RECORD_FILE}: give the folder of a run")
    th.set_num_threads(1)  # one greedy forward pass per step: more threads only add overhead
    try:
        summary = run_test_phase(
            args.run_folder, args.model, args.episodes, None if args.no_inactivity else args.patience,
            args.reward_ceiling, args.max_episode_steps, args.seed, args.device,
        )  # fmt: skip
    except (ValueError, NoModelError, gym.error.Error) as error:
        parser.error(str(error))
    print(
        f"{summary['n_episodes']} episodes: return {summary['mean_reward']:.1f} +/- {summary['std_reward']:.1f}, "
        f"length {summary['mean_ep_length']:.1f}, cut-offs {summary['cutoffs']}; "
        f"written to {args.run_folder / TEST_PHASE_FOLDER}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

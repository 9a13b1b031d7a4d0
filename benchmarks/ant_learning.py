"""
Learning quality on Ant-v4: train, evaluating the greedy agent along the way, then evaluate it over 10 episodes
and report its mean return (the env's standard reward) and its mean per-episode sums of the FWD, HLT and CST
components.

    # BinnedDQN on the standard reward, 3 seeds, 300k steps, with hyperparameter overrides
    python benchmarks/ant_learning.py --algo binned_dqn --timesteps 300000 --seeds 0 1 2 \
        --hyperparams '{"normalize": true, "policy_kwargs": {"net_arch": [512, 128], "layer_norm": true}}' --tag ln
    # LexDQN on [5FWD,HLT,CST] against BinnedDQN on the weighted sum 5FWD+HLT+CST
    python benchmarks/ant_learning.py --algo lex_dqn --objectives "[5FWD,HLT,CST]" --seeds 0 1 2
    python benchmarks/ant_learning.py --algo binned_dqn --objectives "5FWD+HLT+CST" --seeds 0 1 2
    # the final models of sb3-lex train runs (e.g. the main job's), same evaluation
    python benchmarks/ant_learning.py --evaluate runs/main/*/ --tag main --out benchmarks/out/study
    # SB3's SAC with RL Zoo's Ant-v4 hyperparameters, same evaluation
    python benchmarks/ant_learning.py --algo sac --timesteps 100000 --seeds 0 1
    # side by side at equal CPU time: evaluations at 600 and 1800 s of training CPU time, stopping at 1800 s
    python benchmarks/ant_learning.py --algo td3 --timesteps 300000 --seeds 0 --cpu-marks 600 1800 --max-cpu-seconds 1800

Hyperparameters: the Ant-v4 entry of ``zoo_hyperparams/<algo>.yml`` (the recipe ``sb3-lex train`` uses; RL Zoo's
``hyperparams/sac.yml`` and ``td3.yml`` entries, read from the installed rl_zoo3, for SAC and TD3) updated by
``--hyperparams`` (JSON). As in RL Zoo's YAML, ``n_bins`` (the
entry's ``MultiDiscreteToBox`` wrapper) sizes the action wrapper and ``normalize`` (true, or VecNormalize's kwargs)
normalises observations (``norm_reward`` stays off: LexDQN reads reward vectors). The entry's reward wrapper is
replaced by ``--objectives``. Seeds run in parallel processes (``--workers``, one torch
thread each); one JSON file per run, with the evaluation curve (every ``--eval-every`` steps, 5 episodes, and the
training seconds spent until then, wall and CPU, evaluations excluded; ``--cpu-marks`` adds evaluations where the
training CPU time first reaches each mark) and how many greedy episodes ended with the torso too high (a jump, z > 1) or
too low (a fall), goes to ``--out`` with the final model (``.zip``, and ``.vecnormalize.pkl`` when normalised).
``benchmarks/ant_curves.py`` plots them.
"""

import argparse
import json
import pickle
import time
from collections.abc import Sequence
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
import yaml
from rl_zoo3.utils import linear_schedule
from stable_baselines3 import SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_lex import BinnedDQN, LexDQN, MultiDiscreteToBox, MultiObjectiveReward
from sb3_lex.common.vec_normalize import FastVecNormalize
from sb3_lex.zoo import load_hyperparams

ENV_ID = "Ant-v4"
COMPONENTS = ("FWD", "HLT", "CST")
ALGOS: dict[str, type[BaseAlgorithm]] = {"binned_dqn": BinnedDQN, "lex_dqn": LexDQN, "sac": SAC, "td3": TD3}
#: The peers, trained with RL Zoo's own Ant-v4 entries
ZOO_PEERS = ("sac", "td3")


def zoo_peer_hyperparams(algo: str) -> dict[str, Any]:
    """RL Zoo's Ant-v4 entry of ``hyperparams/<algo>.yml`` (the installed rl_zoo3) as constructor kwargs."""
    import rl_zoo3

    entry = yaml.safe_load((Path(rl_zoo3.__file__).parent / "hyperparams" / f"{algo}.yml").read_text())[ENV_ID]
    entry = {key: value for key, value in entry.items() if key not in ("n_timesteps", "policy")}
    if isinstance(entry.get("policy_kwargs"), str):  # RL Zoo writes "dict(net_arch=[400, 300])"
        entry["policy_kwargs"] = eval(entry["policy_kwargs"], {"dict": dict})  # as rl_zoo3 itself reads it
    noise_type, noise_std = entry.pop("noise_type", None), entry.pop("noise_std", None)
    if noise_type is not None:
        if noise_type != "normal":
            raise ValueError(f"{algo}.yml {ENV_ID}: noise_type {noise_type!r} is not handled here, only 'normal'")
        dims = gym.make(ENV_ID).action_space.shape[0]
        entry["action_noise"] = NormalActionNoise(np.zeros(dims), noise_std * np.ones(dims))
    return entry


def recipe(algo: str) -> dict[str, Any]:
    """The YAML entry of Ant-v4 for ``algo`` as constructor kwargs, plus ``n_bins`` and ``normalize``."""
    if algo in ZOO_PEERS:
        return zoo_peer_hyperparams(algo)
    entry = load_hyperparams(algo, ENV_ID)
    for key in ("n_timesteps", "policy", "callback", "env_kwargs"):
        entry.pop(key, None)
    for wrapper in entry.pop("env_wrapper", []):
        name, kwargs = next(iter(wrapper.items())) if isinstance(wrapper, dict) else (wrapper, {})
        if name.endswith("MultiDiscreteToBox"):
            entry["n_bins"] = kwargs["n_bins"]
    return entry


def normalize_kwargs(normalize: bool | dict[str, Any]) -> dict[str, Any] | None:
    if normalize is False:
        return None
    if not isinstance(normalize, bool | dict):
        raise ValueError(f"normalize must be true, false or a dict of VecNormalize kwargs, got {normalize!r}")
    kwargs = {"norm_obs": True, "norm_reward": False, **({} if normalize is True else normalize)}
    if kwargs["norm_reward"]:
        raise ValueError("normalize: norm_reward must stay False (LexDQN reads reward vectors; evaluation uses raw rewards)")
    return kwargs


def zoo_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
    """RL Zoo's ``lin_<value>`` learning rates (a linear decay to 0), as ``sb3-lex train`` reads them from YAML."""
    rate = hyperparams.get("learning_rate")
    if isinstance(rate, str):
        if not rate.startswith("lin_"):
            raise ValueError(f"learning_rate must be a number or 'lin_<number>', got {rate!r}")
        hyperparams["learning_rate"] = linear_schedule(float(rate[len("lin_") :]))
    return hyperparams


def make_env(objectives: str | None, n_bins: int | None, normalize: dict[str, Any] | None) -> DummyVecEnv | VecNormalize:
    def make() -> gym.Env:
        env = gym.make(ENV_ID)
        env = env if objectives is None else MultiObjectiveReward(env, objectives)
        return Monitor(env if n_bins is None else MultiDiscreteToBox(env, n_bins))

    env = DummyVecEnv([make])
    return env if normalize is None else FastVecNormalize(env, **normalize)


def evaluate(model: BaseAlgorithm, episodes: int, seed: int, normalizer: VecNormalize | None = None) -> dict[str, float]:
    """Greedy episodes on the standard env; returns the mean return and mean component sums per episode."""
    env: gym.Env = MultiObjectiveReward(gym.make(ENV_ID), "[" + ",".join(COMPONENTS) + "]", scalar_reward="env")
    if isinstance(model, BinnedDQN):
        env = MultiDiscreteToBox(env, model.q_net.n_bins)
    normalizer = normalizer or model.get_vec_normalize_env()
    returns, sums, lengths = [], [], []
    # Why episodes end early: Ant-v4 terminates when the torso's height leaves healthy_z_range (0.2, 1.0)
    too_high = too_low = 0
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        done, total, components, length = False, 0.0, np.zeros(len(COMPONENTS)), 0
        while not done:
            action, _ = model.predict(obs if normalizer is None else normalizer.normalize_obs(obs), deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total, components, length = total + reward, components + info["vector_reward"], length + 1
            done = terminated or truncated
        if terminated:
            torso_height = float(env.unwrapped.data.qpos[2])
            too_high, too_low = too_high + (torso_height > 1.0), too_low + (torso_height <= 1.0)
        returns.append(total)
        sums.append(components)
        lengths.append(length)
    result = {"return": float(np.mean(returns)), "return_std": float(np.std(returns)), "length": float(np.mean(lengths))}
    result.update(terminated_too_high=too_high, terminated_too_low=too_low)
    result.update({name: float(value) for name, value in zip(COMPONENTS, np.mean(sums, axis=0), strict=True)})
    return result


class EvaluationCurve(BaseCallback):
    """
    Greedy evaluation every ``every`` steps, and where the training CPU time first reaches each of ``cpu_marks``
    (seconds); records the training time spent until then, wall and CPU (``time.process_time``: one torch thread,
    so the seconds of one core), evaluations excluded. Training stops once the CPU time reaches ``max_cpu_seconds``.
    """

    def __init__(
        self, every: int, episodes: int, seed: int, cpu_marks: Sequence[float] = (), max_cpu_seconds: float | None = None
    ) -> None:
        super().__init__()
        self.every, self.episodes, self.seed = every, episodes, seed
        self.cpu_marks, self.max_cpu_seconds = sorted(cpu_marks), max_cpu_seconds
        self.points: list[dict[str, float]] = []
        self._eval_seconds = self._eval_cpu_seconds = 0.0

    def _on_training_start(self) -> None:
        self._start, self._start_cpu = time.perf_counter(), time.process_time()

    def train_cpu_seconds(self) -> float:
        return time.process_time() - self._start_cpu - self._eval_cpu_seconds

    def _on_step(self) -> bool:
        timed = bool(self.cpu_marks) or self.max_cpu_seconds is not None  # the clock is read per step only then
        cpu_seconds = self.train_cpu_seconds() if timed else None
        mark = self.cpu_marks.pop(0) if self.cpu_marks and cpu_seconds >= self.cpu_marks[0] else None
        if self.num_timesteps % self.every == 0 or mark is not None:
            cpu_seconds = self.train_cpu_seconds() if cpu_seconds is None else cpu_seconds
            tic, tic_cpu = time.perf_counter(), time.process_time()
            train_seconds = tic - self._start - self._eval_seconds
            result = evaluate(self.model, self.episodes, self.seed)
            point = {"timesteps": self.num_timesteps, "train_seconds": train_seconds, "train_cpu_seconds": cpu_seconds}
            self.points.append({**point, **({"cpu_mark": mark} if mark is not None else {}), **result})
            self._eval_seconds += time.perf_counter() - tic
            self._eval_cpu_seconds += time.process_time() - tic_cpu
            at = f" (CPU mark {mark:.0f} s)" if mark is not None else ""
            print(f"  [{self.num_timesteps}{at}] return {result['return']:.1f} FWD {result['FWD']:.1f}", flush=True)
        return self.max_cpu_seconds is None or cpu_seconds < self.max_cpu_seconds


class LagrangianTrace(BaseCallback):
    """LexDQN ``selection="lagrangian"``: its weights, smoothed returns, bounds and multipliers every ``every`` steps."""

    def __init__(self, every: int = 2000) -> None:
        super().__init__()
        self.every, self.points = every, []

    def _on_step(self) -> bool:
        state = getattr(self.model, "lagrangian_state", None)
        if state is not None and self.num_timesteps % self.every == 0:
            bounds = self.model.lagrangian_bounds()
            self.points.append({
                "timesteps": self.num_timesteps, "weights": self.model.objective_weights().tolist(),
                "returns": state.mean_return.tolist(), "bounds": [None if np.isnan(b) else b for b in bounds.tolist()],
                "multipliers": state.multipliers.tolist(),
            })  # fmt: skip
        return True


def run(config: dict[str, Any]) -> dict[str, Any]:
    th.set_num_threads(1)
    hyperparams = zoo_schedules({**recipe(config["algo"]), **config["hyperparams"]})
    n_bins = hyperparams.pop("n_bins", None)
    normalize = normalize_kwargs(hyperparams.pop("normalize", False))
    env = make_env(config["objectives"], n_bins, normalize)
    model = ALGOS[config["algo"]]("MlpPolicy", env, seed=config["seed"], **hyperparams)
    curve = EvaluationCurve(
        config["eval_every"], 5, 20_000 + config["seed"], config.get("cpu_marks") or [], config.get("max_cpu_seconds")
    )
    start = time.perf_counter()
    trace = LagrangianTrace()
    model.learn(config["timesteps"], callback=[curve, trace])
    train_seconds = time.perf_counter() - start - curve._eval_seconds
    train_cpu_seconds = curve.train_cpu_seconds()
    final = evaluate(model, config["eval_episodes"], 10_000 + config["seed"])
    result = {**config, "train_seconds": train_seconds, "train_cpu_seconds": train_cpu_seconds,
              "trained_timesteps": model.num_timesteps, **final, "curve": curve.points}  # fmt: skip
    if trace.points:
        result["lagrangian"] = trace.points
    out = Path(config["out"])
    out.mkdir(parents=True, exist_ok=True)
    name = f"{config['algo']}_{config['objectives'] or 'standard'}_{config['timesteps']}_{config['tag']}_s{config['seed']}"
    (out / f"{name}.json").write_text(json.dumps(result, indent=1))
    model.save(out / f"{name}.zip")
    if normalize is not None:
        env.save(str(out / f"{name}.vecnormalize.pkl"))
    print(
        f"{name}: return {result['return']:.1f}  FWD {result['FWD']:.1f}  HLT {result['HLT']:.1f}  "
        f"CST {result['CST']:.1f}  length {result['length']:.0f}  terminated high/low "
        f"{result['terminated_too_high']}/{result['terminated_too_low']}  ({train_seconds:.0f} s)",
        flush=True,
    )
    return result


def evaluate_run(folder: Path, episodes: int, tag: str, out: Path) -> dict[str, Any]:
    """The final model of an ``sb3-lex train`` run folder (``run.json``, ``<env>.zip``) under this protocol."""
    record = json.loads((folder / "run.json").read_text())
    if record["env"] != ENV_ID or record["algo"] not in ("binned_dqn", "lex_dqn"):
        raise ValueError(f"{folder}: needs a binned_dqn or lex_dqn run on {ENV_ID}, not {record['algo']} on {record['env']}")
    th.set_num_threads(1)
    model = ALGOS[record["algo"]].load(folder / f"{ENV_ID}.zip", device="cpu")
    statistics = folder / ENV_ID / "vecnormalize.pkl"
    normalizer = None
    if statistics.exists():
        with statistics.open("rb") as file:
            normalizer = pickle.load(file)  # VecNormalize.load without an env: only its statistics are used
    objectives = record["objectives"]  # the run record's objective spec; None: the env's own reward
    result = dict(
        algo=record["algo"], objectives=objectives, timesteps=model.num_timesteps, seed=record["seed"],
        eval_episodes=episodes, hyperparams=record["hyperparams"], tag=tag, run=str(folder), curve=[],
        **evaluate(model, episodes, 10_000 + record["seed"], normalizer),
    )  # fmt: skip
    name = f"{result['algo']}_{objectives or 'standard'}_{result['timesteps']}_{tag}_s{result['seed']}"
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(result, indent=1))
    print(f"{name}: return {result['return']:.1f}  FWD {result['FWD']:.1f}  length {result['length']:.0f}", flush=True)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=sorted(ALGOS), default="binned_dqn")
    parser.add_argument("--objectives", default=None, help="objective spec; default: the env's standard reward")
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--eval-every", type=int, default=50_000, help="steps between the curve's evaluations")
    parser.add_argument("--hyperparams", type=json.loads, default={}, help="JSON overrides of the YAML recipe")
    parser.add_argument("--tag", default="default", help="names this configuration in the output files")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--cpu-marks", type=float, nargs="+", default=[], metavar="SECONDS",
        help="also evaluate where the training CPU time first reaches each of these (equal-time comparisons)",
    )  # fmt: skip
    parser.add_argument("--max-cpu-seconds", type=float, default=None, help="stop training at this CPU time")
    parser.add_argument("--out", default="benchmarks/out")
    parser.add_argument(
        "--evaluate", nargs="+", type=Path, metavar="RUN",
        help="evaluate the final models of these sb3-lex train run folders instead of training",
    )  # fmt: skip
    args = parser.parse_args()
    if args.evaluate:
        for folder in args.evaluate:
            evaluate_run(folder, args.eval_episodes, args.tag, Path(args.out))
        return
    if args.algo == "lex_dqn" and args.objectives is None:
        parser.error("--algo lex_dqn needs --objectives, e.g. '[5FWD,HLT,CST]'")
    if args.algo in ZOO_PEERS and args.objectives is not None:
        parser.error(f"--algo {args.algo} trains on the standard reward only")
    if any(mark <= 0 for mark in args.cpu_marks) or (args.max_cpu_seconds is not None and args.max_cpu_seconds <= 0):
        parser.error(f"--cpu-marks and --max-cpu-seconds must be > 0, got {args.cpu_marks} and {args.max_cpu_seconds}")

    configs = [
        dict(
            algo=args.algo, objectives=args.objectives, timesteps=args.timesteps, seed=seed, eval_episodes=args.eval_episodes,
            eval_every=args.eval_every, hyperparams=args.hyperparams, tag=args.tag, out=args.out,
            cpu_marks=args.cpu_marks, max_cpu_seconds=args.max_cpu_seconds,
        )
        for seed in args.seeds
    ]  # fmt: skip
    with Pool(min(args.workers, len(configs))) as pool:
        results = pool.map(run, configs)

    keys = ("return", "FWD", "HLT", "CST", "length")
    print(f"\n| {args.algo} {args.objectives or 'standard'} {args.timesteps} steps [{args.tag}] | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    for result in results:
        print(f"| seed {result['seed']} | " + " | ".join(f"{result[k]:.1f}" for k in keys) + " |")
    means = {k: np.mean([r[k] for r in results]) for k in keys}
    print("| **mean** | " + " | ".join(f"**{means[k]:.1f}**" for k in keys) + " |")


if __name__ == "__main__":
    main()

"""
Learning quality on Ant-v4: train, then evaluate the greedy agent over 10 episodes and report its mean return
(the env's standard reward) and its mean per-episode sums of the FWD, HLT and CST components.

    # BinnedDQN on the standard reward, 3 seeds, 100k steps
    python benchmarks/ant_learning.py --algo binned_dqn --timesteps 100000 --seeds 0 1 2
    # LexDQN on [5FWD,HLT,CST] against BinnedDQN on the weighted sum 5FWD+HLT+CST
    python benchmarks/ant_learning.py --algo lex_dqn --objectives "[5FWD,HLT,CST]" --seeds 0 1 2
    python benchmarks/ant_learning.py --algo binned_dqn --objectives "5FWD+HLT+CST" --seeds 0 1 2

Seeds run in parallel processes (``--workers``, one torch thread each); one JSON file per run goes to ``--out``.
"""

import argparse
import json
import time
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

from sb3_lex import BinnedDQN, LexDQN, MultiDiscreteToBox, MultiObjectiveReward
from sb3_lex.demo import ANT_HYPERPARAMS

ENV_ID = "Ant-v4"
COMPONENTS = ("FWD", "HLT", "CST")


def make_env(objectives: str | None) -> gym.Env:
    env = gym.make(ENV_ID)
    return env if objectives is None else MultiObjectiveReward(env, objectives)


def evaluate(model: BinnedDQN, episodes: int, seed: int) -> dict[str, float]:
    """Greedy episodes on the standard env; returns the mean return and mean component sums per episode."""
    components_env = MultiObjectiveReward(gym.make(ENV_ID), "[" + ",".join(COMPONENTS) + "]", scalar_reward="env")
    env = MultiDiscreteToBox(components_env, model.q_net.n_bins)
    returns, sums, lengths = [], [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=seed + episode)
        done, total, components, length = False, 0.0, np.zeros(len(COMPONENTS)), 0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total, components, length = total + reward, components + info["vector_reward"], length + 1
            done = terminated or truncated
        returns.append(total)
        sums.append(components)
        lengths.append(length)
    result = {"return": float(np.mean(returns)), "return_std": float(np.std(returns)), "length": float(np.mean(lengths))}
    result.update({name: float(value) for name, value in zip(COMPONENTS, np.mean(sums, axis=0), strict=True)})
    return result


def run(config: dict[str, Any]) -> dict[str, Any]:
    th.set_num_threads(1)
    algo = LexDQN if config["algo"] == "lex_dqn" else BinnedDQN
    hyperparams = {**ANT_HYPERPARAMS, **config["hyperparams"]}
    start = time.perf_counter()
    model = algo("MlpPolicy", make_env(config["objectives"]), seed=config["seed"], **hyperparams)
    model.learn(config["timesteps"])
    train_seconds = time.perf_counter() - start
    result = {**config, "train_seconds": train_seconds, **evaluate(model, config["eval_episodes"], 10_000 + config["seed"])}
    out = Path(config["out"])
    out.mkdir(parents=True, exist_ok=True)
    name = f"{config['algo']}_{config['objectives'] or 'standard'}_{config['timesteps']}_{config['tag']}_s{config['seed']}"
    (out / f"{name}.json").write_text(json.dumps(result, indent=1))
    print(
        f"{name}: return {result['return']:.1f}  FWD {result['FWD']:.1f}  HLT {result['HLT']:.1f}  "
        f"CST {result['CST']:.1f}  length {result['length']:.0f}  ({train_seconds:.0f} s)",
        flush=True,
    )
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=["binned_dqn", "lex_dqn"], default="binned_dqn")
    parser.add_argument("--objectives", default=None, help="objective spec; default: the env's standard reward")
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--hyperparams", type=json.loads, default={}, help="JSON overrides of demo.ANT_HYPERPARAMS")
    parser.add_argument("--tag", default="default", help="names this configuration in the output files")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="benchmarks/out")
    args = parser.parse_args()
    if args.algo == "lex_dqn" and args.objectives is None:
        parser.error("--algo lex_dqn needs --objectives, e.g. '[5FWD,HLT,CST]'")

    configs = [
        dict(
            algo=args.algo, objectives=args.objectives, timesteps=args.timesteps, seed=seed, eval_episodes=args.eval_episodes,
            hyperparams=args.hyperparams, tag=args.tag, out=args.out,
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

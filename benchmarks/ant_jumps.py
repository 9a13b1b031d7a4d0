"""
How a greedy BinnedDQN gait on Ant-v4 ends: the torso's height and the greedy Q-value over the last steps of every
episode that ended early, and how often the gait uses the extreme bins (a bang-bang gait uses them all the time).

    python benchmarks/ant_jumps.py benchmarks/out/study23/binned_dqn_standard_300000_R15-RR.5-256_s0 --episodes 10

The argument is a model saved by ``benchmarks/ant_learning.py`` (``<run>.zip``, with ``<run>.vecnormalize.pkl`` when
observations were normalised). Episodes use the final evaluation's seeds (10000 + i). "Q" is the greedy action's
value, ``mean_d max_b Q_d(s, b)``; "anticipated" counts the steps before the end at which it first fell below half of
its episode median, i.e. how early the network saw the end coming.
"""

import argparse
import pickle
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th

from sb3_lex import BinnedDQN, MultiDiscreteToBox


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="model path without .zip (as ant_learning.py saved it)")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--last", type=int, default=15, help="steps shown before an early end")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    th.set_num_threads(1)
    model = BinnedDQN.load(Path(f"{args.run}.zip"), device="cpu")
    stats_path = Path(f"{args.run}.vecnormalize.pkl")
    normalizer = pickle.loads(stats_path.read_bytes()) if stats_path.exists() else None
    env = MultiDiscreteToBox(gym.make("Ant-v4"), model.q_net.n_bins)
    anticipated = []
    for episode in range(args.episodes):
        obs, _ = env.reset(seed=10000 + episode)
        heights, values, bins = [], [], []
        terminated = truncated = False
        while not (terminated or truncated):
            model_obs = obs if normalizer is None else normalizer.normalize_obs(obs)
            with th.no_grad():
                q_values = model.q_net(th.as_tensor(model_obs[None], dtype=th.float32))[0]
            action = q_values.argmax(dim=-1)
            values.append(q_values.max(dim=-1).values.mean().item())
            obs, _, terminated, truncated, _ = env.step(action.numpy())
            heights.append(float(env.unwrapped.data.qpos[2]))
            bins.append(action.numpy())
        heights_array, values_array, bins_array = np.array(heights), np.array(values), np.array(bins)
        extreme = np.mean((bins_array == 0) | (bins_array == model.q_net.n_bins - 1))
        end = "a jump (z > 1)" if terminated and heights[-1] > 1.0 else "a fall" if terminated else "the time limit"
        print(
            f"episode {episode}: {len(heights)} steps, ended by {end}; extreme bins {extreme:.0%} of choices; torso "
            f"height median {np.median(heights_array):.2f}, 99th percentile {np.quantile(heights_array, 0.99):.2f}"
        )
        if terminated:
            below = np.flatnonzero(values_array < 0.5 * np.median(values_array))
            steps_before = len(values_array) - int(below[0]) if len(below) else 0
            anticipated.append(steps_before)
            print(f"  last {args.last} steps, torso height: {np.round(heights_array[-args.last :], 2).tolist()}")
            print(f"  last {args.last} steps, greedy Q:     {np.round(values_array[-args.last :]).astype(int).tolist()}")
            print(f"  Q first below half its median {steps_before} steps before the end")
    if anticipated:
        print(f"early ends: {len(anticipated)} of {args.episodes}; anticipated {np.mean(anticipated):.1f} steps before (mean)")
    else:
        print(f"early ends: 0 of {args.episodes}")


if __name__ == "__main__":
    main()

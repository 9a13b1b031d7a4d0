"""
How the greedy episodes of trained MuJoCo agents end: by a jump (the torso above the healthy height range), a fall
(below it), or the time limit, for any run folder of ``sb3-lex train`` or ``sb3-lex benchmark`` (LexSAC, SAC, LexDQN,
BinnedDQN).

    python benchmarks/episode_ends.py /work/ac_runs/lex_HLT-5FWD-CST__s0 /work/ac_runs/scalar_5FWD_HLT_CST__s0

Each run's best model (as the test phase takes it; ``--model final`` for the last), built as ``sb3-lex enjoy`` builds
it, on the final evaluation's seeds (10000 + i). Ant-v4 and Ant-v5 end an episode when the torso's height leaves
``healthy_z_range`` (0.2, 1.0); a jump ends it from above.
"""

import argparse

import numpy as np
import torch as th

from sb3_lex.zoo.gif import _build, _mujoco_env, resolve_agent


def episode_ends(run: str, episodes: int, model: str) -> dict[str, float]:
    agent = resolve_agent(run, model)
    env, trained = _build(agent, seed=10000, width=64, height=64)
    base = _mujoco_env(env)
    if base is None or not hasattr(base, "_healthy_z_range"):
        env.close()
        raise SystemExit(f"{run}: {agent.env_id} has no healthy height range (Ant, Hopper, Walker2d, Humanoid have one)")
    low, high = base._healthy_z_range
    last = {}  # the torso's x and height after the latest step (the VecEnv resets before it hands the step back)
    step = base.step

    def recording_step(action: np.ndarray) -> tuple:
        result = step(action)
        last.update(x=float(base.data.qpos[0]), z=float(base.data.qpos[2]))
        return result

    base.step = recording_step
    counts = {"jump": 0, "fall": 0, "time limit": 0}
    lengths, distances = [], []
    for episode in range(episodes):
        env.seed(10000 + episode)
        obs = env.reset()
        start_x, steps, done = float(base.data.qpos[0]), 0, False
        while not done:
            action, _ = trained.predict(obs, deterministic=True)
            obs, _, dones, infos = env.step(action)
            steps, done = steps + 1, bool(dones[0])
        ended = "time limit" if infos[0].get("TimeLimit.truncated", False) else "jump" if last["z"] > high else "fall"
        counts[ended] += 1
        lengths.append(steps)
        distances.append(last["x"] - start_x)
        assert ended != "fall" or last["z"] < low, f"terminated at height {last['z']:.2f} inside ({low}, {high})"
    env.close()
    return {**counts, "length": float(np.mean(lengths)), "x distance": float(np.mean(distances)), "label": agent.label}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="run folders (or model .zip files in them)")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--model", default="best", help="best (default), final, or a .zip name in the run folder")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    th.set_num_threads(1)
    print("| run | agent | jumps | falls | time limit | mean length | mean x distance |")
    print("|---|---|---|---|---|---|---|")
    for run in args.runs:
        ends = episode_ends(run, args.episodes, args.model)
        print(
            f"| {run} | {ends['label']} | {ends['jump']} | {ends['fall']} | {ends['time limit']} | {ends['length']:.0f}"
            f" | {ends['x distance']:.1f} |"
        )


if __name__ == "__main__":
    main()

"""
Training throughput (env steps per second) of sb3_lex's agents against SB3's DQN, and of LexSAC against SB3's SAC,
measured in the same run.

All agents train on Ant-v4 with the same network ([512, 128]), batch 128, train_freq 4, one torch thread.
SB3's DQN acts on a ``Discrete(D * N)`` proxy of the binned action space, so that its network has the same
output size and does the same work per step. Runs are interleaved (A B A B ...) so that drifts of the machine
hit every agent alike; the figures reported are medians over repeats, and the ratios are medians of the
per-repeat ratios (agents timed back to back), which a drift slower than one repeat does not bias. Steps per CPU
second (``time.process_time``, one torch thread) are reported too: unlike wall time they do not count the time
another process held the core. The "Ant recipe" rows train with the Ant-v4
entries of ``zoo_hyperparams/`` instead (their bins, network, n-step returns, exploration and observation
normalisation), with the same batch size and buffer as the others; LexDQN's recipe is the return-level rule
(``selection="lagrangian"``, ``lex_update="weighted"``), and "LexDQN per-step (Ant recipe)" the same recipe on the
per-step rule it had before. "BinnedDQN R15" is the Ant recipe as it was before the learner study of
``RESULTS.md`` ("A learner that runs with TD3"), fixed here so that a later recipe is timed against it; ``--candidate``
adds a row "BinnedDQN (candidate)": the recipe with the given JSON overrides (as ``ant_learning.py --hyperparams``).
"SB3 SAC" and "LexSAC (K=3)" train with SAC's defaults instead ([256, 256], batch 256, a gradient step per env step;
LexSAC on ``[5FWD,HLT,CST]``), and the last lines give LexSAC's ratio to SB3's SAC.

    python benchmarks/throughput.py --steps 20000 --repeats 3
    python benchmarks/throughput.py --steps 3000 --repeats 5 --agents "BinnedDQN R15" --candidate '{"train_freq": 3}'
    python benchmarks/throughput.py --steps 2000 --repeats 3 --agents "SB3 SAC" "LexSAC (K=3)"
"""

import argparse
import json
import statistics
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import torch as th
from ant_learning import make_env, normalize_kwargs, recipe
from gymnasium import spaces
from stable_baselines3 import DQN, SAC

from sb3_lex import BinnedDQN, LexSAC
from sb3_lex.common.wrappers import MultiDiscreteToBox

ENV_ID = "Ant-v4"
#: LexDQN's per-step rules as the Ant recipe had them before the return-level rule replaced them
PER_STEP_RULE = dict(selection="sequential", lex_update="joint", slack=0.01)
#: BinnedDQN's Ant recipe R15 (the values that set the work per step), the reference of the learner study's
#: throughput bar: a recipe that replaces it must keep at least 0.8x its steps per CPU second
R15 = dict(
    n_bins=7,
    normalize={"norm_obs": True, "norm_reward": False},
    batch_size=128,
    train_freq=4,
    gradient_steps=1,
    n_steps=5,
    target_update_interval=1000,
    per_dimension_exploration=True,
    policy_kwargs={"net_arch": [512, 128], "layer_norm": True},
    bin_schedule=None,  # the recipe's coarse-to-fine bins came after R15
)


class FlatBinProxy(gym.ActionWrapper):
    """``Discrete(D * N)``: index ``d * N + i`` sets dimension d to bin i and the others to the middle bin."""

    def __init__(self, env: gym.Env, n_bins: int) -> None:
        super().__init__(env)
        self.bins = MultiDiscreteToBox(env, n_bins)
        self.n_dims = self.bins.action_space.shape[0]
        self.n_bins = n_bins
        self.action_space = spaces.Discrete(self.n_dims * n_bins)

    def action(self, action: int) -> np.ndarray:
        indices = np.full(self.n_dims, self.n_bins // 2)
        indices[int(action) // self.n_bins] = int(action) % self.n_bins
        return self.bins.action(indices)


def common_kwargs(args: argparse.Namespace) -> dict:
    return dict(
        policy_kwargs=dict(net_arch=[512, 128]),
        batch_size=128,
        train_freq=4,
        learning_starts=args.learning_starts,
        buffer_size=100_000,
        seed=0,
        device="cpu",
    )


def agents(args: argparse.Namespace) -> dict[str, Callable]:
    kwargs = common_kwargs(args)
    made = {
        "SB3 DQN": lambda: DQN("MlpPolicy", FlatBinProxy(gym.make(ENV_ID), args.n_bins), **kwargs),
        "BinnedDQN": lambda: BinnedDQN("MlpPolicy", ENV_ID, n_bins=args.n_bins, **kwargs),
    }
    try:
        from sb3_lex import LexDQN, MultiObjectiveReward

        made["LexDQN (K=3)"] = lambda: LexDQN(
            "MlpPolicy", MultiObjectiveReward(gym.make(ENV_ID), "[5FWD,HLT,CST]"), n_bins=args.n_bins, **kwargs
        )
    except ImportError:
        pass
    for algo, name, objectives in (("binned_dqn", "BinnedDQN", None), ("lex_dqn", "LexDQN", "[5FWD,HLT,CST]")):
        made[f"{name} (Ant recipe)"] = lambda algo=algo, name=name, objectives=objectives: recipe_model(
            algo, objectives, kwargs
        )
    # SB3's SAC with its defaults ([256, 256], batch 256, a gradient step per env step) and LexSAC on the same
    # settings with K = 3 objectives, timed against each other (the others' network and batch do not apply)
    sac_kwargs = {k: kwargs[k] for k in ("learning_starts", "buffer_size", "seed", "device")}
    made["SB3 SAC"] = lambda: SAC("MlpPolicy", gym.make(ENV_ID), **sac_kwargs)
    made["LexSAC (K=3)"] = lambda: LexSAC("MlpPolicy", MultiObjectiveReward(gym.make(ENV_ID), "[5FWD,HLT,CST]"), **sac_kwargs)
    # The recipe's LexDQN acts on the return-level rule; its previous per-step rule, for the ratio between the two
    made["LexDQN per-step (Ant recipe)"] = lambda: recipe_model("lex_dqn", "[5FWD,HLT,CST]", kwargs, **PER_STEP_RULE)
    made["BinnedDQN R15"] = lambda: recipe_model("binned_dqn", None, kwargs, **R15)
    if args.candidate is not None:
        made["BinnedDQN (candidate)"] = lambda: recipe_model("binned_dqn", None, kwargs, **args.candidate)
    if args.agents:
        unknown = sorted(set(args.agents) - set(made))
        if unknown:
            raise SystemExit(f"unknown agents {unknown}; known: {sorted(made)}")
        # The candidate row exists only when --candidate asks for it, so it is kept like the baselines
        kept = (*args.agents, "SB3 DQN", "BinnedDQN", "BinnedDQN (candidate)")
        made = {name: make for name, make in made.items() if name in kept}
    return made


def recipe_model(algo: str, objectives: str | None, kwargs: dict, **overrides: object) -> BinnedDQN:
    from sb3_lex import LexDQN

    hyperparams = {**recipe(algo), **{k: kwargs[k] for k in ("learning_starts", "buffer_size", "seed", "device")}}
    hyperparams.update(overrides)
    env = make_env(objectives, hyperparams.pop("n_bins"), normalize_kwargs(hyperparams.pop("normalize", False)))
    return (LexDQN if algo == "lex_dqn" else BinnedDQN)("MlpPolicy", env, **hyperparams)


def steps_per_second(make_model: Callable, steps: int, learning_starts: int) -> tuple[float, float]:
    """Env steps per wall second and per CPU second of this process."""
    model = make_model()
    # Warm up: fill the buffer past learning_starts (and let torch allocate) before timing
    model.learn(learning_starts + 1000)
    start, start_cpu = time.perf_counter(), time.process_time()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start), steps / (time.process_time() - start_cpu)


def candidate_json(text: str) -> dict:
    overrides = json.loads(text)
    if not isinstance(overrides, dict):
        raise argparse.ArgumentTypeError(f"--candidate must be a JSON object of hyperparameters, got {text!r}")
    return overrides


def median_ratio(values: list[float], baseline: list[float]) -> float:
    return statistics.median(value / base for value, base in zip(values, baseline, strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=20_000, help="timed env steps per run")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--n-bins", type=int, default=11)
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument(
        "--agents", nargs="+", default=None, help='only these rows (and the two baselines), e.g. "LexDQN (Ant recipe)"'
    )
    parser.add_argument(
        "--candidate", type=candidate_json, default=None, help="a BinnedDQN row: the Ant recipe with these JSON overrides"
    )
    args = parser.parse_args()
    th.set_num_threads(1)

    made = agents(args)
    wall: dict[str, list[float]] = {name: [] for name in made}
    cpu: dict[str, list[float]] = {name: [] for name in made}
    for repeat in range(args.repeats):
        for name, make_model in made.items():
            per_wall_second, per_cpu_second = steps_per_second(make_model, args.steps, args.learning_starts)
            wall[name].append(per_wall_second)
            cpu[name].append(per_cpu_second)
            print(
                f"repeat {repeat + 1}/{args.repeats} {name:>22}: {per_wall_second:7.1f} steps/s, "
                f"{per_cpu_second:7.1f} steps per CPU s",
                flush=True,
            )

    print(
        f"\n| agent | env steps/s | ms / step | ratio vs SB3 DQN | steps per CPU s | CPU ratio vs SB3 DQN |"
        f" CPU ratio vs BinnedDQN |  (medians of {args.repeats} repeats)"
    )
    print("|---|---|---|---|---|---|---|")
    for name in made:
        median = statistics.median(wall[name])
        print(
            f"| {name} | {median:.0f} | {1000 / median:.3f} | {median_ratio(wall[name], wall['SB3 DQN']):.2f} "
            f"| {statistics.median(cpu[name]):.0f} | {median_ratio(cpu[name], cpu['SB3 DQN']):.2f} "
            f"| {median_ratio(cpu[name], cpu['BinnedDQN']):.2f} |"
        )
    if "LexDQN (Ant recipe)" in made and "LexDQN per-step (Ant recipe)" in made:
        rule, per_step = cpu["LexDQN (Ant recipe)"], cpu["LexDQN per-step (Ant recipe)"]
        print(f"\nLexDQN's return-level rule against its per-step rule, steps per CPU s: {median_ratio(rule, per_step):.2f}x")
    if "SB3 SAC" in made and "LexSAC (K=3)" in made:
        for clock, values in (("env steps/s", wall), ("steps per CPU s", cpu)):
            print(f"LexSAC (K=3) against SB3 SAC, {clock}: {median_ratio(values['LexSAC (K=3)'], values['SB3 SAC']):.2f}x")
    if "BinnedDQN R15" in made:
        for name in ("BinnedDQN (Ant recipe)", "BinnedDQN (candidate)"):
            if name in made:
                print(f"{name} against BinnedDQN R15, steps per CPU s: {median_ratio(cpu[name], cpu['BinnedDQN R15']):.2f}x")


if __name__ == "__main__":
    main()

"""
Lexicographic rules on LexChoiceEnv, whose lexicographic optimum (bin 1) differs from the optimum of the sum and
of objective 2 alone (bin 2). For each configuration and seed: the share of greedy choices that are
lexicographically optimal, the per-episode objective sums, the share of gradient steps that trained each
objective over the whole run, and objective 1's mean preferred set (bins per dimension) at the greedy steps of
the evaluation.

The slack study compares LexDQN's slack options (``slack`` relative, ``absolute_slack``, ``td_error_slack`` in
units of each objective's running RMS TD error) under the joint update and the sequential rule. With K = 2
objectives only objective 1 has a preferred set, so a per-objective slack list has one value and is the same as
a single number; ``--configs`` picks rows by their number (1-based, in the printed order).

    python benchmarks/lex_choice.py --seeds 0 1 2 3 4 5 6 7 8 9
    python benchmarks/lex_choice.py --configs 1 2 3 4 5 6 --workers 1   # the slack study alone
    python benchmarks/lex_choice.py --ant-steps 30000 --seeds 0          # Ant [5FWD,HLT,CST] preferred sets
    python benchmarks/lex_choice.py --table ties --configs 13 14        # three objectives with exact ties
"""

import argparse
import json
import math
import statistics
from multiprocessing import Pool
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_lex import BinnedDQN, LexDQN
from sb3_lex.common.envs import LEX_CHOICE_HYPERPARAMS, LEX_CHOICE_TABLE, LEX_TIES_TABLE, LexChoiceEnv, evaluate_lex_choice
from sb3_lex.common.selection import preferred_set_sizes

ORIGINAL_SLACK = dict(slack=0.01, absolute_slack=0.0, td_error_slack=0.0)
CONFIGS: dict[str, dict[str, Any] | None] = {
    "LexDQN defaults": {},
    "joint + sequential, slack=0.01 (the previous default)": dict(ORIGINAL_SLACK),
    "joint + sequential, slack=0.05": dict(ORIGINAL_SLACK, slack=0.05),
    "joint + sequential, absolute_slack=0.1": dict(ORIGINAL_SLACK, slack=0.0, absolute_slack=0.1),
    "joint + sequential, slack=0.01 + td_error_slack=1": dict(ORIGINAL_SLACK, td_error_slack=1.0),
    "joint + sequential, slack=0.01 + td_error_slack=3": dict(ORIGINAL_SLACK, td_error_slack=3.0),
    "threshold + intersection (original)": dict(lex_update="threshold", selection="intersection", **ORIGINAL_SLACK),
    "threshold + sequential, slack=0.01": dict(lex_update="threshold", selection="sequential", **ORIGINAL_SLACK),
    "joint + intersection, slack=0.01": dict(lex_update="joint", selection="intersection", **ORIGINAL_SLACK),
    "joint + lagrangian (return-level, its defaults)": dict(selection="lagrangian"),
    "weighted + lagrangian (the Ant recipe's loss)": dict(selection="lagrangian", lex_update="weighted"),
    "joint + lagrangian, tolerance 0.01 + 1 sigma": dict(
        selection="lagrangian", lagrangian_kwargs=dict(tolerance=0.01, noise_tolerance=1.0)
    ),
    "weighted + lagrangian, tolerance 0.01 + 1 sigma": dict(
        selection="lagrangian", lex_update="weighted", lagrangian_kwargs=dict(tolerance=0.01, noise_tolerance=1.0)
    ),
    # (the "..., priority" row of RESULTS.md: lagrangian_priority, retired; commit 70e0d37 has it)
    "BinnedDQN on the sum": None,
}
# --table: LexChoiceEnv's default table (2 objectives) or three objectives with exact ties
TABLES = {"choice": LEX_CHOICE_TABLE, "ties": LEX_TIES_TABLE}


class UpdateShares(BaseCallback):
    """Counts, over the whole run, the gradient steps that back-propagated each objective."""

    def _on_training_start(self) -> None:
        self.n_objectives = getattr(self.model, "n_objectives", 2)
        self.trained = np.zeros(self.n_objectives)
        self.steps = 0

    def _on_rollout_start(self) -> None:
        losses = getattr(self.model, "objective_losses", np.zeros((0, self.n_objectives)))
        if losses.shape[-1] == self.n_objectives:
            self.trained += (~np.isnan(losses)).sum(axis=0)
            self.steps += len(losses)

    def _on_step(self) -> bool:
        return True


def run(job: tuple[str, int, int, str]) -> dict[str, Any]:
    name, seed, timesteps, table_name = job
    th.set_num_threads(1)
    options, table = CONFIGS[name], TABLES[table_name]
    if options is None:
        model = BinnedDQN("MlpPolicy", LexChoiceEnv(table=table), seed=seed, **LEX_CHOICE_HYPERPARAMS)
    else:
        model = LexDQN("MlpPolicy", LexChoiceEnv(table=table), seed=seed, **LEX_CHOICE_HYPERPARAMS, **options)
    shares = UpdateShares()
    model.learn(timesteps, callback=shares)
    greedy = PreferredSetSizes(model) if options is not None else model
    lexicographic, sums = evaluate_lex_choice(greedy, table=table)
    trained = shares.trained / max(shares.steps, 1) if options is not None else np.full(2, np.nan)
    preferred = statistics.mean(greedy.sizes) if options is not None else math.nan
    return dict(
        name=name, seed=seed, lexicographic=lexicographic, obj1=float(sums[0]), obj2=float(sums[1]),
        share1=float(trained[0]), share2=float(trained[1]), preferred1=preferred,
    )  # fmt: skip


class PreferredSetSizes:
    """A LexDQN's greedy ``predict`` that also keeps objective 1's preferred-set size (bins per dimension)."""

    def __init__(self, model: LexDQN) -> None:
        self.model, self.sizes = model, []

    def predict(self, observation: np.ndarray, deterministic: bool = False) -> tuple[np.ndarray, Any]:
        action, state = self.model.predict(observation, deterministic=deterministic)
        sizes = preferred_set_sizes(self.model.q_net.last_preferred)  # none under "lagrangian"
        self.sizes.append(sizes[0].item() if len(sizes) else math.nan)
        return action, state


def percent(value: float) -> str:
    """A share as a percentage; ``-`` where it does not apply (NaN: the scalar agent has no objectives)."""
    return "-" if math.isnan(value) else f"{value:.0%}"


# Slack options applied to one trained Ant network (K = 3, sequential: objectives 1 and 2 have preferred sets)
ANT_SLACKS: dict[str, dict[str, Any]] = {
    "slack=0.01 (the previous default)": dict(ORIGINAL_SLACK),
    "slack=0.05": dict(ORIGINAL_SLACK, slack=0.05),
    "slack=[0.05, 0.01] (per objective)": dict(ORIGINAL_SLACK, slack=[0.05, 0.01]),
    "absolute_slack=0.1": dict(ORIGINAL_SLACK, slack=0.0, absolute_slack=0.1),
    "absolute_slack=1": dict(ORIGINAL_SLACK, slack=0.0, absolute_slack=1.0),
    "slack=0.01 + td_error_slack=1": dict(ORIGINAL_SLACK, td_error_slack=1.0),
    "slack=0.01 + td_error_slack=3": dict(ORIGINAL_SLACK, td_error_slack=3.0),
}


# The starting values of the Ant study, under which RESULTS.md measured the preferred sets (there
# "sb3_lex.demo.ANT_HYPERPARAMS", from the package's former demo module); the tuned recipe is in zoo_hyperparams/
ANT_HYPERPARAMS: dict[str, Any] = dict(
    n_bins=5,
    learning_rate=3e-4,
    buffer_size=200_000,
    learning_starts=5_000,
    batch_size=128,
    gamma=0.99,
    train_freq=4,
    target_update_interval=2_000,
    exploration_fraction=0.2,
    exploration_final_eps=0.05,
    policy_kwargs=dict(net_arch=[512, 128]),
)


def ant_preferred_sets(timesteps: int, seed: int) -> None:
    """
    Train LexDQN with its defaults on Ant-v4 ``[5FWD,HLT,CST]`` (:data:`ANT_HYPERPARAMS`) for
    ``timesteps`` steps, then measure objective 1's and 2's mean preferred sets (bins per dimension) under each
    of :data:`ANT_SLACKS`, on the same network and the same observations (the last 5000 of the replay buffer),
    the TD-error slack with the running RMS TD errors of the training (tracked for the measurement if the
    defaults do not use them).
    """
    import time

    import gymnasium as gym

    from sb3_lex import MultiObjectiveReward
    from sb3_lex.lex_dqn.policies import LexQNetwork

    th.set_num_threads(1)
    hyperparams = dict(ANT_HYPERPARAMS)
    n_bins = hyperparams.pop("n_bins")
    env = MultiObjectiveReward(gym.make("Ant-v4"), "[5FWD,HLT,CST]")
    model = LexDQN("MlpPolicy", env, n_bins=n_bins, seed=seed, **hyperparams)
    if not model.q_net.tracks_td_error:
        # Track the TD errors without using them: a slack coefficient below any Q-value's resolution
        model = LexDQN("MlpPolicy", env, n_bins=n_bins, seed=seed, td_error_slack=1e-30, **hyperparams)
    start = time.perf_counter()
    model.learn(timesteps)
    minutes = (time.perf_counter() - start) / 60
    end = model.replay_buffer.pos if not model.replay_buffer.full else model.replay_buffer.buffer_size
    observations = th.as_tensor(model.replay_buffer.observations[max(end - 5000, 0) : end, 0], device=model.device)
    with th.no_grad():
        q_values = model.q_net(observations)
    rms = model.q_net.td_error_rms().tolist()
    print(f"\nAnt-v4 [5FWD,HLT,CST], LexDQN defaults, {timesteps} steps ({minutes:.1f} min), seed {seed}")
    print(f"running RMS TD error per objective: {', '.join(f'{r:.3f}' for r in rms)}")
    print(f"mean |Q| per objective: {', '.join(f'{v:.2f}' for v in q_values.abs().mean(dim=(0, 2, 3)).tolist())}")
    print()
    print(f"| slack option | obj. 1 preferred bins (of {n_bins}) | obj. 2 preferred bins |")
    print("|---|---|---|")
    for name, options in ANT_SLACKS.items():
        net = LexQNetwork(
            model.observation_space, model.action_space, model.q_net.features_extractor, model.q_net.features_dim,
            model.q_net.net_arch, n_objectives=3, **options,
        )  # fmt: skip
        if net.tracks_td_error:
            net.td_error_mean_square.copy_(model.q_net.td_error_mean_square)
            net.td_error_updates.copy_(model.q_net.td_error_updates)
            net._refresh_slacks()
        sizes = preferred_set_sizes(net.choose(q_values).preferred).tolist()
        print(f"| {name} | {sizes[0]:.2f} | {sizes[1]:.2f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--timesteps", type=int, default=5000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--configs", type=int, nargs="+", default=None, help="row numbers (1-based); default: all")
    parser.add_argument("--table", choices=sorted(TABLES), default="choice", help="the env's table (default: choice)")
    parser.add_argument("--ant-steps", type=int, default=None, help="instead: the Ant preferred sets after this many steps")
    args = parser.parse_args()
    if args.ant_steps is not None:
        ant_preferred_sets(args.ant_steps, args.seeds[0])
        return
    names = list(CONFIGS)
    chosen = names if args.configs is None else [names[i - 1] for i in args.configs]
    # Seed by seed, so that an interrupted study still compares every configuration on the same seeds
    jobs = [(name, seed, args.timesteps, args.table) for seed in args.seeds for name in chosen]
    results = []
    with Pool(args.workers) as pool:
        for result in pool.imap(run, jobs):
            results.append(result)
            print(f"[{len(results)}/{len(jobs)}] {json.dumps(result)}", flush=True)

    env = LexChoiceEnv(table=TABLES[args.table])
    optimum = ", ".join(f"{v:g}" for v in env.table[env.lexicographic_bins[0]] * env.episode_length)
    print(f"\n{len(args.seeds)} seeds, {args.timesteps} steps, table {args.table!r}"
          f"; optimum: objective sums ({optimum}) per episode")
    print()
    print("| agent | seeds finding the optimum (>95% of choices) | optimal choices | objective 1 | objective 2 "
          "| steps training obj. 1 | steps training obj. 2 | obj. 1 preferred bins |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    keys = ("lexicographic", "obj1", "obj2", "share1", "share2", "preferred1")
    for name in chosen:
        rows = [r for r in results if r["name"] == name]
        found = sum(r["lexicographic"] > 0.95 for r in rows)
        mean = {k: statistics.mean(r[k] for r in rows) for k in keys}
        preferred = "-" if math.isnan(mean["preferred1"]) else f"{mean['preferred1']:.2f}"
        print(
            f"| {name} | {found}/{len(rows)} | {mean['lexicographic']:.0%} | {mean['obj1']:.2f} | {mean['obj2']:.2f} "
            f"| {percent(mean['share1'])} | {percent(mean['share2'])} | {preferred} |"
        )
    print("\nPer seed (optimal choices, objective 1):")
    for name in chosen:
        rows = sorted((r for r in results if r["name"] == name), key=lambda r: r["seed"])
        print(f"- {name}: " + ", ".join(f"{r['seed']}: {r['lexicographic']:.0%} / {r['obj1']:.2f}" for r in rows))


if __name__ == "__main__":
    main()

"""
Lexicographic rules on LexChoiceEnv, whose lexicographic optimum (bin 1) differs from the optimum of the sum and
of objective 2 alone (bin 2). For each configuration and seed: the share of greedy choices that are
lexicographically optimal, the per-episode objective sums, and the share of gradient steps that trained each
objective over the whole run.

    python benchmarks/lex_choice.py --seeds 0 1 2 3 4 5 6 7 8 9
"""

import argparse
import statistics
from multiprocessing import Pool
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_lex import BinnedDQN, LexDQN
from sb3_lex.common.envs import LEX_CHOICE_HYPERPARAMS, LexChoiceEnv, evaluate_lex_choice

CONFIGS = {
    "LexDQN joint + sequential (default)": dict(lex_update="joint", selection="sequential"),
    "LexDQN threshold + intersection (original)": dict(lex_update="threshold", selection="intersection"),
    "LexDQN threshold + sequential": dict(lex_update="threshold", selection="sequential"),
    "LexDQN joint + intersection": dict(lex_update="joint", selection="intersection"),
    "BinnedDQN on the sum": None,
}


class UpdateShares(BaseCallback):
    """Counts, over the whole run, the gradient steps that back-propagated each objective."""

    def _on_training_start(self) -> None:
        self.trained = np.zeros(2)
        self.steps = 0

    def _on_rollout_start(self) -> None:
        losses = getattr(self.model, "objective_losses", np.zeros((0, 2)))
        if losses.shape[-1] == 2:
            self.trained += (~np.isnan(losses)).sum(axis=0)
            self.steps += len(losses)

    def _on_step(self) -> bool:
        return True


def run(job: tuple[str, int, int]) -> dict[str, Any]:
    name, seed, timesteps = job
    th.set_num_threads(1)
    options = CONFIGS[name]
    if options is None:
        model = BinnedDQN("MlpPolicy", LexChoiceEnv(), seed=seed, **LEX_CHOICE_HYPERPARAMS)
    else:
        model = LexDQN("MlpPolicy", LexChoiceEnv(), seed=seed, **LEX_CHOICE_HYPERPARAMS, **options)
    shares = UpdateShares()
    model.learn(timesteps, callback=shares)
    lexicographic, sums = evaluate_lex_choice(model)
    trained = shares.trained / max(shares.steps, 1) if options is not None else np.full(2, np.nan)
    return dict(
        name=name, seed=seed, lexicographic=lexicographic, obj1=sums[0], obj2=sums[1], share1=trained[0], share2=trained[1]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10)))
    parser.add_argument("--timesteps", type=int, default=5000)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    jobs = [(name, seed, args.timesteps) for name in CONFIGS for seed in args.seeds]
    with Pool(args.workers) as pool:
        results = pool.map(run, jobs)

    print(f"\n{len(args.seeds)} seeds, {args.timesteps} steps; optimum: objective sums (5.0, 3.0) per episode\n")
    print("| agent | seeds finding the optimum (>95% of choices) | optimal choices | objective 1 | objective 2 "
          "| steps training obj. 1 | steps training obj. 2 |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for name in CONFIGS:
        rows = [r for r in results if r["name"] == name]
        found = sum(r["lexicographic"] > 0.95 for r in rows)
        mean = {k: statistics.mean(r[k] for r in rows) for k in ("lexicographic", "obj1", "obj2", "share1", "share2")}
        print(
            f"| {name} | {found}/{len(rows)} | {mean['lexicographic']:.0%} | {mean['obj1']:.2f} | {mean['obj2']:.2f} "
            f"| {mean['share1']:.0%} | {mean['share2']:.0%} |"
        )


if __name__ == "__main__":
    main()

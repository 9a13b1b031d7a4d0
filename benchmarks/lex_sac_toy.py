"""
LexSAC on LexChoiceBoxEnv, whose lexicographic optimum (the end of objective 1's plateau, a = 0.5 in context 0 and
-0.5 in context 1) differs from the optimum of the sum and of objective 2 alone (a = 1, -1): on how many fresh
seeds does LexSAC take the lexicographic optimum? For each seed: the share of greedy actions within 0.1 of the
lexicographic optimum, the per-episode objective sums, the weights the actor ended on, and the greedy action in
each context at the first step. The bar (issue 39): >= 9 of 10 fresh seeds. ``--sac`` adds SB3's SAC on the sum,
which should take the sum's optimum instead.

    python benchmarks/lex_sac_toy.py                      # seeds 100-109 (fresh: the tests use 0-2)
    python benchmarks/lex_sac_toy.py --seeds 0 1 2 --sac
    python benchmarks/lex_sac_toy.py --steps 3000 --hyperparams '{"learning_rate": 1e-3}'
"""

import argparse
import json
import time

import numpy as np
import torch as th
from stable_baselines3 import SAC

from sb3_lex import LexSAC
from sb3_lex.common.envs import LEX_CHOICE_BOX_HYPERPARAMS, LEX_CHOICE_BOX_STEPS, LexChoiceBoxEnv, evaluate_lex_choice_box

#: a seed takes the lexicographic optimum when at least this share of its greedy actions do
TAKEN = 0.95


def run(algo: type[SAC], seed: int, steps: int, hyperparams: dict) -> dict:
    start = time.process_time()
    model = algo("MlpPolicy", LexChoiceBoxEnv(), seed=seed, **hyperparams)
    model.learn(steps)
    share, sums = evaluate_lex_choice_box(model)
    contexts = np.array([[1, 0, 0], [0, 1, 0]], dtype=np.float32)  # context 0 and 1, first step
    return {
        "seed": seed,
        "share": share,
        "sums": sums.round(2).tolist(),
        "weights": model.objective_weights().round(2).tolist() if isinstance(model, LexSAC) else None,
        "actions": [round(float(action), 2) for action in model.predict(contexts, deterministic=True)[0].ravel()],
        "cpu_s": round(time.process_time() - start, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(100, 110)), help="default: 100-109")
    parser.add_argument("--steps", type=int, default=LEX_CHOICE_BOX_STEPS, help=f"default: {LEX_CHOICE_BOX_STEPS}")
    parser.add_argument("--hyperparams", type=json.loads, default={}, help="JSON overrides of LEX_CHOICE_BOX_HYPERPARAMS")
    parser.add_argument("--sac", action="store_true", help="also SB3's SAC on the sum of the objectives")
    args = parser.parse_args()
    th.set_num_threads(1)
    hyperparams = {**LEX_CHOICE_BOX_HYPERPARAMS, **args.hyperparams}
    rows = [("LexSAC", LexSAC)] + ([("SAC on the sum", SAC)] if args.sac else [])
    for name, algo in rows:
        results = []
        for seed in args.seeds:
            results.append(run(algo, seed, args.steps, hyperparams))
            print(name, json.dumps(results[-1]), flush=True)
        taken = sum(result["share"] >= TAKEN for result in results)
        shares = ", ".join(f"{result['share']:.2f}" for result in results)
        print(f"{name}: the lexicographic optimum on {taken} of {len(results)} seeds ({args.steps} steps; shares {shares})\n")


if __name__ == "__main__":
    main()

"""
One run from Python, on the package's one training path (the one ``sb3-lex train`` and ``sb3-lex benchmark`` take):
train with the recipe of ``zoo_hyperparams/<algo>.yml`` into rl_zoo3's run folder, then play its test phase.

    python examples/train_and_test.py --algo lex_dqn --env Ant-v4 --timesteps 20000
"""

import argparse
from pathlib import Path

from rl_zoo3.utils import get_latest_run_id

from sb3_lex import run_test_phase
from sb3_lex.zoo.commands import train_main

parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("--algo", choices=["binned_dqn", "lex_dqn"], default="lex_dqn")
parser.add_argument("--env", default="Ant-v4", help="an env with an entry in zoo_hyperparams/<algo>.yml")
parser.add_argument("--timesteps", type=int, default=20_000)
parser.add_argument("--log-folder", type=Path, default=Path("logs"))
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--test-episodes", type=int, default=20)
args = parser.parse_args()

every = str(max(args.timesteps // 4, 1))  # four evaluations (best_model.zip) and four checkpoints
train_main(["--algo", args.algo, "--env", args.env, "-n", str(args.timesteps), "-f", str(args.log_folder),
            "--seed", str(args.seed), "--eval-freq", every, "--save-freq", every])  # fmt: skip
algo_folder = args.log_folder / args.algo
run_folder = algo_folder / f"{args.env}_{get_latest_run_id(str(algo_folder), args.env)}"
summary = run_test_phase(run_folder, n_episodes=args.test_episodes, patience=None)  # no inactivity cut, as the main job
print(f"{run_folder}: test return {summary['mean_reward']:.1f} +/- {summary['std_reward']:.1f}, cut-offs {summary['cutoffs']}")

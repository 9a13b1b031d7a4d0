"""
Same numbers before and after a refactoring: short seeded ``sb3-lex train`` runs of the Ant recipes, whose training
curves (every episode's return and length, from the Monitor file) and final greedy actions (on 64 fixed
observations) are written to one JSON file; ``--compare`` tells where two such files differ.

    python benchmarks/same_numbers.py -o before.json            # on the old commit
    python benchmarks/same_numbers.py -o after.json             # on the new one
    python benchmarks/same_numbers.py --compare before.json after.json

Cases: BinnedDQN's and LexDQN's Ant-v4 recipes (the zoo entries), and the study's health-first LexDQN with
periodic resets every 5000 steps (so that a short run resets). ``--legacy`` spells the options as the commits
before the lean classes did (``lagrangian_*`` and ``reset_*`` constructor arguments).
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

# Ant's tolerances written out: the rule's own defaults changed after the lean classes (1% and 1 standard error)
LAGRANGIAN = {
    "base_weights": [1, 0.2, 1], "tolerance": 0.05, "noise_tolerance": 2.0, "forgetting": 0.01, "relax": 0.1,
    "warmup_steps": 0,
}  # fmt: skip
HEALTH_FIRST_WRAPPERS = (
    "env_wrapper:[{'sb3_lex.MultiObjectiveReward': {'objectives': '[HLT,5FWD,CST]'}}, "
    "{'sb3_lex.MultiDiscreteToBox': {'n_bins': 7}}]"
)


def cases(legacy: bool) -> dict[str, tuple[str, list[str]]]:
    """:return: each case's algorithm and ``-params`` entries"""
    if legacy:
        lagrangian = [f"lagrangian_{key}:{value!r}" for key, value in LAGRANGIAN.items()]
        resets = ["reset_interval:5000", "reset_layers:1"]
    else:
        lagrangian = [f"lagrangian_kwargs:{LAGRANGIAN!r}"]
        resets = [
            "callback:['sb3_lex.common.callbacks.RewardComponentsCallback', "
            "{'sb3_lex.common.schedules.PeriodicResetCallback': {'interval': 5000, 'layers': 1}}]"
        ]
    health_first = [HEALTH_FIRST_WRAPPERS, "bin_schedule:None", "train_freq:3", "objective_loss_weight:1.0", *lagrangian]
    return {
        "binned_dqn_recipe": ("binned_dqn", []),
        "lex_dqn_recipe": ("lex_dqn", []),
        "lex_dqn_health_first_resets": ("lex_dqn", [*health_first, *resets]),
    }


def run_case(algo: str, params: list[str], steps: int, seed: int, folder: Path) -> dict[str, Any]:
    argv = [sys.executable, "-m", "sb3_lex", "train", "--algo", algo, "--env", "Ant-v4", "-n", str(steps)]
    argv += ["--seed", str(seed), "--num-threads", "1", "--eval-freq", "-1", "-f", str(folder)]
    if params:
        argv += ["-params", *params]
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
    run = next(path for path in folder.glob(f"{algo}/Ant-v4_*") if path.is_dir())
    episodes = [line.split(",") for line in (run / "0.monitor.csv").read_text().splitlines()[2:]]

    from sb3_lex import ALGOS

    model = ALGOS[algo].load(run / "Ant-v4.zip", device="cpu")
    observations = np.random.default_rng(0).normal(size=(64, *model.observation_space.shape)).astype(np.float32)
    actions, _ = model.predict(observations, deterministic=True)
    return {
        "returns": [round(float(row[0]), 4) for row in episodes],
        "lengths": [int(row[1]) for row in episodes],
        "actions": actions.tolist(),
    }


def compare(before: dict[str, Any], after: dict[str, Any]) -> int:
    differences = 0
    for case, old in before.items():
        new = after.get(case)
        for key in ("returns", "lengths", "actions"):
            same = new is not None and old[key] == new[key]
            differences += not same
            print(f"{case} {key}: {'same' if same else 'DIFFERENT'} ({len(old[key])} values)")
    return differences


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-o", "--out", type=Path, help="the JSON file to write")
    parser.add_argument("--steps", type=int, default=20_000, help="env steps per case (default 20000)")
    parser.add_argument("--seed", type=int, default=0, help="the seed (default 0)")
    parser.add_argument("--legacy", action="store_true", help="the options as the commits before the lean classes spell them")
    parser.add_argument("--cases", nargs="+", help="a subset of the cases (default: all)")
    parser.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"), help="compare two JSON files")
    args = parser.parse_args()
    if args.compare:
        before, after = (json.loads(path.read_text()) for path in args.compare)
        sys.exit(1 if compare(before, after) else 0)
    if args.out is None:
        parser.error("-o/--out is required unless --compare")
    results = {}
    for name, (algo, params) in cases(args.legacy).items():
        if args.cases and name not in args.cases:
            continue
        with tempfile.TemporaryDirectory() as folder:
            results[name] = run_case(algo, params, args.steps, args.seed, Path(folder))
        print(f"{name}: {len(results[name]['returns'])} episodes", flush=True)
    args.out.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()

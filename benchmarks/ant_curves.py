"""
Learning curves of the Ant-v4 study: return and FWD per greedy episode against env steps (mean and min-max band over
seeds) for each configuration written by ``benchmarks/ant_learning.py``, with the published SAC and TD3 returns as
reference points; and the return each configuration reaches after the same training time.

    python benchmarks/ant_curves.py benchmarks/out/study --tags R1 zoo -o benchmarks/ant_curves.png --seconds 600
    python benchmarks/ant_curves.py benchmarks/out/study --tags R1 R5 R6 R8 zoo --match standard -o benchmarks/ant_curves.png
"""

import argparse
import json
import re
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

# Ant-v3, 27 observations, 10 seeds, deterministic evaluation (mean, std), as quoted in the Ant-recipe issue
PUBLISHED = {"SAC": {100_000: (1020, 450), 300_000: (3561, 780)}, "TD3": {100_000: (828, 224), 300_000: (2836, 523)}}


def load(folder: Path, tags: list[str] | None) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = defaultdict(list)
    for path in sorted(folder.glob("*.json")):
        run = json.loads(path.read_text())
        if tags and run["tag"] not in tags:
            continue
        groups[f"{run['algo']} {run['objectives'] or 'standard'} [{run['tag']}]"].append(run)
    return dict(groups)


def curve(runs: list[dict], key: str) -> tuple[np.ndarray, np.ndarray]:
    """Steps common to every run, and the values of each run there, shape (runs, steps)."""
    steps = sorted(set.intersection(*({p["timesteps"] for p in run["curve"]} for run in runs)))
    values = np.array([[next(p[key] for p in run["curve"] if p["timesteps"] == s) for s in steps] for run in runs])
    return np.array(steps), values


def at_seconds(run: dict, seconds: float) -> float | None:
    """The return of the last evaluation reached within ``seconds`` of training."""
    reached = [p for p in run["curve"] if p["train_seconds"] <= seconds]
    return reached[-1]["return"] if reached else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", type=Path)
    parser.add_argument("--tags", nargs="*", help="configurations to plot (ant_learning.py --tag); default: all")
    parser.add_argument("--match", default=None, help="only the configurations whose name matches this regular expression")
    parser.add_argument("-o", "--output", type=Path, default=Path("benchmarks/ant_curves.png"))
    parser.add_argument("--seconds", type=float, default=600.0, help="training time for the equal-time comparison")
    args = parser.parse_args()
    groups = load(args.folder, args.tags)
    if args.match:
        groups = {name: runs for name, runs in groups.items() if re.search(args.match, name)}
    if not groups:
        parser.error(f"no runs in {args.folder} for tags {args.tags}")

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8))
    for name, group in groups.items():
        runs = [run for run in group if run["curve"]]  # runs evaluated with --evaluate have no curve
        if not runs:
            continue
        for ax, key in zip(axes, ("return", "FWD"), strict=True):
            steps, values = curve(runs, key)
            (line,) = ax.plot(steps, values.mean(0), marker="o", ms=3, label=f"{name} ({len(runs)} seeds)")
            if len(runs) > 1:
                ax.fill_between(steps, values.min(0), values.max(0), color=line.get_color(), alpha=0.2)
    for agent, marker in (("SAC", "*"), ("TD3", "^")):
        points = PUBLISHED[agent]
        axes[0].errorbar(list(points), [m for m, _ in points.values()], [s for _, s in points.values()],
                         fmt=marker, color="k", ms=9, capsize=3, label=f"{agent} published (Ant-v3, 10 seeds)")  # fmt: skip
    axes[0].axhline(1000, color="grey", ls=":", lw=1, label="standing still (~1000)")
    for ax, key in zip(axes, ("return (standard Ant-v4 reward)", "FWD per episode"), strict=True):
        ax.set_xlabel("env steps")
        ax.set_ylabel(key)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Ant-v4: greedy evaluation (5 episodes per point; band: min-max over seeds)")
    fig.tight_layout()
    fig.savefig(args.output, dpi=110)
    print(f"Wrote {args.output}")

    keys = ("return", "FWD", "HLT", "CST", "length")
    header = " | ".join(keys)
    print(
        f"\n| configuration (final: 10 greedy episodes per seed) | seeds | {header} | per seed (return / FWD / length) "
        "| ended by a jump / a fall |"
    )
    print("|---" * (len(keys) + 4) + "|")
    # *: the final model of an sb3-lex train run (ant_learning.py --evaluate), e.g. of the main job
    for name, runs in groups.items():
        means = " | ".join(f"{np.mean([run[k] for run in runs]):.1f}" for k in keys)
        per_seed = "; ".join(
            f"s{run['seed']}{'*' if 'run' in run else ''}: {run['return']:.0f} / {run['FWD']:.0f} / {run['length']:.0f}"
            for run in runs
        )
        # Counted by ant_learning.py since it records them; older runs have no count
        counted = [run for run in runs if "terminated_too_high" in run]
        ends = (
            f"{sum(run['terminated_too_high'] for run in counted)} / {sum(run['terminated_too_low'] for run in counted)}"
            f" of {sum(run['eval_episodes'] for run in counted)}"
            if counted
            else "-"
        )
        print(f"| {name} | {len(runs)} | {means} | {per_seed} | {ends} |")

    print(f"\n| configuration | return after {args.seconds:.0f} s of training (per seed) | mean |")
    print("|---|---|---|")
    for name, runs in groups.items():
        values = [at_seconds(run, args.seconds) for run in runs]
        reached = [v for v in values if v is not None]
        shown = ", ".join("-" if v is None else f"{v:.0f}" for v in values)
        print(f"| {name} | {shown} | {np.mean(reached):.0f} |" if reached else f"| {name} | {shown} | - |")


if __name__ == "__main__":
    main()

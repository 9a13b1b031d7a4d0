"""
LexDQN ``selection="lagrangian"`` over training, from ``benchmarks/ant_learning.py``'s JSON files: per objective
but the last, the smoothed training-episode return ``J_k`` against its bound ``Jhat_k - tol_k``; and the weights
``w_k`` that the agent acts on. One row per order (``--objectives``), one colour per seed.

    python benchmarks/lagrangian_curves.py benchmarks/out/study21c --tag LAG5-f LAG5-h -o benchmarks/lagrangian_curves.png
"""

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sb3_lex.common.rewards import parse_objectives


def load(folder: Path, tags: list[str]) -> dict[str, list[dict]]:
    """The runs with a ``lagrangian`` trace, by objective order."""
    runs: dict[str, list[dict]] = {}
    for path in sorted(folder.glob("*.json")):
        record = json.loads(path.read_text())
        if record.get("tag") in tags and record.get("lagrangian"):
            runs.setdefault(record["objectives"], []).append(record)
    if not runs:
        raise SystemExit(f"no run of tags {tags} with a lagrangian trace in {folder}")
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", type=Path)
    parser.add_argument("--tag", nargs="+", required=True, help="configurations (ant_learning.py --tag)")
    parser.add_argument("-o", "--output", type=Path, default=Path("benchmarks/lagrangian_curves.png"))
    args = parser.parse_args()

    runs = load(args.folder, args.tag)
    n_constraints = max(len(run["lagrangian"][0]["weights"]) - 1 for records in runs.values() for run in records)
    figure, axes = plt.subplots(
        len(runs), n_constraints + 1, figsize=(5 * (n_constraints + 1), 3.2 * len(runs)), squeeze=False
    )
    for row, (order, records) in enumerate(sorted(runs.items())):
        names = [
            f"{o.weight:g}{o.component}".removeprefix("1") if o.weight != 1 else o.component for o in parse_objectives(order)
        ]
        for run in sorted(records, key=lambda r: r["seed"]):
            trace = run["lagrangian"]
            steps = np.array([point["timesteps"] for point in trace]) / 1000
            colour = f"C{run['seed']}"
            for k in range(len(names) - 1):
                returns = [point["returns"][k] for point in trace]
                bounds = [np.nan if point["bounds"][k] is None else point["bounds"][k] for point in trace]
                axis = axes[row, k]
                axis.plot(steps, returns, color=colour, label=f"J, seed {run['seed']}")
                axis.plot(steps, bounds, color=colour, linestyle="--", label=f"bound, seed {run['seed']}")
                axis.set_title(f"{order} [{run['tag']}]: {names[k]} (objective {k + 1})")
            weights = np.array([point["weights"] for point in trace])
            for k, name in enumerate(names):
                axes[row, -1].plot(steps, weights[:, k], color=colour, linestyle=("-", "--", ":")[k % 3],
                                   label=f"w {name}, seed {run['seed']}")  # fmt: skip
            axes[row, -1].set_title(f"{order}: weights w_k")
        for axis in axes[row]:
            axis.set_xlabel("env steps (k)")
            axis.legend(fontsize=6)
    figure.tight_layout()
    figure.savefig(args.output, dpi=90)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()

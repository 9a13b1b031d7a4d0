"""
The return-level rule over training (LexDQN ``selection="lagrangian"``, LexSAC): per objective but the last, the
smoothed training-episode return ``J_k`` against its bound ``Jhat_k - tol_k``; and the weights ``w_k`` that the
agent acts on. One row per order, one colour per seed. From ``benchmarks/ant_learning.py``'s JSON files (``--tag``),
or from the TensorBoard logs of a benchmark's run folders (``--runs``: ``rollout/return_obj<k>``,
``rollout/bound_obj<k>``, ``rollout/weight_obj<k>``).

    python benchmarks/lagrangian_curves.py benchmarks/out/study21c --tag LAG5-f LAG5-h -o benchmarks/lagrangian_curves.png
    python benchmarks/lagrangian_curves.py runs/actor_critic --runs -o docs/_static/actor_critic_multipliers.png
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


def _at_steps(curve, steps: np.ndarray) -> np.ndarray:
    """A curve's values at these steps, NaN where it has none (a bound before the warm-up; no curve at all)."""
    values = dict(zip(curve.steps.tolist(), curve.values.tolist(), strict=True)) if curve is not None else {}
    return np.array([values.get(step, np.nan) for step in steps.tolist()])


def load_runs_folder(folder: Path) -> dict[str, list[dict]]:
    """The runs of a benchmark folder that logged the rule, by objective order, as :func:`load` gives them."""
    from sb3_lex.analysis.load import load_runs

    runs: dict[str, list[dict]] = {}
    for run in load_runs([folder], jobs=1, progress=False).runs:
        n_objectives = sum(tag.startswith("rollout/weight_obj") for tag in run.scalars)
        if not n_objectives or run.tags.objectives is None:
            continue
        weights = [run.scalars[f"rollout/weight_obj{k + 1}"] for k in range(n_objectives)]
        steps = weights[0].steps

        returns = [_at_steps(run.scalars.get(f"rollout/return_obj{k + 1}"), steps) for k in range(n_objectives)]
        bounds = [_at_steps(run.scalars.get(f"rollout/bound_obj{k + 1}"), steps) for k in range(n_objectives)]
        trace = [
            {"timesteps": int(step), "returns": [r[i] for r in returns], "bounds": [b[i] for b in bounds],
             "weights": [w.values[i] for w in weights]}
            for i, step in enumerate(steps.tolist())
        ]  # fmt: skip
        record = {"tag": run.tags.algo, "objectives": run.tags.objectives, "seed": run.tags.seed or 0, "lagrangian": trace}
        runs.setdefault(run.tags.objectives, []).append(record)
    if not runs:
        raise SystemExit(f"no run in {folder} logged rollout/weight_obj<k>")
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folder", type=Path)
    parser.add_argument("--tag", nargs="+", help="configurations (ant_learning.py --tag)")
    parser.add_argument("--runs", action="store_true", help="folder is a benchmark's: read its runs' TensorBoard logs")
    parser.add_argument("-o", "--output", type=Path, default=Path("benchmarks/lagrangian_curves.png"))
    args = parser.parse_args()

    if args.runs == bool(args.tag):
        parser.error("give exactly one of --tag (ant_learning.py's JSON files) and --runs (a benchmark folder)")
    runs = load_runs_folder(args.folder) if args.runs else load(args.folder, args.tag)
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

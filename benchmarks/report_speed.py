"""
Speed of ``sb3-lex report``: 100 runs of 1000 episodes each must be reported in under a minute on a 2-core machine.

Writes the synthetic runs first (SB3's logger, the run-folder contract: 20 configurations x 5 seeds, half
LexDQN with K=3 objectives, half BinnedDQN on the weighted sum; per episode the components, objectives, return,
length, running means and per-objective losses; an evaluation every 10 episodes; a test phase of 20 episodes with
xy paths), then times the report command end to end in a fresh process (imports included), and prints the
phases from ``summary.json``.

    python benchmarks/report_speed.py                      # 100 runs x 1000 episodes (writing them: ~3-5 min)
    python benchmarks/report_speed.py --folder /tmp/runs   # keep the runs and reuse them on the next call
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REWARD_ORDERS = ("[5FWD,HLT,CST]", "[HLT,5FWD,CST]", "[5FWD,CST,HLT]", "[ORG,HLT,CST]", "[HLT,ORG,CST]")
SIZES = ("256,64", "512,128")


def configurations(n_runs: int, seeds: int) -> list[dict]:
    """``n_runs`` run specs: configurations (LexDQN and BinnedDQN, reward orders, sizes) x ``seeds`` seeds."""
    specs = []
    index = 0
    while len(specs) < n_runs:
        order = REWARD_ORDERS[(index // 2) % len(REWARD_ORDERS)]
        size = SIZES[(index // (2 * len(REWARD_ORDERS))) % len(SIZES)]
        lexicographic = index % 2 == 0
        variant = index // (2 * len(REWARD_ORDERS) * len(SIZES))
        if lexicographic:
            label = f"Ant-v4 [LEX] [20S] [SL-0{variant + 1}] | {order} [{size}]"
            objectives, algo, model = order, "lex_dqn", ("LEX", "20S", f"SL-0{variant + 1}")
        else:
            weighted = " ".join(f"[{term}]" for term in order.strip("[]").split(","))
            label = f"Ant-v4 [BIN] [20S] [V{variant}] | {weighted} [{size}]"
            objectives, algo, model = weighted, "binned_dqn", ("BIN", "20S", f"V{variant}")
        for seed in range(seeds):
            if len(specs) == n_runs:
                break
            specs.append(
                {
                    "label": label,
                    "algo": algo,
                    "objectives": objectives,
                    "model_tags": model,
                    "size": size,
                    "seed": seed,
                    "level": 1.0 + 0.1 * (index % 7),
                    "run_name": f"Ant-v4_{index:02d}_{seed}",
                    "subfolder": algo,
                }
            )
        index += 1
    return specs


def _write(spec: dict, folder: str, episodes: int) -> str:
    from sb3_lex.analysis.synthetic import write_synthetic_run

    spec = dict(spec)
    subfolder = spec.pop("subfolder")
    root = Path(folder) / subfolder / spec["run_name"]
    if (root / "run.json").is_file():
        return str(root)  # written by an earlier call
    return str(
        write_synthetic_run(Path(folder) / subfolder, n_episodes=episodes, episode_length=200, test_episodes=20, **spec)
    )


def write_runs(folder: Path, n_runs: int, episodes: int, seeds: int, jobs: int) -> float:
    """Write the synthetic runs (skipping those already there); return the seconds it took."""
    start = time.perf_counter()
    specs = configurations(n_runs, seeds)
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(_write, specs, [str(folder)] * len(specs), [episodes] * len(specs)))
    return time.perf_counter() - start


def time_report(folder: Path, out: Path, extra: list[str]) -> tuple[float, float, dict]:
    """Run ``python -m sb3_lex.analysis`` in a fresh process; return wall seconds, CPU seconds, summary.json."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "sb3_lex.analysis", str(folder), "-o", str(out), "--no-progress", *extra], check=True
    )
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, json.loads((out / "summary.json").read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument(
        "--folder", type=Path, default=None, help="where to write (and reuse) the runs; default: a temp folder"
    )
    parser.add_argument("--jobs", type=int, default=2, help="processes writing the runs")
    parser.add_argument("--repeats", type=int, default=1, help="times the report is timed")
    parser.add_argument("--out", type=Path, default=None, help="where to keep the report (default: a temp folder)")
    parser.add_argument("report_args", nargs=argparse.REMAINDER, help="extra arguments for the report, after --")
    args = parser.parse_args()
    extra = [a for a in args.report_args if a != "--"]
    with tempfile.TemporaryDirectory() as temporary:
        folder = args.folder or Path(temporary) / "runs"
        folder.mkdir(parents=True, exist_ok=True)
        written = write_runs(folder, args.runs, args.episodes, args.seeds, args.jobs)
        print(f"{args.runs} runs x {args.episodes} episodes in {folder} (written or found in {written:.0f} s)")
        for repeat in range(args.repeats):
            out = (args.out or Path(temporary)) / f"report_{repeat}"
            load = os.getloadavg()[0]
            wall, cpu, summary = time_report(folder, out, extra)
            print(
                f"report: {wall:.1f} s wall, {cpu:.1f} s CPU (load average before: {load:.1f} on {os.cpu_count()} CPUs);"
                f" phases {summary['timings']}; {len(summary['groups'])} groups, {len(summary['figures'])} metric figures,"
                f" {len(summary['problems'])} problems"
            )


if __name__ == "__main__":
    main()

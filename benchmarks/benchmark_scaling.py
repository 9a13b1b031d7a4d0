"""
Scaling of the benchmark runner: wall time of the same small grid with 1 and with 2 local workers (scaling efficiency
= T1 / (2 * T2); the goal is >= 0.9 on 2 cores), and the Ray executor against the process pool with the same
number of workers (its overhead, the start of a local Ray included).

    python benchmarks/benchmark_scaling.py                      # smoke grid (LexChoice-v0), 4 runs of 3000 steps
    python benchmarks/benchmark_scaling.py --timesteps 5000 --seeds 0-3 --no-ray

Each configuration trains the grid from scratch into its own folder (``sb3-lex benchmark ... --no-report``); the
machine's load average before each is printed, because other processes on the machine distort the result.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def wall_time(
    grid_args: list[str], seeds: str, timesteps: int, workers: int, executor: str, output: Path
) -> tuple[float, float]:
    """
    :param grid_args: the grid and its ``--points`` filter
    :param seeds: the seeds
    :param timesteps: env steps per run
    :param workers: runs at once
    :param executor: ``local`` or ``ray``
    :param output: a fresh output folder
    :return: the wall time of ``sb3-lex benchmark`` and the CPU time of all its processes (seconds; a local Ray's
        own processes are not children, so not counted); it must end with every run done
    """
    command = [
        sys.executable, "-m", "sb3_lex", "benchmark", *grid_args, "--seeds", seeds, "--timesteps", str(timesteps),
        "--test-episodes", "5", "--workers", str(workers), "--executor", executor, "--no-report", "-o", str(output),
    ]  # fmt: skip
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}")
    return seconds, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grid", default="smoke", help="a grid file or smoke/main/original (default: smoke)")
    parser.add_argument("--points", default="scalar|lex_joint", help="regular expression of the grid points to run")
    parser.add_argument("--seeds", default="0-1")
    parser.add_argument("--timesteps", type=int, default=3000)
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray executor")
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers to this file")
    args = parser.parse_args()
    grid_args = [args.grid, "--points", args.points]
    configurations = [("local", 1), ("local", 2)] + ([] if args.no_ray else [("ray", 2)])
    times: dict[str, float] = {}
    cpu: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="benchmark_scaling_") as folder:
        for executor, workers in configurations:
            load = os.getloadavg()[0]
            key = f"{executor}-{workers}"
            times[key], cpu[key] = wall_time(grid_args, args.seeds, args.timesteps, workers, executor, Path(folder) / key)
            print(f"{executor:5s} {workers} worker(s): {times[key]:7.1f} s wall, {cpu[key]:7.1f} s CPU "
                  f"(load average before: {load:.2f})", flush=True)  # fmt: skip
    efficiency = times["local-1"] / (2 * times["local-2"])
    print(f"scaling efficiency (1 -> 2 workers): {efficiency:.2f} (goal >= 0.9)")
    # CPU work per run is what parallel workers cannot share: equal CPU at 1 and 2 workers means the runner adds no
    # work of its own, so that on an otherwise idle machine the wall time halves
    print(f"CPU time 2 workers / 1 worker: {cpu['local-2'] / cpu['local-1']:.2f}")
    results = {"seconds": times, "cpu_seconds": cpu, "scaling_efficiency": efficiency, "load_average": os.getloadavg()[0]}
    if "ray-2" in times:
        overhead = times["ray-2"] - times["local-2"]
        results["ray_overhead_seconds"] = overhead
        print(f"Ray executor vs process pool (2 workers): {overhead:+.1f} s ({overhead / times['local-2']:+.0%})")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()

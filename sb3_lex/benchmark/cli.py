"""
sb3-lex benchmark: train every point of a grid with every seed, each run one sb3-lex train, then its test phase,
then the report of all of them (sb3-lex report).

    sb3-lex benchmark GRID --seeds 0-4 -o runs/                      # every core of this machine, one run each
    sb3-lex benchmark GRID --seeds 0-4 --timesteps 300000 --workers 2 -o runs/
    sb3-lex benchmark GRID --seeds 0-1 --dry-run -o runs/            # the runs and their commands
    sb3-lex benchmark GRID --seeds 0-4 --executor ray -o runs/       # a local Ray (localhost only)
    sb3-lex benchmark GRID --seeds 0-4 --executor ray --address auto -o /shared/runs   # a Ray cluster

GRID is a grid file in the format of zoo_hyperparams/grid_original.yml ("original" names that one). Run the same
command again after a stop or a crash: finished runs are skipped, interrupted ones resume from their last
checkpoint, failed ones are tried again. On a cluster the output folder must be storage that every machine shares.
"""

import argparse
import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from sb3_lex.benchmark.runs import DEFAULT_CHECKPOINT_EVERY, BenchmarkError, expand, parse_seeds
from sb3_lex.common.errors import CommandError, write_error_message

#: grid names that stand for a file of the package
GRID_ALIASES = {
    "original": Path(__file__).parents[1] / "zoo" / "hyperparams" / "grid_original.yml",
    # the main job is the study grid on two seeds (make main)
    "main": Path(__file__).parent / "grids" / "study.yml",
    "smoke": Path(__file__).parent / "grids" / "smoke.yml",
    "study": Path(__file__).parent / "grids" / "study.yml",
    "actor_critic": Path(__file__).parent / "grids" / "actor_critic.yml",
}


def build_parser() -> argparse.ArgumentParser:
    """:return: the parser of ``sb3-lex benchmark``"""
    parser = argparse.ArgumentParser(
        prog="sb3-lex benchmark", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("grid", help=f"the grid file, or one of the package's: {', '.join(GRID_ALIASES)}")
    parser.add_argument("--seeds", default="0", help="seeds: 0-4, 0,3,7 or a mix (default: 0)")
    parser.add_argument("-o", "--output", required=True, type=Path, help="the output folder, a folder per run (required)")
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--timesteps", type=int, default=None,
                        help="train every run this many env steps (default: the grid budget's)")
    budget.add_argument("--episodes", type=int, default=None,
                        help="train every run this many episodes (default: the grid budget's)")
    parser.add_argument("--budget", default=None, help="a budget of the grid file (default: episodes, else its first)")
    parser.add_argument("--test-episodes", type=int, default=None, help="test-phase episodes (default: the budget's)")
    parser.add_argument("--points", default=None,
                        help="only the grid points whose name (or folder name) matches this regular expression "
                        "(default: every point)")
    parser.add_argument("--checkpoint-every", type=int, default=DEFAULT_CHECKPOINT_EVERY,
                        help="env steps between checkpoints: what a killed run loses at most "
                        f"(default: {DEFAULT_CHECKPOINT_EVERY})")
    parser.add_argument("--train-args", default="",
                        help='more sb3-lex train arguments for every run, e.g. "--eval-freq 20000" (default: none)')
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="local: a pool of processes on this machine; ray: Ray tasks (default: local)")
    parser.add_argument("--workers", type=int, default=None,
                        help="runs at once (local) or the CPUs of a local Ray (default: the CPU count)")
    parser.add_argument("--address", default=None,
                        help="the Ray cluster to join: auto, HOST:PORT or ray://HOST:PORT (default: none, a local Ray)")
    parser.add_argument("--cpus-per-run", type=float, default=1.0, help="the CPU request of a run's Ray task (default: 1)")
    parser.add_argument("--max-retries", type=int, default=3,
                        help="Ray: how often a task whose worker died is rerun (default: 3)")
    parser.add_argument("--ray-dashboard", action="store_true",
                        help="start the dashboard of a local Ray, on localhost (default: off)")
    parser.add_argument("--dry-run", action="store_true", help="list the runs and their commands; run nothing (default: off)")
    parser.add_argument("--no-report", action="store_true", help="do not write the report at the end (default: off)")
    parser.add_argument("--report-args", default="",
                        help='more sb3-lex report arguments, e.g. "--group-by algo objectives" (default: none)')
    parser.add_argument("--progress-every", type=float, default=30.0, help="seconds between progress lines (default: 30)")
    return parser  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """
    ``sb3-lex benchmark`` (see the module's docstring).

    :param argv: the arguments after ``benchmark`` (None: ``sys.argv[1:]``)
    :return: 0 when every run is done and the report written, 1 when a run failed or the output could not be written,
        2 for bad input (an output folder that is not this benchmark's or cannot be written included), 130 when stopped
    """
    from sb3_lex.benchmark.executors import LocalExecutor, RayExecutor
    from sb3_lex.benchmark.runner import dry_run, run_benchmark

    parser = build_parser()
    args = parser.parse_args(argv)
    grid = GRID_ALIASES.get(args.grid, Path(args.grid))
    if args.address is not None and args.executor != "ray":
        parser.error("--address joins a Ray cluster: give --executor ray too")
    try:
        train_args = tuple(shlex.split(args.train_args))
        given = [arg for arg in train_args if arg.split("=")[0] in ("-i", "--trained-agent", "--resume")]
        if given:
            raise BenchmarkError(
                f"--train-args cannot hold {given[0]}: the benchmark resumes runs from their checkpoints itself"
            )
        runs = expand(grid, parse_seeds(args.seeds), args.budget, args.timesteps, args.episodes, args.test_episodes,
                      args.points, args.checkpoint_every, train_args)  # fmt: skip
        if args.dry_run:
            dry_run(runs, args.output.resolve())
            return 0
        if args.executor == "ray":
            executor = RayExecutor(args.address, args.cpus_per_run, args.workers, args.max_retries, args.ray_dashboard)
        else:
            executor = LocalExecutor(args.workers or os.cpu_count() or 1)
        command_line = ["sb3-lex", "benchmark", *(sys.argv[1:] if argv is None else argv)]

        def expand_grid(path: Path, seeds: Sequence[int]) -> list:
            # every point of a grid file, with this invocation's budget options: what the output folder is checked by
            return expand(path, seeds, args.budget, args.timesteps, args.episodes, args.test_episodes, None,
                          args.checkpoint_every, train_args)  # fmt: skip

        return run_benchmark(runs, args.output, executor, not args.no_report, tuple(shlex.split(args.report_args)),
                             args.progress_every, command_line=command_line, expand_grid=expand_grid)  # fmt: skip
    except (BenchmarkError, CommandError) as error:
        print(f"sb3-lex benchmark: error: {error}", file=sys.stderr)
        return getattr(error, "exit_code", 2)
    except OSError as error:
        message = write_error_message(error, f"the output folder {args.output}")
        if message is None:
            raise
        print(f"sb3-lex benchmark: error: {message}. The finished runs are kept: make room (or give a writable -o) "
              "and run the same command again.", file=sys.stderr)  # fmt: skip
        return 1


if __name__ == "__main__":
    raise SystemExit(main())

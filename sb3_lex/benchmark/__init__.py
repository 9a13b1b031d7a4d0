"""
The benchmark runner: a grid (:mod:`sb3_lex.zoo.grid`) times seeds, each run one ``sb3-lex train`` in its own
folder, resumable from checkpoints, on a local process pool or on Ray, ending in the report (``sb3-lex benchmark``).
"""

from sb3_lex.benchmark.execute import RunResult, execute_run, resume_checkpoint
from sb3_lex.benchmark.executors import LocalExecutor, RayExecutor
from sb3_lex.benchmark.runner import Progress, dry_run, run_benchmark, write_report, write_summary
from sb3_lex.benchmark.runs import BenchmarkError, BenchmarkRun, expand, parse_seeds, safe_name
from sb3_lex.benchmark.state import RunFolder, RunState

__all__ = [
    "BenchmarkError",
    "BenchmarkRun",
    "LocalExecutor",
    "Progress",
    "RayExecutor",
    "RunFolder",
    "RunResult",
    "RunState",
    "dry_run",
    "execute_run",
    "expand",
    "parse_seeds",
    "resume_checkpoint",
    "run_benchmark",
    "safe_name",
    "write_report",
    "write_summary",
]

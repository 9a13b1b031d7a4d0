"""``sb3-lex report RUNS... -o OUT``: the report as a command (also ``python -m sb3_lex.analysis``)."""

from __future__ import annotations

import argparse
import sys
import time

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The report's argument parser."""
    from sb3_lex.analysis.report import DEFAULT_METRICS, RANK_METRICS

    parser = argparse.ArgumentParser(
        prog="sb3-lex report",
        description="Group, rank and compare training runs from their TensorBoard logs, run records and test phases; "
        "write figures, tables and a self-contained HTML report.",
    )
    parser.add_argument(
        "runs", nargs="+", help="folders holding runs (any depth: rl_zoo3 logs/, the study's session folders), or event files"
    )
    parser.add_argument("-o", "--output", required=True, help="output folder (created)")
    parser.add_argument(
        "--where",
        nargs="+",
        default=[],
        metavar="KEY=VALUE",
        help="keep runs whose field satisfies each condition: algo=lex_dqn, batch_size>=64, label='Ant*' "
        "(=, !=, >, <, >=, <=; keys: label env algo seed objectives model reward size and hyperparameters)",
    )
    parser.add_argument(
        "--tags", nargs="+", default=[], metavar="TAG", help="keep runs having all these tags: LEX 20S 512,128"
    )
    parser.add_argument(
        "--group-by",
        nargs="+",
        default=["label"],
        metavar="KEY",
        help="grouping keys (default: label, i.e. the seeds of one configuration); e.g. reward, or algo objectives",
    )
    parser.add_argument(
        "--metrics",
        nargs="+",
        default=[],
        metavar="PATTERN",
        help=f"shell patterns of metrics (TensorBoard tags, test_phase/<column>); default: {' '.join(DEFAULT_METRICS)}",
    )
    parser.add_argument(
        "--x", dest="x_axis", choices=["timesteps", "episodes"], default="timesteps", help="x axis of the curves"
    )
    parser.add_argument(
        "--rank-by",
        default=None,
        metavar="METRIC",
        help=f"metric that ranks runs and groups (default: first of {', '.join(RANK_METRICS)})",
    )
    parser.add_argument(
        "--rank-stat",
        choices=["final", "max"],
        default="final",
        help="rank runs by the final score or by the best value (the original study's order)",
    )
    parser.add_argument(
        "--final-fraction", type=float, default=0.1, help="share of the last steps averaged for a training metric's score"
    )
    parser.add_argument("--points", type=int, default=200, help="grid points of the resampled curves")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap resamples")
    parser.add_argument("--confidence", type=float, default=0.95, help="coverage of the intervals")
    parser.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    parser.add_argument("--max-paths", type=int, default=20, help="test episodes per run in the xy-path figures")
    parser.add_argument("--formats", nargs="+", default=["png", "svg"], choices=["png", "svg", "pdf"], help="figure formats")
    parser.add_argument(
        "--no-videos", action="store_true", help="leave out the videos (GIF, MP4) found in the runs and the input folders"
    )
    parser.add_argument(
        "--inline-video-mb",
        type=float,
        default=10.0,
        metavar="MB",
        help="a video up to this size goes inline in report.html; a larger one is copied to OUT/videos/ and linked "
        "(0: link every video; default 10)",
    )
    parser.add_argument("--jobs", type=int, default=None, help="loader processes (default: the CPU count)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    """
    Run the report command.

    :param argv: the arguments (default: ``sys.argv[1:]``)
    :return: 0 on success, 2 for bad options or keys, no runs found or an output folder that cannot be written (the
        message says which), 1 when writing failed midway (a full disk)
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    from sb3_lex.analysis.report import ReportOptions, write_report

    options = ReportOptions(
        where=args.where,
        tags=args.tags,
        group_by=args.group_by,
        metrics=args.metrics,
        x_axis=args.x_axis,
        points=args.points,
        final_fraction=args.final_fraction,
        rank_by=args.rank_by,
        rank_stat=args.rank_stat,
        reps=args.reps,
        confidence=args.confidence,
        seed=args.seed,
        max_paths=args.max_paths,
        formats=args.formats,
        videos=not args.no_videos,
        inline_video_mb=args.inline_video_mb,
    )
    from sb3_lex.common.errors import CommandError, check_writable, write_error_message

    start = time.perf_counter()
    try:
        options.check()
        check_writable(args.output, "the report's output folder")
        report = write_report(args.runs, args.output, options, jobs=args.jobs, progress=not args.no_progress)
    except (ValueError, CommandError) as error:
        print(f"sb3-lex report: error: {error}", file=sys.stderr)
        return getattr(error, "exit_code", 2)
    except OSError as error:
        message = write_error_message(error, f"the report's output folder {args.output}")
        if message is None:
            raise
        print(f"sb3-lex report: error: {message}", file=sys.stderr)
        return 1
    skipped = sum(p.severity == "skipped" for p in report.problems)
    trimmed = sum(p.severity == "trimmed" for p in report.problems)
    print(
        f"{len(report.runs)} runs in {len(report.groups)} groups, {len(report.curves) + len(report.score_metrics)} metrics;"
        f" problems: {skipped} skipped, {trimmed} trimmed, {len(report.problems) - skipped - trimmed} notes"
        f" ({time.perf_counter() - start:.1f} s)"
    )
    print(f"report: {args.output}/report.html")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

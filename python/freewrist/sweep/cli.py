"""``freewrist sweep SPEC.toml``: run (or resume) a sweep; docs/sweep.md."""

from __future__ import annotations

import sys
from pathlib import Path

from ..cli_args import int_in

EXIT_INTERRUPTED = 130  # as a shell reports a process stopped by SIGINT


def executor_arguments(parser) -> None:
    """--workers / --scheduler / --dask-local / --in-process (at most one)."""
    parser.add_argument("--workers", type=int_in(1, 1024), help="local worker processes (default: one per core)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                        help="run on this Dask scheduler's workers (each must have this freewrist installed)")
    parser.add_argument("--dask-local", type=int_in(1, 1024), metavar="N", help="start a Dask LocalCluster of N workers")
    parser.add_argument("--in-process", action="store_true", help="run every task in this process (debugging)")


def executor_of(args):
    from .executors import make_executor

    return make_executor(workers=args.workers, scheduler=args.scheduler, dask_local=args.dask_local,
                         in_process=args.in_process)


def report_outcome(outcome, command: str) -> int:
    """Print what finished (and how to resume an interrupted sweep); the exit code."""
    print(f"{outcome.finished}/{outcome.tasks} tasks finished ({outcome.skipped} before this run,"
          f" {outcome.done} done and {outcome.failed} failed in {outcome.wall_s:.1f} s)")
    if outcome.failures:
        print(f"{len(outcome.failures)} failed tasks (rows with task_status = failed; listed in summary.md):")
        for task_id, error_type, message in outcome.failures[:10]:
            print(f"  {task_id}: {error_type}: {(message or '').splitlines()[0] if message else ''}")
    if outcome.rows_path:
        print(f"rows: {outcome.rows_path}, {outcome.csv_path}")
    if outcome.interrupted:
        print(f"interrupted: resume with `{command} --resume --out {outcome.out_dir}`", file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0


def _command(args) -> int:
    try:  # the optional extra (pip install 'freewrist[sweep]'): imported only when a sweep runs
        from .engine import run_sweep
        from .spec import load_spec
        from .store import SPEC_COPY
    except ImportError as e:
        raise ValueError(f"freewrist sweep needs pyarrow (pip install 'freewrist[sweep]'): {e}") from None
    executor = executor_of(args)  # the options first: a wrong combination says so before any work
    if args.spec is None:
        if not (args.resume and args.out):
            raise ValueError("give a SPEC.toml, or --resume --out DIR to resume the sweep in DIR")
        spec_path = Path(args.out) / SPEC_COPY
    else:
        spec_path = Path(args.spec)
    spec = load_spec(spec_path)
    out = Path(args.out) if args.out else Path("out") / "sweeps" / spec.name
    print(f"sweep {spec.name} ({spec.study}) on {executor.describe()} -> {out}")
    outcome = run_sweep(spec, out, executor, resume=args.resume, retry_failed=args.retry_failed,
                        spec_text=spec_path.read_text(encoding="utf-8"), show_progress=not args.quiet)
    summary = out / "summary.md"
    if summary.exists() and not args.quiet:
        print(summary.read_text(encoding="utf-8"))
    return report_outcome(outcome, "freewrist sweep")


def register(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="a parameter sweep of a study (SPEC.toml, docs/sweep.md): rows in Parquet/CSV")
    p.add_argument("spec", nargs="?", help="the sweep's spec (TOML); with --resume, default DIR/spec.toml")
    p.add_argument("--out", help="output directory (default out/sweeps/<name>)")
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out: finished tasks are not re-run")
    p.add_argument("--retry-failed", action="store_true", help="with --resume, run the failed tasks again")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary table")
    executor_arguments(p)
    p.set_defaults(func=_command)

"""The ``servo-sim sweep`` and ``servo-sim study-plot`` commands (added to the CLI's parser)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from servo_sim.cli_options import non_negative_int, positive_float, positive_int


def _cmd_sweep(args: argparse.Namespace) -> int:
    from servo_sim.study import store
    from servo_sim.study.runner import StudyRequest, run_study
    from servo_sim.study.spec import StudyError  # lazy: numpy and the experiment layer

    target = Path(args.target)
    is_study = target.is_dir() and (target / store.STUDY_JSON).is_file()
    if args.replay_set is not None:
        if not is_study:
            raise StudyError(f"--replay-set: {target} is not a study directory (no study.json)")
        from servo_sim.study.replay import replay_set

        result = replay_set(
            target, args.replay_set, Path(args.out) if args.out else None, overwrite=args.overwrite
        )
        print(result)
        return 0
    if is_study:
        if not args.resume:
            raise StudyError(f"{target} is a study directory: add --resume or --replay-set ID")
        out, experiment = target, None
    else:
        if not args.out:
            raise StudyError("--out DIR is required for a new study")
        out, experiment = Path(args.out), target
    req = StudyRequest(
        experiment=experiment,
        out=out,
        grid=tuple(args.grid),
        monte_carlo=tuple(args.monte_carlo),
        samples=args.samples,
        seed=args.seed,
        duration=args.duration,
        criteria=tuple(args.criterion),
        chunk_size=args.chunk_size,
        scheduler=args.scheduler,
        workers=args.workers,
        resume=args.resume,
        overwrite=args.overwrite,
        progress=not args.no_progress,
    )
    result = run_study(req)
    if result.interrupted:
        from servo_sim import termination

        kept = len(list((out / store.CHUNKS).glob("chunk-*.parquet")))
        print(
            f"servo-sim sweep: {termination.describe()}; {kept} of {result.chunks} chunks kept in "
            f"{out} (servo-sim sweep {out} --resume continues)",
            file=sys.stderr,
        )
        return termination.exit_code()  # 130, or 143 (SIGTERM), 129 (SIGHUP)
    rate = f", {rate_text(result.sets_per_s)} sets/s" if result.computed_chunks else ""
    print(
        f"wrote {out / store.RESULTS}: {result.n_sets} sets: {verdicts(result)} "
        f"({result.computed_chunks} of {result.chunks} chunks computed in "
        f"{result.wall_time:.1f} s{rate})"
    )
    return 0


def rate_text(rate: float) -> str:
    """Sets/s as the summary line shows it: whole numbers from 10 on, two digits below (a
    study of long scalar-loop sets runs well under one set a second)."""
    return f"{rate:.0f}" if rate >= 10 else f"{rate:.2g}"


#: Errored sets whose errors the summary line quotes.
ERRORS_SHOWN = 3


def verdicts(result) -> str:
    """``P passed the criteria, F failed them, E errored (set 3: why; ...)``."""
    errored = result.errored or 0
    failed = result.n_sets - (result.passed or 0) - errored
    text = f"{result.passed} passed the criteria, {failed} failed them, {errored} errored"
    if errored:
        shown = "; ".join(f"set {i}: {e}" for i, e in result.errors[:ERRORS_SHOWN])
        more = f"; {errored - ERRORS_SHOWN} more in study.json" if errored > ERRORS_SHOWN else ""
        text += f" ({shown}{more})"
    return text


def _cmd_study_plot(args: argparse.Namespace) -> int:
    from servo_sim.study.plot import plot_study

    for path in plot_study(
        Path(args.study),
        Path(args.out) if args.out else None,
        args.metric,
        args.worst,
        overwrite=args.overwrite,
    ):
        print(f"wrote {path}")
    return 0


def add_subparsers(sub) -> None:
    """Add ``sweep`` and ``study-plot`` to the CLI's subcommands."""
    sweep = sub.add_parser(
        "sweep",
        help="parameter grid or Monte-Carlo study of an experiment: the vectorised batch where it "
        "applies, else the in-process loop (Parquet results)",
    )
    sweep.add_argument(
        "target", help="experiment file, or a study directory (--resume, --replay-set)"
    )
    sweep.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=START:STOP:N",
        help="grid axis (N points, ends included) or KEY=V1,V2,...; repeatable",
    )
    sweep.add_argument(
        "--monte-carlo",
        action="append",
        default=[],
        metavar="KEY=DIST",
        help="uniform(A,B), normal(MU,SIGMA) or lognormal(MU,SIGMA); repeatable",
    )
    sweep.add_argument("--samples", type=positive_int, default=None, help="Monte-Carlo sets")
    sweep.add_argument(
        "--seed", type=non_negative_int, default=None, help="Monte-Carlo seed (default 0)"
    )
    sweep.add_argument(
        "--duration", type=positive_float, default=None, help="override the duration in s"
    )
    sweep.add_argument(
        "--criterion",
        action="append",
        default=[],
        metavar="METRIC<=V",
        help="pass/fail bound (also criteria: in the experiment); repeatable",
    )
    sweep.add_argument("--out", default=None, help="study directory to create (replay: run dir)")
    sweep.add_argument("--chunk-size", type=positive_int, default=None, help="sets per chunk")
    sweep.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="run the chunks on this Dask cluster (default: this machine's cores)",
    )
    sweep.add_argument("--workers", type=positive_int, default=None, help="local worker processes")
    sweep.add_argument("--resume", action="store_true", help="continue an interrupted study")
    sweep.add_argument("--overwrite", action="store_true", help="replace an existing study")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.add_argument(
        "--replay-set",
        type=non_negative_int,
        default=None,
        metavar="ID",
        help="re-run set ID of a study as a single in-process run with its bag",
    )
    sweep.set_defaults(func=_cmd_sweep)

    plot = sub.add_parser(
        "study-plot", help="robustness maps, histograms and worst cases of a study"
    )
    plot.add_argument("study", help="study directory (servo-sim sweep --out)")
    plot.add_argument("--out", default=None, help="directory for the figures (default STUDY/plots)")
    plot.add_argument(
        "--metric", default=None, help="metric to map (default: the first criterion's, else iae)"
    )
    plot.add_argument("--worst", type=non_negative_int, default=5, help="worst cases to list")
    plot.add_argument(
        "--overwrite", action="store_true", help="replace figures and worst_cases.csv already there"
    )
    plot.set_defaults(func=_cmd_study_plot)

"""The ``servo-sim`` command line (``servo-sim -h`` lists the commands).

User errors (a bad file, an existing output, a bad bag) print one line naming the problem and
exit with code 2; a run that fails exits 1 and says which node failed; any other exception is a
bug and ends with its traceback (exit 1).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from servo_sim import termination
from servo_sim.errors import USER_ERROR, USER_ERRORS


def _run_all(
    experiment: Path,
    out: Path,
    overwrite: bool,
    in_process: bool,
    progress: bool,
    timeout: float | None,
    domain_id: int | None = None,
    split_hosts: bool = False,
    foxglove: tuple[int, str] | None = None,
    pin_loop: bool = True,
) -> list:
    """Run every variant of an experiment file; a sweep writes one run directory per value."""
    from servo_sim.experiment import load_experiments
    from servo_sim.sim.in_process import run_in_process

    exps = load_experiments(experiment)
    if len(exps) > 1:
        out.mkdir(parents=True, exist_ok=True)
    results = []
    for exp in exps:
        target = out / exp.variant if len(exps) > 1 else out
        if in_process:
            results.append(run_in_process(exp, target, overwrite, progress=progress))
        else:
            from servo_sim.orchestration.ros_run import (
                run_experiment,  # rclpy: only for runs through ROS
            )
            from servo_sim.tools.foxglove_bridge import bridge_observer

            results.append(
                run_experiment(
                    exp,
                    target,
                    overwrite,
                    progress=progress,
                    wall_timeout=timeout,
                    domain_id=domain_id,
                    split_hosts=split_hosts,
                    observer=None if foxglove is None else bridge_observer(exp, *foxglove),
                    pin_loop=pin_loop,
                )
            )
    return results


def _summaries(results: list) -> str:
    """Write each run's summary.json and return the metrics table of all of them."""
    from servo_sim.analysis.loaded_run import load_run, run_metrics, write_summary
    from servo_sim.analysis.metrics import format_table

    table = {}
    for result in results:
        run = load_run(result.out, data=result.data)
        metrics = run_metrics(run)
        write_summary(run, metrics)
        table[run.name] = metrics
    return format_table(table)


def _cmd_run(args: argparse.Namespace) -> int:
    from servo_sim.results.run_result import describe_result

    if args.foxglove is not None and args.in_process:
        raise ValueError("--foxglove serves a ROS run: drop --in-process")
    results = _run_all(
        Path(args.experiment),
        Path(args.out),
        args.overwrite,
        args.in_process,
        not args.no_progress,
        args.timeout,
        args.domain_id,
        args.split_hosts,
        None if args.foxglove is None else (args.foxglove, args.foxglove_host),
        not args.no_pin,
    )
    for result in results:
        print(describe_result(result))
    print(_summaries(results))
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from servo_sim.analysis.export import export_csv

    result = export_csv(Path(args.bag), Path(args.csv), overwrite=args.overwrite)
    note = " (bag truncated: the recording was cut short)" if result.truncated else ""
    print(f"wrote {result.csv_path}: {result.rows} rows, columns {', '.join(result.columns)}{note}")
    return 0


def _cmd_graph(args: argparse.Namespace) -> int:
    from motor_sim.bondgraph import describe, load_model, render_png

    model = load_model(args.model)
    if args.block_diagram:
        from motor_sim.bondgraph.block_diagram import render_block_diagram

        render_block_diagram(model, Path(args.out))
    else:
        render_png(model, Path(args.out))
    print(describe(model))
    print(f"wrote {args.out}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from servo_sim.analysis.loaded_run import load_run
    from servo_sim.analysis.plots import legend_labels, plot_all

    runs = [load_run(p) for p in args.bags]
    labels = legend_labels([r.info for r in runs]) if len(runs) > 1 else [runs[0].name]
    results = plot_all(
        [(label, r.table, r.info) for label, r in zip(labels, runs, strict=True)],
        Path(args.out),
        overwrite=args.overwrite,
    )
    for result in results:
        print(f"wrote {result.path}")
    return 0


def _cmd_metrics(args: argparse.Namespace) -> int:
    from servo_sim.analysis.loaded_run import load_run, run_metrics
    from servo_sim.analysis.metrics import format_table

    metrics = {}
    for path in args.bags:
        run = load_run(path)
        metrics[run.name] = run_metrics(run)
    print(json.dumps(metrics, indent=2) if args.json else format_table(metrics))
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from servo_sim.tools.reproduce import reproduce

    rep = reproduce(
        Path(args.out), args.overwrite, args.in_process, args.quick, progress=not args.no_progress
    )
    for claim in rep.claims:
        print(f"{claim.figure:9s} {'true ' if claim.holds else 'FALSE'} {claim.claim}")
        if claim.criterion:
            print(f"          criterion: {claim.criterion}")
        print(f"          measured: {claim.measured}")
    print(f"figures and report: {rep.report}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    """The paper reproduced through ROS, plus the open-loop step exported to CSV."""
    from servo_sim.analysis.export import export_csv

    code = _cmd_reproduce(args)
    run = Path(args.out) / "runs" / "open_loop_bond_graph" / "run"
    exported = export_csv(run / "bag", run / "open_loop_step.csv")
    print(f"open-loop step: bag {run / 'bag'}, csv {exported.csv_path} ({exported.rows} rows)")
    return code


#: Subcommands their own modules define, in ``--help`` order: a module is imported only when
#: its command runs (or for the full ``--help``), so a run does not load the lab, the bridge,
#: the param tool or the study (~50 ms of its start-up).
MODULE_COMMANDS = {
    "tf": "servo_sim.tools.tf",
    "param": "servo_sim.tools.param",
    "lab": "servo_sim.lab.server",
    "replay": "servo_sim.tools.replay",
    "bench": "servo_sim.tools.bench",
    "sweep": "servo_sim.study.cli",
    "study-plot": "servo_sim.study.cli",
}


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``servo-sim``; with ``command`` (the first argument) the
    subcommands of other modules are left out unless it is one of them."""
    import importlib

    from servo_sim import cli_options
    from servo_sim.tools import foxglove_options

    # One line for every parse error, as for the other user errors (exit 2).
    parser = cli_options.ArgumentParser(prog="servo-sim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser(
        "run", help="run an experiment and record it to a bag (one per sweep value)"
    )
    run.add_argument("experiment", help="experiment file (config/experiments/*.yaml)")
    run.add_argument("--out", required=True, help="run directory to create")
    run.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    run.add_argument("--in-process", action="store_true", help="run without ROS, same classes")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument(
        "--timeout", type=cli_options.positive_float, default=None, help="wall-clock limit in s"
    )
    run.add_argument(
        "--split-hosts",
        action="store_true",
        help="plant and recorder in one network namespace, controllers in another (root)",
    )
    run.add_argument(
        "--domain-id",
        type=cli_options.domain_id,
        default=None,
        help="ROS domain of the run (default: a free one, reserved for the run)",
    )
    run.add_argument(
        "--no-pin",
        action="store_true",
        help="do not bind the plant and its controllers to one CPU core in lockstep (default: "
        "bound, the step handoff is then a context switch, not a wake-up of another core)",
    )
    foxglove_options.add_argument(run)
    run.set_defaults(func=_cmd_run)

    export = sub.add_parser("export", help="export a bag to CSV, one row per plant step")
    export.add_argument("bag", help="bag directory (DIR/bag)")
    export.add_argument("--csv", required=True, help="CSV file to write")
    export.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing CSV (a run's own files are never written)",
    )
    export.set_defaults(func=_cmd_export)

    graph = sub.add_parser("graph", help="render a bond graph model and print its equations")
    graph.add_argument("model", help="model file (config/models/*.yaml)")
    graph.add_argument("--out", required=True, help="PNG file to write")
    graph.add_argument(
        "--block-diagram",
        action="store_true",
        help="draw the block diagram derived from the causal bond graph (paper Fig 4)",
    )
    graph.set_defaults(func=_cmd_graph)

    plot = sub.add_parser("plot", help="plot one or more runs (several on one axis)")
    plot.add_argument("bags", nargs="+", help="run directories or their bags")
    plot.add_argument("--out", required=True, help="directory for the PNG files")
    plot.add_argument(
        "--overwrite",
        action="store_true",
        help="replace PNG files already there (a run's own files are never written)",
    )
    plot.set_defaults(func=_cmd_plot)

    metrics = sub.add_parser("metrics", help="step and tracking metrics of one or more runs")
    metrics.add_argument("bags", nargs="+", help="run directories or their bags")
    metrics.add_argument("--json", action="store_true", help="print JSON instead of a table")
    metrics.set_defaults(func=_cmd_metrics)

    for name, func, text in (
        ("reproduce", _cmd_reproduce, "the paper's figures, their metrics and claims (REPORT.md)"),
        ("demo", _cmd_demo, "the built-in demonstration (what `make demo` runs): reproduce"),
    ):
        cmd = sub.add_parser(name, help=text)
        cmd.add_argument(
            "--out",
            default="runs/demo" if name == "demo" else None,
            required=name != "demo",
            help="output directory",
        )
        cmd.add_argument("--overwrite", action="store_true", help="replace earlier outputs")
        cmd.add_argument("--in-process", action="store_true", help="run without ROS")
        cmd.add_argument("--quick", action="store_true", help="shortened scenarios")
        cmd.add_argument("--no-progress", action="store_true", help="no progress bar")
        cmd.set_defaults(func=func)

    if command in sub.choices:
        return parser
    wanted = [MODULE_COMMANDS[command]] if command in MODULE_COMMANDS else MODULE_COMMANDS.values()
    for name in dict.fromkeys(wanted):  # each module once, in order
        module = importlib.import_module(name)
        (getattr(module, "add_subparser", None) or module.add_subparsers)(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``servo-sim``.

    A user error (:data:`servo_sim.errors.USER_ERRORS`) prints one line and returns 2; a failed
    run returns its :class:`~servo_sim.results.run_result.RunError` code; Ctrl-C, SIGTERM and
    SIGHUP, from the first line on, stop the command cleanly and return 130, 143 or 129
    (:mod:`servo_sim.termination`); anything else is a bug and propagates with its traceback
    (exit 1).
    """
    whole_process = argv is None  # the program itself, not a caller in its own process
    argv = sys.argv[1:] if argv is None else argv
    command = argv[0] if argv and not argv[0].startswith("-") else None
    with termination.as_ctrl_c(whole_process):
        try:
            return _main(argv)
        except KeyboardInterrupt:
            where = f"servo-sim {command}" if command else "servo-sim"
            print(f"{where}: {termination.describe()}", file=sys.stderr)
            return termination.exit_code()


def _main(argv: list[str]) -> int:
    """Parse ``argv`` and run its command; user errors and failed runs become exit codes."""
    from servo_sim import blas_threads

    blas_threads.pin()  # before anything imports numpy; the nodes and workers inherit it
    from servo_sim.results.run_result import RunError

    args = build_parser(argv[0] if argv else None).parse_args(argv)
    try:
        return args.func(args)
    except RunError as err:
        print(f"servo-sim {args.command}: {err}", file=sys.stderr)
        return err.exit_code
    except USER_ERRORS as err:
        print(f"servo-sim {args.command}: {err}", file=sys.stderr)
        return USER_ERROR


if __name__ == "__main__":
    sys.exit(main())

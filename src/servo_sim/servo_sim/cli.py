"""The ``servo-sim`` command line: run, export, graph and demo (``servo-sim -h`` lists them).

User errors (a bad file, an existing output, a bad bag) print one line naming the problem and
exit with code 2; a run that fails exits 1 and says which node failed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from motor_sim.bondgraph import BondGraphError
from motor_sim.plant import PlantError
from servo_sim import paths
from servo_sim.run_files import OutputError
from servo_sim.yaml_source import ConfigError

USER_ERROR = 2


def _cmd_run(args: argparse.Namespace) -> int:
    from servo_sim.experiment import load_experiment
    from servo_sim.inprocess import run_in_process
    from servo_sim.run import describe_result, run_experiment

    exp = load_experiment(args.experiment)
    if args.in_process:
        result = run_in_process(exp, Path(args.out), args.overwrite, progress=not args.no_progress)
    else:
        result = run_experiment(
            exp,
            Path(args.out),
            args.overwrite,
            progress=not args.no_progress,
            wall_timeout=args.timeout,
        )
    print(describe_result(result))
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from servo_sim.export import export_csv

    result = export_csv(Path(args.bag), Path(args.csv))
    note = " (bag truncated: the recording was cut short)" if result.truncated else ""
    print(f"wrote {result.csv_path}: {result.rows} rows, columns {', '.join(result.columns)}{note}")
    return 0


def _cmd_graph(args: argparse.Namespace) -> int:
    from motor_sim.bondgraph import describe, load_model, render_png

    model = load_model(args.model)
    render_png(model, Path(args.out))
    print(describe(model))
    print(f"wrote {args.out}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from servo_sim.experiment import load_experiment
    from servo_sim.export import export_csv
    from servo_sim.run import describe_result, run_experiment

    out = Path(args.out)
    exp = load_experiment(paths.config_dir() / "experiments" / "open_loop_step.yaml")
    result = run_experiment(exp, out / exp.name, args.overwrite, progress=not args.no_progress)
    csv = out / exp.name / "open_loop_step.csv"
    exported = export_csv(result.bag, csv)
    print(describe_result(result))
    print(f"  csv:      {csv} ({exported.rows} rows)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``servo-sim``."""
    parser = argparse.ArgumentParser(prog="servo-sim", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run an experiment and record it to a bag")
    run.add_argument("experiment", help="experiment file (config/experiments/*.yaml)")
    run.add_argument("--out", required=True, help="run directory to create")
    run.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    run.add_argument("--in-process", action="store_true", help="run without ROS, same classes")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--timeout", type=float, default=None, help="wall-clock limit in s")
    run.set_defaults(func=_cmd_run)

    export = sub.add_parser("export", help="export a bag to CSV, one row per plant step")
    export.add_argument("bag", help="bag directory (DIR/bag)")
    export.add_argument("--csv", required=True, help="CSV file to write")
    export.set_defaults(func=_cmd_export)

    graph = sub.add_parser("graph", help="render a bond graph model and print its equations")
    graph.add_argument("model", help="model file (config/models/*.yaml)")
    graph.add_argument("--out", required=True, help="PNG file to write")
    graph.set_defaults(func=_cmd_graph)

    demo = sub.add_parser("demo", help="the built-in demonstration (what `make demo` runs)")
    demo.add_argument("--out", default="runs/demo", help="output directory")
    demo.add_argument("--overwrite", action="store_true", help="replace earlier demo outputs")
    demo.add_argument("--no-progress", action="store_true", help="no progress bar")
    demo.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``servo-sim``."""
    from servo_sim.bag_reader import BagError
    from servo_sim.run import RunError

    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, OutputError, BagError, PlantError, BondGraphError) as err:
        print(f"servo-sim {args.command}: {err}", file=sys.stderr)
        return USER_ERROR
    except RunError as err:
        print(f"servo-sim {args.command}: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print(f"servo-sim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
